"""Identify delta1..delta4 of the reduced model from a velocity record. Pure numerics.

Output-error criterion: the reduced model is simulated from the recorded
commands with the exact zero-order-hold solution (twin/firstorder.py) and the
velocity residuals are minimised by Levenberg-Marquardt
(``scipy.optimize.least_squares(method="lm")``) with an analytic Jacobian.

The v and omega channels are independent (delta1, delta3 only affect v;
delta2, delta4 only omega), so each start solves two 2-parameter problems.
LM runs on log(delta): the same optimum, but a step can never make a delta
non-positive, where the model's exp(-delta3 h/delta1) would overflow.

Starts follow the paper's protocol: each delta drawn from N(mu = 1, sigma^2 = 1)
restricted to (0, 1), by inverse-CDF sampling of the truncated normal
(``scipy.stats.truncnorm``), which is the same distribution as redrawing until
the value falls in (0, 1).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import cont2discrete, lfilter
from scipy.stats import truncnorm

from twin.errors import ConfigError
from twin.firstorder import simulate
from twin.reduced import DELTA_KEYS, Delta
from twin.velocity_record import VelocityRecord

#: |correlation| between a channel's two parameters above which we warn.
ILL_CONDITIONED_CORRELATION = 0.995
#: A 95 % half-width above this fraction of the estimate counts as poorly determined.
POORLY_DETERMINED_RELATIVE_CI = 0.1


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


@dataclass
class IdentificationResult:
    starts: list[StartResult]
    delta: Delta
    """The mean over starts."""
    variance: Delta
    std: Delta
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    """4x4 correlation of (delta1..delta4) at the optimum (block diagonal: channels are independent)."""
    residual_std: dict[str, float]
    equation_error: Delta | None
    warnings: list[str] = field(default_factory=list)
    measurement: str = "mean"
    n_samples: int = 0

    def as_dict(self) -> dict:
        return {
            "starts": [{"start": s.start.as_dict(), "identified": s.identified.as_dict(), "cost": s.cost,
                        "iterations": s.iterations, "function_evaluations": s.function_evaluations,
                        "seconds": s.seconds} for s in self.starts],
            "mean": self.delta.as_dict(),
            "variance": self.variance.as_dict(),
            "std": self.std.as_dict(),
            "ci95": {k: [float(lo), float(hi)] for k, (lo, hi) in self.ci95.items()},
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
        raise ConfigError(f"--starts must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    draws = truncnorm.rvs(a=-1.0, b=0.0, loc=1.0, scale=1.0, size=(n, 4), random_state=rng)
    return [Delta.from_array(row) for row in draws]


# ------------------------------------------------------------------ channels
def _channel_residuals(t, u, y, measurement):
    """Residual and Jacobian in log(delta). MINPACK asks for the Jacobian at the point
    it last evaluated, so one simulation with sensitivities serves both."""
    y0 = float(y[0])
    target = y[1:]
    cache: dict = {}

    def evaluate(theta):
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            d_in, d_gain = np.exp(theta)
            tau, gain = d_in / d_gain, 1.0 / d_gain
            yhat, s_tau, s_gain = simulate(t, u, tau, gain, y0, measurement, sensitivities=True)
            # chain rule to log(delta_inertia), log(delta_gain)
            jac = np.column_stack([tau * s_tau, -tau * s_tau - gain * s_gain])
            cache[key] = (yhat - target, jac)
        return cache[key]

    return (lambda theta: evaluate(theta)[0]), (lambda theta: evaluate(theta)[1])


def fit_channel(t, u, y, start: tuple[float, float], measurement: str = "mean"):
    """Fit (delta_inertia, delta_gain) of one channel. Returns the scipy OptimizeResult."""
    fun, jac = _channel_residuals(t, u, y, measurement)
    with np.errstate(over="ignore", invalid="ignore"):
        result = least_squares(fun, np.log(start), jac=jac, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                               max_nfev=2000)
    return result


def _channel_covariance(result, n_params=2):
    """Covariance of (delta_inertia, delta_gain) from the residual variance and the Jacobian."""
    residuals = result.fun
    dof = max(residuals.size - n_params, 1)
    s2 = float(residuals @ residuals) / dof
    delta = np.exp(result.x)
    J = result.jac / delta  # d r / d delta  from  d r / d log(delta)
    jtj = J.T @ J
    try:
        cov = s2 * np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov = np.full((n_params, n_params), np.inf)
    return cov, float(np.sqrt(s2))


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
def identify(record: VelocityRecord, *, starts: int = 4, seed: int = 0, measurement: str = "mean",
             start_values: list[Delta] | None = None) -> IdentificationResult:
    """The paper's Table 2 protocol on one record, with uncertainty and diagnostics."""
    record.validate()
    ee = equation_error(record)
    _check_signs(ee, record.source)
    channels = (("v", record.v_cmd, record.v, ("delta1", "delta3")),
                ("omega", record.omega_cmd, record.omega, ("delta2", "delta4")))
    starts_list = start_values if start_values is not None else paper_starts(starts, seed)
    results: list[StartResult] = []
    best: dict[str, object] = {}
    for start in starts_list:
        s = start.as_dict()
        identified: dict[str, float] = {}
        cost, nit, nfev = 0.0, 0, 0
        tic = time.perf_counter()
        for name, u, y, keys in channels:
            fit = fit_channel(record.t, u, y, (s[keys[0]], s[keys[1]]), measurement)
            values = np.exp(fit.x)
            identified.update(zip(keys, values.tolist()))
            cost += float(fit.cost)
            nit += int(fit.njev or 0)
            nfev += int(fit.nfev)
            if name not in best or fit.cost < best[name].cost:
                best[name] = fit
        seconds = time.perf_counter() - tic
        results.append(StartResult(start, Delta(**identified), cost, nit, nfev, seconds))

    values = np.array([r.identified.as_array() for r in results])
    mean = Delta.from_array(values.mean(axis=0))
    variance = Delta.from_array(values.var(axis=0, ddof=1) if len(results) > 1 else np.zeros(4))
    std = Delta.from_array(np.sqrt(variance.as_array()))
    for key, value in mean.as_dict().items():
        if not np.isfinite(value) or value <= 0 or value > 1e6:
            raise ConfigError(f"{record.source}: {key} came out non-physical ({value:.4g}): the record does not "
                              f"follow a first-order response to its command")

    ci95: dict[str, tuple[float, float]] = {}
    corr = np.eye(4)
    residual_std: dict[str, float] = {}
    notes: list[str] = []
    index = {k: i for i, k in enumerate(DELTA_KEYS)}
    for name, _, _, keys in channels:
        cov, sigma = _channel_covariance(best[name])
        residual_std[name] = sigma
        estimate = np.exp(best[name].x)
        half = 1.96 * np.sqrt(np.diag(cov))
        for key, est, hw in zip(keys, estimate, half):
            ci95[key] = (float(est - hw), float(est + hw))
        r = cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]) if np.all(np.isfinite(cov)) else 1.0
        i, j = index[keys[0]], index[keys[1]]
        corr[i, j] = corr[j, i] = r
        relative = half / estimate
        if (not np.isfinite(r) or abs(r) > ILL_CONDITIONED_CORRELATION or not np.all(np.isfinite(relative))
                or np.max(relative) > POORLY_DETERMINED_RELATIVE_CI):
            notes.append(f"ill-conditioned {name} channel: corr({keys[0]}, {keys[1]}) = {r:.4f}, 95 % CI "
                         f"+/-{100 * relative[0]:.3g} % and +/-{100 * relative[1]:.3g} %; the excitation is too "
                         f"poor to separate {keys[0]} (inertia) from {keys[1]} (gain) — use commands that change "
                         f"faster than the robot's time constant")
    spread = values.std(axis=0) / np.abs(values.mean(axis=0))
    if len(results) > 1 and np.max(spread) > 1e-4:
        notes.append(f"starts disagree (relative spread up to {np.max(spread):.2g}): local minima or a flat cost")
    ci_order = {k: ci95[k] for k in DELTA_KEYS}
    return IdentificationResult(results, mean, variance, std, ci_order, corr, residual_std, ee, notes,
                                measurement, record.n)


def _check_signs(ee: Delta, source: str) -> None:
    """A negative equation-error gain means the data do not fit any positive delta."""
    for key in ("delta3", "delta4"):
        value = getattr(ee, key)
        if value <= 0:
            channel = "v" if key == "delta3" else "omega"
            raise ConfigError(f"{source}: {key} would come out non-positive ({value:.4g}): the measured {channel} "
                              f"does not follow its command with a positive gain (check the columns' signs)")


# ---------------------------------------------------------------- validation
def predict(record: VelocityRecord, delta: Delta, measurement: str = "mean") -> tuple[np.ndarray, np.ndarray]:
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


def validate(record: VelocityRecord, delta: Delta, measurement: str = "mean") -> Validation:
    v_hat, w_hat = predict(record, delta, measurement)
    return Validation(fit_percent(record.v[1:], v_hat), fit_percent(record.omega[1:], w_hat), v_hat, w_hat)


def relative_difference(a: Delta, b: Delta) -> dict[str, float]:
    """(a - b) / b per delta."""
    return {k: (getattr(a, k) - getattr(b, k)) / getattr(b, k) for k in DELTA_KEYS}


__all__ = ["identify", "validate", "paper_starts", "equation_error", "fit_percent", "predict",
           "IdentificationResult", "StartResult", "Validation", "relative_difference"]
