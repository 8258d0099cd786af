"""A robot's log on its own clocks, and the reduced model simulated exactly against it. Pure numerics.

A real log is two streams: commands, events at whatever instants the controller
sent them, and measurements, at the sensor's own instants. Nothing here puts
them on one grid. A command is held from its arrival until the next one, or
until the robot's command timeout (0.6 s on the Kobuki) sets it to zero; with a
dead time T the robot acts on it T later. The first-order channel

    tau dy/dt = -y + gain u(t - T)

is solved exactly between consecutive breakpoints (the instants where the held,
delayed input changes, and the measurement instants), so a fractional delay is
as exact as a whole-sample one. A measurement is either the state at its
instant ("instant") or, as odometry reports it, the mean of y since the
previous measurement ("mean"). The sensitivities to tau and gain follow the
same recursions, so the fit has an analytic Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from twin.errors import ConfigError
from twin.limits import KOBUKI_COMMAND_TIMEOUT_S
from twin.reduced.firstorder import MEASUREMENTS, Measurement, ltv_first_order


@dataclass(frozen=True)
class Stream:
    """Samples of (v [m/s], omega [rad/s]) at instants t_s [s], increasing."""

    t_s: np.ndarray
    v: np.ndarray
    omega: np.ndarray

    def __post_init__(self):
        for name in ("t_s", "v", "omega"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))

    @property
    def n(self) -> int:
        return int(self.t_s.size)

    def window(self, start_s: float, end_s: float) -> Stream:
        keep = (self.t_s >= start_s) & (self.t_s <= end_s)
        return Stream(self.t_s[keep], self.v[keep], self.omega[keep])

    def channel(self, name: str) -> np.ndarray:
        return {"v": self.v, "omega": self.omega}[name]


@dataclass(frozen=True)
class RobotLog:
    """Commands and measured velocities of one robot, each on its own clock (seconds from the log's start)."""

    commands: Stream
    measurements: Stream
    source: str = "log"
    timeout_s: float | None = KOBUKI_COMMAND_TIMEOUT_S
    """A command older than this is replaced by zero, as on the robot; None: held for ever."""
    meta: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return float(self.measurements.t_s[-1] - self.measurements.t_s[0]) if self.measurements.n else 0.0

    def window(self, start_s: float, end_s: float) -> RobotLog:
        """The measurements in [start, end]; the commands from the last one before start (still in force)."""
        c = self.commands
        first = max(int(np.searchsorted(c.t_s, start_s, side="right")) - 1, 0)
        keep = np.arange(c.n) >= first
        keep &= c.t_s <= end_s
        return RobotLog(Stream(c.t_s[keep], c.v[keep], c.omega[keep]), self.measurements.window(start_s, end_s),
                        self.source, self.timeout_s, dict(self.meta))


def held_input(t_cmd: np.ndarray, u_cmd: np.ndarray, timeout_s: float | None, delay_s: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """The input the robot acts on, as breakpoints b[0..m-1] and values: u = values[j] on [b[j], b[j+1]).

    Before the first command (plus delay) the input is zero; a command lasts until the next one or its
    timeout, shifted by the dead time."""
    t_cmd = np.asarray(t_cmd, dtype=float)
    u_cmd = np.asarray(u_cmd, dtype=float)
    starts = t_cmd + delay_s
    if timeout_s is None:
        return starts, u_cmd
    ends = t_cmd + timeout_s + delay_s
    expired = np.r_[ends[:-1] < starts[1:], True]  # the command times out before the next arrives
    breaks = np.concatenate([starts, ends[expired]])
    values = np.concatenate([u_cmd, np.zeros(int(expired.sum()))])
    order = np.argsort(breaks, kind="stable")
    return breaks[order], values[order]


@dataclass(frozen=True)
class EventGrid:
    """The breakpoints between consecutive measurements of one channel, fixed for one dead time."""

    h: np.ndarray
    """Sub-interval lengths [s]."""
    u: np.ndarray
    """The held input on each sub-interval."""
    at_measurement: np.ndarray
    """Grid index of each measurement instant."""
    t_meas: np.ndarray


def event_grid(t_meas: np.ndarray, breaks: np.ndarray, values: np.ndarray) -> EventGrid:
    """Merge the measurement instants with the input's breakpoints inside [t_meas[0], t_meas[-1]]."""
    t_meas = np.asarray(t_meas, dtype=float)
    inside = breaks[(breaks > t_meas[0]) & (breaks < t_meas[-1])]
    grid = np.union1d(t_meas, inside)
    # input on [grid[j], grid[j+1]): the last break at or before grid[j]
    which = np.searchsorted(breaks, grid[:-1], side="right") - 1
    u = np.where(which >= 0, values[np.clip(which, 0, None)], 0.0)
    return EventGrid(np.diff(grid), u, np.searchsorted(grid, t_meas), t_meas)


def simulate_events(grid: EventGrid, tau: float, gain: float, y0: float, measurement: Measurement = "mean",
                    sensitivities: bool = False):
    """The channel's output at t_meas[1:] (the first measurement sets the state), and optionally dy/dtau
    and dy/dgain. ``y0`` is the instantaneous value at t_meas[0]."""
    if measurement not in MEASUREMENTS:
        raise ConfigError(f"measurement: must be one of {', '.join(MEASUREMENTS)}, got {measurement!r}")
    h, u = grid.h, grid.u
    a = np.exp(-h / tau)
    ss = gain * u
    x = ltv_first_order(a, (1.0 - a) * ss, y0)          # state at every grid point
    xk = x[:-1]
    idx = grid.at_measurement
    if measurement == "instant":
        y = x[idx[1:]]
        if not sensitivities:
            return y
        da = a * h / tau**2
        s_tau = ltv_first_order(a, da * (xk - ss), 0.0)
        s_gain = ltv_first_order(a, (1.0 - a) * u, 0.0)
        return y, s_tau[idx[1:]], s_gain[idx[1:]]
    # exact integral of y over each sub-interval, accumulated; means between measurements
    one_minus_a = 1.0 - a
    integral = ss * h + (xk - ss) * tau * one_minus_a
    cum = np.concatenate([[0.0], np.cumsum(integral)])
    span = np.diff(grid.t_meas)
    y = np.diff(cum[idx]) / span
    if not sensitivities:
        return y
    da = a * h / tau**2
    s_tau = ltv_first_order(a, da * (xk - ss), 0.0)[:-1]
    s_gain = ltv_first_order(a, one_minus_a * u, 0.0)[:-1]
    d_tau = s_tau * tau * one_minus_a + (xk - ss) * (one_minus_a - tau * da)
    d_gain = u * h + (s_gain - u) * tau * one_minus_a
    cum_tau = np.concatenate([[0.0], np.cumsum(d_tau)])
    cum_gain = np.concatenate([[0.0], np.cumsum(d_gain)])
    return y, np.diff(cum_tau[idx]) / span, np.diff(cum_gain[idx]) / span
