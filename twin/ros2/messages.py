"""ROS 2's message kit: twin/ros/fill.py's builders with cyclonedds structs made from the ROS 2 definitions
(twin/ros2/types.py), and builtin_interfaces/Time stamps."""

from __future__ import annotations

from twin.ros2 import types
from twin.ros2.types import Distro

TIME = "builtin_interfaces/msg/Time"


class Ros2Kit:
    ros1 = False

    def __init__(self, distro: Distro = "jazzy"):
        self.distro = types.check_distro(distro)

    def new(self, msgtype: str, **fields):
        return types.new(self.distro, msgtype, **fields)

    def stamp(self, seconds: float):
        ns = int(round(seconds * 1e9))
        return types.new(self.distro, TIME, sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def seconds(self, stamp) -> float:
        return stamp.sec + stamp.nanosec * 1e-9


