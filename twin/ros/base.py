"""``twin ros base``: the twin as the ``mobile_base`` node, standing where kobuki_node stands (ROS 1).

Subscribes to ``/mobile_base/commands/velocity`` and ``/cmd_vel`` (geometry_msgs/Twist): a command is held
and times out after 0.6 s, as on the robot (the twin's own firmware timeout). Publishes at the odometry
rate (50 Hz): ``/odom`` (frame odom, child base_footprint, from the encoders), ``/tf``, ``/joint_states``,
``/mobile_base/sensors/imu_data`` (yaw and yaw rate: the gyro's on the kobuki drive profile, MuJoCo's on the
paper profile) and, clearly apart, ``/ground_truth``, which a real robot does not have. Each of the twin's
sensors is published on its own topic (``~<sensor>_topic``: ``~odometry_topic``, ``~imu_topic``,
``~bumpers_topic``, ``~scan_topic``...), as twin/ros/messages.py turns its reading into messages: the
Kobuki's switches as an event per change (kobuki_msgs), a scan once per new scan. With any of the switches
the node also publishes ``/mobile_base/sensors/core`` (kobuki_msgs/SensorState, ``~core_topic``) every packet.
``/tf_static`` (latched) holds the fixed frames: base_footprint to base_link to each sensor's site. Frame and
topic names are private parameters with the Kobuki's defaults.

The loop, its pacing, lock-step and the simulation control are twin/ros/session.py's, the same as ROS 2's.
Control: ``~pause_physics``, ``~unpause_physics``, ``~reset_simulation`` (std_srvs/Empty, Gazebo's names and
type), ``~step`` (twin_msgs/Step: N physics steps while paused) and the Kobuki's
``/mobile_base/commands/reset_odometry`` (std_msgs/Empty).

Time. By default physics runs in wall-clock real time and messages carry ROS time. With ``sim_time`` the
node publishes ``/clock`` and steps physics in lock-step with it, ``real_time_factor`` times faster than
real time, so nodes with ``use_sim_time`` follow. Lock-step implies sim time.

Commands arrive on rospy's threads; they are handed to the physics at the start of each tick, so MuJoCo is
only ever stepped on the node's own thread.
"""

from __future__ import annotations

import functools
import signal
from pathlib import Path

import genpy.dynamic
import rosgraph
import rospy
from genmsg import MsgContext, gentools, msg_loader
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty
from std_srvs.srv import Empty as EmptyService
from std_srvs.srv import EmptyResponse
from tf2_msgs.msg import TFMessage

from twin.errors import TwinError
from twin.io import kobuki_msgs
from twin.robot.sim import Twin
from twin.ros import fill, messages
from twin.ros.runtime import wait_for_master
from twin.ros.session import BaseReport, BaseSession, Control, LockStep, base_from_scenario, write_session_recording

__all__ = ["BaseNode", "BaseReport", "MasterLost", "base_from_scenario", "write_session_recording"]

DEFAULTS = {"odom_frame": "odom", "base_frame": "base_footprint", "publish_tf": True,
            "command_topic": "/mobile_base/commands/velocity", "cmd_vel_topic": "/cmd_vel",
            "joint_states_topic": "/joint_states", "ground_truth_topic": "/ground_truth",
            "core_topic": kobuki_msgs.CORE_TOPIC, "reset_odometry_topic": "/mobile_base/commands/reset_odometry"}
"""The node's private parameters and their defaults; each sensor adds ``~<name>_topic`` (its own topic)."""
#: The control services (private names) and what each asks of the session.
SERVICES = {"pause_physics": Control.PAUSE, "unpause_physics": Control.RESUME, "reset_simulation": Control.RESET}
STEP_SERVICE = "step"
STEP_SRV = Path(__file__).resolve().parents[1] / "io" / "msg" / "twin_msgs" / "Step.srv"


class MasterLost(TwinError):
    """The ROS master stopped answering while the node ran."""


@functools.cache
def step_service_class() -> type:
    """twin_msgs/Step as a rospy service class, made by genmsg and genpy from twin/io/msg/twin_msgs/Step.srv:
    the md5 sum is genmsg's of that text, as a catkin build of the package would give."""
    text = STEP_SRV.read_text()
    context = MsgContext.create_default()
    spec = msg_loader.load_srv_from_string(context, text, "twin_msgs/Step")
    md5 = gentools.compute_md5(context, spec)
    request_text, _, response_text = text.partition("\n---\n")
    request = genpy.dynamic.generate_dynamic("twin_msgs/StepRequest", request_text)["twin_msgs/StepRequest"]
    response = genpy.dynamic.generate_dynamic("twin_msgs/StepResponse", response_text)["twin_msgs/StepResponse"]
    return type("Step", (), {"_type": "twin_msgs/Step", "_md5sum": md5, "_request_class": request,
                             "_response_class": response})


class BaseNode:
    def __init__(self, twin: Twin, *, real_time_factor: float | None = 1.0, sim_time: bool = False,
                 duration_s: float | None = None, initial_pose=(0.0, 0.0, 0.0), lockstep: LockStep | None = None,
                 paused: bool = False):
        self.twin = twin
        self.sim_time = sim_time or lockstep is not None
        self.session = BaseSession(twin, initial_pose=initial_pose, real_time_factor=real_time_factor,
                                   duration_s=duration_s, lockstep=lockstep, paused=paused)
        self.rtf = real_time_factor
        self._tick: fill.TickMessages | None = None
        self._uri = ""
        self._command_subs: list = []

    def stop(self, *_):
        self.session.stop()

    # ------------------------------------------------------------ BaseIO
    def publish(self, sim_time_s: float, again: bool) -> float:
        if self.sim_time:
            stamp = messages.stamp(sim_time_s)
            self._clock.publish(Clock(clock=stamp))
        else:
            stamp = rospy.Time.now()
        if sim_time_s == 0.0 and not again:
            self._tick.restart()
            self._pubs["tf_static"].publish(self._tick.static(stamp))
        for output, msg in self._tick(stamp):
            self._pubs[output].publish(msg)
        return stamp.to_sec()

    def check(self) -> None:
        if not rosgraph.is_master_online(self._uri):
            raise MasterLost(f"the ROS master at ROS_MASTER_URI={self._uri} stopped answering at "
                             f"{self.twin.time_s:.2f} s: the base stopped")

    def command_publishers(self) -> int:
        return sum(sub.get_num_connections() for sub in self._command_subs)

    # ------------------------------------------------------------------ run
    def run(self) -> BaseReport:
        self._uri = wait_for_master()
        if self.sim_time:
            rospy.set_param("/use_sim_time", True)
            if self.rtf is not None:
                rospy.set_param("/twin_real_time_factor", float(self.rtf))
        rospy.init_node("mobile_base", disable_signals=True, anonymous=False)
        defaults = {**DEFAULTS, **{f"{s.name}_topic": s.topic for s in self.twin.sensors.values() if s.topic}}
        self._params = params = {k: rospy.get_param(f"~{k}", v) for k, v in defaults.items()}
        self._tick = fill.TickMessages(messages.KIT, self.twin, fill.Names(
            params["odom_frame"], params["base_frame"], bool(params["publish_tf"])))
        self._pubs = self._publishers(params)
        self._clock = rospy.Publisher("/clock", Clock, queue_size=10) if self.sim_time else None
        session = self.session
        for topic in (params["command_topic"], params["cmd_vel_topic"]):
            self._command_subs.append(rospy.Subscriber(topic, Twist, self._on_command, queue_size=10))
        rospy.Subscriber(params["reset_odometry_topic"], Empty,
                         lambda _msg: session.control(Control.RESET_ODOMETRY), queue_size=10)
        for name, kind in SERVICES.items():
            rospy.Service(f"~{name}", EmptyService, functools.partial(self._serve, kind))
        step = step_service_class()
        rospy.Service(f"~{STEP_SERVICE}", step, self._serve_step)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.stop)
        try:
            return session.run(self)
        finally:
            rospy.signal_shutdown("twin ros base ended")

    def _on_command(self, msg) -> None:
        # One source per publisher and topic, as the connections command_publishers counts
        header = getattr(msg, "_connection_header", {})
        source = f"{header.get('topic', '')}|{header.get('callerid', '')}"
        self.session.command(float(msg.linear.x), float(msg.angular.z), source)

    def _serve(self, kind: Control, _request):
        result = self.session.control(kind)
        if not result.success:
            raise rospy.ServiceException(result.message)
        return EmptyResponse()

    def _serve_step(self, request):
        result = self.session.control(Control.STEP, int(request.steps))
        return step_service_class()._response_class(success=result.success, message=result.message,
                                                     time_s=result.time_s)

    def _publishers(self, params) -> dict:
        """One publisher per output: the fixed ones, each sensor's, and the core state where the twin has any of
        the Kobuki's switches (without them its bitmasks would claim sensors the twin does not have)."""
        pubs = {"tf": rospy.Publisher("/tf", TFMessage, queue_size=10),
                "tf_static": rospy.Publisher("/tf_static", TFMessage, queue_size=1, latch=True),
                "joints": rospy.Publisher(params["joint_states_topic"], JointState, queue_size=10),
                "truth": rospy.Publisher(params["ground_truth_topic"], Odometry, queue_size=10)}
        for sensor in self.twin.sensors.values():
            if sensor.topic:
                pubs[sensor.name] = rospy.Publisher(params[f"{sensor.name}_topic"],
                                                    messages.message_type(sensor.reading), queue_size=10)
        if self._tick.switches:
            pubs["core"] = rospy.Publisher(params["core_topic"], messages.kobuki_class("SensorState"),
                                           queue_size=10)
        return pubs
