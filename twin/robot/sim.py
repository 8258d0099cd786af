"""The twin: MuJoCo physics of the TurtleBot 2, made of parts (:func:`build_twin` puts them together,
settled and calibrated; twin/robot/assemble.py makes each part):

- :class:`~twin.robot.physics.Physics`: its own MjModel and MjData, the settled state, ground truth;
- a :class:`~twin.robot.drive.Drive`: the wheel controller of the drive profile (the paper's PD, the
  Kobuki's PID);
- a :class:`~twin.robot.channel.CommandChannel`: what a command goes through on its way to that
  controller (timeout, smoother, driver, encoding, transport delay);
- :class:`~twin.robot.sensors.Sensor` objects: odometry, the IMU, and whatever else the twin carries.

Stepping runs the drive in chunks between events (a sensor sample, the channel's next event), checking the
physics after each. Ground truth is read from MuJoCo; the sensors only from what they sample.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from twin.errors import ConfigError
from twin.robot import assemble
from twin.robot.build import TwinModel, load_twin
from twin.robot.channel import CommandChannel
from twin.robot.drive import Drive, DriveState
from twin.robot.kobuki import KobukiProfile, PidSI
from twin.robot.physics import Physics
from twin.robot.sensors import Sensor, SensorContext, make_sensors
from twin.robot.sensors.config import SensorsConfig
from twin.robot.steps import whole_steps
from twin.state import PlanarState


class Twin:
    """Step the twin with (v, omega) commands; read ground truth, the sensors and drive telemetry.

    Made by :func:`build_twin` (or :meth:`load`); the constructor only holds its parts.

    >>> twin = Twin.load()
    >>> twin.command(0.2, 0.0)
    >>> twin.advance(1.0)
    >>> twin.ground_truth().v   # about 0.2 / delta3
    """

    def __init__(self, physics: Physics, drive: Drive | None = None, channel: CommandChannel | None = None,
                 sensors: dict[str, Sensor] | None = None, *, packet_steps: int = 0,
                 odometry_radii_m: tuple[float, float] = (0.0, 0.0), profile: KobukiProfile | None = None):
        # Every part is required; the defaults only let Twin(model), the constructor of an older version, say so.
        if not isinstance(physics, Physics) or drive is None or channel is None or sensors is None or packet_steps < 1:
            raise TypeError(f"Twin() holds a twin's parts, got a {type(physics).__name__}: build a twin of a model "
                            f"with build_twin(model) (twin.robot.sim), or Twin.load()")
        self.physics = physics
        self.model = physics.model
        self.mj = physics.mj
        self.data = physics.data
        self.drive = drive
        self.channel = channel
        self.sensors = sensors
        self.profile = profile
        self.odometry_radii_m = odometry_radii_m
        self.steps_per_odometry = packet_steps
        """The sensor packets' period in physics steps (the odometry's)."""
        self._dt = physics.timestep_s
        self._sampled = [(s, s.period_steps) for s in sensors.values()]
        # Every chunk ends on the next sample of any sensor and on the next packet.
        self._periods = tuple(sorted({packet_steps} | {p for _, p in self._sampled}))
        self._held: dict[str, collections.deque] = {s.name: collections.deque() for s in sensors.values()
                                                    if s.delay_steps > 0}
        self.step_count = 0

    @classmethod
    def load(cls, path=None, *, odometry_radii_m=None, **kwargs) -> Twin:
        """Compile the model at ``path`` (default models/scene.xml) and build the paper profile's twin of it.

        Keyword arguments other than ``odometry_radii_m`` go to :func:`twin.robot.build.load_twin`."""
        return build_twin(load_twin(path, **kwargs), odometry_radii_m=odometry_radii_m)

    # ------------------------------------------------------------ state
    def reset(self, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> None:
        """Put the settled robot at (x, y) with heading theta, at rest, at time zero."""
        physics = self.physics
        physics.place(x, y, theta)
        self.drive.reset()
        if physics.settle_pending:  # astride surfaces on a world: it settles under the drive at rest
            physics.settle_placed()
        physics.forward()
        self.step_count = 0
        physics.start_turns(theta)
        self.channel.reset()
        pose = PlanarState(x, y, theta)
        for sensor in self.sensors.values():
            sensor.reset(physics, pose)
        for name, held in self._held.items():
            # until its first delayed report is due, a sensor reads what it reported at reset
            held.clear()
            held.append((0, self.sensors[name].read()))

    def reset_odometry(self) -> None:
        """kobuki_node's ``reset_odometry``: the odometry's pose and the IMU's heading read zero from now on; the
        physics, the firmware and every other sensor are untouched."""
        for sensor in self.sensors.values():
            rezero = getattr(sensor, "rezero", None)
            if rezero is not None:
                rezero(self.physics, self.time_s)

    @property
    def time_s(self) -> float:
        return self.step_count * self._dt

    # ------------------------------------------------------------ commands
    def command(self, v_m_s: float, omega_rad_s: float) -> None:
        """A cmd_vel message arriving now: held until the next one, or until the timeout."""
        if not (math.isfinite(v_m_s) and math.isfinite(omega_rad_s)):
            raise ConfigError(f"command: v and omega must be finite, got ({v_m_s}, {omega_rad_s})")
        if self.channel.command(self.step_count, float(v_m_s), float(omega_rad_s)):
            self.drive.act_on(self.channel.target)

    @property
    def commanded(self) -> tuple[float, float]:
        """The (v_d, w_d) the firmware is acting on now (zero after a timeout)."""
        target = self.channel.target
        return (target.v, target.omega)

    # ------------------------------------------------------------ stepping
    def advance(self, duration_s: float) -> None:
        """Run the physics for duration_s, a whole number of physics steps."""
        self.step(whole_steps(duration_s, self._dt, "advance", allow_zero=True))

    def step(self, n: int) -> None:
        """Run ``n`` physics steps."""
        drive, channel, physics = self.drive, self.channel, self.physics
        periods, max_chunk = self._periods, drive.max_chunk
        while n > 0:
            now = self.step_count
            if channel.update(now):
                drive.act_on(channel.target)
            chunk = min(n, max_chunk)
            for period in periods:
                if period - now % period < chunk:
                    chunk = period - now % period
            if chunk > 1:  # a chunk of one step ends on every event anyway
                event = channel.next_event(now)
                if event is not None and event - now < chunk:
                    chunk = event - now
            drive.run(chunk)
            now += chunk
            self.step_count = now
            n -= chunk
            # Checked and the yaw's turns counted at least every packet and when the call ends, as a chunk of
            # the paper's native steps is: a drive that steps one at a time need not pay for them per step.
            if chunk > 1 or n == 0 or now % self.steps_per_odometry == 0:
                physics.check()
                physics.track_turns()
            self._sample(now)

    def _sample(self, now: int) -> None:
        """The sensors due at step ``now``, then the sensor packet (which a driver may forward a command on)."""
        time_s = now * self._dt
        for sensor, period in self._sampled:
            if now % period == 0:
                sensor.sample(self.physics, time_s)
                if sensor.delay_steps:
                    self._held[sensor.name].append((now + sensor.delay_steps, sensor.read()))
        if now % self.steps_per_odometry == 0 and self.channel.packet(now):
            self.drive.act_on(self.channel.target)

    # ------------------------------------------------------------ readout
    def read(self, name: str):
        """Sensor ``name``'s latest report, its delay respected."""
        sensor = self.sensors[name]
        if not sensor.delay_steps:
            return sensor.read()
        held = self._held[name]
        while len(held) > 1 and held[1][0] <= self.step_count:
            held.popleft()
        return held[0][1]

    def readings(self) -> dict[str, object]:
        """Every sensor's latest report, by name."""
        return {name: self.read(name) for name in self.sensors}

    def ground_truth(self) -> PlanarState:
        """MuJoCo's pose and body velocity now (theta unwrapped continuously from reset)."""
        return self.physics.ground_truth(self.step_count * self._dt)

    def odometry(self) -> PlanarState:
        """The pose and twist the base last reported (updated at the odometry rate)."""
        return self.read("odometry")

    def imu(self):
        """(heading [rad], yaw rate [rad/s]) as the base's inertial packet last reported them: the gyro's on
        the kobuki profile, MuJoCo's own on the paper profile (which has no gyro model)."""
        return self.read("imu")

    def wheel_angles(self) -> tuple[float, float]:
        """The wheel joints' angles (left, right) [rad] now."""
        return self.physics.wheel_angles()

    def body_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (nbody, 3) and quaternions wxyz (nbody, 4) of every body now."""
        return self.physics.body_poses()

    def drive_state(self) -> DriveState:
        return self.drive.state()

    @property
    def saturated_steps(self) -> int:
        """Physics steps run with a wheel's voltage saturated since reset."""
        return self.drive.saturated_steps


def build_twin(model: TwinModel, profile: KobukiProfile | None = None, *,
               odometry_radii_m: assemble.RadiiChoice | None = None, command_latency_s: float | None = None,
               pid_override: PidSI | None = None, sensors: SensorsConfig | None = None) -> Twin:
    """A settled twin of ``model``: the paper profile's when ``profile`` is None, else the Kobuki's.

    ``odometry_radii_m``: the wheel radii the odometry assumes. None or "nominal": the radius the firmware
    assumes (the MJCF's, what the Kobuki driver uses); "calibrated": each wheel's rolling radius measured in
    2 s of straight driving, as a careful odometry calibration would find; or a (left, right) pair in m.
    ``command_latency_s``: from the driver's send to the firmware acting on it (None: the kobuki profile's
    own, none on the paper's). ``pid_override`` replaces the Kobuki PID's gains in SI. ``sensors``: the
    optional sensors it carries (bumpers, cliffs, wheel drops, a scan; None: none of them)."""
    physics = assemble.make_physics(model)
    drive = assemble.make_drive(physics, profile, pid_override)
    channel = assemble.make_channel(physics, profile, command_latency_s)
    assemble.settle(physics, drive)
    packet_steps = assemble.packet_steps(physics)
    nominal = (model.firmware_radius_m, model.firmware_radius_m)

    def assembled(radii: tuple[float, float], channel: CommandChannel) -> Twin:
        made = make_sensors(SensorContext(physics, profile, radii, sensors or SensorsConfig()))
        twin = Twin(physics, drive, channel, made, packet_steps=packet_steps, odometry_radii_m=radii,
                    profile=profile)
        twin.reset()
        return twin

    choice = assemble.radii_choice(odometry_radii_m)
    if choice == "calibrated":
        # The calibration drives through the profile's own command path: a latency given on top of it (a
        # scenario's) delays when the robot starts, not what its wheels roll.
        probe = assembled(nominal, assemble.make_channel(physics, profile))
        choice = assemble.measure_rolling_radii(probe)
    return assembled(nominal if choice == "nominal" else choice, channel)
