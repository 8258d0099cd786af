"""Twins stepped together: :class:`TwinBatch` runs N twins of the paper profile one control period at a time.

Each twin keeps its own compiled model and data (a variant's perturbation changes masses, inertias, friction and
the drive's gains). Per variant and period the batch runs the twin's own drive for the period (PaperPD.run: the
native chunk, checked for saturation at both ends, rolled back and run step by step near the battery) and its
physics checks, then reads its positions and velocities with one ``mj_getState``; the rest of what the twin's step
does around the drive (the yaw's turns, the odometry, ground truth) is numpy over all variants at once
(twin/batch/numerics.py). A variant whose physics or controller fails is masked: it steps no more, and its error is
kept as the unbatched path would record it.

The batch keeps its own turn counts and odometry and bypasses the twins' command channels: after a batch run, reset a
twin (Twin.reset) before stepping it alone.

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
from twin.robot.paper_drive import PaperPD
from twin.robot.sim import Twin

#: What the batch reads after each chunk: positions, then velocities.
READ_SPEC = mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL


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
        nq, nv = twins[0].mj.nq, twins[0].mj.nv
        if any((t.mj.nq, t.mj.nv) != (nq, nv) for t in twins):
            raise ValueError("TwinBatch: the twins' joints differ (their states do not line up)")
        self.twins = twins
        self.n = n = len(twins)
        self.period_steps = period_steps
        self.dt = twins[0].model.timestep_s
        self.alive = np.ones(n, dtype=bool)
        self.errors: list[str | None] = [None] * n
        self.step_count = 0
        phys = [t.physics for t in twins]
        self._state = np.empty((n, nq + nv))
        self._lanes = [(t.drive, t.mj, t.data, self._state[i]) for i, t in enumerate(twins)]
        self._qpos_adr = np.array([p.qpos_adr for p in phys])
        self._qvel_adr = nq + np.array([p.root_dof for p in phys])
        self._wheel_q = np.array([p.wheel_qpos for p in phys]).T
        self._rows = np.arange(n)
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
        for twin in self.twins:
            twin.reset(x, y, theta)
        self.step_count = 0
        get = mujoco.mj_getState
        for i in np.flatnonzero(self.alive).tolist():
            _, m, d, row = self._lanes[i]
            get(m, d, row, READ_SPEC)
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
        the paper profile's channel passes it on at once, as this Target)."""
        alive = self.alive
        for i, v, w in zip(np.flatnonzero(alive).tolist(), np.asarray(v_m_s, float)[alive].tolist(),
                           np.asarray(omega_rad_s, float)[alive].tolist(), strict=True):
            self._lanes[i][0].act_on(Target(v, w))

    def fail(self, index: int, message: str) -> None:
        """Stop twin ``index`` with ``message`` (its row's error)."""
        if self.alive[index]:
            self.alive[index] = False
            self.errors[index] = message

    # ------------------------------------------------------------ stepping
    def advance(self) -> None:
        """One control period for every running twin."""
        steps, lanes, get = self.period_steps, self._lanes, mujoco.mj_getState

        def chunk(i: int) -> str | None:  # Twin.step's chunk: the drive, then the physics' checks
            drive, m, d, row = lanes[i]
            try:
                drive.run(steps)
                drive.physics.check()
            except Exception as exc:  # this variant's failure (or crash), masked as run_variant records it
                return one_line(exc)
            get(m, d, row, READ_SPEC)
            return None

        alive = np.flatnonzero(self.alive).tolist()
        if self._pool is None or len(alive) < 2 * self.threads:
            errors = [chunk(i) for i in alive]
        else:
            errors = list(self._pool.map(chunk, alive, chunksize=-(-len(alive) // self.threads)))
        for i, error in zip(alive, errors, strict=True):
            if error is not None:
                self.fail(i, error)
        self.step_count += steps
        self._after_chunk()

    def _after_chunk(self) -> None:
        """Physics.track_turns for every twin, then the odometry packet and ground truth."""
        state = self._state
        self._truth(track=True)
        wl, wr = self._wheel_q
        rows = self._rows
        self.odometry.update(state[rows, wl], state[rows, wr], self.step_count * self.dt)

    def _truth(self, track: bool = False) -> None:
        s, rows = self._state, self._rows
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
