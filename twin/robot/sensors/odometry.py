"""Wheel-encoder odometry as a sensor: the paper profile's (ticks into arcs at the odometry rate) and
kobuki_node's (16-bit counters over the firmware's millisecond stamps, heading from the gyro)."""

from __future__ import annotations

from twin.robot.kobuki import KobukiOdometry
from twin.robot.odometry import WheelOdometry
from twin.robot.physics import Physics
from twin.robot.sensors.base import SensorContext
from twin.robot.steps import rate_steps
from twin.state import PlanarState

TOPIC = "/odom"


class Odometry:
    """The base's odometry, sampled at its rate (each sample a sensor packet)."""

    name = "odometry"
    topic = TOPIC
    reading = PlanarState
    delay_steps = 0

    def __init__(self, integrator: WheelOdometry | KobukiOdometry, period_steps: int, gyro=None):
        self.integrator = integrator
        self.period_steps = period_steps
        self._gyro = gyro

    @classmethod
    def make(cls, ctx: SensorContext) -> Odometry:
        model = ctx.physics.model
        drive = model.drive
        period = rate_steps(drive.odometry_rate_Hz, model.timestep_s, "odometry_rate_Hz")
        left, right = ctx.odometry_radii_m
        if ctx.profile is None:
            return cls(WheelOdometry(drive.rad_per_tick, left, right, model.plant.half_track_m), period)
        p = ctx.profile
        gyro = ctx.made.get("imu") if p.heading == "gyro" else None
        return cls(KobukiOdometry(drive.rad_per_tick, left, right, model.plant.half_track_m, use_gyro=gyro is not None,
                                  sensor_clock=p.sensor_clock), period, gyro)

    def reset(self, physics: Physics, pose: PlanarState) -> None:
        self.integrator.reset(*physics.wheel_angles(), pose.x, pose.y, pose.theta, 0.0)

    def rezero(self, physics: Physics, time_s: float) -> None:
        """kobuki_node's reset_odometry: the pose restarts from (0, 0, 0) here, the heading with it (on the gyro
        heading, the offset that makes the gyro's angle read zero now, as the driver's heading offset)."""
        angle = self._gyro.angle_and_rate()[0] if self._gyro is not None else 0.0
        self.integrator.reset(*physics.wheel_angles(), 0.0, 0.0, -angle, time_s)
        self.integrator.state = PlanarState(time_s=time_s)

    def sample(self, physics: Physics, time_s: float) -> None:
        left, right = physics.wheel_qpos
        qpos = physics.qpos
        if self._gyro is None:
            self.integrator.update(qpos.item(left), qpos.item(right), time_s)
        else:
            self.integrator.update(qpos.item(left), qpos.item(right), time_s, self._gyro.angle_and_rate())

    def read(self) -> PlanarState:
        return self.integrator.state
