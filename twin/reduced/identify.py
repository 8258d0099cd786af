"""Identify delta1..delta4 of the reduced model from a velocity record. Pure numerics.

Output-error criterion: the reduced model is simulated from the recorded
commands with the exact zero-order-hold solution (twin/reduced/firstorder.py) and the
velocity residuals are minimised by Levenberg-Marquardt
(``scipy.optimize.least_squares(method="lm")``, MINPACK's lmder) with an
analytic Jacobian.

The v and omega channels are independent (delta1, delta3 only affect v;
delta2, delta4 only omega), so each start solves two 2-parameter problems.
LM runs on log(delta) relative to the start, x = log(delta / delta_start), with
MINPACK's step bound starting at one e-fold (``x_scale``): a first step can then
neither make a delta non-positive nor jump to where the model's response is
flat (delta ~ 1e30) and LM has no gradient to come back by. LM widens the
bound itself when the steps succeed.

Each start of each channel ends with a status (``STATUSES``). Only converged
starts that reach the best cost found count: the result is their consensus
(mean) and its spread; diverged starts, starts stopped by the evaluation
limit and starts caught in another local minimum are reported, not averaged.
Only when no start of a channel converges is the fit refused.

Starts follow the paper's protocol: each delta drawn from N(mu = 1, sigma^2 = 1)
restricted to (0, 1), by inverse-CDF sampling of the truncated normal
(``scipy.stats.truncnorm``), which is the same distribution as redrawing until
the value falls in (0, 1).

Confidence intervals come from twin/reduced/covariance.py: a sandwich under an
ARMA(1,1) model of the residuals, since odometry's residuals are far from white.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from scipy.optimize import OptimizeResult, least_squares
from scipy.signal import cont2discrete, lfilter
from scipy.stats import truncnorm

from twin.errors import ConfigError, IdentificationError
from twin.reduced.covariance import CI_METHOD, NoiseModel, sandwich_covariance
from twin.reduced.firstorder import Measurement, simulate
from twin.reduced.model import DELTA_KEYS, Delta
from twin.reduced.record import VelocityRecord

#: |correlation| between a channel's two parameters above which we warn.
ILL_CONDITIONED_CORRELATION = 0.995
#: A 95 % half-width above this fraction of the estimate counts as poorly determined.
POORLY_DETERMINED_RELATIVE_CI = 0.1
#: A delta outside this range [s or -] is no physical robot: the start diverged.
DELTA_RANGE = (1e-6, 1e6)
#: Function evaluations per channel and start before LM is stopped (status max_iterations).
MAX_EVALUATIONS = 2000
#: Converged starts whose cost is within this relative margin of the best one reached the
#: same minimum (measured: starts that agree end within 1e-12 of each other's cost).
SAME_MINIMUM_RELATIVE_COST = 1e-7
#: LM's first step is bounded to this many e-folds of delta (MINPACK factor 100 x x_scale).
FIRST_STEP_E_FOLDS = 1.0
_MINPACK_FACTOR = 100.0

CHANNELS = (("v", "v_cmd", "v", ("delta1", "delta3")), ("omega", "omega_cmd", "omega", ("delta2", "delta4")))
FitStatus = Literal["converged", "local_minimum", "diverged", "max_iterations"]
STATUSES: tuple[FitStatus, ...] = get_args(FitStatus)
"""converged: LM met its tolerance at the best cost found; local_minimum: it met its tolerance at a
higher cost; diverged: a delta left DELTA_RANGE or the cost became non-finite; max_iterations: LM
was stopped after MAX_EVALUATIONS evaluations."""


@dataclass(frozen=True)
class ChannelFit:
    """One start's fit of one channel: (delta_inertia, delta_gain) and how LM ended."""

    estimate: tuple[float, float]
    cost: float
    status: FitStatus
    iterations: int
    function_evaluations: int
    result: object
    """scipy's OptimizeResult (residuals and Jacobian at the end)."""


@dataclass(frozen=True)
class StartResult:
    """One start of the Table 2 protocol."""

    start: Delta
    identified: Delta
    cost: float
    """0.5 * sum of squared residuals of both channels [(m/s)^2 + (rad/s)^2]."""
    iterations: int
    """Jacobian evaluations (LM iterations), both channels."""
    function_evaluations: int
    seconds: float
    status: FitStatus = "converged"
    """The worse of the two channels' statuses (STATUSES)."""
    channel_status: dict[str, FitStatus] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"start": self.start.as_dict(), "identified": self.identified.as_dict(), "cost": self.cost,
                "iterations": self.iterations, "function_evaluations": self.function_evaluations,
                "seconds": self.seconds, "status": self.status, "channel_status": dict(self.channel_status)}


@dataclass
class IdentificationResult:
    starts: list[StartResult]
    delta: Delta
    """The consensus: per channel, the mean over the starts that converged to the best minimum."""
    variance: Delta
    """Variance across those starts (0 with one)."""
    std: Delta
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    """4x4 correlation of (delta1..delta4) at the optimum (block diagonal: channels are independent)."""
    residual_std: dict[str, float]
    equation_error: Delta | None
    warnings: list[str] = field(default_factory=list)
    measurement: Measurement = "mean"
    n_samples: int = 0
    consensus: dict[str, int] = field(default_factory=dict)
    """Per channel, how many starts the consensus is the mean of."""
    noise: dict[str, NoiseModel] = field(default_factory=dict)
    """Per channel, the ARMA(1,1) model of the residuals behind the intervals."""
    ci_method: str = CI_METHOD
    dead_time_s: dict[str, float] = field(default_factory=lambda: {"v": 0.0, "omega": 0.0})
    """Per channel, the input delay of the model [s] (0 for the paper's model)."""
    dead_time_ci95: dict[str, tuple[float, float] | None] = field(default_factory=lambda: {"v": None, "omega": None})

    @property
    def status_counts(self) -> dict[str, int]:
        return {s: sum(r.status == s for r in self.starts) for s in STATUSES}

    def as_dict(self) -> dict:
        return {
            "starts": [s.as_dict() for s in self.starts],
            "status_counts": self.status_counts,
            "consensus_starts": dict(self.consensus),
            "mean": self.delta.as_dict(),
            "variance": self.variance.as_dict(),
            "std": self.std.as_dict(),
            "ci95": {k: [float(lo), float(hi)] for k, (lo, hi) in self.ci95.items()},
            "ci_method": self.ci_method,
            "dead_time_s": dict(self.dead_time_s),
            "dead_time_ci95": {k: (list(v) if v is not None else None) for k, v in self.dead_time_ci95.items()},
            "noise_model": {k: {"ar": n.ar, "ma": n.ma, "innovation_std": float(np.sqrt(n.sigma2)),
                                "lag1_autocorrelation": n.lag1_autocorrelation} for k, n in self.noise.items()},
            "correlation": self.correlation.tolist(),
            "residual_std": self.residual_std,
            "equation_error": self.equation_error.as_dict() if self.equation_error else None,
            "warnings": list(self.warnings),
            "measurement": self.measurement,
            "n_samples": self.n_samples,
        }


def paper_starts(n: int, seed: int) -> list[Delta]:
    """n start vectors, each delta from N(1, 1) truncated to (0, 1)."""
    if n < 1:
        raise ConfigError(f"starts: must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    draws = truncnorm.rvs(a=-1.0, b=0.0, loc=1.0, scale=1.0, size=(n, 4), random_state=rng)
    return [Delta.from_array(row) for row in draws]


# ------------------------------------------------------------------ channels
def _channel_residuals(sim, target, log_start):
    """Residual and Jacobian in x = log(delta) - log(start), for ``sim(tau, gain) -> (y, dy/dtau, dy/dgain)``.
    MINPACK asks for the Jacobian at the point it last evaluated, so one simulation with sensitivities
    serves both."""
    cache: dict = {}

    def evaluate(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            d_in, d_gain = np.exp(log_start + x)
            tau, gain = d_in / d_gain, 1.0 / d_gain
            yhat, s_tau, s_gain = sim(tau, gain)
            # chain rule to log(delta_inertia), log(delta_gain)
            jac = np.column_stack([tau * s_tau, -tau * s_tau - gain * s_gain])
            cache[key] = (yhat - target, jac)
        return cache[key]

    return (lambda x: evaluate(x)[0]), (lambda x: evaluate(x)[1])


def fit_problem(sim, target: np.ndarray, start: tuple[float, float], tolerance: float = 1e-12) -> ChannelFit:
    """Fit (delta_inertia, delta_gain) of one channel from one start; the status is provisional
    (converged or not): the protocol tells a local minimum from the best one across starts."""
    log_start = np.log(np.asarray(start, dtype=float))
    fun, jac = _channel_residuals(sim, target, log_start)
    scale = FIRST_STEP_E_FOLDS / _MINPACK_FACTOR
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        try:
            result = least_squares(fun, np.zeros(2), jac=jac, method="lm", xtol=tolerance, ftol=tolerance,
                                   gtol=tolerance, max_nfev=MAX_EVALUATIONS, x_scale=np.full(2, scale))
        except ValueError:  # the residuals are not finite at the start itself: nowhere to go from
            residuals = fun(np.zeros(2))
            return ChannelFit(tuple(float(x) for x in start), math.inf, "diverged", 0, 1,
                              OptimizeResult(x=np.zeros(2), fun=residuals, jac=jac(np.zeros(2)), cost=math.inf,
                                             status=-1, nfev=1, njev=0))
    with np.errstate(over="ignore"):
        estimate = np.exp(log_start + result.x)
    lo, hi = DELTA_RANGE
    if not (np.all(np.isfinite(estimate)) and np.all((estimate > lo) & (estimate < hi))
            and np.isfinite(result.cost)):
        status = "diverged"
    elif result.status == 0:
        status = "max_iterations"
    else:
        status = "converged"
    return ChannelFit((float(estimate[0]), float(estimate[1])), float(result.cost), status,
                      int(result.njev or 0), int(result.nfev), result)


def _channel_covariance(fit: ChannelFit) -> tuple[np.ndarray, float, NoiseModel]:
    """Covariance of (delta_inertia, delta_gain), the residual std and the residuals' noise model."""
    residuals = fit.result.fun
    J = fit.result.jac / np.asarray(fit.estimate)  # d r / d delta  from  d r / d log(delta)
    sigma = float(np.sqrt(residuals @ residuals / max(residuals.size - 2, 1)))
    try:
        cov, noise = sandwich_covariance(J, residuals)
    except np.linalg.LinAlgError:
        cov, noise = np.full((2, 2), np.inf), NoiseModel(0.0, 0.0, sigma**2)
    return cov, sigma, noise


# ------------------------------------------------------------ equation error
def equation_error(record: VelocityRecord, filter_time_constant_s: float | None = None) -> Delta:
    """Linear least squares on  delta1 dv_f/dt + delta3 v_f = u_f  with state-variable filtered signals.

    The filter is F(s) = 1/(T s + 1)^2 on v and u; s F(s) gives the filtered
    derivative without differencing noise. The held command is filtered by
    F's zero-order-hold discretisation (exact for a held input), the measured
    velocity by its first-order-hold one (accurate for a smooth signal).
    Uneven records are interpolated onto their mean step first: this estimate
    is a cross-check and a starting point, not the result.

    Biased: noise on v sits in the regressors (errors in variables, which
    shrinks delta1 and delta3 toward zero), and odometry's interval-mean
    velocity lags the instantaneous one by half a sample, which the regression
    reads as extra inertia (delta1 too large by about delta3 h / 2).
    """
    t = record.t
    h = float(np.mean(np.diff(t)))
    grid = t[0] + h * np.arange(record.n)
    T = filter_time_constant_s or 5.0 * h
    den = np.polymul([T, 1.0], [T, 1.0])
    bU, aU, _ = cont2discrete(([1.0], den), h, method="zoh")
    bF, aF, _ = cont2discrete(([1.0], den), h, method="foh")
    bD, aD, _ = cont2discrete(([1.0, 0.0], den), h, method="foh")
    values = []
    for cmd, meas in (("v_cmd", "v"), ("omega_cmd", "omega")):
        u = np.interp(grid, t, getattr(record, cmd))
        y = np.interp(grid, t, getattr(record, meas))
        uf = lfilter(np.ravel(bU), aU, u)
        yf, dyf = lfilter(np.ravel(bF), aF, y), lfilter(np.ravel(bD), aD, y)
        skip = int(10 * T / h)  # filter transient
        A = np.column_stack([dyf[skip:], yf[skip:]])
        coef, *_ = np.linalg.lstsq(A, uf[skip:], rcond=None)
        values.append(coef)
    return Delta(float(values[0][0]), float(values[1][0]), float(values[0][1]), float(values[1][1]))


# ------------------------------------------------------------------ protocol
def _consensus(fits: list[ChannelFit]) -> list[int]:
    """Indices of the starts that converged to the best minimum; relabels the others' status."""
    converged = [i for i, f in enumerate(fits) if f.status == "converged"]
    if not converged:
        return []
    best = min(fits[i].cost for i in converged)
    same = [i for i in converged if fits[i].cost <= best * (1.0 + SAME_MINIMUM_RELATIVE_COST) + 1e-300]
    for i in converged:
        if i not in same:
            fits[i] = ChannelFit(fits[i].estimate, fits[i].cost, "local_minimum", fits[i].iterations,
                                 fits[i].function_evaluations, fits[i].result)
    return same


def _worst(statuses) -> FitStatus:
    return max(statuses, key=STATUSES.index)


def identify(record: VelocityRecord, *, starts: int = 4, seed: int = 0, measurement: Measurement = "mean",
             start_values: list[Delta] | None = None) -> IdentificationResult:
    """The paper's Table 2 protocol on one record, with uncertainty and diagnostics."""
    record.validate()
    ee = equation_error(record)
    _check_signs(ee, record.source)
    starts_list = start_values if start_values is not None else paper_starts(starts, seed)
    problems = {}
    for name, cmd, meas, _ in CHANNELS:
        t, u, y = record.t, getattr(record, cmd), getattr(record, meas)
        y0 = float(y[0])
        problems[name] = (lambda tau, gain, t=t, u=u, y0=y0:
                          simulate(t, u, tau, gain, y0, measurement, sensitivities=True), y[1:])
    return run_protocol(problems, starts_list, record.source, measurement=measurement, n_samples=record.n,
                        equation_error_delta=ee)


def run_protocol(problems: dict, starts_list: list[Delta], source: str, *, measurement: Measurement, n_samples: int,
                 equation_error_delta: Delta | None = None, covariance=None) -> IdentificationResult:
    """The Table 2 protocol over both channels' problems: ``problems[name] = (sim, target)`` with
    ``sim(tau, gain) -> (y, dy/dtau, dy/dgain)``. Fits every start, labels each, takes the consensus, and the
    intervals from ``covariance(name, best_fit) -> (cov, residual_std, noise)`` (default: the sandwich of
    twin/reduced/covariance.py over delta alone)."""
    covariance = covariance or (lambda name, fit: _channel_covariance(fit))
    fits: dict[str, list[ChannelFit]] = {name: [] for name, *_ in CHANNELS}
    seconds = []
    for start in starts_list:
        s = start.as_dict()
        tic = time.perf_counter()
        for name, _, _, keys in CHANNELS:
            sim, target = problems[name]
            fits[name].append(fit_problem(sim, target, (s[keys[0]], s[keys[1]])))
        seconds.append(time.perf_counter() - tic)
    chosen = {name: _consensus(fits[name]) for name in fits}
    failed = [name for name, idx in chosen.items() if not idx]
    if failed:
        name = failed[0]
        counts = {s: sum(f.status == s for f in fits[name]) for s in STATUSES}
        summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
        raise IdentificationError(
            f"{source}: no start of the {name} channel converged ({summary} of {len(starts_list)} starts; "
            f"a diverged start left delta in {DELTA_RANGE[0]:g}..{DELTA_RANGE[1]:g}): try more starts "
            f"or another seed")

    results: list[StartResult] = []
    for i, start in enumerate(starts_list):
        identified: dict[str, float] = {}
        status = {}
        for name, _, _, keys in CHANNELS:
            identified.update(zip(keys, fits[name][i].estimate, strict=True))
            status[name] = fits[name][i].status
        results.append(StartResult(
            start, Delta(**identified), sum(fits[n][i].cost for n in fits), sum(fits[n][i].iterations for n in fits),
            sum(fits[n][i].function_evaluations for n in fits), seconds[i], _worst(status.values()), status))

    mean: dict[str, float] = {}
    variance: dict[str, float] = {}
    ci95: dict[str, tuple[float, float]] = {}
    corr = np.eye(4)
    residual_std: dict[str, float] = {}
    noise: dict[str, NoiseModel] = {}
    notes: list[str] = []
    index = {k: i for i, k in enumerate(DELTA_KEYS)}
    for name, _, _, keys in CHANNELS:
        idx = chosen[name]
        values = np.array([fits[name][i].estimate for i in idx])
        for j, key in enumerate(keys):
            mean[key] = float(values[:, j].mean())
            variance[key] = float(values[:, j].var(ddof=1)) if len(idx) > 1 else 0.0
        best = min((fits[name][i] for i in idx), key=lambda f: f.cost)
        cov, sigma, noise[name] = covariance(name, best)
        residual_std[name] = sigma
        half = 1.96 * np.sqrt(np.diag(cov)[:2])
        for key, hw in zip(keys, half, strict=True):
            ci95[key] = (mean[key] - float(hw), mean[key] + float(hw))
        r = cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]) if np.all(np.isfinite(cov)) else 1.0
        i, j = index[keys[0]], index[keys[1]]
        corr[i, j] = corr[j, i] = r
        relative = half / np.array([mean[k] for k in keys])
        confounded = not np.isfinite(r) or abs(r) > ILL_CONDITIONED_CORRELATION
        wide = not np.all(np.isfinite(relative)) or np.max(relative) > POORLY_DETERMINED_RELATIVE_CI
        if confounded:
            notes.append(f"ill-conditioned {name} channel: corr({keys[0]}, {keys[1]}) = {r:.4f}, 95 % CI "
                         f"+/-{100 * relative[0]:.3g} % and +/-{100 * relative[1]:.3g} %; the excitation is too "
                         f"poor to separate {keys[0]} (inertia) from {keys[1]} (gain) — use commands that change "
                         f"faster than the robot's time constant")
        elif wide:
            inertia_wide, gain_wide = (bool(x > POORLY_DETERMINED_RELATIVE_CI) or not np.isfinite(x) for x in relative)
            ci = (f"95 % CI +/-{100 * relative[0]:.3g} % ({keys[0]}) and +/-{100 * relative[1]:.3g} % ({keys[1]}), "
                  f"not confounded (corr {r:+.4f})")
            if inertia_wide and not gain_wide:
                why = (f"the commands change too slowly against the channel's time constant "
                       f"({mean[keys[0]] / mean[keys[1]]:.3g} s) to show its inertia — use commands that change "
                       f"faster than that")
            elif gain_wide and not inertia_wide:
                why = "the commands are held too briefly to show the steady gain — hold them for a few time constants"
            else:
                why = "the log holds too little response against its noise — record longer, or with larger commands"
            notes.append(f"poorly determined {name} channel: {ci}; {why}")
        left_out = len(starts_list) - len(idx)
        if left_out:
            counts = {s: sum(f.status == s for f in fits[name]) for s in STATUSES[1:]}
            why = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
            notes.append(f"{name} channel: {left_out} of {len(starts_list)} starts left out of the consensus ({why})")
    delta = Delta(**{k: mean[k] for k in DELTA_KEYS})
    var = Delta(**{k: variance[k] for k in DELTA_KEYS})
    std = Delta.from_array(np.sqrt(var.as_array()))
    return IdentificationResult(results, delta, var, std, {k: ci95[k] for k in DELTA_KEYS}, corr, residual_std,
                                equation_error_delta, notes, measurement, n_samples,
                                {n: len(i) for n, i in chosen.items()}, noise)


def _check_signs(ee: Delta, source: str) -> None:
    """A negative equation-error gain means the data do not fit any positive delta."""
    for key in ("delta3", "delta4"):
        value = getattr(ee, key)
        if value <= 0:
            channel = "v" if key == "delta3" else "omega"
            raise ConfigError(f"{source}: {key} would come out non-positive ({value:.4g}): the measured {channel} "
                              f"does not follow its command with a positive gain (check the columns' signs)")


# ---------------------------------------------------------------- validation
def predict(record: VelocityRecord, delta: Delta, measurement: Measurement = "mean") -> tuple[np.ndarray, np.ndarray]:
    """The reduced model's v and omega at t[1:], simulated from the record's commands."""
    v = simulate(record.t, record.v_cmd, delta.time_constant_v_s, 1.0 / delta.delta3, float(record.v[0]),
                 measurement)
    w = simulate(record.t, record.omega_cmd, delta.time_constant_omega_s, 1.0 / delta.delta4,
                 float(record.omega[0]), measurement)
    return v, w


def fit_percent(measured: np.ndarray, predicted: np.ndarray) -> float:
    """100 (1 - ||y - y_hat|| / ||y - mean(y)||): the NRMSE fit of MATLAB's compare."""
    spread = np.linalg.norm(measured - measured.mean())
    if spread == 0:
        return float("nan")
    return float(100.0 * (1.0 - np.linalg.norm(measured - predicted) / spread))


@dataclass(frozen=True)
class Validation:
    fit_v_percent: float
    fit_omega_percent: float
    v_predicted: np.ndarray
    omega_predicted: np.ndarray

    def as_dict(self) -> dict:
        return {"fit_v_percent": self.fit_v_percent, "fit_omega_percent": self.fit_omega_percent}


def validate(record: VelocityRecord, delta: Delta, measurement: Measurement = "mean") -> Validation:
    v_hat, w_hat = predict(record, delta, measurement)
    return Validation(fit_percent(record.v[1:], v_hat), fit_percent(record.omega[1:], w_hat), v_hat, w_hat)


def relative_difference(a: Delta, b: Delta) -> dict[str, float]:
    """(a - b) / b per delta."""
    return {k: (getattr(a, k) - getattr(b, k)) / getattr(b, k) for k in DELTA_KEYS}


__all__ = ["identify", "validate", "paper_starts", "equation_error", "fit_percent", "predict",
           "IdentificationResult", "StartResult", "Validation", "relative_difference"]
