"""The paper's PD velocity loop (Appendix 1) as the twin's drive: native in MuJoCo between events.

The loop is native (twin/robot/build.py), so between events physics runs as one
``mj_step(..., nstep=N)`` call. Per-wheel voltage saturation does not fit the
native form; it is handled exactly, to one physics step, like this:

1. Each chunk of steps between events starts from a saved state and runs
   natively. At its end the demanded terminal voltages are checked.
2. If a voltage came near the battery limit, the chunk is checked exactly and,
   when any wheel really saturated, rolled back and rerun step by step. On
   each such step a saturated wheel is driven by the battery voltage through
   its voltage actuator, and an unsaturated one by its own PD law: the D part
   on its own acceleration as joint armature (implicit), the cross part on
   the other wheel's acceleration explicitly.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twin.robot.channel import Target
from twin.robot.drive import DriveState, drive_state, solve_saturation
from twin.robot.physics import Physics

#: A chunk whose voltage at either end exceeds this fraction of the battery runs
#: step by step, with saturation decided exactly on every step. Half the battery
#: leaves room for contact transients: a caster touching down in a fast turn put
#: spikes of up to 6.5 V on the D term within one chunk (measured, beyond the spec).
NEAR_LIMIT = 0.5


class PaperPD:
    """The drive of the paper profile (and of the kobuki profile with ``wheel_controller: paper_pd``)."""

    def __init__(self, physics: Physics, max_chunk: int):
        self.physics = physics
        self.max_chunk = max_chunk
        model = physics.model
        m = physics.mj
        drive = model.drive
        self._ka_over_R = drive.torque_per_volt_N_m_per_V
        self._back_emf = drive.back_emf_V_s_per_rad
        # The PD gains as plain floats: the per-chunk voltage check reads them on every chunk.
        self._gains = (drive.kPT, drive.kDT, drive.kPR, drive.kDR)
        self._battery_V = drive.battery_V
        self._loop_actuators = list(model.loop_actuators)
        self._voltage_actuators = list(model.voltage_actuators)
        self._tendons = list(model.tendons)
        self._wheel_dofs = list(model.wheel_dof)
        self._kv = m.actuator_gainprm[self._loop_actuators, 0].copy()
        self._tendon_armature = m.tendon_armature[self._tendons].copy()
        self.rotor_armature = m.dof_armature[self._wheel_dofs].copy()
        # The firmware computes v and w from encoder rates with the radius it assumes.
        r = model.firmware_radius_m
        d = model.plant.half_track_m
        # v = a_v . qdot_wheels, w = a_w . qdot_wheels  (left, right)
        self._a_v = np.array([0.5 * r, 0.5 * r])
        self._a_w = np.array([-0.5 * r / d, 0.5 * r / d])
        self._a_v_scalars = (float(self._a_v[0]), float(self._a_v[1]))
        self._a_w_scalars = (float(self._a_w[0]), float(self._a_w[1]))
        # Demanded voltages (eq. 17): left = u_v - u_w, right = u_v + u_w.
        self._w_sign = np.array([-1.0, 1.0])
        # D part per wheel: V_i -= sum_j dcoef[i, j] * qacc_j
        self._dcoef = drive.kDT * self._a_v[None, :] + (self._w_sign[:, None] * drive.kDR) * self._a_w[None, :]
        self._dcoef_cross = self._dcoef - np.diag(np.diag(self._dcoef))
        self._native = False
        self.reset()

    def reset(self) -> None:
        self._cmd = (0.0, 0.0)
        self._voltage = (0.0, 0.0)
        self._saturated = False
        self.saturated_steps = 0
        self._set_native()

    def act_on(self, target: Target) -> None:
        self._cmd = (target.v, target.omega)
        ctrl = self.physics.data.ctrl
        ctrl[self._loop_actuators[0]] = target.v
        ctrl[self._loop_actuators[1]] = target.omega

    # ------------------------------------------------------------ stepping
    def run(self, steps: int) -> None:
        physics = self.physics
        m, d = physics.mj, physics.data
        near = NEAR_LIMIT * self._battery_V
        if not self._saturated:
            physics.save()
            # mj_forward + mj_implicit is exactly mj_step for the implicitfast
            # integrator; splitting it lets the chunk's first step, right after a
            # command change, be checked for saturation at no extra cost.
            mujoco.mj_forward(m, d)
            vl, vr = self._demanded_voltage()
            if max(abs(vl), abs(vr)) < near:
                mujoco.mj_implicit(m, d)  # a non-finite qacc ends up in qvel, which Physics.check() reads
                if steps > 1:
                    mujoco.mj_step(m, d, nstep=steps - 1)
                # The loop is first order between commands, so apart from contact
                # transients the voltage peaks at a chunk's start or end. qacc is
                # from the start of the last step, close enough for the margin.
                vl, vr = self._demanded_voltage()
                if max(abs(vl), abs(vr)) < near:
                    self._voltage = (vl, vr)
                    return
                physics.restore()
        try:
            for _ in range(steps):
                self._saturated = self._step_exact()
        finally:
            # Also on a PhysicsError: the next run starts from the native loop.
            self._set_native()

    def _demanded_voltage(self) -> tuple[float, float]:
        """Terminal voltages (left, right) the PD law asks for at the current velocities and qacc."""
        # Scalar arithmetic: this runs once per chunk, where numpy's per-call cost dominates.
        dl, dr = self.physics.wheel_dofs
        qvel, qacc = self.physics.qvel, self.physics.qacc
        ql, qr, al, ar = qvel.item(dl), qvel.item(dr), qacc.item(dl), qacc.item(dr)
        avl, avr = self._a_v_scalars
        awl, awr = self._a_w_scalars
        kPT, kDT, kPR, kDR = self._gains
        u_v = kPT * (self._cmd[0] - (avl * ql + avr * qr)) - kDT * (avl * al + avr * ar)
        u_w = kPR * (self._cmd[1] - (awl * ql + awr * qr)) - kDR * (awl * al + awr * ar)
        return u_v - u_w, u_v + u_w

    def _p_voltage(self, qdot: np.ndarray) -> np.ndarray:
        kPT, _, kPR, _ = self._gains
        u_v = kPT * (self._cmd[0] - self._a_v @ qdot)
        u_w = kPR * (self._cmd[1] - self._a_w @ qdot)
        return u_v + self._w_sign * u_w

    def _step_exact(self) -> bool:
        """One physics step with per-wheel saturation decided exactly. Returns whether any wheel saturated."""
        physics = self.physics
        m, d = physics.mj, physics.data
        limit = self._battery_V
        self._set_native()
        mujoco.mj_forward(m, d)
        vl, vr = self._demanded_voltage()
        if max(abs(vl), abs(vr)) <= limit:
            physics.check_acc()
            mujoco.mj_implicit(m, d)
            self._voltage = (vl, vr)
            return False
        dofs = self._wheel_dofs
        p_volts = self._p_voltage(d.qvel[dofs])
        volts = np.array((vl, vr))

        def volts_for(saturated: np.ndarray) -> np.ndarray:
            # A wheel that is not saturated keeps its own D part implicit, as
            # armature; the cross term uses the other wheel's latest qacc.
            nonlocal volts
            explicit = p_volts - self._dcoef_cross @ d.qacc[dofs].copy()
            clipped = np.sign(volts) * limit
            self._set_saturated(saturated, np.where(saturated, clipped, explicit))
            mujoco.mj_forward(m, d)
            volts = np.where(saturated, clipped, p_volts - self._dcoef @ d.qacc[dofs])
            return volts

        volts, _ = solve_saturation(volts_for, np.abs(volts) > limit, limit)
        self.saturated_steps += 1
        physics.check_acc()
        mujoco.mj_implicit(m, d)
        self._voltage = (float(volts[0]), float(volts[1]))
        return True

    def _set_native(self) -> None:
        if self._native:
            return
        m = self.physics.mj
        for i, act in enumerate(self._loop_actuators):
            m.actuator_gainprm[act, 0] = self._kv[i]
            m.actuator_biasprm[act, 2] = -self._kv[i]
        m.tendon_armature[self._tendons] = self._tendon_armature
        m.dof_armature[self._wheel_dofs] = self.rotor_armature
        self.physics.data.ctrl[self._voltage_actuators] = 0.0
        self._native = True

    def _set_saturated(self, saturated: np.ndarray, ctrl: np.ndarray) -> None:
        m = self.physics.mj
        self._native = False
        for act in self._loop_actuators:
            m.actuator_gainprm[act, 0] = 0.0
            m.actuator_biasprm[act, 2] = 0.0
        m.tendon_armature[self._tendons] = 0.0
        own_d = self._ka_over_R * np.diag(self._dcoef)
        m.dof_armature[self._wheel_dofs] = self.rotor_armature + np.where(saturated, 0.0, own_d)
        self.physics.data.ctrl[self._voltage_actuators] = ctrl

    # ------------------------------------------------------------ readout
    def state(self) -> DriveState:
        return drive_state(self._voltage, self.physics.wheel_speeds(), self._battery_V, self._ka_over_R,
                           self._back_emf, self._saturated)

    @property
    def commanded(self) -> tuple[float, float]:
        return self._cmd
