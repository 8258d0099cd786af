"""Twins stepped together: :class:`TwinBatch` runs N twins of the paper profile one control period at a time.

Each twin keeps its own compiled model and data (a variant's perturbation changes masses, inertias, friction and
the drive's gains). A period of a variant is, in Python, a handful of calls: its loop ctrl written, ``mj_step`` for
the first step, a ``tolist()`` of that step's acceleration, ``mj_step`` for the rest; its state is then read with
the others' in one ``np.concatenate`` per buffer. What the paper profile's drive (PaperPD.run)
does around its native chunk is done on arrays over all variants afterwards: the saturation screen on the demanded
voltage at the chunk's start and end (the same formula, in the same order of operations, against the same margin:
the same decision bit for bit; ``qacc_warmstart`` after a step is that step's ``qacc``), the physics checks (MuJoCo's
warnings, a finite state). A variant that fails either is put back where its period began and runs the period
through the drive's own code (PaperPD.run: the native chunk, rolled back and run step by step near the battery, and
Physics.check), as do the variants whose last period ended saturated: the row is then the unbatched path's in every
case. The rest of what the twin's step does around the drive (the yaw's turns, the odometry, ground truth) is numpy
over all variants (twin/batch/numerics.py). A variant whose physics or controller fails is masked: it steps no more,
and its error is kept as the unbatched path would record it.

The batch keeps its own turn counts, odometry and commands and bypasses the twins' command channels and the drives'
readouts (PaperPD.state, commanded): after a batch run, reset a twin (Twin.reset) before stepping it alone.

The physics calls release Python's GIL, so ``threads`` > 1 runs the variants' chunks on a small pool of threads.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np

from twin.batch.numerics import BatchOdometry, count_turns, truth_velocities, yaw_of_quaternions
from twin.errors import one_line
from twin.robot.channel import Target
from twin.robot.odometry import WheelOdometry
from twin.robot.paper_drive import NEAR_LIMIT, PaperPD
from twin.robot.physics import STATE_SPEC
from twin.robot.sim import Twin

#: The state layout of the reset's snapshot, from which a period put back is rebuilt (Physics.save's).
READ_SPEC = STATE_SPEC
_PARTS = {"qpos": mujoco.mjtState.mjSTATE_QPOS, "qvel": mujoco.mjtState.mjSTATE_QVEL,
          "warmstart": mujoco.mjtState.mjSTATE_WARMSTART, "ctrl": mujoco.mjtState.mjSTATE_CTRL}


#: The state a period put back does not carry over from the period's start (TwinBatch._run_alone restores the
#: rest from the reset's snapshot): the batch takes only twins that have none of it.
_UNRESTORED = (mujoco.mjtState.mjSTATE_ACT | mujoco.mjtState.mjSTATE_HISTORY | mujoco.mjtState.mjSTATE_PLUGIN
               | mujoco.mjtState.mjSTATE_PLASTIC)


def _offsets(m: mujoco.MjModel) -> dict[str, int]:
    """Where each part the batch reads starts in READ_SPEC's layout (mj_getState orders the parts by their bits)."""
    return {name: mujoco.mj_stateSize(m, int(READ_SPEC) & (int(bit) - 1)) for name, bit in _PARTS.items()}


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
    if twin.mj.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
        return "the integrator is not implicitfast (the drive's split first step and the batch's screen assume it)"
    if twin.drive.max_chunk < period_steps:
        return "the drive cannot run a control period natively"
    if mujoco.mj_stateSize(twin.mj, _UNRESTORED):
        return "the model has activations, actuator history, plugin or plasticity state (a period put back keeps none)"
    return None


class TwinBatch:
    """N twins of the paper profile in lock-step, one control period per :meth:`advance`.

    Commands, ground truth and odometry are arrays with one element per twin. :attr:`alive` masks the twins that
    still run; :attr:`errors` holds the one-line error of each that stopped (None while it runs). :meth:`reset`
    starts a run (the batch's snapshot of each twin is taken there)."""

    def __init__(self, twins: list[Twin], period_steps: int, threads: int = 1):
        for twin in twins:
            reason = unbatchable(twin, period_steps)
            if reason is not None:
                raise ValueError(f"TwinBatch: {reason}")
        m = twins[0].mj
        at = _offsets(m)
        phys = [t.physics for t in twins]
        if any((t.mj.nq, t.mj.nv, t.mj.opt.timestep) != (m.nq, m.nv, m.opt.timestep) or _offsets(t.mj) != at
               or t.physics.wheel_dofs != phys[0].wheel_dofs
               or tuple(t.model.loop_actuators) != tuple(twins[0].model.loop_actuators) for t in twins):
            raise ValueError("TwinBatch: the twins' joints, time steps, wheels or loop actuators do not line up")
        self.twins = twins
        self.n = n = len(twins)
        self.period_steps = period_steps
        self.dt = twins[0].model.timestep_s
        self.alive = np.ones(n, dtype=bool)
        self.errors: list[str | None] = [None] * n
        self.step_count = 0
        self._lanes = [(t.mj, t.data) for t in twins]
        self._drives = [t.drive for t in twins]
        # Views of every twin's buffers (valid for the data's lifetime, as Physics' own): np.concatenate reads them
        # all in one call, where a read per twin would cost a Python call per twin and period.
        self._views = {name: [getattr(t.data, name) for t in twins] for name in ("qpos", "qvel", "qacc_warmstart")}
        self._ctrl = [t.data.ctrl for t in twins]
        self._warnings = [t.data.warning.number for t in twins]
        self._loop = tuple(int(a) for a in twins[0].model.loop_actuators)
        self._at = at
        self._cmd = np.zeros((n, 2))
        # A command path with a timeout (the paper profile's cmd_vel timeout) zeroes a command left standing that
        # long; the batch does not model it, so it refuses a period that would reach it (unbatchable: the timeout
        # is longer than one period, so a command each period never times out).
        timeouts = [t.channel.timeout for t in twins if t.channel.timeout is not None]
        self._timeout_steps = min(timeouts) if timeouts else None
        self._since_command = 0
        self._started = False
        self._slow = np.zeros(n, dtype=bool)
        self.periods_put_back = 0
        """Periods, over every twin since reset, whose native attempt the screen or the checks rejected and that
        were rerun from their start through the drive (a period run alone after a saturated one is not counted)."""
        if len({(p.qpos_adr, p.root_dof, p.wheel_qpos) for p in phys}) > 1:
            raise ValueError("TwinBatch: the twins' free joints or wheels sit at different addresses")
        self._qpos_adr, self._root_dof, self._wheel_q = phys[0].qpos_adr, phys[0].root_dof, phys[0].wheel_qpos
        self._wheel_dofs = np.array(phys[0].wheel_dofs)
        # A payload's body adds its applied force to the state's tail, so the saved states differ in width.
        self._base = [np.empty(mujoco.mj_stateSize(t.mj, READ_SPEC)) for t in twins]
        self._start_qacc = [[0.0] * m.nv for _ in range(n)]
        # The drives' screen constants as arrays: PaperPD._demanded_voltage's, variant by variant.
        drives = self._drives
        self._gains = np.array([d._gains for d in drives]).T
        self._a_v = np.array([d._a_v_scalars for d in drives]).T
        self._a_w = np.array([d._a_w_scalars for d in drives]).T
        self._near = np.array([NEAR_LIMIT * d._battery_V for d in drives])
        self.threads = threads
        self._pool = ThreadPoolExecutor(threads) if threads > 1 else None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    @property
    def saturated_steps(self) -> int:
        """Physics steps run with a wheel saturated, over every twin since reset (the drives' own count)."""
        return sum(t.drive.saturated_steps for t in self.twins)

    # ------------------------------------------------------------ state
    def reset(self, x: float, y: float, theta: float) -> None:
        """Every twin at (x, y, theta) at rest, at time zero (Twin.reset), and the batch's own records of them."""
        for i in np.flatnonzero(self.alive).tolist():
            try:
                self.twins[i].reset(x, y, theta)
            except Exception as exc:  # one twin's (a start pose its world refuses): its row's error, as unbatched
                self.fail(i, one_line(exc))
        self.step_count = 0
        self._since_command = 0
        self._started = True
        self._cmd[:] = 0.0
        self._slow[:] = [d._saturated for d in self._drives]
        self.periods_put_back = 0
        # What a period is put back to when it must be rerun, but for what stepping changes (time, positions,
        # velocities, warm start: the period's own) and the loop's ctrl (its command): the rest of the state
        # (applied forces, the voltage actuators' ctrl, ...) does not change in a batch.
        for i in np.flatnonzero(self.alive).tolist():
            m, d = self._lanes[i]
            mujoco.mj_getState(m, d, self._base[i], READ_SPEC)
        if len({self._lanes[i][1].time for i in np.flatnonzero(self.alive).tolist()}) > 1:
            raise ValueError("TwinBatch: the twins' clocks differ after reset (the batch keeps one time for all)")
        self._read()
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
        the paper profile's channel passes it on at once, and the period puts it in the loop's ctrl as
        PaperPD.act_on does)."""
        alive = self.alive
        self._cmd[alive, 0] = np.asarray(v_m_s, float)[alive]
        self._cmd[alive, 1] = np.asarray(omega_rad_s, float)[alive]
        self._since_command = 0

    def fail(self, index: int, message: str) -> None:
        """Stop twin ``index`` with ``message`` (its row's error)."""
        if self.alive[index]:
            self.alive[index] = False
            self.errors[index] = message

    # ------------------------------------------------------------ stepping
    def advance(self) -> None:
        """One control period for every running twin."""
        if not self._started:
            raise RuntimeError("TwinBatch.advance: reset the batch first (TwinBatch.reset)")
        steps, lanes, step = self.period_steps, self._lanes, mujoco.mj_step
        if self._timeout_steps is not None and self._since_command + steps > self._timeout_steps:
            raise ValueError(f"TwinBatch.advance: the command would stand longer than the command path's timeout "
                             f"({self._timeout_steps} steps), which the batch does not model: command more often")
        self._since_command += steps
        start_v = self._v
        start = (self._time, self._q, start_v, self._w)  # where each twin's period begins
        fast = np.flatnonzero(self.alive & ~self._slow)

        # The drive's native chunk, its first step alone: that step's qacc (its qacc_warmstart after it) is the one
        # PaperPD.run screens after mj_forward. Read by tolist(): after a step has evicted the caches, one
        # mj_getState costs a variant 6 % of its period, tolist() 2 % (measured).
        warm, starts = self._views["qacc_warmstart"], self._start_qacc
        ctrl, (lv, lw), cv, cw = self._ctrl, self._loop, self._cmd[:, 0].tolist(), self._cmd[:, 1].tolist()

        def native(i: int) -> None:
            m, d = lanes[i]
            c = ctrl[i]  # PaperPD.act_on's ctrl, written here while the twin's data is in cache
            c[lv] = cv[i]
            c[lw] = cw[i]
            step(m, d)
            starts[i] = warm[i].tolist()
            if steps > 1:
                step(m, d, nstep=steps - 1)

        failed = self._each(native, fast)
        self._read()
        ok = self._passed(fast, start_v, np.array(starts))
        if failed:
            ok &= ~np.isin(fast, list(failed))
        tried = set(fast[~ok].tolist())
        again = sorted(tried | set(np.flatnonzero(self.alive & self._slow).tolist()))
        for i in again:
            self._run_alone(i, start, i in tried)
        if again:
            self._read()
        self.step_count += steps
        self._after_chunk()

    def _each(self, fn, rows: np.ndarray) -> set[int]:
        """``fn(i)`` for each twin of ``rows`` (on the pool when there is one); the twins whose call raised (a MuJoCo
        error: the drive's own run says it as the unbatched path does)."""
        order = rows.tolist()
        failed: set[int] = set()

        def part(chunk: list[int]) -> None:
            for i in chunk:
                try:
                    fn(i)
                except Exception:
                    failed.add(i)

        if self._pool is None or len(order) < 2 * self.threads:
            part(order)
        else:
            size = -(-len(order) // self.threads)
            list(self._pool.map(part, [order[k:k + size] for k in range(0, len(order), size)]))
        return failed

    def sync(self) -> None:
        """Read every twin's state again: after a twin's data was changed between periods (a period put back
        returns to the state read after the last one)."""
        self._read()

    def _read(self) -> None:
        """Every twin's time, positions, velocities and last accelerations (their warm start), in one call each."""
        first = int(np.flatnonzero(self.alive)[0]) if self.alive.any() else 0
        # One time for all: every twin steps the same steps of the same time step from time zero (checked).
        self._time = self._lanes[first][1].time
        n, views = self.n, self._views
        self._q = np.concatenate(views["qpos"]).reshape(n, -1)  # np.stack's Python loop costs four times more
        self._v = np.concatenate(views["qvel"]).reshape(n, -1)
        self._w = np.concatenate(views["qacc_warmstart"]).reshape(n, -1)

    def _passed(self, fast: np.ndarray, start_qvel: np.ndarray, start_qacc: np.ndarray) -> np.ndarray:
        """Which of ``fast`` ran their chunk as PaperPD.run would have kept it: the demanded voltage below the
        margin at the chunk's start and end (PaperPD._demanded_voltage on arrays, a NaN fails), no MuJoCo warning
        and a finite state (Physics.check). Computed over every twin and then taken at ``fast``: numpy's
        indexing per array would cost more than the arithmetic (a stopped twin's NaN only fails itself)."""
        q, v, w = self._q, self._v, self._w
        dl, dr = self._wheel_dofs.tolist()
        kPT, kDT, kPR, kDR = self._gains
        avl, avr = self._a_v
        awl, awr = self._a_w
        cv, cw = self._cmd[:, 0], self._cmd[:, 1]
        with np.errstate(all="ignore"):
            ok = np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1) & np.isfinite(w).all(axis=1)
            ok &= ~np.concatenate(self._warnings).reshape(self.n, -1).any(axis=1)
            for qvel, qacc in ((start_qvel, start_qacc), (v, w)):
                ql, qr, al, ar = qvel[:, dl], qvel[:, dr], qacc[:, dl], qacc[:, dr]
                u_v = kPT * (cv - (avl * ql + avr * qr)) - kDT * (avl * al + avr * ar)
                u_w = kPR * (cw - (awl * ql + awr * qr)) - kDR * (awl * al + awr * ar)
                ok &= np.maximum(np.abs(u_v - u_w), np.abs(u_v + u_w)) < self._near
        return ok[fast]

    def _run_alone(self, i: int, start: tuple, put_back: bool) -> None:
        """Twin ``i``'s period through its own drive and checks (Twin.step's chunk), from the period's start."""
        m, d = self._lanes[i]
        drive = self._drives[i]
        if put_back:  # undo the native attempt: the state, and the warnings it raised (none before it, or it stopped)
            state, at = self._base[i].copy(), self._at
            time_s, q, v, w = start
            state[0] = time_s
            state[at["qpos"]:at["qpos"] + m.nq] = q[i]
            state[at["qvel"]:at["qvel"] + m.nv] = v[i]
            state[at["warmstart"]:at["warmstart"] + m.nv] = w[i]
            state[at["ctrl"] + np.array(self._loop)] = self._cmd[i]
            mujoco.mj_setState(m, d, state, READ_SPEC)
            self._warnings[i][:] = 0
            self.periods_put_back += 1
        drive.act_on(Target(float(self._cmd[i, 0]), float(self._cmd[i, 1])))
        try:
            drive.run(self.period_steps)
            drive.physics.check()
        except Exception as exc:  # this variant's failure (or crash), masked as run_variant records it
            self.fail(i, one_line(exc))
            return
        self._slow[i] = drive._saturated

    def _after_chunk(self) -> None:
        """Physics.track_turns for every twin, then the odometry packet and ground truth."""
        self._truth(track=True)
        wl, wr = self._wheel_q
        self.odometry.update(self._q[:, wl], self._q[:, wr], self.step_count * self.dt)

    def _truth(self, track: bool = False) -> None:
        q, v = self._q, self._v
        a, b = self._qpos_adr, self._root_dof
        x, y = q[:, a], q[:, a + 1]
        qw, qx, qy, qz = q[:, a + 3], q[:, a + 4], q[:, a + 5], q[:, a + 6]
        yaw = yaw_of_quaternions(qw, qx, qy, qz)
        if track:
            self._turns = count_turns(yaw, self._last_yaw, self._turns)
        self._last_yaw = yaw
        vel = truth_velocities(yaw, qx, qy, qz, qw, v[:, b], v[:, b + 1], v[:, b + 3], v[:, b + 4], v[:, b + 5])
        self.truth = (x, y, yaw + 2.0 * math.pi * self._turns, *vel)
        """Ground truth of every twin now: x, y, theta (unwrapped from reset), v, omega (arrays)."""
