"""``twin ros controller``: the paper's controller stack (twin/ros/tracker.py) as a ROS 1 node.

It subscribes to ``/odom`` (and ``/ground_truth`` when it exists) and publishes
``/mobile_base/commands/velocity``: one command for each odometry message at the scenario's controller rate.
With ``lockstep`` it answers every odometry message, as a lock-stepped base (``twin ros base --lockstep``)
waits for.
"""

from __future__ import annotations

import signal

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

from twin.ros import messages
from twin.ros.runtime import wait_for_master
from twin.ros.tracker import ControllerReport, LostOdometry, Tracker

__all__ = ["ControllerNode", "ControllerReport", "LostOdometry"]


class _RospyIO:
    def __init__(self, publisher):
        self.publisher = publisher

    def publish_command(self, v_m_s: float, omega_rad_s: float) -> None:
        self.publisher.publish(messages.twist(v_m_s, omega_rad_s))

    def now_s(self) -> float:
        return rospy.Time.now().to_sec()

    def running(self) -> bool:
        return not rospy.is_shutdown()


class ControllerNode:
    def __init__(self, scenario, *, duration_s: float | None = None, model: str | None = None,
                 lockstep: bool = False):
        self.tracker = Tracker(scenario, duration_s=duration_s, model=model, answer_every=lockstep)

    def run(self) -> ControllerReport:
        wait_for_master()
        rospy.init_node("twin_controller", disable_signals=True, anonymous=True)
        pub = rospy.Publisher("/mobile_base/commands/velocity", Twist, queue_size=10)
        tracker = self.tracker
        rospy.Subscriber("/odom", Odometry, lambda msg: tracker.odometry(messages.planar(msg)), queue_size=10)
        # Unbounded: a truth message dropped under load would leave its tick to be measured against another's.
        rospy.Subscriber("/ground_truth", Odometry, lambda msg: tracker.truth(messages.planar(msg)), queue_size=None)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, tracker.stop)
        try:
            return tracker.run(_RospyIO(pub))
        finally:
            rospy.signal_shutdown("twin ros controller ended")
