"""The real Kobuki's command path, wheel controller, gyro and sensor clock, as pure numerics.

Each part follows a published source (shared/reference/kobuki-command-path.md); where the source is
silent, the assumption is stated on the part and in docs/kobuki.md:

- :func:`encode_velocity`: kobuki_core ``DiffDrive::velocityCommands``, (v, omega) to a speed [mm/s] and
  an arc radius [mm], both C shorts;
- :func:`decode_wheel_speeds`: the firmware's side of the protocol's "Base Control" table;
- :class:`AccelerationLimiter`: kobuki_core ``AccelerationLimiter`` (off by default, as in kobuki_node);
- :class:`WheelPid`: the firmware's per-wheel PID with the protocol's default gains;
- :class:`Gyro`: the factory-calibrated z gyro whose integrated angle the base reports in 0.01 deg;
- :class:`KobukiOdometry`: kobuki_node's odometry: translation from encoder ticks differentiated over
  the firmware's millisecond timestamps, heading from the gyro (``use_imu_heading: true``).

The MuJoCo side that drives these: twin/robot/firmware_drive.py (the PID), twin/robot/channel.py (the command
path), twin/robot/sensors/ (the gyro and the odometry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from twin.errors import ConfigError
from twin.reduced.model import arc_step
from twin.schema import param
from twin.state import PlanarState

#: kobuki_core DiffDrive: |omega| or |v| below this counts as zero [rad/s, m/s].
ENCODING_EPSILON = 1e-4
SHORT_MIN, SHORT_MAX = -32768, 32767
#: The PID's output is taken as a signed 16-bit PWM duty: this many counts put the battery voltage on a motor.
PWM_FULL_SCALE = 32767
#: Firmware counters: 16-bit encoder counts and a 16-bit millisecond timestamp, both wrapping.
COUNTER_MODULO = 65536
DEG = math.pi / 180.0
#: kobuki issue 389: about 200 ms from a velocity command to the first change in the reported odometry.
#: The twin's default transport-and-firmware delay is chosen so that its own command-to-first-odometry
#: change is that figure (measured in docs/kobuki.md); a user report, so uncertain by tens of ms.
KOBUKI_COMMAND_LATENCY_S = 0.17

WheelController = Literal["pid", "paper_pd"]
Heading = Literal["gyro", "encoders"]


# ------------------------------------------------------------------ encoding
def _short(value: float) -> int:
    """C's conversion to ``short`` after clamping: truncation toward zero."""
    return int(math.trunc(min(max(value, SHORT_MIN), SHORT_MAX)))


def encode_velocity(v_m_s: float, omega_rad_s: float, bias_m: float) -> tuple[int, int]:
    """The driver's (speed [mm/s], radius [mm]) for a (v, omega) command; ``bias_m`` is the wheel separation.

    Straight (|omega| < eps): radius 0, speed 1000 v. Pure rotation (|v| < eps or |1000 v / omega| <= 1):
    radius 1, speed 1000 b omega / 2. Otherwise radius R = 1000 v / omega and the outer wheel's speed
    (R +- 1000 b / 2) omega. Both cut to C shorts, so the radius saturates at +-32767 mm."""
    if abs(omega_rad_s) < ENCODING_EPSILON:
        radius, speed = 0.0, 1000.0 * v_m_s
    elif abs(v_m_s) < ENCODING_EPSILON or abs(1000.0 * v_m_s / omega_rad_s) <= 1.0:
        radius, speed = 1.0, 1000.0 * bias_m * omega_rad_s / 2.0
    else:
        radius = 1000.0 * v_m_s / omega_rad_s
        half = 1000.0 * bias_m / 2.0
        speed = (radius + half) * omega_rad_s if radius > 0.0 else (radius - half) * omega_rad_s
    return _short(speed), _short(radius)


def decode_wheel_speeds(speed_mm_s: int, radius_mm: int, bias_m: float) -> tuple[float, float]:
    """The firmware's wheel rim speeds (left, right) [m/s] for a (speed, radius) command.

    Radius 0: both wheels at the speed. Radius 1: turn in place, the right wheel at +speed, the left at
    -speed. Radius R > 1: the centre of the arc on the left, the right (outer) wheel at the speed and the left
    at speed (R - b/2) / (R + b/2). R < -1: the mirror, the left wheel outer. The protocol leaves radius -1
    undefined; the driver never sends it, and it is read here as a turn in place like +1."""
    speed = speed_mm_s / 1000.0
    if radius_mm == 0:
        return speed, speed
    if abs(radius_mm) == 1:
        return -speed, speed
    half = 1000.0 * bias_m / 2.0
    if radius_mm > 1:
        return speed * (radius_mm - half) / (radius_mm + half), speed
    return speed, speed * (radius_mm + half) / (radius_mm - half)


# ------------------------------------------------------------------ limiter
@dataclass(frozen=True)
class AccelerationLimits:
    """kobuki_core AccelerationLimiter's defaults: accelerating and decelerating limits."""

    linear_acc_m_s2: float = param(0.5, low=0.0, high=100.0, low_open=True, unit="m/s^2", doc="speeding up")
    linear_dec_m_s2: float = param(0.6, low=0.0, high=100.0, low_open=True, unit="m/s^2", doc="slowing down")
    angular_acc_rad_s2: float = param(3.5, low=0.0, high=1000.0, low_open=True, unit="rad/s^2", doc="speeding up")
    angular_dec_rad_s2: float = param(4.2, low=0.0, high=1000.0, low_open=True, unit="rad/s^2",
                                      doc="slowing down")


class AccelerationLimiter:
    """kobuki_core's limiter, run each time the driver sends a command, with the time since the last one.

    As in kobuki_core, "decelerating" means the command decreasing, whatever its sign: going faster
    backwards is limited by the deceleration limit (the asymmetry of kobuki_core issue 52)."""

    def __init__(self, limits: AccelerationLimits):
        self.limits = limits
        self.reset()

    def reset(self) -> None:
        self._last: tuple[float, float] = (0.0, 0.0)

    def limit(self, v_m_s: float, omega_rad_s: float, dt_s: float) -> tuple[float, float]:
        lim = self.limits
        last_v, last_w = self._last
        v = min(max(v_m_s, last_v - lim.linear_dec_m_s2 * dt_s), last_v + lim.linear_acc_m_s2 * dt_s)
        w = min(max(omega_rad_s, last_w - lim.angular_dec_rad_s2 * dt_s), last_w + lim.angular_acc_rad_s2 * dt_s)
        self._last = (v, w)
        return v, w


# ------------------------------------------------------------------ velocity smoother
@dataclass(frozen=True)
class SmootherSpec:
    """The TurtleBot 2 bringup's velocity smoother in front of the base (yocs/kobuki velocity_smoother with
    turtlebot_bringup's smoother.yaml: 1.0 m/s^2, 2.0 rad/s^2, decelerating 1.5 times faster, 20 Hz;
    kobuki-command-path.md). Each channel is limited on its own (the ROS node also scales the two channels to
    reach their targets together; that coupling is left out), and a sign change is braked all the way through.
    The twin drops an input older than the driver's 0.6 s timeout (the ROS node: the shorter of three input
    periods and 0.5 s) and ramps to zero; while it publishes, the driver's own timeout never fires."""

    linear_acc_m_s2: float = param(1.0, low=0.0, high=100.0, low_open=True, unit="m/s^2", doc="speeding up")
    angular_acc_rad_s2: float = param(2.0, low=0.0, high=1000.0, low_open=True, unit="rad/s^2", doc="speeding up")
    decel_factor: float = param(1.5, low=0.0, high=100.0, low_open=True, doc="slowing down is this many times faster")
    rate_Hz: float = param(20.0, low=1.0, high=500.0, unit="Hz", doc="how often the smoother publishes to the driver")


class VelocitySmoother:
    """One output per smoother period, stepped toward the latest command by at most the period's acceleration
    (the deceleration when the command's magnitude falls)."""

    def __init__(self, spec: SmootherSpec):
        self.spec = spec
        self.reset()

    def reset(self) -> None:
        self.output: tuple[float, float] = (0.0, 0.0)

    def step(self, target: tuple[float, float]) -> tuple[float, float]:
        s = self.spec
        dt = 1.0 / s.rate_Hz
        out = []
        for want, have, acc in zip(target, self.output, (s.linear_acc_m_s2, s.angular_acc_rad_s2), strict=True):
            limit = acc * (s.decel_factor if abs(want) < abs(have) or want * have < 0 else 1.0) * dt
            out.append(have + min(max(want - have, -limit), limit))
        self.output = (out[0], out[1])
        return self.output


# ------------------------------------------------------------------ wheel PID
@dataclass(frozen=True)
class PidGains:
    """The firmware's per-wheel PID in the protocol's own numbers (the factory defaults; the protocol
    sends them times 1000). Assumed units, since neither they nor the loop rate are published: the error
    is the wheel's rim speed in mm/s, the output a signed PWM duty of ``PWM_FULL_SCALE`` counts
    (the battery voltage), the integral a sum and the derivative a difference per loop tick."""

    kp: float = param(100.0, low=0.0, high=1e5, doc="proportional gain [counts per mm/s]")
    ki: float = param(0.1, low=0.0, high=1e5, doc="integral gain [counts per mm/s, per loop tick]")
    kd: float = param(2.0, low=0.0, high=1e7, doc="derivative gain [counts per mm/s change per tick]")
    rate_Hz: float = param(500.0, low=1.0, high=500.0, unit="Hz",
                           doc="the loop rate (not published; assumed); its period a whole number of 2 ms steps")

    def si(self, battery_V: float) -> PidSI:
        """The same gains per wheel in SI, on the wheel's rim speed: what each does to the terminal voltage."""
        volts_per_count_m_s = battery_V / PWM_FULL_SCALE * 1000.0
        return PidSI(kp_V_s_per_m=self.kp * volts_per_count_m_s,
                     ki_V_per_m=self.ki * self.rate_Hz * volts_per_count_m_s,
                     kd_V_s2_per_m=self.kd / self.rate_Hz * volts_per_count_m_s)

    @classmethod
    def from_si(cls, si: PidSI, battery_V: float, rate_Hz: float) -> PidGains:
        volts_per_count_m_s = battery_V / PWM_FULL_SCALE * 1000.0
        return cls(kp=si.kp_V_s_per_m / volts_per_count_m_s, ki=si.ki_V_per_m / (rate_Hz * volts_per_count_m_s),
                   kd=si.kd_V_s2_per_m * rate_Hz / volts_per_count_m_s, rate_Hz=rate_Hz)


@dataclass(frozen=True)
class PidSI:
    """A wheel PID's gains on the rim speed error: V = kp e + ki int(e) dt + kd de/dt."""

    kp_V_s_per_m: float
    ki_V_per_m: float
    kd_V_s2_per_m: float


def paper_pd_as_wheel_pid(kPT: float, kDT: float, kPR: float, kDR: float, half_track_m: float) -> PidSI:
    """The paper's PD on (v, omega) as one PID per wheel (no integral). Exact when kPR = kPT d and
    kDR = kDT d, which the paper's gains satisfy; otherwise the two loops cannot be split per wheel."""
    for name, cross, own in (("kPR", kPR, kPT), ("kDR", kDR, kDT)):
        if not math.isclose(cross, own * half_track_m, rel_tol=1e-9, abs_tol=1e-12):
            raise ConfigError(f"{name}: the paper's loop is one PID per wheel only when {name} = "
                              f"{'kPT' if name == 'kPR' else 'kDT'} d ({own * half_track_m:g}), got {cross:g}")
    return PidSI(kp_V_s_per_m=kPT, ki_V_per_m=0.0, kd_V_s2_per_m=kDT)


class WheelPid:
    """Proportional and integral parts of the two wheels' PIDs, updated once per loop tick (held between).

    The derivative part acts on the measured speed (no kick on a command step) and is applied by the twin
    as its continuous equivalent, kd times the wheel's acceleration, implicitly: explicitly, a D gain as
    large as the paper's would be unstable at a 2 ms step, and for the firmware's own kd the two differ by
    nothing measurable (twin/robot/firmware_drive.py). Anti-windup by conditional integration: a wheel whose
    voltage saturated in the last tick does not integrate an error that would drive it further."""

    def __init__(self, gains: PidSI, period_s: float):
        self.gains = gains
        self.period_s = period_s
        self.reset()

    def reset(self) -> None:
        self.integral_m = np.zeros(2)

    def update(self, target_m_s: np.ndarray, measured_m_s: np.ndarray, last_voltage_V: np.ndarray,
               limit_V: float) -> np.ndarray:
        """The P + I voltages (left, right) [V] for this tick."""
        error = target_m_s - measured_m_s
        pushing = (np.abs(last_voltage_V) >= limit_V) & (np.sign(error) == np.sign(last_voltage_V))
        self.integral_m = self.integral_m + np.where(pushing, 0.0, error * self.period_s)
        return self.gains.kp_V_s_per_m * error + self.gains.ki_V_per_m * self.integral_m


# ------------------------------------------------------------------ gyro
@dataclass(frozen=True)
class GyroSpec:
    """The base's z gyro as its firmware integrates it. Noise density from the ST L3G4200D data sheet
    (0.03 deg/s/sqrt(Hz); kobuki_node scales the raw gyro packet by that part's 8.75 mdeg/s per digit); the
    residual bias after the factory calibration is not published and defaults to zero. Every parameter
    can be set to zero."""

    bias_rad_s: float = param(0.0, low=-0.1, high=0.1, unit="rad/s", doc="residual rate bias")
    noise_density_rad_s_sqrt_Hz: float = param(0.03 * DEG, low=0.0, high=0.1, unit="rad/s/sqrt(Hz)",
                                               doc="white rate noise; integrates to an angle random walk")
    angle_resolution_rad: float = param(0.01 * DEG, low=0.0, high=0.1, unit="rad",
                                        doc="the reported angle's step (0.01 deg; 0: none)")
    rate_resolution_rad_s: float = param(0.01 * DEG, low=0.0, high=0.1, unit="rad/s",
                                         doc="the reported rate's step (0.01 deg/s; 0: none)")
    full_scale_rad_s: float = param(250.0 * DEG, low=0.0, high=100.0, low_open=True, unit="rad/s",
                                    doc="the rate at which the reading saturates: 250 deg/s, the L3G4200D's range at "
                                        "the 8.75 mdeg/s per digit kobuki_node scales its raw packet by (an "
                                        "inference; Yujin specifies accuracy only to 110 deg/s, 'degrades "
                                        "above': how is not published)")
    over_range_gain: float = param(0.0, low=0.0, high=1.0,
                                   doc="how much of the rate above full scale is still measured (0: none, "
                                       "the reading saturates; 1: no degradation)")
    seed: int = param(0, low=0, high=2**31 - 1, doc="seed of the gyro's noise")


class Gyro:
    """Integrates the sampled z rate as the firmware does and reports the angle and rate it would send."""

    def __init__(self, spec: GyroSpec, sample_period_s: float, scale: float = 1.0):
        """``scale``: the factory calibration's scale factor (the twin sets it so that the gyro, tilted with
        the chassis at rest, reads the yaw rate of a level turn)."""
        self.spec = spec
        self.dt = sample_period_s
        self.scale = scale
        self._noise_scale = spec.noise_density_rad_s_sqrt_Hz / math.sqrt(sample_period_s)
        self.reset()

    def reset(self, angle_rad: float = 0.0) -> None:
        self._rng = np.random.default_rng(self.spec.seed)
        self.angle_rad = angle_rad
        self._last: float | None = None

    def measure(self, true_rate_rad_s: float) -> float:
        s = self.spec
        r = true_rate_rad_s * self.scale
        if abs(r) > s.full_scale_rad_s:
            r = math.copysign(s.full_scale_rad_s + s.over_range_gain * (abs(r) - s.full_scale_rad_s), r)
        r += s.bias_rad_s
        if self._noise_scale:
            r += self._noise_scale * float(self._rng.standard_normal())
        return r

    def sample(self, true_rate_rad_s: float) -> None:
        """One rate sample at t_j, integrated over the period that ends there, (t_j-1, t_j]: MuJoCo's
        semi-implicit Euler moves the yaw by the step's end rate times the step, and so does the gyro, so that
        without noise and bias the gyro's angle is MuJoCo's yaw (a trapezoid would lag it by dt/2 times the
        change in rate)."""
        r = self.measure(true_rate_rad_s)
        if self._last is not None:
            self.angle_rad += r * self.dt
        self._last = r

    def report(self) -> tuple[float, float]:
        """(angle [rad], rate [rad/s]) now, quantised as the base sends them. The period since the last sample
        is taken at the last sample's rate (an error of dt^2 times the yaw acceleration, not accumulated)."""
        last = self._last or 0.0
        angle = self.angle_rad + last * self.dt
        return _quantise(angle, self.spec.angle_resolution_rad), _quantise(last, self.spec.rate_resolution_rad_s)


def _quantise(value: float, step: float) -> float:
    return round(value / step) * step if step > 0.0 else value


# ------------------------------------------------------------------ profile
@dataclass(frozen=True)
class KobukiProfile:
    """``drive.profile: kobuki``: each part of the real base's command path, switchable."""

    command_encoding: bool = param(True, doc="the driver's integer speed [mm/s] and radius [mm] with its special "
                                             "cases, decoded by the firmware into wheel speeds")
    wheel_controller: WheelController = param("pid", doc="pid: the firmware's per-wheel PID; paper_pd: the "
                                                         "paper's PD of Appendix 1")
    heading: Heading = param("gyro", doc="where the odometry's heading comes from (kobuki_node's use_imu_heading)")
    acceleration_limiter: bool = param(False, doc="kobuki_core's limiter (off by default, as on the robot)")
    velocity_smoother: bool = param(False, doc="the TurtleBot bringup's velocity smoother in front of the driver "
                                               "(drive.smoother; off by default: the base alone)")
    sensor_clock: bool = param(True, doc="50 Hz sensor packets with millisecond timestamps: the odometry "
                                         "differentiates over them and the driver forwards commands on them")
    pid: PidGains = field(default_factory=PidGains)
    gyro: GyroSpec = field(default_factory=GyroSpec)
    limits: AccelerationLimits = field(default_factory=AccelerationLimits)
    smoother: SmootherSpec = field(default_factory=SmootherSpec)
    command_latency_s: float = KOBUKI_COMMAND_LATENCY_S
    """From the driver's send to the firmware acting on it [s] (the scenario's drive.command_latency_s)."""


# ------------------------------------------------------------------ odometry
class KobukiOdometry:
    """kobuki_node's odometry from one sensor packet to the next.

    The translation comes from the encoder tick increments (16-bit, wrapping) along the arc they imply, in
    the frame of the last reported heading (ecl's extend_pose); the velocity is that increment over the
    difference of the packets' millisecond timestamps (16-bit, wrapping). With the gyro heading, the heading
    and the yaw rate are then overwritten by the gyro's (kobuki_node Odometry::update). The heading is kept
    continuous (kobuki_node wraps it; the twin's records unwrap every heading)."""

    def __init__(self, rad_per_tick: float, radius_left_m: float, radius_right_m: float, half_track_m: float,
                 use_gyro: bool, sensor_clock: bool):
        self.rad_per_tick = rad_per_tick
        self.radius_left_m, self.radius_right_m = radius_left_m, radius_right_m
        self.half_track_m = half_track_m
        self.use_gyro = use_gyro
        self.sensor_clock = sensor_clock
        self.state = PlanarState()

    def counts(self, angle_left_rad: float, angle_right_rad: float) -> tuple[int, int]:
        return (math.floor(angle_left_rad / self.rad_per_tick) % COUNTER_MODULO,
                math.floor(angle_right_rad / self.rad_per_tick) % COUNTER_MODULO)

    @staticmethod
    def timestamp_ms(time_s: float) -> int:
        return int(round(time_s * 1000.0)) % COUNTER_MODULO

    def reset(self, angle_left_rad: float, angle_right_rad: float, x: float, y: float, theta: float,
              time_s: float = 0.0) -> None:
        self._counts = self.counts(angle_left_rad, angle_right_rad)
        self._stamp = self.timestamp_ms(time_s)
        self._theta0 = theta
        self.state = PlanarState(x=x, y=y, theta=theta, time_s=time_s)

    def update(self, angle_left_rad: float, angle_right_rad: float, time_s: float,
               gyro: tuple[float, float] | None = None) -> PlanarState:
        counts = self.counts(angle_left_rad, angle_right_rad)
        dl_ticks = _wrapped_difference(counts[0], self._counts[0])
        dr_ticks = _wrapped_difference(counts[1], self._counts[1])
        self._counts = counts
        stamp = self.timestamp_ms(time_s)
        s = self.state
        if self.sensor_clock:
            period = _wrapped_difference(stamp, self._stamp) / 1000.0
        else:
            period = time_s - s.time_s
        self._stamp = stamp
        dl = dl_ticks * self.rad_per_tick * self.radius_left_m
        dr = dr_ticks * self.rad_per_tick * self.radius_right_m
        ds = 0.5 * (dl + dr)
        dtheta = (dr - dl) / (2.0 * self.half_track_m)
        x, y, theta = arc_step(s.x, s.y, s.theta, ds, dtheta)
        v, omega = (ds / period, dtheta / period) if period > 0 else (s.v, s.omega)
        if self.use_gyro and gyro is not None:
            theta, omega = self._theta0 + gyro[0], gyro[1]
        self.state = PlanarState(x, y, theta, v, omega, time_s)
        return self.state


def _wrapped_difference(now: int, before: int) -> int:
    """A 16-bit counter's signed increment, as the driver takes it (short arithmetic)."""
    d = (now - before) % COUNTER_MODULO
    return d - COUNTER_MODULO if d >= COUNTER_MODULO // 2 else d
