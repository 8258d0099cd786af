"""Wheel-encoder odometry as the Kobuki base reports it. Pure numerics.

The base counts encoder ticks (2578.33 per wheel revolution), and at its
odometry rate (50 Hz) turns the tick increments into a pose increment along a
circular arc, and into the reported twist (increment / period).
"""

from __future__ import annotations

import math

from twin.reduced.model import arc_step
from twin.state import PlanarState


class WheelOdometry:
    """Integrates encoder ticks into a pose, with the wheel radii and track the base assumes."""

    def __init__(self, rad_per_tick: float, radius_left_m: float, radius_right_m: float, half_track_m: float):
        self.rad_per_tick = rad_per_tick
        self.radius_left_m = radius_left_m
        self.radius_right_m = radius_right_m
        self.half_track_m = half_track_m
        self.state = PlanarState()
        self._ticks: tuple[int, int] | None = None

    def ticks(self, angle_left_rad: float, angle_right_rad: float) -> tuple[int, int]:
        """Encoder counts for the wheel angles (the encoder truncates toward -inf)."""
        return (math.floor(angle_left_rad / self.rad_per_tick), math.floor(angle_right_rad / self.rad_per_tick))

    def reset(self, angle_left_rad: float, angle_right_rad: float, x: float, y: float, theta: float,
              time_s: float = 0.0) -> None:
        self._ticks = self.ticks(angle_left_rad, angle_right_rad)
        self.state = PlanarState(x=x, y=y, theta=theta, time_s=time_s)

    def update(self, angle_left_rad: float, angle_right_rad: float, time_s: float) -> PlanarState:
        rad_per_tick = self.rad_per_tick
        # ticks() written out: this runs at every sensor packet
        left, right = math.floor(angle_left_rad / rad_per_tick), math.floor(angle_right_rad / rad_per_tick)
        last_left, last_right = self._ticks if self._ticks is not None else (left, right)
        dl = (left - last_left) * rad_per_tick * self.radius_left_m
        dr = (right - last_right) * rad_per_tick * self.radius_right_m
        self._ticks = (left, right)
        ds = 0.5 * (dl + dr)
        dtheta = (dr - dl) / (2.0 * self.half_track_m)
        s = self.state
        period = time_s - s.time_s
        x, y, theta = arc_step(s.x, s.y, s.theta, ds, dtheta)
        v, omega = (ds / period, dtheta / period) if period > 0 else (s.v, s.omega)
        self.state = PlanarState(x, y, theta, v, omega, time_s)
        return self.state
