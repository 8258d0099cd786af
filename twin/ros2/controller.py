"""``twin ros2 controller``: the paper's controller stack (twin/ros/tracker.py) as a ROS 2 node over DDS.

It subscribes to ``odom`` (and ``ground_truth`` when the base publishes it) and publishes
``commands/velocity``, kobuki_ros's names, relative to the namespace asked for: the same code drives
``twin ros2 base`` and a real TurtleBot 2 under kobuki_ros. With ``lockstep`` it answers every odometry
message, as a lock-stepped base waits for.
"""

from __future__ import annotations

import signal
import time

from twin.ros import fill
from twin.ros.tracker import ControllerReport, Tracker
from twin.ros2 import dds
from twin.ros2.dds import GraphOptions, QosProfile
from twin.ros2.messages import Ros2Kit

NODE_NAME = "twin_controller"
COMMAND_TOPIC, ODOMETRY_TOPIC, TRUTH_TOPIC = "commands/velocity", "odom", "ground_truth"
#: kobuki_ros's odometry publisher's depth; a reliable subscription matches it.
ODOMETRY_QOS = QosProfile(50)
TRUTH_DEPTH = 10_000


class _DdsIO:
    def __init__(self, writer, kit: Ros2Kit):
        self.writer, self.kit = writer, kit
        self.open = True
        self.clock_s: float | None = None
        """The latest /clock [s], when the base publishes one (sim time): the odometry's age is on its clock."""

    def on_clock(self, msg) -> None:
        self.clock_s = self.kit.seconds(msg.clock)

    def publish_command(self, v_m_s: float, omega_rad_s: float) -> None:
        self.writer.write(fill.twist(self.kit, v_m_s, omega_rad_s))

    def now_s(self) -> float:
        return self.clock_s if self.clock_s is not None else time.time()

    def running(self) -> bool:
        return self.open


class ControllerNode:
    def __init__(self, scenario, *, duration_s: float | None = None, model: str | None = None,
                 lockstep: bool = False, graph: GraphOptions | None = None):
        self.graph = graph or GraphOptions()
        self.kit = Ros2Kit(self.graph.distro)
        self.tracker = Tracker(scenario, duration_s=duration_s, model=model, answer_every=lockstep,
                               odometry_topic=dds.resolve(ODOMETRY_TOPIC, self.graph.namespace, NODE_NAME))

    def run(self) -> ControllerReport:
        node = dds.Node(NODE_NAME, self.graph)
        kit, tracker = self.kit, self.tracker
        writer = node.publisher(COMMAND_TOPIC, fill.TWIST)
        node.subscription(ODOMETRY_TOPIC, fill.ODOMETRY, lambda msg: tracker.odometry(fill.planar(kit, msg)),
                          ODOMETRY_QOS)
        # Deep: a truth message dropped under load would leave its tick to be measured against another's.
        node.subscription(TRUTH_TOPIC, fill.ODOMETRY, lambda msg: tracker.truth(fill.planar(kit, msg)),
                          QosProfile(TRUTH_DEPTH))
        io = _DdsIO(writer, kit)
        node.subscription("/clock", fill.CLOCK, io.on_clock, QosProfile(1, reliable=False))
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, tracker.stop)
        try:
            return tracker.run(io)
        finally:
            io.open = False
            node.close()
