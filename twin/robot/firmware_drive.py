"""The Kobuki firmware's per-wheel PID as the twin's drive (``drive.profile: kobuki``, ``wheel_controller:
pid``), one physics step at a time.

The P and I parts are held between the firmware's loop ticks (twin/robot/kobuki.py :class:`WheelPid`); the
D part on the rim speed, V = -kd r qacc, is a wheel torque k_a/R V, which is an added inertia k_a/R kd r:
it is applied as joint armature, implicitly. Under the PID the paper's native loop is switched off for
good: the wheels are driven through their voltage actuators.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twin.robot.channel import Target
from twin.robot.drive import DriveState, drive_state, solve_saturation
from twin.robot.kobuki import PidSI, WheelPid
from twin.robot.physics import Physics

#: No wheel saturated: where each step's saturation search starts (solve_saturation does not change it).
_NONE_SATURATED = np.zeros(2, dtype=bool)


class FirmwarePid:
    """The drive of the kobuki profile: see the module docstring. ``gains`` in SI, ``loop_steps`` the
    firmware loop's period in physics steps."""

    max_chunk = 1

    def __init__(self, physics: Physics, gains: PidSI, loop_steps: int):
        self.physics = physics
        self.gains = gains
        model = physics.model
        drive = model.drive
        self._loop_steps = loop_steps
        self._pid = WheelPid(gains, loop_steps * physics.timestep_s)
        self._battery_V = drive.battery_V
        self._ka_over_R = drive.torque_per_volt_N_m_per_V
        self._back_emf = drive.back_emf_V_s_per_rad
        self._radius_m = model.firmware_radius_m
        self._d_armature = drive.torque_per_volt_N_m_per_V * gains.kd_V_s2_per_m * model.firmware_radius_m
        self._wheel_dofs = list(model.wheel_dof)
        self._voltage_acts = list(model.voltage_actuators)
        self._loop_actuators = list(model.loop_actuators)
        self._tendons = list(model.tendons)
        self._rotor_armature = physics.mj.dof_armature[self._wheel_dofs].copy()
        self.reset()

    def reset(self) -> None:
        self._wheel_target = np.zeros(2)
        self._v_pi = np.zeros(2)
        self._phase = 0
        self._pid.reset()
        self._voltage = (0.0, 0.0)
        self._saturated = False
        self.saturated_steps = 0
        m = self.physics.mj
        for act in self._loop_actuators:
            m.actuator_gainprm[act, 0] = 0.0
            m.actuator_biasprm[act, 2] = 0.0
        m.tendon_armature[self._tendons] = 0.0
        m.dof_armature[self._wheel_dofs] = self._rotor_armature + self._d_armature
        self.physics.data.ctrl[self._voltage_acts] = 0.0

    def act_on(self, target: Target) -> None:
        if target.wheels is None:  # a command in (v, omega): the wheel speeds it means
            half = self._bias_half()
            self._wheel_target = np.array((target.v - target.omega * half, target.v + target.omega * half))
        else:
            self._wheel_target = np.array(target.wheels)

    def _bias_half(self) -> float:
        return self.physics.model.plant.half_track_m

    def run(self, steps: int) -> None:
        for _ in range(steps):
            if self._phase == 0:
                measured = self.physics.data.qvel[self._wheel_dofs] * self._radius_m
                self._v_pi = self._pid.update(self._wheel_target, measured, np.asarray(self._voltage),
                                              self._battery_V)
            self._phase = (self._phase + 1) % self._loop_steps
            self._step()

    def _step(self) -> None:
        """One physics step, with per-wheel saturation decided exactly: a wheel whose total voltage (P + I
        held, D on this step's acceleration) would pass the battery gets the battery voltage and loses its D
        armature."""
        physics = self.physics
        m, d = physics.mj, physics.data
        limit = self._battery_V
        v_pi = self._v_pi
        volts, saturated = solve_saturation(self._volts_for, _NONE_SATURATED, limit)
        volts = np.where(saturated, np.sign(v_pi) * limit, volts)
        physics.check_acc()
        mujoco.mj_implicit(m, d)
        self._voltage = (float(volts[0]), float(volts[1]))
        self._saturated = bool(saturated.any())
        self.saturated_steps += int(self._saturated)

    def _volts_for(self, saturated: np.ndarray) -> np.ndarray:
        """Configure the step for this saturated set, run mj_forward, and return the voltages the PID asks for
        (P + I held, D on the step's acceleration)."""
        m, d, dofs, v_pi = self.physics.mj, self.physics.data, self._wheel_dofs, self._v_pi
        m.dof_armature[dofs] = self._rotor_armature + np.where(saturated, 0.0, self._d_armature)
        d.ctrl[self._voltage_acts] = np.where(saturated, np.sign(v_pi) * self._battery_V, v_pi)
        mujoco.mj_forward(m, d)
        return v_pi - self.gains.kd_V_s2_per_m * self._radius_m * d.qacc[dofs]

    def state(self) -> DriveState:
        return drive_state(self._voltage, self.physics.wheel_speeds(), self._battery_V, self._ka_over_R,
                           self._back_emf, self._saturated)

    def wheel_targets(self) -> tuple[float, float]:
        """The rim speeds (left, right) [m/s] the firmware is driving the wheels to now."""
        return float(self._wheel_target[0]), float(self._wheel_target[1])
