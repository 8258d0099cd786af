"""The inertial packet: the Kobuki's z gyro as its firmware integrates it, or, on the paper profile (which has
no gyro model), MuJoCo's own heading and yaw rate."""

from __future__ import annotations

import mujoco

from twin.errors import ConfigError
from twin.robot.kobuki import Gyro
from twin.robot.physics import Physics
from twin.robot.sensors.base import ImuReading, SensorContext
from twin.robot.steps import rate_steps
from twin.state import PlanarState

TOPIC = "/mobile_base/sensors/imu_data"
#: The MJCF's rate gyro on the base (models/turtlebot2.xml).
GYRO_SENSOR = "gyro"


class TruthImu:
    """MuJoCo's heading and yaw rate, sampled at the sensor packets' rate."""

    name = "imu"
    topic = TOPIC
    reading = ImuReading
    delay_steps = 0

    def __init__(self, period_steps: int):
        self.period_steps = period_steps
        self._reading = ImuReading(0.0, 0.0)
        self._offset_rad = 0.0
        """The heading that reads zero since the last reset_odometry (none before one)."""

    def reset(self, physics: Physics, pose: PlanarState) -> None:
        self._reading = ImuReading(pose.theta, 0.0)
        self._offset_rad = 0.0

    def rezero(self, physics: Physics, time_s: float) -> None:
        """reset_odometry: the heading reads zero from here on, as the driver's heading offset makes it."""
        heading, rate = physics.heading_and_yaw_rate()
        self._offset_rad = heading
        self._reading = ImuReading(0.0, rate)

    def sample(self, physics: Physics, time_s: float) -> None:
        heading, rate = physics.heading_and_yaw_rate()
        self._reading = ImuReading(heading - self._offset_rad, rate)

    def read(self) -> ImuReading:
        return self._reading


class GyroImu:
    """The Kobuki's gyro, sampled on every physics step and integrated as its firmware does; reports the angle
    from the reset heading and the rate, quantised as the base sends them (twin/robot/kobuki.py :class:`Gyro`)."""

    name = "imu"
    topic = TOPIC
    reading = ImuReading
    delay_steps = 0
    period_steps = 1

    def __init__(self, gyro: Gyro, sensordata_index: int, site: int):
        self.gyro = gyro
        self._index = sensordata_index
        self._site = site
        self._theta0 = 0.0

    def calibrate(self, physics: Physics) -> None:
        """The factory calibration: at rest the chassis is pitched on its casters (0.8 deg here), so its
        gyro's axis is off the vertical; scaling by 1 / cos(tilt) makes it read a level turn's yaw rate."""
        physics.set_state(physics.settled)
        physics.forward()
        self.gyro.scale = 1.0 / float(physics.data.site_xmat[self._site][8])

    def reset(self, physics: Physics, pose: PlanarState) -> None:
        self._theta0 = pose.theta
        self.gyro.reset()

    def rezero(self, physics: Physics, time_s: float) -> None:
        """reset_odometry: the heading reads zero from here on (kobuki_driver's heading offset)."""
        self._theta0 = -self.gyro.report()[0]

    def sample(self, physics: Physics, time_s: float) -> None:
        # mj_forward of the step just run computed the sensor at the step's start
        self.gyro.sample(physics.data.sensordata.item(self._index))

    def angle_and_rate(self) -> tuple[float, float]:
        """What the odometry's heading takes: the angle from reset and the rate."""
        return self.gyro.report()

    def read(self) -> ImuReading:
        angle, rate = self.gyro.report()
        return ImuReading(self._theta0 + angle, rate)


def make_imu(ctx: SensorContext) -> TruthImu | GyroImu:
    """The gyro on the kobuki profile (whatever the odometry's heading: kobuki_node publishes the gyro's
    packet either way), MuJoCo's truth on the paper's and on a model without the gyro."""
    physics = ctx.physics
    model = physics.model
    if ctx.profile is None:
        return TruthImu(rate_steps(model.drive.odometry_rate_Hz, model.timestep_s, "odometry_rate_Hz"))
    if mujoco.mj_name2id(physics.mj, mujoco.mjtObj.mjOBJ_SENSOR, GYRO_SENSOR) < 0:
        if ctx.profile.heading == "gyro":
            raise ConfigError(f"{model.path}: the kobuki profile's gyro heading needs a <gyro name=\"{GYRO_SENSOR}\"> "
                              f"sensor on the base")
        return TruthImu(rate_steps(model.drive.odometry_rate_Hz, model.timestep_s, "odometry_rate_Hz"))
    sensor = physics.mj.sensor(GYRO_SENSOR)
    site = int(physics.mj.sensor_objid[sensor.id])
    imu = GyroImu(Gyro(ctx.profile.gyro, model.timestep_s), int(sensor.adr[0]) + 2, site)
    imu.calibrate(physics)
    return imu
