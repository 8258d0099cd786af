"""The one Protocol every sensor of the twin follows, and what a sensor is built from.

A sensor samples the physics at its own period (a whole number of physics steps), keeps its own noise and
quantisation, and reports a named, typed reading (a NamedTuple, so that a reading unpacks like a tuple and
its fields name columns of a trace). A report may be delayed: the twin holds it back ``delay_steps``.
Recordings, bags and ROS publishers iterate over a twin's sensors and their readings' fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

from twin.robot.kobuki import KobukiProfile
from twin.robot.physics import Physics
from twin.state import PlanarState


class ImuReading(NamedTuple):
    """An inertial packet: the heading [rad] (continuous from reset) and the yaw rate [rad/s]."""

    heading_rad: float
    yaw_rate_rad_s: float


class Sensor(Protocol):
    """A sensor on the twin. ``name`` is its key in the twin's readings; ``topic`` where the ROS base and the
    bags publish it (None: nowhere); ``reading`` the NamedTuple it reports."""

    name: str
    topic: str | None
    reading: type
    period_steps: int
    delay_steps: int

    def reset(self, physics: Physics, pose: PlanarState) -> None:
        """Start over with the robot at ``pose`` (physics already placed there and forwarded)."""

    def sample(self, physics: Physics, time_s: float) -> None:
        """Take a sample at the end of a physics step, ``time_s`` after reset."""

    def read(self) -> Any:
        """The latest report, a ``reading``."""


@dataclass
class SensorContext:
    """What a sensor is made from: the twin's physics, its drive profile (None: the paper's), the wheel radii
    the odometry assumes, and the sensors made before it (in the order of twin/robot/sensors/__init__.py)."""

    physics: Physics
    profile: KobukiProfile | None
    odometry_radii_m: tuple[float, float]
    made: dict[str, Sensor] = field(default_factory=dict)
