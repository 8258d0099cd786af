"""The twin: MuJoCo physics of the TurtleBot 2 behind the firmware's PD velocity loop.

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

Events are the odometry ticks (50 Hz) and the 0.6 s command timeout. Ground
truth is read from MuJoCo; odometry only from the encoder ticks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from twin.errors import ConfigError, PhysicsError
from twin.robot.build import WHEELS as WHEEL_NAMES
from twin.robot.build import TwinModel, load_twin
from twin.robot.odometry import WheelOdometry
from twin.state import PlanarState

#: A chunk whose voltage at either end exceeds this fraction of the battery runs
#: step by step, with saturation decided exactly on every step. Half the battery
#: leaves room for contact transients: a caster touching down in a fast turn put
#: spikes of up to 6.5 V on the D term within one chunk (measured, beyond the spec).
_NEAR_LIMIT = 0.5
_SETTLE_S = 0.5


GroundTruth = PlanarState
"""MuJoCo's pose of base_link (on the vertical through the axle midpoint, 25 mm below the axle) and its
body-frame velocity: the shared planar record (the old name is kept for callers)."""


@dataclass(frozen=True)
class DriveState:
    """Per-wheel terminal voltage [V], motor torque at the wheel [N m] and wheel speed [rad/s]."""

    voltage_left_V: float
    voltage_right_V: float
    torque_left_N_m: float
    torque_right_N_m: float
    wheel_speed_left_rad_s: float
    wheel_speed_right_rad_s: float
    saturated: bool


def _yaw(quat_wxyz: np.ndarray) -> float:
    w, x, y, z = quat_wxyz
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class Twin:
    """Step the twin with (v, omega) commands; read ground truth, odometry and drive telemetry.

    >>> twin = Twin.load()
    >>> twin.command(0.2, 0.0)
    >>> twin.advance(1.0)
    >>> twin.ground_truth().v   # about 0.2 / delta3
    """

    def __init__(self, model: TwinModel, *, odometry_radii_m: tuple[float, float] | str | None = None):
        """``odometry_radii_m``: the wheel radii the odometry assumes. None or "nominal": the
        radius the firmware assumes (the MJCF's, what the Kobuki driver uses); "calibrated":
        each wheel's rolling radius measured in 2 s of straight driving when the twin is
        built, as a careful odometry calibration would find; or a (left, right) pair in m."""
        self.model = model
        m = model.mj
        self.mj = m
        self.data = mujoco.MjData(m)
        drive = model.drive
        dt = model.timestep_s
        self._dt = dt
        steps = 1.0 / (drive.odometry_rate_Hz * dt)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ConfigError(f"odometry_rate_Hz = {drive.odometry_rate_Hz}: its period must be a whole "
                              f"number of {dt} s physics steps")
        self.steps_per_odometry = int(round(steps))
        self.timeout_steps = int(round(drive.cmd_vel_timeout_s / dt))

        self._ka_over_R = drive.torque_per_volt_N_m_per_V
        self._back_emf = drive.back_emf_V_s_per_rad
        # The PD gains as plain floats: the per-chunk voltage check reads them on every chunk.
        self._gains = (drive.kPT, drive.kDT, drive.kPR, drive.kDR)
        self._battery_V = drive.battery_V
        self._kv = m.actuator_gainprm[list(model.loop_actuators), 0].copy()
        self._tendon_armature = m.tendon_armature[list(model.tendons)].copy()
        self._rotor_armature = m.dof_armature[list(model.wheel_dof)].copy()
        # The firmware computes v and w from encoder rates with the radius it assumes.
        r_l = r_r = model.firmware_radius_m
        d = model.plant.half_track_m
        # v = a_v . qdot_wheels, w = a_w . qdot_wheels  (left, right)
        self._a_v = np.array([0.5 * r_l, 0.5 * r_r])
        self._a_w = np.array([-0.5 * r_l / d, 0.5 * r_r / d])
        self._a_v_scalars = (float(self._a_v[0]), float(self._a_v[1]))
        self._a_w_scalars = (float(self._a_w[0]), float(self._a_w[1]))
        self._dofs = (int(model.wheel_dof[0]), int(model.wheel_dof[1]))
        # Demanded voltages (eq. 17): left = u_v - u_w, right = u_v + u_w.
        self._w_sign = np.array([-1.0, 1.0])
        # D part per wheel: V_i -= sum_j dcoef[i, j] * qacc_j
        self._dcoef = drive.kDT * self._a_v[None, :] + (self._w_sign[:, None] * drive.kDR) * self._a_w[None, :]
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._native = False
        self._saved = np.empty(mujoco.mj_stateSize(m, self._state_spec))
        # Views of mjData's buffers (valid for its lifetime: mj_resetData does not reallocate), taken once;
        # each attribute access on MjData builds a new numpy view, which per chunk costs more than the reads.
        self._qpos, self._qvel, self._qacc = self.data.qpos, self.data.qvel, self.data.qacc
        self._warnings = self.data.warning.number
        self._settled = self._settle()
        nominal = (model.firmware_radius_m, model.firmware_radius_m)
        self.odometry_model = WheelOdometry(drive.rad_per_tick, nominal[0], nominal[1], model.plant.half_track_m)
        if odometry_radii_m is None or odometry_radii_m == "nominal":
            radii = nominal
        elif odometry_radii_m == "calibrated":
            radii = self._calibrate_rolling_radii()
        elif isinstance(odometry_radii_m, str):
            raise ConfigError(
                f"odometry radii: must be nominal, calibrated or (left, right) in m, got {odometry_radii_m!r}"
            )
        else:
            radii = tuple(float(r) for r in odometry_radii_m)
            if len(radii) != 2 or min(radii) <= 0:
                raise ConfigError(f"odometry radii: need two radii > 0 m, got {odometry_radii_m!r}")
        self.odometry_model = WheelOdometry(drive.rad_per_tick, radii[0], radii[1], model.plant.half_track_m)
        self.odometry_radii_m = radii
        self.reset()

    @classmethod
    def load(cls, path=None, *, odometry_radii_m=None, **kwargs) -> Twin:
        """Compile the model at ``path`` (default models/scene.xml) and make a twin of it.

        Keyword arguments other than ``odometry_radii_m`` go to :func:`twin.robot.build.load_twin`."""
        return cls(load_twin(path, **kwargs), odometry_radii_m=odometry_radii_m)

    # ------------------------------------------------------------------ state
    def _settle(self) -> np.ndarray:
        """Let the robot come to rest on its wheels once; reset() reuses that state."""
        m, d = self.mj, self.data
        mujoco.mj_resetData(m, d)
        self._set_native()
        d.ctrl[:] = 0.0
        mujoco.mj_step(m, d, nstep=int(round(_SETTLE_S / m.opt.timestep)))
        self._check()
        settled = np.empty_like(self._saved)
        mujoco.mj_getState(m, d, settled, self._state_spec)
        return settled

    def _calibrate_rolling_radii(self) -> tuple[float, float]:
        """Each wheel's rolling radius, measured as its centre's ground speed over its spin rate
        during 2 s of straight driving at 0.2 m/s (a careful odometry calibration)."""
        m, d = self.mj, self.data
        self.reset()
        samples = []
        vel = np.zeros(6)
        for k in range(100):
            self.command(0.2, 0.0)
            self.advance(0.02)
            if k < 50:
                continue
            row = []
            for side, name in enumerate(WHEEL_NAMES):
                body = m.body(name).id
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
                heading = d.xmat[self.model.base_body].reshape(3, 3)[:, 0]
                row.append(float(vel[3:] @ heading) / float(d.qvel[self.model.wheel_dof[side]]))
            samples.append(row)
        radii = np.mean(samples, axis=0)
        self.reset()
        return float(radii[0]), float(radii[1])

    def reset(self, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> None:
        """Put the settled robot at (x, y) with heading theta, at rest, at time zero."""
        m, d = self.mj, self.data
        mujoco.mj_resetData(m, d)
        mujoco.mj_setState(m, d, self._settled, self._state_spec)
        adr = m.jnt_qposadr[m.body_jntadr[self.model.base_body]]
        settled_yaw = _yaw(d.qpos[adr + 3:adr + 7])
        turn = np.empty(4)
        mujoco.mju_axisAngle2Quat(turn, np.array([0.0, 0.0, 1.0]), theta - settled_yaw)
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, turn, d.qpos[adr + 3:adr + 7].copy())
        d.qpos[adr:adr + 2] = (x, y)
        d.qpos[adr + 3:adr + 7] = quat
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.time = 0.0
        d.ctrl[:] = 0.0
        self._set_native()
        mujoco.mj_forward(m, d)
        self.step_count = 0
        self._cmd = (0.0, 0.0)
        self._cmd_step: int | None = None
        self._last_yaw = _yaw(d.qpos[adr + 3:adr + 7])
        # theta outside (-pi, pi] starts that many turns away, so that ground truth starts at theta
        self._yaw_turns = round((theta - self._last_yaw) / (2.0 * math.pi))
        self._voltage = np.zeros(2)
        self._saturated = False
        self.saturated_steps = 0
        self._qpos_adr = adr
        self._root_dof = int(m.jnt_dofadr[m.body_jntadr[self.model.base_body]])
        self.odometry_model.reset(*self._wheel_angles(), x, y, theta, 0.0)

    @property
    def time_s(self) -> float:
        return self.step_count * self._dt

    def wheel_angles(self) -> tuple[float, float]:
        """The wheel joints' angles (left, right) [rad] now."""
        return self._wheel_angles()

    def _wheel_angles(self) -> tuple[float, float]:
        q, (left, right) = self._qpos, self.model.wheel_qpos
        return q.item(left), q.item(right)

    # --------------------------------------------------------------- commands
    def command(self, v_m_s: float, omega_rad_s: float) -> None:
        """A cmd_vel message arriving now: held until the next one, or until the timeout."""
        if not (math.isfinite(v_m_s) and math.isfinite(omega_rad_s)):
            raise ConfigError(f"command: v and omega must be finite, got ({v_m_s}, {omega_rad_s})")
        self._cmd = (float(v_m_s), float(omega_rad_s))
        self._cmd_step = self.step_count
        self._apply_command()

    def _apply_command(self) -> None:
        self.data.ctrl[self.model.loop_actuators[0]] = self._cmd[0]
        self.data.ctrl[self.model.loop_actuators[1]] = self._cmd[1]

    @property
    def commanded(self) -> tuple[float, float]:
        """The (v_d, w_d) the firmware is acting on now (zero after a timeout)."""
        return self._cmd

    # ---------------------------------------------------------------- stepping
    def advance(self, duration_s: float) -> None:
        """Run the physics for duration_s, a whole number of physics steps."""
        steps = duration_s / self._dt
        n = int(round(steps))
        if n < 0 or abs(steps - n) > 1e-6:
            raise ConfigError(f"advance: {duration_s} s is not a whole number of "
                              f"{self.model.timestep_s} s physics steps")
        self.step(n)

    def step(self, n: int) -> None:
        per = self.steps_per_odometry
        run_chunk, check, track_turns = self._run_chunk, self._check, self._track_turns
        while n > 0:
            count = self.step_count
            chunk = per - count % per
            if chunk > n:
                chunk = n
            if self._cmd_step is not None:
                until_timeout = self._cmd_step + self.timeout_steps - count
                if until_timeout <= 0:
                    self._timeout()
                elif until_timeout < chunk:
                    chunk = until_timeout
            run_chunk(chunk)
            count += chunk
            self.step_count = count
            n -= chunk
            check()
            track_turns()
            if count % per == 0:
                self._sensor_tick()

    def _timeout(self) -> None:
        """The driver's cmd_vel timeout: the command becomes zero."""
        self._cmd, self._cmd_step = (0.0, 0.0), None
        self._apply_command()

    def _sensor_tick(self) -> None:
        """A sensor packet: the odometry integrates the encoder ticks since the last one."""
        left, right = self.model.wheel_qpos
        qpos = self._qpos
        self.odometry_model.update(qpos.item(left), qpos.item(right), self.step_count * self._dt)

    def _run_chunk(self, k: int) -> None:
        m, d = self.mj, self.data
        near = _NEAR_LIMIT * self._battery_V
        if not self._saturated:
            mujoco.mj_getState(m, d, self._saved, self._state_spec)
            # mj_forward + mj_implicit is exactly mj_step for the implicitfast
            # integrator; splitting it lets the chunk's first step, right after a
            # command change, be checked for saturation at no extra cost.
            mujoco.mj_forward(m, d)
            vl, vr = self._demanded_voltage()
            if max(abs(vl), abs(vr)) < near:
                mujoco.mj_implicit(m, d)  # a non-finite qacc ends up in qvel, which _check() reads
                if k > 1:
                    mujoco.mj_step(m, d, nstep=k - 1)
                # The loop is first order between commands, so apart from contact
                # transients the voltage peaks at a chunk's start or end. qacc is
                # from the start of the last step, close enough for the margin.
                vl, vr = self._demanded_voltage()
                if max(abs(vl), abs(vr)) < near:
                    self._voltage = (vl, vr)
                    return
                mujoco.mj_setState(m, d, self._saved, self._state_spec)
        try:
            for _ in range(k):
                self._saturated = self._step_exact()
        finally:
            # Also on a PhysicsError: the model may be shared with other twins.
            self._set_native()

    def _demanded_voltage(self) -> tuple[float, float]:
        """Terminal voltages (left, right) the PD law asks for at the current velocities and qacc."""
        # Scalar arithmetic: this runs once per chunk, where numpy's per-call cost dominates.
        dl, dr = self._dofs
        qvel, qacc = self._qvel, self._qacc
        ql, qr, al, ar = qvel.item(dl), qvel.item(dr), qacc.item(dl), qacc.item(dr)
        avl, avr = self._a_v_scalars
        awl, awr = self._a_w_scalars
        kPT, kDT, kPR, kDR = self._gains
        u_v = kPT * (self._cmd[0] - (avl * ql + avr * qr)) - kDT * (avl * al + avr * ar)
        u_w = kPR * (self._cmd[1] - (awl * ql + awr * qr)) - kDR * (awl * al + awr * ar)
        return u_v - u_w, u_v + u_w

    def _p_voltage(self, qdot: np.ndarray) -> np.ndarray:
        drive = self.model.drive
        u_v = drive.kPT * (self._cmd[0] - self._a_v @ qdot)
        u_w = drive.kPR * (self._cmd[1] - self._a_w @ qdot)
        return u_v + self._w_sign * u_w

    def _step_exact(self) -> bool:
        """One physics step with per-wheel saturation decided exactly. Returns whether any wheel saturated."""
        m, d = self.mj, self.data
        limit = self.model.drive.battery_V
        self._set_native()
        mujoco.mj_forward(m, d)
        vl, vr = self._demanded_voltage()
        if max(abs(vl), abs(vr)) <= limit:
            self._check_acc()
            mujoco.mj_implicit(m, d)
            self._voltage = (vl, vr)
            return False
        volts = np.array((vl, vr))
        saturated = np.abs(volts) > limit
        dofs = list(self.model.wheel_dof)
        p_volts = self._p_voltage(d.qvel[dofs])
        for _ in range(3):
            # A wheel that is not saturated keeps its own D part implicit, as
            # armature; the cross term uses the other wheel's latest qacc.
            qacc = d.qacc[dofs].copy()
            explicit = p_volts - (self._dcoef - np.diag(np.diag(self._dcoef))) @ qacc
            clipped = np.sign(volts) * limit
            self._set_saturated(saturated, np.where(saturated, clipped, explicit))
            mujoco.mj_forward(m, d)
            volts = np.where(saturated, clipped, p_volts - self._dcoef @ d.qacc[dofs])
            newly = (~saturated) & (np.abs(volts) > limit)
            if not newly.any():
                break
            saturated |= newly
        self.saturated_steps += 1
        self._check_acc()
        mujoco.mj_implicit(m, d)
        self._voltage = (float(volts[0]), float(volts[1]))
        return True

    def _set_native(self) -> None:
        if self._native:
            return
        m, model = self.mj, self.model
        for i, act in enumerate(model.loop_actuators):
            m.actuator_gainprm[act, 0] = self._kv[i]
            m.actuator_biasprm[act, 2] = -self._kv[i]
        m.tendon_armature[list(model.tendons)] = self._tendon_armature
        m.dof_armature[list(model.wheel_dof)] = self._rotor_armature
        self.data.ctrl[list(model.voltage_actuators)] = 0.0
        self._native = True

    def _set_saturated(self, saturated: np.ndarray, ctrl: np.ndarray) -> None:
        m, model = self.mj, self.model
        self._native = False
        for act in model.loop_actuators:
            m.actuator_gainprm[act, 0] = 0.0
            m.actuator_biasprm[act, 2] = 0.0
        m.tendon_armature[list(model.tendons)] = 0.0
        own_d = self._ka_over_R * np.diag(self._dcoef)
        m.dof_armature[list(model.wheel_dof)] = self._rotor_armature + np.where(saturated, 0.0, own_d)
        self.data.ctrl[list(model.voltage_actuators)] = ctrl

    # ----------------------------------------------------------------- checks
    def _check_acc(self) -> None:
        if not math.isfinite(self.data.qacc.sum()):  # mj_step's own check, which mj_implicit skips
            raise PhysicsError(f"physics diverged at t = {self.data.time:.3f} s (non-finite acceleration)")

    def _check(self) -> None:
        # Python's any() and sum() over .tolist(): on arrays this small numpy's reductions cost more.
        if any(self._warnings.tolist()):
            which = int(np.flatnonzero(self._warnings)[0])
            name = mujoco.mjtWarning(which).name
            raise PhysicsError(f"MuJoCo warning {name} at t = {self.data.time:.3f} s: the run was stopped")
        # mj_step's own checks turn a NaN into a BADQPOS/BADQVEL/BADQACC warning, caught
        # above; a chunk of one step (mj_forward + mj_implicit only) has no mj_step, and a
        # bad acceleration there ends up in qvel: one sum finds it (inf - inf is nan).
        if not math.isfinite(sum(self._qvel.tolist())):
            raise PhysicsError(f"physics diverged at t = {self.data.time:.3f} s (non-finite state)")

    # ---------------------------------------------------------------- readout
    def _yaw_now(self) -> float:
        qw, qx, qy, qz = self._qpos[self._qpos_adr + 3:self._qpos_adr + 7].tolist()
        return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))

    def _track_turns(self) -> None:
        """Count whole turns of the yaw after every chunk, so that ground truth's theta is continuous
        however rarely it is read. A chunk is at most one odometry period (20 ms); the yaw would
        have to turn faster than pi per chunk (157 rad/s) to be miscounted."""
        yaw = self._yaw_now()
        jump = yaw - self._last_yaw
        if jump > math.pi:
            self._yaw_turns -= 1
        elif jump < -math.pi:
            self._yaw_turns += 1
        self._last_yaw = yaw

    def ground_truth(self) -> PlanarState:
        """MuJoCo's pose and body velocity now. theta is unwrapped continuously from reset
        (turns are counted inside the stepping loop), not wrapped to (-pi, pi]."""
        qpos, adr = self._qpos, self._qpos_adr
        qw, qx, qy, qz = qpos[adr + 3:adr + 7].tolist()
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        theta = yaw + 2.0 * math.pi * self._yaw_turns
        dof = self._root_dof
        vx, vy, _, wx, wy, wz = self._qvel[dof:dof + 6].tolist()
        # Free joint: linear velocity in the world frame, angular in the body frame;
        # the yaw rate is the world-z component of the latter.
        v = vx * math.cos(yaw) + vy * math.sin(yaw)
        # world z row of the rotation of the current quaternion (d.xmat is one step old)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        x, y = qpos[adr:adr + 2].tolist()
        return PlanarState(x, y, theta, v, r20 * wx + r21 * wy + r22 * wz, self.step_count * self._dt)

    def body_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (nbody, 3) and quaternions wxyz (nbody, 4) of every body at the current state.

        mj_step leaves xpos/xquat at the start of its last step; kinematics brings them to qpos."""
        mujoco.mj_kinematics(self.mj, self.data)
        return self.data.xpos.copy(), self.data.xquat.copy()

    def odometry(self) -> PlanarState:
        """The pose and twist the base last reported (updated at the odometry rate)."""
        return self.odometry_model.state

    def imu(self) -> tuple[float, float]:
        """(heading [rad], yaw rate [rad/s]) as the base's inertial packet reports them. The paper profile has
        no gyro model: it reports MuJoCo's own (twin/robot/kobuki_twin.py has the gyro)."""
        g = self.ground_truth()
        return g.theta, g.omega

    def drive_state(self) -> DriveState:
        # Scalar arithmetic (the same operations numpy did elementwise): this is read at every tick.
        dl, dr = self._dofs
        ql, qr = self._qvel.item(dl), self._qvel.item(dr)
        limit = self._battery_V
        v0, v1 = self._voltage
        vl, vr = min(max(float(v0), -limit), limit), min(max(float(v1), -limit), limit)
        ka, kb = self._ka_over_R, self._back_emf
        return DriveState(vl, vr, ka * (vl - kb * ql), ka * (vr - kb * qr), ql, qr, self._saturated)
