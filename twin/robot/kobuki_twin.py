"""The twin behind the real Kobuki's command path (``drive.profile: kobuki``).

Same MuJoCo robot as :class:`twin.robot.sim.Twin`; what differs is between the command and the wheels
and between the wheels and the odometry (twin/robot/kobuki.py for each part):

    (v, omega) -> [velocity smoother, 20 Hz] -> [acceleration limiter] -> [speed/radius encoding]
    -> firmware wheel speeds
               -> per-wheel PID (or the paper's PD) -> motor voltages -> MuJoCo
    encoders + gyro sensor -> 50 Hz packets with millisecond timestamps -> odometry

With ``sensor_clock`` the driver forwards the latest command to the firmware on each sensor packet
(kobuki_core sends its base-control command from the packet loop), so a command waits up to one packet
period. What the driver sends reaches the firmware ``command_latency_s`` later (transport and firmware);
the cmd_vel timeout is the driver's, before that delay.

The profile steps physics one 2 ms step at a time: the PID and the gyro are sampled every step.
"""

from __future__ import annotations

import collections
import copy
import dataclasses
import math

import mujoco
import numpy as np

from twin.errors import ConfigError
from twin.robot.build import TwinModel
from twin.robot.kobuki import (
    AccelerationLimiter,
    Gyro,
    KobukiOdometry,
    KobukiProfile,
    PidSI,
    VelocitySmoother,
    WheelPid,
    decode_wheel_speeds,
    encode_velocity,
)
from twin.robot.sim import Twin

GYRO_SENSOR = "gyro"


class KobukiTwin(Twin):
    """The twin with the Kobuki's driver, firmware and sensors: see the module docstring.

    ``pid_override`` replaces the PID's gains in SI (a check against the paper's PD mapped per wheel)."""

    def __init__(self, model: TwinModel, profile: KobukiProfile | None = None, *,
                 odometry_radii_m=None, pid_override: PidSI | None = None):
        # Its own MjModel: under the PID the paper's loop is switched off in the model's fields, and a model may
        # be shared with twins of the paper profile.
        model = dataclasses.replace(model, mj=copy.deepcopy(model.mj))
        self.profile = profile or KobukiProfile()
        p = self.profile
        dt = model.timestep_s
        self._pid_mode = p.wheel_controller == "pid"
        # index lists for the per-step work, made once
        self._wheel_dofs = list(model.wheel_dof)
        self._voltage_acts = list(model.voltage_actuators)
        pid_steps = 1.0 / (p.pid.rate_Hz * dt)
        if abs(pid_steps - round(pid_steps)) > 1e-6:
            raise ConfigError(f"drive.pid.rate_Hz: its period must be a whole number of {dt:g} s physics steps, "
                              f"got {p.pid.rate_Hz:g} Hz")
        self._pid_steps = int(round(pid_steps))
        gains = pid_override or p.pid.si(model.drive.battery_V)
        r = model.firmware_radius_m
        self.pid_si = gains
        self._pid = WheelPid(gains, self._pid_steps * dt)
        # The D part on the rim speed is V = -kd r qacc, a wheel torque k_a/R V: an added inertia k_a/R kd r.
        self._d_armature = model.drive.torque_per_volt_N_m_per_V * gains.kd_V_s2_per_m * r
        self._bias_m = 2.0 * model.plant.half_track_m
        self._limiter = AccelerationLimiter(p.limits)
        self._smoother = VelocitySmoother(p.smoother)
        smoother_steps = 1.0 / (p.smoother.rate_Hz * dt)
        if p.velocity_smoother and abs(smoother_steps - round(smoother_steps)) > 1e-6:
            raise ConfigError(f"drive.smoother.rate_Hz: its period must be a whole number of {dt:g} s physics steps, "
                              f"got {p.smoother.rate_Hz:g} Hz")
        self._smoother_steps = int(round(smoother_steps)) if p.velocity_smoother else 0
        sensor = model.mj.sensor(GYRO_SENSOR) if _has_sensor(model.mj, GYRO_SENSOR) else None
        if sensor is None and p.heading == "gyro":
            raise ConfigError(f"{model.path}: the kobuki profile's gyro heading needs a <gyro name=\"{GYRO_SENSOR}\"> "
                              f"sensor on the base")
        self._gyro_adr = int(sensor.adr[0]) + 2 if sensor is not None else -1
        self._gyro = Gyro(p.gyro, dt)
        latency_steps = p.command_latency_s / dt
        if p.command_latency_s < 0 or abs(latency_steps - round(latency_steps)) > 1e-6:
            raise ConfigError(f"drive.command_latency_s: {p.command_latency_s:g} s is not a whole number of {dt:g} s "
                              f"physics steps")
        self._latency_steps = int(round(latency_steps))
        super().__init__(model, odometry_radii_m=odometry_radii_m)
        if sensor is not None:
            # The factory calibration: at rest the chassis is pitched on its casters (0.8 deg here), so its
            # gyro's axis is off the vertical; scaling by 1 / cos(tilt) makes it read a level turn's yaw rate.
            mujoco.mj_setState(self.mj, self.data, self._settled, self._state_spec)
            mujoco.mj_forward(self.mj, self.data)
            site = int(self.mj.sensor_objid[sensor.id])
            self._gyro.scale = 1.0 / float(self.data.site_xmat[site][8])
        radii = self.odometry_radii_m
        self.odometry_model = KobukiOdometry(model.drive.rad_per_tick, radii[0], radii[1], model.plant.half_track_m,
                                             use_gyro=p.heading == "gyro", sensor_clock=p.sensor_clock)
        self.reset()

    # ------------------------------------------------------------ state
    def reset(self, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> None:
        self._host_cmd = (0.0, 0.0)
        self._in_transit: collections.deque[tuple[int, tuple[float, float]]] = collections.deque()
        self._last_send_s = 0.0
        self._wheel_target = np.zeros(2)
        self._v_pi = np.zeros(2)
        self._pid_phase = 0
        self._theta0 = theta
        self._limiter.reset()
        self._smoother.reset()
        self._smoother_in = (0.0, 0.0)
        self._pid.reset()
        self._gyro.reset()
        super().reset(x, y, theta)

    # ------------------------------------------------------------ commands
    def command(self, v_m_s: float, omega_rad_s: float) -> None:
        """A cmd_vel reaching the driver now. Without the sensor clock it goes to the firmware at once;
        with it, on the next sensor packet."""
        if not (math.isfinite(v_m_s) and math.isfinite(omega_rad_s)):
            raise ConfigError(f"command: v and omega must be finite, got ({v_m_s}, {omega_rad_s})")
        self._cmd_step = self.step_count
        if self._smoother_steps:  # the smoother takes it; the driver hears the smoother, at its own rate
            self._smoother_in = (float(v_m_s), float(omega_rad_s))
            return
        self._host_cmd = (float(v_m_s), float(omega_rad_s))
        if not self.profile.sensor_clock:
            self._send()

    def _timeout(self) -> None:
        if self._smoother_steps:  # a stale input: the smoother ramps its output down to zero
            self._smoother_in, self._cmd_step = (0.0, 0.0), None
            return
        self._host_cmd, self._cmd_step = (0.0, 0.0), None
        if not self.profile.sensor_clock:
            self._send()

    def _send(self) -> None:
        """The driver's base-control command, limited and encoded, on its way to the firmware."""
        v, w = self._host_cmd
        now = self.time_s
        if self.profile.acceleration_limiter:
            v, w = self._limiter.limit(v, w, now - self._last_send_s)
        self._last_send_s = now
        half = 0.5 * self._bias_m
        if self.profile.command_encoding:
            wheels = decode_wheel_speeds(*encode_velocity(v, w, self._bias_m), self._bias_m)
        else:
            wheels = (v - w * half, v + w * half)
        if self._latency_steps == 0:
            self._receive(wheels)
        else:
            self._in_transit.append((self.step_count + self._latency_steps, wheels))

    def _receive(self, wheels: tuple[float, float]) -> None:
        """The firmware acting on a command: the wheel speeds it decoded."""
        left, right = wheels
        self._wheel_target = np.array((left, right))
        # What the paper's PD acts on, and what `commanded` reports: the firmware's (v, omega).
        self._cmd = (0.5 * (left + right), (right - left) / self._bias_m)
        if not self._pid_mode:
            self._apply_command()

    # ------------------------------------------------------------ stepping
    def _sensor_tick(self) -> None:
        left, right = self.model.wheel_qpos
        qpos = self.data.qpos
        if isinstance(self.odometry_model, KobukiOdometry):
            gyro = self._gyro.report() if self.profile.heading == "gyro" else None
            self.odometry_model.update(float(qpos[left]), float(qpos[right]), self.step_count * self._dt, gyro)
        else:  # while the base class calibrates the rolling radii, before the Kobuki's odometry exists
            self.odometry_model.update(float(qpos[left]), float(qpos[right]), self.step_count * self._dt)
        if self.profile.sensor_clock:
            self._send()

    def _run_chunk(self, k: int) -> None:
        for i in range(k):
            if self._smoother_steps and (self.step_count + i) % self._smoother_steps == 0:
                self._host_cmd = self._smoother.step(self._smoother_in)
                if not self.profile.sensor_clock:
                    self._send()
            transit = self._in_transit
            while transit and transit[0][0] <= self.step_count + i:
                self._receive(transit.popleft()[1])
            if self._pid_mode:
                if self._pid_phase == 0:
                    self._pid_tick()
                self._pid_phase = (self._pid_phase + 1) % self._pid_steps
                self._step_pid()
            else:
                super()._run_chunk(1)
            if self._gyro_adr >= 0:
                # mj_forward of this step computed the sensor at the step's start
                self._gyro.sample(float(self.data.sensordata[self._gyro_adr]))

    def _pid_tick(self) -> None:
        dofs = self._wheel_dofs
        measured = self.data.qvel[dofs] * self.model.firmware_radius_m
        self._v_pi = self._pid.update(self._wheel_target, measured, np.asarray(self._voltage),
                                      self.model.drive.battery_V)

    def _step_pid(self) -> None:
        """One physics step under the PID, with per-wheel saturation decided exactly: a wheel whose total
        voltage (P + I held, D on this step's acceleration) would pass the battery gets the battery voltage
        and loses its D armature."""
        m, d = self.mj, self.data
        limit = self.model.drive.battery_V
        dofs = self._wheel_dofs
        saturated = np.zeros(2, dtype=bool)
        for _ in range(3):
            self._configure_pid(saturated)
            d.ctrl[self._voltage_acts] = np.where(saturated, np.sign(self._v_pi) * limit, self._v_pi)
            mujoco.mj_forward(m, d)
            volts = self._v_pi - self.pid_si.kd_V_s2_per_m * self.model.firmware_radius_m * d.qacc[dofs]
            newly = (~saturated) & (np.abs(volts) > limit)
            if not newly.any():
                break
            saturated |= newly
        volts = np.where(saturated, np.sign(self._v_pi) * limit, volts)
        self._check_acc()
        mujoco.mj_implicit(m, d)
        self._voltage = (float(volts[0]), float(volts[1]))
        self._saturated = bool(saturated.any())
        self.saturated_steps += int(self._saturated)

    def _configure_pid(self, saturated: np.ndarray) -> None:
        self.mj.dof_armature[self._wheel_dofs] = self._rotor_armature + np.where(saturated, 0.0, self._d_armature)

    def _set_native(self) -> None:
        if not self._pid_mode:
            super()._set_native()
            return
        # Under the PID the paper's loop is switched off for good: the wheels are driven by their voltages.
        m, model = self.mj, self.model
        for act in model.loop_actuators:
            m.actuator_gainprm[act, 0] = 0.0
            m.actuator_biasprm[act, 2] = 0.0
        m.tendon_armature[list(model.tendons)] = 0.0
        m.dof_armature[self._wheel_dofs] = self._rotor_armature + self._d_armature
        self.data.ctrl[self._voltage_acts] = 0.0
        self._native = False

    def imu(self) -> tuple[float, float]:
        """The gyro's (heading [rad], yaw rate [rad/s]), quantised as the base sends them, from the reset
        heading; MuJoCo's own when the profile's gyro is off."""
        if self.profile.heading != "gyro":
            return super().imu()
        angle, rate = self._gyro.report()
        return self._theta0 + angle, rate

    def wheel_targets(self) -> tuple[float, float]:
        """The rim speeds (left, right) [m/s] the firmware is driving the wheels to now."""
        return float(self._wheel_target[0]), float(self._wheel_target[1])


def _has_sensor(mj: mujoco.MjModel, name: str) -> bool:
    return mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SENSOR, name) >= 0
