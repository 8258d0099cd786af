"""A robot's log replayed on the twin: its commands at their own instants, the twin's odometry at the log's.

The commands go in on the 2 ms physics grid, shifted by a dead time; the firmware's timeout acts as on the
robot, and a log whose robot holds commands for ever gets them repeated. The twin's side is the odometry
without the encoder's quantisation: the mean wheel speed over each 20 ms period, the expectation of what the
robot's encoders measure. Used by `twin calibrate` (twin/studies/calibration.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from twin.reduced.events import RobotLog
from twin.robot.sim import Twin

BURN_IN_S = 1.0
"""The twin starts at rest at the log's first measurement; this much of the start is left out of the cost."""


@dataclass
class LogDrive:
    """A log prepared for rollouts: command steps on the physics grid, measurements, windows."""

    t0_s: float
    cmd_steps: np.ndarray
    cmd_v: np.ndarray
    cmd_w: np.ndarray
    meas_t: np.ndarray
    meas_v: np.ndarray
    meas_w: np.ndarray
    fit_end_s: float
    end_s: float
    physics_step_s: float
    dead_time_s: float
    hold_commands: bool = False
    """The log's robot holds a command for ever (RobotLog.timeout_s None): the twin's own 0.6 s timeout must not
    stop it between two of them, so the rollout repeats the command in force."""

    @classmethod
    def from_log(cls, log: RobotLog, dead_time_s: float, physics_step_s: float, fit_end_s: float) -> LogDrive:
        m, c = log.measurements, log.commands
        t0 = float(m.t_s[0])
        steps = np.round((c.t_s + dead_time_s - t0) / physics_step_s).astype(np.int64)
        return cls(t0, np.maximum(steps, 0), c.v.copy(), c.omega.copy(), m.t_s - t0, m.v.copy(), m.omega.copy(),
                   fit_end_s - t0, float(m.t_s[-1]) - t0, physics_step_s, dead_time_s,
                   log.timeout_s is None)

    def window(self, part: Literal["fit", "holdout"]) -> np.ndarray:
        if part == "fit":
            return (self.meas_t >= BURN_IN_S) & (self.meas_t <= self.fit_end_s)
        return self.meas_t > self.fit_end_s

    @property
    def scales(self) -> tuple[float, float]:
        fit = self.window("fit")
        return (max(float(np.std(self.meas_v[fit])), 1e-6), max(float(np.std(self.meas_w[fit])), 1e-6))


def rollout(twin: Twin, drive: LogDrive, until_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tick times [s], v [m/s], omega [rad/s]) of the twin's unquantised odometry over the log to until_s."""
    twin.reset()
    per = twin.steps_per_odometry
    n_ticks = int(math.ceil(until_s / (per * drive.physics_step_s))) + 1
    angles = np.empty((n_ticks + 1, 2))
    angles[0] = twin.wheel_angles()
    cmd = 0
    steps = drive.cmd_steps
    # commands already in force at the start
    while cmd < steps.size and steps[cmd] <= 0:
        cmd += 1
    held = (0.0, 0.0)
    if cmd:
        held = (float(drive.cmd_v[cmd - 1]), float(drive.cmd_w[cmd - 1]))
        twin.command(*held)
    now = last_sent = 0
    # repeat a held command well inside the twin's timeout
    refresh = int(0.5 * twin.model.drive.cmd_vel_timeout_s / drive.physics_step_s)
    for k in range(1, n_ticks + 1):
        tick = k * per
        while cmd < steps.size and steps[cmd] < tick:
            at = int(steps[cmd])
            if at > now:
                twin.step(at - now)
                now = at
            # the last of several commands in one step wins
            while cmd + 1 < steps.size and steps[cmd + 1] == at:
                cmd += 1
            held = (float(drive.cmd_v[cmd]), float(drive.cmd_w[cmd]))
            twin.command(*held)
            last_sent = at
            cmd += 1
        twin.step(tick - now)
        now = tick
        if drive.hold_commands and now - last_sent >= refresh:
            twin.command(*held)
            last_sent = now
        angles[k] = twin.wheel_angles()
    r = twin.model.firmware_radius_m
    d = twin.model.plant.half_track_m
    period = per * drive.physics_step_s
    dq = np.diff(angles, axis=0)
    v = r * (dq[:, 0] + dq[:, 1]) / (2.0 * period)
    w = r * (dq[:, 1] - dq[:, 0]) / (2.0 * d * period)
    t = np.arange(1, n_ticks + 1) * period
    return t, v, w


def predict(twin: Twin, drive: LogDrive, until_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The twin's v and omega at every measurement instant up to until_s (NaN after)."""
    t, v, w = rollout(twin, drive, until_s)
    keep = drive.meas_t <= t[-1]
    v_at = np.full(drive.meas_t.size, np.nan)
    w_at = np.full(drive.meas_t.size, np.nan)
    v_at[keep] = np.interp(drive.meas_t[keep], t, v)
    w_at[keep] = np.interp(drive.meas_t[keep], t, w)
    return v_at, w_at
