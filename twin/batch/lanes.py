"""Twins stepped together: :class:`TwinBatch` runs N twins of the paper profile one control period at a time.

Each twin keeps its own compiled model and data (a variant's perturbation changes masses, inertias, friction and
the drive's gains). Per variant and period the batch makes the MuJoCo calls the twin's own step makes
(twin/robot/paper_drive.py's native chunk: save, ``mj_forward``, ``mj_implicit``, ``mj_step`` of the rest) and reads
the state back with one ``mj_getState``; everything else (the saturation checks at both ends of the chunk, the
physics checks, the yaw's turns, the odometry, ground truth) is numpy over all variants at once
(twin/batch/numerics.py). A chunk that comes near the battery is rolled back and run by the twin's own exact
per-step code, as it would be unbatched. A variant whose physics or controller fails is masked: it steps no more,
and its error is kept as the unbatched path raises it.

The physics calls release Python's GIL, so ``threads`` > 1 runs the variants' C calls on a small pool of threads.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np

from twin.batch.numerics import BatchOdometry, count_turns, truth_velocities, yaw_of_quaternions
from twin.errors import PhysicsError
from twin.robot.odometry import WheelOdometry
from twin.robot.paper_drive import NEAR_LIMIT, PaperPD
from twin.robot.physics import STATE_SPEC
from twin.robot.sim import Twin


def state_offsets(mj) -> dict[str, int]:
    """Where each part of STATE_SPEC (the twin's saved state) starts in mj_getState's vector."""
    out, offset = {}, 0
    for bit in range(mujoco.mjtState.mjNSTATE.value):
        part = 1 << bit
        if STATE_SPEC & part:
            out[mujoco.mjtState(part).name] = offset
            offset += mujoco.mj_stateSize(mj, part)
    return out


def unbatchable(twin: Twin, period_steps: int) -> str | None:
    """Why ``twin`` cannot run in a batch with a control period of ``period_steps`` physics steps (None: it can).

    The batch is the paper profile's native chunk, one per control period, with a command at every period:
    a drive, command path or sensor that needs the twin's event-driven stepping runs unbatched."""
    if not isinstance(twin.drive, PaperPD) or twin.profile is not None:
        return "the drive profile is not the paper's (the Kobuki's firmware steps one physics step at a time)"
    channel = twin.channel
    if (not channel.line.immediate or channel.smoother is not None or channel.limiter is not None
            or channel.forward_on_packet or channel.encode is not None):
        return "the command path delays, smooths, limits or encodes commands"
    if channel.timeout is not None and channel.timeout <= period_steps:
        return "the command timeout is not longer than the control period"
    if set(twin.sensors) - {"odometry", "imu"} or any(s.delay_steps for s in twin.sensors.values()):
        return "the twin carries sensors beyond odometry and the IMU, or delayed ones"
    if not isinstance(twin.sensors["odometry"].integrator, WheelOdometry):
        return "the odometry is not the paper profile's"
    if twin._periods != (period_steps,) or twin.steps_per_odometry != period_steps:
        return "the control period is not the sensor packet's"
    if twin.drive.max_chunk < period_steps:
        return "the drive cannot run a control period natively"
    return None


class TwinBatch:
    """N twins of the paper profile in lock-step, one control period per :meth:`advance`.

    Commands, ground truth and odometry are arrays with one element per twin. :attr:`alive` masks the twins that
    still run; :attr:`errors` holds the one-line error of each that stopped (None while it runs)."""

    def __init__(self, twins: list[Twin], period_steps: int, threads: int = 1):
        for twin in twins:
            reason = unbatchable(twin, period_steps)
            if reason is not None:
                raise ValueError(f"TwinBatch: {reason}")
        self.twins = twins
        self.n = n = len(twins)
        self.period_steps = period_steps
        self.dt = twins[0].model.timestep_s
        self.alive = np.ones(n, dtype=bool)
        self.errors: list[str | None] = [None] * n
        self.step_count = 0
        self.rolled_back = 0
        """Chunks run step by step by a twin's own exact code (near the battery, or after a saturated chunk)."""
        drives = [t.drive for t in twins]
        phys = [t.physics for t in twins]
        mj = twins[0].mj
        # A payload is a body of its own: the state's applied body forces (after the parts the batch reads) grow.
        self._sizes = [mujoco.mj_stateSize(p.mj, STATE_SPEC) for p in phys]
        size = max(self._sizes)
        read = ("mjSTATE_QPOS", "mjSTATE_QVEL", "mjSTATE_CTRL")
        if any([state_offsets(p.mj)[k] for k in read] != [state_offsets(mj)[k] for k in read] or p.mj.nv != mj.nv
               for p in phys):
            raise ValueError("TwinBatch: the twins' joints differ (their states do not line up)")
        # Two buffers of each twin's full state (what Physics.save keeps): the chunk's start, from which a chunk near
        # the battery is rolled back, and its end, read after every chunk; they swap roles at each chunk. One
        # mj_getState per twin and chunk gives both the next chunk's saved state and what the batch reads.
        self._buffers = (np.empty((n, size)), np.empty((n, size)))
        offsets = state_offsets(mj)
        self._qpos_off, self._qvel_off, ctrl = (offsets["mjSTATE_QPOS"], offsets["mjSTATE_QVEL"],
                                                offsets["mjSTATE_CTRL"])
        self._lanes = [(p.mj, p.data, p.qacc, p.wheel_dofs[0], p.wheel_dofs[1], p.data.ctrl, d._loop_actuators[0],
                        d._loop_actuators[1]) for p, d in zip(phys, drives, strict=True)]
        self._drives = drives
        # The drives' constants, per twin (a perturbation changes gains, battery and radius).
        self._av = np.array([d._a_v_scalars for d in drives]).T
        self._aw = np.array([d._a_w_scalars for d in drives]).T
        self._gains = np.array([d._gains for d in drives]).T
        self._near = np.array([NEAR_LIMIT * d._battery_V for d in drives])
        self._qpos_adr = self._qpos_off + np.array([p.qpos_adr for p in phys])
        self._qvel_adr = self._qvel_off + np.array([p.root_dof for p in phys])
        self._wheel_q = self._qpos_off + np.array([p.wheel_qpos for p in phys]).T
        self._wheel_v = self._qvel_off + np.array([p.wheel_dofs for p in phys]).T
        self._ctrl_cols = ctrl + np.array([d._loop_actuators for d in drives]).T
        self._rows = np.arange(n)
        self.cmd_v = np.zeros(n)
        self.cmd_omega = np.zeros(n)
        self.threads = threads
        self._pool = ThreadPoolExecutor(threads) if threads > 1 else None
        self._groups = [list(range(i, n, threads)) for i in range(threads)] if threads > 1 else [list(range(n))]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    # ------------------------------------------------------------ state
    def reset(self, x: float, y: float, theta: float) -> None:
        """Every twin at (x, y, theta) at rest, at time zero (Twin.reset), and the batch's own records of them."""
        for twin in self.twins:
            twin.reset(x, y, theta)
        self.step_count = 0
        self.cmd_v[:] = 0.0
        self.cmd_omega[:] = 0.0
        self._save(self._buffers[0], np.flatnonzero(self.alive).tolist())
        phys = [t.physics for t in self.twins]
        self._last_yaw = np.array([p._last_yaw for p in phys])
        self._turns = np.array([p._yaw_turns for p in phys])
        odos = [t.sensors["odometry"].integrator for t in self.twins]
        self.odometry = BatchOdometry([o.rad_per_tick for o in odos], [o.radius_left_m for o in odos],
                                      [o.radius_right_m for o in odos], [o.half_track_m for o in odos],
                                      [o._ticks[0] for o in odos], [o._ticks[1] for o in odos],
                                      [o.state.x for o in odos], [o.state.y for o in odos],
                                      [o.state.theta for o in odos])
        self._truth()

    def command(self, v_m_s: np.ndarray, omega_rad_s: np.ndarray) -> None:
        """A command to every running twin, held for the next period (Twin.command without the channel's work:
        the paper profile's channel passes it on at once)."""
        self.cmd_v = np.array(v_m_s, float)
        self.cmd_omega = np.array(omega_rad_s, float)
        alive = np.flatnonzero(self.alive)
        start, rows = self._buffers[0], alive
        start[rows, self._ctrl_cols[0][rows]] = self.cmd_v[rows]  # the saved state as Physics.save would take it now
        start[rows, self._ctrl_cols[1][rows]] = self.cmd_omega[rows]
        for i, v, w in zip(alive.tolist(), self.cmd_v[rows].tolist(), self.cmd_omega[rows].tolist(), strict=True):
            lane = self._lanes[i]
            ctrl = lane[5]
            ctrl[lane[6]] = v
            ctrl[lane[7]] = w
            self._drives[i]._cmd = (v, w)

    def fail(self, index: int, message: str) -> None:
        """Stop twin ``index`` with ``message`` (its row's error)."""
        if self.alive[index]:
            self.alive[index] = False
            self.errors[index] = message

    # ------------------------------------------------------------ stepping
    def _each(self, fn, indices: list[int]) -> list:
        """fn(i) for each index, on the thread pool when there is one; the results in index order."""
        if self._pool is None or len(indices) < 2 * self.threads:
            return [fn(i) for i in indices]
        parts = [indices[k::self.threads] for k in range(self.threads)]
        done = self._pool.map(lambda part: [fn(i) for i in part], parts)
        out = dict(zip((i for part in parts for i in part), (r for rows in done for r in rows), strict=False))
        return [out[i] for i in indices]

    def _demanded(self, qvel: np.ndarray, qacc: list[tuple], indices: np.ndarray) -> np.ndarray:
        """Whether each twin's demanded terminal voltage stays below the near-limit (PaperPD._demanded_voltage)."""
        ql, qr = qvel[indices, self._wheel_v[0][indices]], qvel[indices, self._wheel_v[1][indices]]
        al, ar = np.array(qacc, float).reshape(-1, 2).T
        avl, avr = self._av[:, indices]
        awl, awr = self._aw[:, indices]
        kPT, kDT, kPR, kDR = self._gains[:, indices]
        u_v = kPT * (self.cmd_v[indices] - (avl * ql + avr * qr)) - kDT * (avl * al + avr * ar)
        u_w = kPR * (self.cmd_omega[indices] - (awl * ql + awr * qr)) - kDR * (awl * al + awr * ar)
        return np.maximum(np.abs(u_v - u_w), np.abs(u_v + u_w)) < self._near[indices]

    def advance(self) -> None:
        """One control period for every running twin."""
        steps = self.period_steps
        lanes = self._lanes
        start_state, end_state = self._buffers
        sizes = self._sizes
        get, setter = mujoco.mj_getState, mujoco.mj_setState
        fwd, implicit, step = mujoco.mj_forward, mujoco.mj_implicit, mujoco.mj_step
        alive = np.flatnonzero(self.alive)
        native = np.array([i for i in alive.tolist() if not self._drives[i]._saturated], dtype=int)

        def start(i):  # the split first step of PaperPD.run (its save is the start buffer's row)
            m, d, qacc, dl, dr = lanes[i][:5]
            fwd(m, d)
            return qacc.item(dl), qacc.item(dr)

        def finish(i):
            m, d, qacc, dl, dr = lanes[i][:5]
            implicit(m, d)
            if steps > 1:
                step(m, d, steps - 1)
            get(m, d, end_state[i, :sizes[i]], STATE_SPEC)
            return qacc.item(dl), qacc.item(dr)

        exact = [i for i in alive.tolist() if self._drives[i]._saturated]
        if native.size:
            ok = self._demanded(start_state, self._each(start, native.tolist()), native)
            back = native[~ok].tolist()
            going = native[ok]
            if going.size:
                ok = self._demanded(end_state, self._each(finish, going.tolist()), going)
                back += going[~ok].tolist()
            for i in back:  # as PaperPD.run: back to the chunk's start (Physics.restore), then step by step
                setter(lanes[i][0], lanes[i][1], start_state[i, :sizes[i]], STATE_SPEC)
            exact += back
        for i in sorted(exact):
            self._run_exact(i, steps)
        self._save(end_state, sorted(exact))
        self.rolled_back += len(exact)
        self.step_count += steps
        self._buffers = (end_state, start_state)
        self._after_chunk()

    def _run_exact(self, i: int, steps: int) -> None:
        """PaperPD.run's rollback path, for a chunk that came near the battery (or follows a saturated one)."""
        drive = self._drives[i]
        try:
            drive.run_exact(steps)
        except PhysicsError as exc:
            self.fail(i, str(exc).splitlines()[0])

    def _save(self, into: np.ndarray, indices: list[int]) -> None:
        get, lanes = mujoco.mj_getState, self._lanes
        for i in indices:
            get(lanes[i][0], lanes[i][1], into[i, :self._sizes[i]], STATE_SPEC)

    def _after_chunk(self) -> None:
        """Physics.check and track_turns for every running twin, then the odometry packet and ground truth."""
        lanes, state = self._lanes, self._buffers[0]
        alive = np.flatnonzero(self.alive)
        q0, v1 = self._qpos_off, self._qvel_off + self.twins[0].mj.nv
        finite = np.isfinite(state[alive, q0:v1].sum(axis=1))
        for i, good in zip(alive.tolist(), finite.tolist(), strict=True):
            if not good or any(self.twins[i].physics._warnings.tolist()):
                try:
                    self.twins[i].physics.check()
                    raise PhysicsError(f"physics diverged at t = {lanes[i][1].time:.3f} s (non-finite state)")
                except PhysicsError as exc:
                    self.fail(i, str(exc).splitlines()[0])
        self._truth(track=True)
        wl, wr = self._wheel_q
        rows = self._rows
        self.odometry.update(state[rows, wl], state[rows, wr], self.step_count * self.dt)

    def _truth(self, track: bool = False) -> None:
        s, rows = self._buffers[0], self._rows
        a, b = self._qpos_adr, self._qvel_adr
        x, y = s[rows, a], s[rows, a + 1]
        qw, qx, qy, qz = s[rows, a + 3], s[rows, a + 4], s[rows, a + 5], s[rows, a + 6]
        yaw = yaw_of_quaternions(qw, qx, qy, qz)
        if track:
            self._turns = count_turns(yaw, self._last_yaw, self._turns)
        self._last_yaw = yaw
        v, omega = truth_velocities(yaw, qx, qy, qz, qw, s[rows, b], s[rows, b + 1], s[rows, b + 3], s[rows, b + 4],
                                    s[rows, b + 5])
        self.truth = (x, y, yaw + 2.0 * math.pi * self._turns, v, omega)
        """Ground truth of every twin now: x, y, theta (unwrapped from reset), v, omega (arrays)."""
