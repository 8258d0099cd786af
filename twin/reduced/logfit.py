"""Identify delta, and the dead time, from a robot's log on its own clocks. Pure numerics.

The log (twin/reduced/events.py) is split into segments wherever either stream
has a gap longer than ``gap_limit_s``; each segment is simulated from its own
first measurement, so no fit spans a gap. The first 70 % of the measured time
is fitted, the rest held out.

Dead time. The channel's cost is not differentiable in the delay on a sample
grid, but with the exact fractional-delay solution it is a smooth-enough
function of T between breakpoints, so T is searched rather than put into LM:
a grid from 0 to ``MAX_DEAD_TIME_S`` in 50 ms steps (widened while its best
point sits on its end, up to ``DEAD_TIME_CAP_S``, past which the log is refused
as a clock offset), each point an LM fit of delta warm-started from its
neighbour, then a golden-section search on the
best bracket down to 1 ms. At the best T the paper's protocol runs from its
random starts (statuses, consensus). The interval of T comes from the same
sandwich covariance as delta's, with the residuals' derivative in T taken by
central differences (±1 ms), so the intervals of delta account for T's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from twin.errors import ConfigError
from twin.reduced.covariance import sandwich_covariance
from twin.reduced.events import MEASUREMENTS, EventGrid, Measurement, RobotLog, event_grid, held_input, simulate_events
from twin.reduced.identify import (
    CHANNELS,
    ChannelFit,
    IdentificationResult,
    fit_percent,
    fit_problem,
    paper_starts,
    run_protocol,
)
from twin.reduced.model import Channel, Delta

MAX_DEAD_TIME_S = 0.5
"""The dead-time grid's first span [s]: above the 50-250 ms that users report for real drive chains. It widens
by as much again while its best point sits on its upper end."""
DEAD_TIME_CAP_S = 2.0
"""Past this no search goes: a longer "dead time" is a clock offset, refused with that reason."""
SIGN_SCAN_S = 5.0
"""How far a log refused for its sign is searched for a delay that would explain it instead (an offset)."""
DEAD_TIME_GRID_S = 0.05
DEAD_TIME_TOLERANCE_S = 0.001
GAP_LIMIT_S = 1.0
"""A pause longer than this in either stream [s] splits the log into segments. Above the Kobuki's 0.6 s
command timeout, which the model reproduces: a controller that pauses less than this is data."""
HOLDOUT_FRACTION = 0.3
MIN_TIME_CONSTANTS = 10.0
"""A fit needs at least this many of the channel's time constants of data."""
MIN_SEGMENT_SAMPLES = 10
#: LM's tolerances while searching the dead time (the final fit at the best one uses the protocol's 1e-12):
#: the cost at 1e-8 relative is settled to far below its change over a millisecond of delay.
SEARCH_TOLERANCE = 1e-8
SEARCH_SPAN_S = 180.0
"""How much of the fitted log the dead-time search uses [s]."""
_WARM_START = (0.5, 0.5)

DeadTime = Literal["auto"] | float
"""A channel's dead time: "auto" searches it, a number [s] fixes it."""


@dataclass(frozen=True)
class Segment:
    start_s: float
    end_s: float
    n: int


@dataclass
class LogIdentification:
    """What ``twin identify --data`` found in a log."""

    result: IdentificationResult
    dead_time_s: dict[str, float]
    dead_time_ci95: dict[str, tuple[float, float] | None]
    validation: dict[str, float]
    """Held-out fit [%] of v and omega (NRMSE, as MATLAB's compare) with the identified delta and dead time."""
    validation_without_dead_time: dict[str, float] | None
    """The same for the delay-free model fitted to the same data (None when the dead time was fixed)."""
    segments: list[Segment]
    gaps: list[tuple[str, float, float]]
    """(stream, start [s], length [s]) of each gap that split the log."""
    measurement: Measurement
    measurement_evidence: dict[str, float] = field(default_factory=dict)
    """Residual sum of squares of both channels under each measurement model, at the fitted dead time."""
    cost_profile: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    """Per channel, (dead time [s], cost) along the search."""
    fit_end_s: float = 0.0


def find_gaps(log: RobotLog, limit_s: float) -> list[tuple[str, float, float]]:
    gaps = []
    for name, stream in (("commands", log.commands), ("measurements", log.measurements)):
        dt = np.diff(stream.t_s)
        for k in np.flatnonzero(dt > limit_s):
            gaps.append((name, float(stream.t_s[k]), float(dt[k])))
    return sorted(gaps, key=lambda g: g[1])


def segments_of(log: RobotLog, start_s: float, end_s: float, gaps) -> list[Segment]:
    """Spans of [start, end] between gaps, each with enough measurements to fit."""
    cuts = [start_s]
    for _, at, length in gaps:
        if start_s < at < end_s:
            cuts += [at, at + length]
    cuts.append(end_s)
    out = []
    t = log.measurements.t_s
    for lo, hi in zip(cuts[::2], cuts[1::2], strict=True):
        n = int(np.count_nonzero((t >= lo) & (t <= hi)))
        if n >= MIN_SEGMENT_SAMPLES:
            out.append(Segment(lo, hi, n))
    return out


class ChannelData:
    """One channel of a log over some segments: the event grids for a dead time, and the simulation."""

    def __init__(self, log: RobotLog, channel: Channel, segments: list[Segment], measurement: Measurement):
        self.log, self.channel, self.segments, self.measurement = log, channel, segments, measurement
        m = log.measurements
        self.parts = []
        for seg in segments:
            keep = (m.t_s >= seg.start_s) & (m.t_s <= seg.end_s)
            self.parts.append((m.t_s[keep], m.channel(channel)[keep]))
        self.target = np.concatenate([y[1:] for _, y in self.parts])
        self._grids: dict[float, list[EventGrid]] = {}

    def grids(self, delay_s: float) -> list[EventGrid]:
        key = round(delay_s, 9)
        if key not in self._grids:
            c = self.log.commands
            breaks, values = held_input(c.t_s, c.channel(self.channel), self.log.timeout_s, delay_s)
            self._grids = {key: [event_grid(t, breaks, values) for t, _ in self.parts]}
        return self._grids[key]

    def simulator(self, delay_s: float, measurement: Measurement | None = None):
        grids = self.grids(delay_s)
        measurement = measurement or self.measurement
        y0s = [float(y[0]) for _, y in self.parts]

        def sim(tau, gain):
            outs = [simulate_events(g, tau, gain, y0, measurement, sensitivities=True) for g, y0 in zip(
                grids, y0s, strict=True)]
            return tuple(np.concatenate([o[i] for o in outs]) for i in range(3))

        return sim

    def fit(self, delay_s: float, start=_WARM_START, measurement: Measurement | None = None,
            tolerance: float = 1e-12) -> ChannelFit:
        return fit_problem(self.simulator(delay_s, measurement), self.target, start, tolerance)

    def residuals(self, delay_s: float, delta_inertia: float, delta_gain: float) -> np.ndarray:
        tau, gain = delta_inertia / delta_gain, 1.0 / delta_gain
        return self.simulator(delay_s)(tau, gain)[0] - self.target


def _first_span(segments: list[Segment], span_s: float) -> list[Segment]:
    out, used = [], 0.0
    for seg in segments:
        length = seg.end_s - seg.start_s
        if used + length <= span_s:
            out.append(seg)
            used += length
        else:
            out.append(Segment(seg.start_s, seg.start_s + (span_s - used), seg.n))
            break
    return out


def search_dead_time(data: ChannelData) -> tuple[float, list[tuple[float, float]]]:
    """The dead time that minimises the channel's cost: a 50 ms grid, then golden section to 1 ms."""
    profile = []
    start = _WARM_START
    best = (math.inf, 0.0)
    fits = {}
    top, first = MAX_DEAD_TIME_S, 0.0
    while True:
        # The grid widens while its best point sits on its upper end: a delay there may lie beyond it.
        for delay in np.arange(first, top + 1e-9, DEAD_TIME_GRID_S):
            fit = data.fit(float(delay), start, tolerance=SEARCH_TOLERANCE)
            cost = fit.cost if fit.status == "converged" else math.inf
            profile.append((float(delay), float(cost)))
            fits[float(delay)] = fit
            if fit.status == "converged":
                start = fit.estimate
            best = min(best, (cost, float(delay)))
        if best[1] < top - 0.5 * DEAD_TIME_GRID_S:
            break
        if top >= DEAD_TIME_CAP_S - 1e-9:
            raise ConfigError(f"{data.log.source}: the {data.channel} channel's dead time would be beyond "
                              f"{DEAD_TIME_CAP_S:g} s, the search's end: no robot's command path is that slow; the "
                              f"command and odometry stamps are likely offset (give the dead time, or fix the stamps)")
        first, top = top + DEAD_TIME_GRID_S, min(top + MAX_DEAD_TIME_S, DEAD_TIME_CAP_S)
    _, center = best
    lo, hi = max(center - DEAD_TIME_GRID_S, 0.0), min(center + DEAD_TIME_GRID_S, top)
    warm = fits[center].estimate if fits[center].status == "converged" else _WARM_START

    def cost_at(delay):
        fit = data.fit(delay, warm, tolerance=SEARCH_TOLERANCE)
        c = fit.cost if fit.status == "converged" else math.inf
        profile.append((float(delay), float(c)))
        return c

    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = cost_at(c), cost_at(d)
    while b - a > DEAD_TIME_TOLERANCE_S:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = cost_at(c)
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = cost_at(d)
    candidates = [(best[0], center), (fc, c), (fd, d)]
    return min(candidates)[1], sorted(profile)


def _covariance_with_dead_time(data: ChannelData, delay_s: float, fit: ChannelFit, vary_delay: bool):
    """Sandwich covariance of (delta_inertia, delta_gain[, T]) at the optimum."""
    residuals = fit.result.fun
    J = fit.result.jac / np.asarray(fit.estimate)
    if vary_delay:
        step = DEAD_TIME_TOLERANCE_S
        lo = max(delay_s - step, 0.0)
        hi = delay_s + step
        dT = (data.residuals(hi, *fit.estimate) - data.residuals(lo, *fit.estimate)) / (hi - lo)
        J = np.column_stack([J, dT])
    sigma = float(np.sqrt(residuals @ residuals / max(residuals.size - J.shape[1], 1)))
    cov, noise = sandwich_covariance(J, residuals)
    return cov, sigma, noise


def _check_identifiable(log: RobotLog, fit_end_s: float) -> None:
    c = log.commands
    before = c.t_s <= fit_end_s
    for name, unit in (("v", "m/s"), ("omega", "rad/s")):
        values = c.channel(name)[before]
        if values.size == 0 or np.ptp(values) == 0.0:
            level = values[0] if values.size else 0.0
            raise ConfigError(f"{log.source}: the {name} command never changes ({level:g} {unit}) in the fitted part: "
                              f"with no transient, delta's inertia cannot be told from its gain")


def _check_signs(log: RobotLog, fit_end_s: float) -> None:
    """A measured velocity that goes against its command fits no positive delta: say so, naming the channel.
    Where the measurement follows the command only some seconds later, that is named too: a clock offset
    between the streams looks like a sign error at zero delay. (Accepting a log because some delay makes it
    fit would accept a sign-flipped one driven by a periodic command, at half its period.)"""
    c, m = log.commands, log.measurements
    keep = m.t_s <= fit_end_s

    def correlation(name: str, delay: float) -> float:
        which = np.searchsorted(c.t_s, m.t_s[keep] - delay, side="right") - 1
        u = np.where(which >= 0, c.channel(name)[np.clip(which, 0, None)], 0.0)
        return float(u @ m.channel(name)[keep])

    for name, _, _, keys in CHANNELS:
        if correlation(name, 0.0) > 0.0:
            continue
        delays = np.arange(0.0, SIGN_SCAN_S + 1e-9, DEAD_TIME_GRID_S)
        best = float(delays[int(np.argmax([correlation(name, float(d)) for d in delays]))])
        later = (f"; it follows its command best {best:.2f} s later: if the stamps are offset by that much, fix "
                 f"them or give the dead time" if best > MAX_DEAD_TIME_S and correlation(name, best) > 0.0 else "")
        raise ConfigError(f"{log.source}: {keys[1]} would come out non-positive: the measured {name} does not "
                          f"follow its command with a positive gain (check the columns' or topics' signs){later}")


def _validate(log: RobotLog, segments, delta: Delta, dead_time: dict[str, float], measurement: Measurement) -> dict:
    out = {}
    for name, _, _, keys in CHANNELS:
        data = ChannelData(log, name, segments, measurement)
        d_in, d_gain = getattr(delta, keys[0]), getattr(delta, keys[1])
        predicted = data.residuals(dead_time[name], d_in, d_gain) + data.target
        out[f"fit_{name}_percent"] = fit_percent(data.target, predicted)
    return out


def identify_log(log: RobotLog, *, starts: int = 4, seed: int = 0, measurement: Measurement = "mean",
                 dead_time: DeadTime = "auto", holdout_fraction: float = HOLDOUT_FRACTION,
                 gap_limit_s: float = GAP_LIMIT_S) -> LogIdentification:
    """delta (and the dead time) of a log; the last ``holdout_fraction`` of its measured time is held out."""
    if measurement not in MEASUREMENTS:
        raise ConfigError(f"measurement: must be one of {', '.join(MEASUREMENTS)}, got {measurement!r}")
    m = log.measurements
    if m.n < 2 * MIN_SEGMENT_SAMPLES or log.commands.n < 2:
        raise ConfigError(f"{log.source}: {m.n} measurements and {log.commands.n} commands are too few to identify")
    t0, t1 = float(m.t_s[0]), float(m.t_s[-1])
    fit_end = t0 + (1.0 - holdout_fraction) * (t1 - t0)
    gaps = find_gaps(log, gap_limit_s)
    fit_segments = segments_of(log, t0, fit_end, gaps)
    hold_segments = segments_of(log, fit_end, t1, gaps)
    if not fit_segments:
        raise ConfigError(f"{log.source}: no stretch of the log without a gap over {gap_limit_s:g} s has "
                          f"{MIN_SEGMENT_SAMPLES} measurements to fit")
    _check_identifiable(log, fit_end)
    _check_signs(log, fit_end)
    data = {name: ChannelData(log, name, fit_segments, measurement) for name, *_ in CHANNELS}
    profiles: dict[str, list] = {}
    if dead_time == "auto":
        # The search runs on the first SEARCH_SPAN_S of fitted data: a dead time is a property of every
        # transient, and more data sharpen delta, not where the delay lies (the final fit uses all of it).
        search_segments = _first_span(fit_segments, SEARCH_SPAN_S)
        delays = {}
        for name in data:
            searched = ChannelData(log, name, search_segments, measurement)
            delays[name], profiles[name] = search_dead_time(searched)
    else:
        delays = {name: float(dead_time) for name in data}
    problems = {name: (data[name].simulator(delays[name]), data[name].target) for name in data}
    vary = dead_time == "auto"
    result = run_protocol(problems, paper_starts(starts, seed), log.source, measurement=measurement,
                          n_samples=int(m.n), covariance=lambda name, fit: _covariance_with_dead_time(
                              data[name], delays[name], fit, vary))
    # the dead time's interval, from the 3-parameter sandwich
    ci = {}
    for name, _, _, keys in CHANNELS:
        if not vary:
            ci[name] = None
            continue
        best = data[name].fit(delays[name], (getattr(result.delta, keys[0]), getattr(result.delta, keys[1])))
        cov, _, _ = _covariance_with_dead_time(data[name], delays[name], best, True)
        half = 1.96 * math.sqrt(max(cov[2, 2], 0.0))
        ci[name] = (max(delays[name] - half, 0.0), delays[name] + half)
    result.dead_time_s = dict(delays)
    result.dead_time_ci95 = ci
    for name, _, _, keys in CHANNELS:
        # The shortest time constant the data allow (the lower end of delta_inertia's interval): a log is
        # refused only when even that is too long for it; a poorly determined one is a warning instead.
        tau = max(result.ci95[keys[0]][0], 0.0) / getattr(result.delta, keys[1])
        span = sum(s.end_s - s.start_s for s in fit_segments)
        if span < MIN_TIME_CONSTANTS * tau:
            raise ConfigError(f"{log.source}: {span:.3g} s of fitted log is shorter than {MIN_TIME_CONSTANTS:g} time "
                              f"constants of the {name} channel (tau = {tau:.3g} s): record a longer log")
    validation = _validate(log, hold_segments, result.delta, delays, measurement) if hold_segments else {}
    without = None
    if vary and hold_segments:
        zero = {name: 0.0 for name in data}
        free = run_protocol({name: (data[name].simulator(0.0), data[name].target) for name in data},
                            paper_starts(1, seed), log.source, measurement=measurement, n_samples=int(m.n))
        without = _validate(log, hold_segments, free.delta, zero, measurement)
    evidence = {}
    for model in MEASUREMENTS:
        total = 0.0
        for name, _, _, keys in CHANNELS:
            start = (getattr(result.delta, keys[0]), getattr(result.delta, keys[1]))
            total += 2.0 * data[name].fit(delays[name], start, measurement=model, tolerance=SEARCH_TOLERANCE).cost
        evidence[model] = total
    return LogIdentification(result, delays, ci, validation, without, fit_segments + hold_segments, gaps,
                             measurement, evidence, profiles, fit_end)
