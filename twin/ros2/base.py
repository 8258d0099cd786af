"""``twin ros2 base``: the twin as kobuki_ros's node on a ROS 2 graph, over DDS (twin/ros2/dds.py).

The node is ``kobuki`` (kobuki_node's launch file gives that name) in the namespace asked for, with
kobuki_ros's relative names, types and QoS (kobuki-base/kobuki_ros, ``kobuki_ros.cpp``; docs/ros2.md has the
table): it takes ``commands/velocity`` (geometry_msgs/Twist, QoS 10) and, for the many nodes that publish it,
``cmd_vel``; ``commands/reset_odometry`` (std_msgs/Empty); it publishes ``odom`` (depth 50), ``/tf`` and
``joint_states``, ``sensors/imu_data``, ``sensors/core`` and the ``events/*`` (depth 100, reliable, as kobuki_ros),
``/tf_static`` (transient-local, depth 1, as tf2's static broadcaster), ``scan`` (best-effort, depth 5: ROS 2's
sensor-data profile, as laser drivers use it), ``ground_truth`` (which no robot has) and, with sim time,
``/clock`` (reliable, depth 1: rclcpp's best-effort clock subscribers match it). Services under the node:
``~/pause_physics``, ``~/unpause_physics``, ``~/reset_simulation`` (std_srvs/srv/Empty, Gazebo's names and
type) and ``~/step`` (twin_msgs/srv/Step).

The loop, its pacing, lock-step and the simulation control are twin/ros/session.py's, the same as ROS 1's.
"""

from __future__ import annotations

import functools
import signal
import time

from twin.ros import fill
from twin.ros.session import BaseReport, BaseSession, Control, LockStep
from twin.ros2 import dds, types
from twin.ros2.dds import DEFAULT, SENSOR_DATA, STATIC, GraphOptions, QosProfile
from twin.ros2.messages import Ros2Kit

__all__ = ["BaseNode", "BaseReport", "ros2_name"]

NODE_NAME = "kobuki"
PARAMETERS = {"odom_frame": "odom", "base_frame": "base_footprint", "publish_tf": True}
"""kobuki_ros's frame parameters and their values in its kobuki_node_params.yaml."""
COMMAND_TOPICS = ("commands/velocity", "cmd_vel")
RESET_ODOMETRY_TOPIC = "commands/reset_odometry"
SERVICES = {"~/pause_physics": Control.PAUSE, "~/unpause_physics": Control.RESUME,
            "~/reset_simulation": Control.RESET}
STEP_SERVICE = "~/step"
EMPTY, STEP = "std_srvs/srv/Empty", "twin_msgs/srv/Step"
#: kobuki_ros's publishers' depths (reliable, volatile), by output; the rest take DEFAULT.
QOS = {"odometry": QosProfile(50), "tf": QosProfile(100), "joints": QosProfile(100), "imu": QosProfile(100),
       "core": QosProfile(100), "bumpers": QosProfile(100), "cliffs": QosProfile(100),
       "wheel_drops": QosProfile(100), "scan": SENSOR_DATA}
CLOCK_QOS = QosProfile(1)


def ros2_name(topic: str) -> str:
    """A sensor's ROS 1 topic as kobuki_ros names it: ``/mobile_base/events/bumper`` -> ``events/bumper``,
    ``/odom`` -> ``odom`` (relative, so that a namespace applies)."""
    prefix = "/mobile_base/"
    return topic[len(prefix):] if topic.startswith(prefix) else topic.lstrip("/")


class BaseNode:
    def __init__(self, twin, *, real_time_factor: float | None = 1.0, sim_time: bool = False,
                 duration_s: float | None = None, initial_pose=(0.0, 0.0, 0.0), lockstep: LockStep | None = None,
                 paused: bool = False, graph: GraphOptions | None = None, parameters: dict | None = None):
        self.twin = twin
        self.graph = graph = graph or GraphOptions()
        self.sim_time = sim_time or lockstep is not None
        self.session = BaseSession(twin, initial_pose=initial_pose, real_time_factor=real_time_factor,
                                   duration_s=duration_s, lockstep=lockstep, paused=paused)
        self.parameters = {**PARAMETERS, **(parameters or {})}
        self.kit = Ros2Kit(graph.distro)
        self.node: dds.Node | None = None
        self._tick = fill.TickMessages(self.kit, twin, fill.Names(
            self.parameters["odom_frame"], self.parameters["base_frame"], bool(self.parameters["publish_tf"])))
        self._command_readers: list = []

    def stop(self, *_):
        self.session.stop()

    # ------------------------------------------------------------ BaseIO
    def publish(self, sim_time_s: float, again: bool) -> float:
        seconds = sim_time_s if self.sim_time else time.time()
        stamp = self.kit.stamp(seconds)
        if self.sim_time:
            self._writers["clock"].write(self.kit.new(fill.CLOCK, clock=stamp))
        if sim_time_s == 0.0 and not again:
            self._tick.restart()
            self._writers["tf_static"].write(self._tick.static(stamp))
        for output, msg in self._tick(stamp):
            self._writers[output].write(msg)
        return seconds

    def check(self) -> None:
        """DDS has no master to lose: nothing to check."""

    def command_publishers(self) -> int:
        return sum(len(reader.get_matched_publications()) for reader in self._command_readers)

    # ------------------------------------------------------------ run
    def open(self) -> dds.Node:
        """Join the graph: the publishers, subscriptions and services (``run`` calls it)."""
        node = self.node = dds.Node(NODE_NAME, self.graph)
        session = self.session
        writers = {"tf": node.publisher("/tf", fill.TF_MESSAGE, QOS["tf"]),
                   "tf_static": node.publisher("/tf_static", fill.TF_MESSAGE, STATIC),
                   "joints": node.publisher("joint_states", fill.JOINT_STATE, QOS["joints"]),
                   "truth": node.publisher("ground_truth", fill.ODOMETRY, DEFAULT)}
        for sensor in self.twin.sensors.values():
            if sensor.topic:
                writers[sensor.name] = node.publisher(ros2_name(sensor.topic), fill.message_type(sensor.reading, False),
                                                      QOS.get(sensor.name, DEFAULT))
        if self._tick.switches:
            writers["core"] = node.publisher("sensors/core", "kobuki_ros_interfaces/msg/SensorState", QOS["core"])
        if self.sim_time:
            writers["clock"] = node.publisher("/clock", fill.CLOCK, CLOCK_QOS)
        self._writers = writers

        def on_command(msg) -> None:
            session.command(msg.linear.x, msg.angular.z, str(msg.sample_info.publication_handle))

        self._command_readers = [node.subscription(topic, fill.TWIST, on_command) for topic in COMMAND_TOPICS]
        node.subscription(RESET_ODOMETRY_TOPIC, "std_msgs/msg/Empty", lambda _msg: session.control(
            Control.RESET_ODOMETRY))
        for name, kind in SERVICES.items():
            node.service(name, EMPTY, functools.partial(self._serve, kind))
        node.service(STEP_SERVICE, STEP, self._serve_step)
        return node

    def _serve(self, kind: Control, _request):
        self.session.control(kind)
        return types.new(self.graph.distro, f"{EMPTY}_Response")

    def _serve_step(self, request):
        result = self.session.control(Control.STEP, int(request.steps))
        return types.new(self.graph.distro, f"{STEP}_Response", success=result.success, message=result.message,
                         time_s=result.time_s)

    def run(self) -> BaseReport:
        self.open()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.stop)
        try:
            return self.session.run(self)
        finally:
            self.node.close()
