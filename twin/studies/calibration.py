"""``twin calibrate``: fit the twin's physical parameters (MJCF and firmware) to one robot's log.

The fit is output error of the full MuJoCo twin: each evaluation rolls the twin out over the log, driven by
the log's commands at their own instants (shifted by the dead time), and compares its odometry velocity with
the log's at the log's own measurement instants. The twin's side is the odometry without the encoder's
quantisation (the mean wheel speed over each 20 ms period): the quantisation is the log's measurement noise,
and the expected value is what a model should predict; it also keeps the cost smooth in the parameters.

- The dead time comes from the reduced model's search on the same log (twin/reduced/logfit.py) and is held
  there, because a rollout can only shift commands by whole 2 ms steps.
- Starts: the physics whose analytic delta matches the log's identified delta (cheap: no MuJoCo), the
  nominal robot, and random ones around it.
- Levenberg-Marquardt (scipy's trust-region reflective, bounded) in log-parameters, with a forward-difference
  Jacobian whose columns are rollouts run in parallel.
- Identifiability from the Jacobian at the optimum: a pair whose estimates correlate beyond
  ``SEPARABLE_CORRELATION`` is not separable, and the later-named one is fixed at its nominal value and the
  rest refitted; a parameter that the log leaves uncertain by more than a factor ``UNIDENTIFIABLE_FACTOR``
  is refused with an error naming it.
- Intervals: the sandwich covariance under the ARMA(1,1) residual model of the identification
  (twin/reduced/covariance.py), in log space, so the 95 % intervals are multiplicative.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

from twin.errors import ConfigError, IdentificationError, ParameterError, PhysicsError
from twin.io.atomic import write_text
from twin.io.bags import LogSource, read_log
from twin.io.config import check_range
from twin.io.progress import Progress
from twin.limits import MAX_SEED, MAX_STARTS, MAX_WORKERS
from twin.reduced.covariance import sandwich_covariance
from twin.reduced.events import RobotLog
from twin.reduced.identify import fit_percent
from twin.reduced.logfit import HOLDOUT_FRACTION, DeadTime, LogIdentification, identify_log
from twin.reduced.model import Delta
from twin.robot.build import DEFAULT_MODEL, TwinModel, load_twin, read_spec, remove_drive
from twin.robot.sim import build_twin
from twin.robot.summary import model_summary
from twin.robot.tunable import TIED, TUNABLE, read_values, spec_edit
from twin.studies.calibration_result import CalibrationResult, Check, ParameterEstimate, checks_pass
from twin.studies.identification import command_variation, held_commands
from twin.studies.log_replay import LogDrive, predict
from twin.studies.pool import process_pool
from twin.studies.separability import analytic_for, least_separable, structurally_tangled

#: What a command-plus-odometry log identifies (docs/calibration.md): k_DT (with k_DR = d k_DT) sets delta1 and
#: delta2 together, the yaw inertia what delta2 needs beyond that, and the viscous friction delta3 and delta4;
#: the mass and the P gains enter the same deltas and are not separable from these by odometry alone.
DEFAULT_PARAMS = ("kDT", "viscous_friction_N_m_s")
UNIDENTIFIABLE_FACTOR = 1.5
"""A parameter whose 95 % interval spans more than this factor either way is not identified by the log."""
FD_STEP = 0.01
"""Forward-difference step in log-parameter (1 %)."""
MAX_EVALUATIONS = 40
"""LM evaluations per start (each a rollout); the fits here converge in 5 to 20."""
MIN_LOG_S = 10.0


# ------------------------------------------------------------------ one evaluation (also in worker processes)
@dataclass(frozen=True)
class Problem:
    """Everything an evaluation needs: the model the fit starts from, the parameters it fits (their names and
    nominal values), those it holds, and the log's drive."""

    nominal_model: TwinModel
    names: tuple[str, ...]
    nominal: tuple[float, ...]
    fixed: dict
    drive: LogDrive

    def values(self, x: np.ndarray) -> dict[str, float]:
        out = dict(self.fixed)
        out.update({n: v0 * math.exp(float(xi)) for n, v0, xi in zip(self.names, self.nominal, x, strict=True)})
        return out

    def __reduce__(self):
        # A worker gets the model's path, not the compiled model: pickled, that is 5 MB (the floor's texture),
        # which takes as long to send and unpickle as compiling the file again there.
        return (_problem_at, (str(self.nominal_model.path), self.names, self.nominal, self.fixed, self.drive))


def _problem_at(model_path: str, names, nominal, fixed, drive) -> Problem:
    return Problem(load_twin(model_path), names, nominal, fixed, drive)


def model_for(nominal_model: TwinModel, values: dict[str, float]) -> TwinModel:
    """The nominal model's file compiled with the named parameters set to ``values``."""
    return load_twin(nominal_model.path, edit=spec_edit(values, nominal_model))


def residuals(problem: Problem, x: np.ndarray) -> np.ndarray:
    """Scaled output errors of v and omega over the fit window."""
    try:
        twin = build_twin(model_for(problem.nominal_model, problem.values(x)))
        v, w = predict(twin, problem.drive, problem.drive.fit_end_s)
    except (ConfigError, PhysicsError):
        # an edit the physics refuses (an unstable loop, a negative mass), or one that diverges: no fit at all
        fit = problem.drive.window("fit")
        return np.full(2 * int(fit.sum()), 1e3)
    d = problem.drive
    fit = d.window("fit")
    sv, sw = d.scales
    return np.concatenate([(v[fit] - d.meas_v[fit]) / sv, (w[fit] - d.meas_w[fit]) / sw])


def _column(args):
    problem, x, i = args
    xp = np.array(x, dtype=float)
    xp[i] += FD_STEP
    return residuals(problem, xp)


class _Evaluator:
    """Residuals and forward-difference Jacobians, the Jacobian's columns in a process pool."""

    def __init__(self, problem: Problem, pool):
        self.problem, self.pool = problem, pool
        self.costs: list[float] = []
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def fun(self, x):
        r = residuals(self.problem, x)
        self.costs.append(float(0.5 * r @ r))
        self._last = (np.array(x, dtype=float), r)
        return r

    def jac(self, x):
        if self._last is not None and np.array_equal(self._last[0], x):
            r0 = self._last[1]
        else:
            r0 = residuals(self.problem, x)
        tasks = [(self.problem, np.asarray(x, dtype=float), i) for i in range(len(x))]
        columns = list(self.pool.map(_column, tasks)) if self.pool is not None else [_column(t) for t in tasks]
        return np.column_stack([(c - r0) / FD_STEP for c in columns])


# ------------------------------------------------------------------ the job
def parse_params(text: str | None) -> tuple[str, ...]:
    """Parameter names separated by commas (``"kDT,mass_kg"``); None: the default set. ``calibrate`` checks
    them against the model."""
    if text is None:
        return DEFAULT_PARAMS
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise ParameterError("params", "names no parameter")
    return names


def check_params(names: tuple[str, ...], model: TwinModel) -> None:
    """Each name a key of the model's summary (``twin model --json``), calibratable, none twice."""
    known = set(model_summary(model)["params"])
    for name in names:
        if name not in known:
            raise ParameterError("params", f"{name}: unknown parameter (the keys of `twin model --json`; "
                                           f"calibratable: {', '.join(TUNABLE)})")
        if name in TIED:
            raise ParameterError("params", f"{name}: {TIED[name]}")
        if name not in TUNABLE:
            raise ParameterError("params", f"{name}: the model has no calibratable parameter of that name "
                                           f"(calibratable: {', '.join(TUNABLE)})")
    if not names:
        raise ParameterError("params", "names no parameter")
    if len(set(names)) != len(names):
        raise ParameterError("params", "names a parameter twice")


def _delta_start(names, nominal_model, identified: Delta) -> np.ndarray:
    """Log-parameters whose analytic delta is closest to the log's identified delta (no MuJoCo)."""
    nominal = read_values(nominal_model, names)
    target = identified.as_array()
    if not set(names) - {"battery_V"}:
        return np.zeros(len(names))

    def deltas(x):
        values = {n: nominal[n] * math.exp(float(xi)) for n, xi in zip(names, x, strict=True)}
        try:
            d = analytic_for(nominal_model, values).as_array()
        except ConfigError:
            return np.full(4 + len(names), 1e3)
        # a faint pull to nominal for what delta cannot see
        return np.concatenate([np.log(d / target), 1e-3 * np.asarray(x)])

    return least_squares(deltas, np.zeros(len(names)), bounds=(-3.0, 3.0), method="trf").x


def calibrate(source: LogSource | str | Path | None = None, *, params: tuple[str, ...] = DEFAULT_PARAMS,
              model_path: str | Path | None = None, out_dir: str | Path | None = None, starts: int = 3, seed: int = 0,
              dead_time: DeadTime = "auto", workers: int = 2, log: RobotLog | None = None,
              progress: Progress | None = None) -> CalibrationResult:
    """Fit ``params`` of the model at ``model_path`` to a robot's log; write the calibrated model into ``out_dir``.

    The log is ``log`` when given (already read), else read from ``source`` (a path reads it with LogSource's
    defaults). ``progress`` hears of each stage and each start of each fit."""
    say = progress.stage if progress is not None else (lambda _text: None)
    check_range("starts", starts, 1, MAX_STARTS)
    check_range("seed", seed, 0, MAX_SEED)
    check_range("workers", workers, 1, MAX_WORKERS)
    if dead_time != "auto":
        check_range("dead_time_s", float(dead_time), 0.0, 1.0)
    tic = time.perf_counter()
    if out_dir is not None:
        check_output_folder(out_dir)
    model_path = Path(model_path) if model_path is not None else DEFAULT_MODEL
    nominal_model = load_twin(model_path)
    check_params(params, nominal_model)
    say("reading the log")
    log = _read(source, log)
    say(f"the reduced model and the dead time on {log.duration_s:.0f} s of log")
    reduced = _reduced_fit(log, seed, dead_time, nominal_model.timestep_s)
    t_identify = time.perf_counter() - tic
    drive = LogDrive.from_log(log, reduced.delay_s, nominal_model.timestep_s, reduced.fit_end_s)
    nominal = read_values(nominal_model, params)
    identified = reduced.found.result.delta if reduced.found else None
    with process_pool(workers, preload=["twin.studies.calibration"]) if workers > 1 and len(params) > 1 \
            else _no_pool() as pool:
        def fit(active: list[str], fixed: list[dict]) -> _Fit:
            # Each fit draws its random starts from the seed and the set it fits, so neither the order the
            # parameters were named in nor the order of the trial fits changes any fit.
            rng = np.random.default_rng([seed, zlib.crc32(",".join(active).encode())])
            return _fit(nominal_model, nominal, active, fixed, drive, pool, identified, starts, rng, progress)

        outcome, active, fixed = _fit_separable(fit, params, nominal_model, nominal)
        _check_identified(outcome.sigma, active)
        say("the dead time's shift at the fit")
        shift = _dead_time_shift(log, reduced.found, reduced.delay_s, reduced.fit_end_s, nominal_model.timestep_s,
                                 outcome.problem, outcome.best.x, pool)
    values = outcome.problem.values(outcome.best.x)
    calibrated_model = model_for(nominal_model, values)
    estimates = _estimates(active, values, nominal, outcome.sigma, shift)
    t_fit = time.perf_counter() - tic - t_identify
    say("the held-out check")
    validation, series = _held_out(drive, calibrated_model, nominal_model, reduced.found)
    checks = calibration_checks(estimates, calibrated_model.delta, reduced.found, validation)
    model_file = _write_model(out_dir, checks_pass(checks), model_path, values, nominal_model, log)
    corr = outcome.corr
    return CalibrationResult(
        parameters=estimates, fixed=fixed, validation=validation,
        correlation={a: {b: float(corr[i, j]) for j, b in enumerate(active)} for i, a in enumerate(active)},
        dead_time_s=_dead_time_report(reduced, dead_time, shift), model_path=model_file,
        delta_calibrated=calibrated_model.delta, delta_identified=identified,
        notes=[reduced.note] if reduced.note else [], seconds=time.perf_counter() - tic,
        starts=[{"start": label, "cost": float(sol.cost), "evaluations": int(sol.nfev), "status": int(sol.status),
                 "estimate": {n: float(nominal[n] * math.exp(xi)) for n, xi in zip(active, sol.x, strict=True)}}
                for label, _, sol in outcome.runs],
        costs=outcome.evaluator.costs, series=series,
        timings_s={"identify": t_identify, "fit": t_fit, "total": time.perf_counter() - tic},
        source={"log": str(LogSource.of(source).path) if source is not None else log.source,
                "model": str(model_path), "params": list(params), "command_timeout_s": log.timeout_s},
        checks=checks, fit_end_s=reduced.fit_end_s,
        excitation={name: command_variation(u) for name, u in held_commands(
            log, log.measurements.t_s > reduced.fit_end_s).items()})


def _read(source: LogSource | str | Path | None, log: RobotLog | None) -> RobotLog:
    if log is None:
        if source is None:
            raise ParameterError("source", "names no log (a LogSource, a path, or log= a log already read)")
        log = read_log(source)
    if log.duration_s < MIN_LOG_S:
        raise ConfigError(f"{log.source}: {log.duration_s:.3g} s of odometry is too short to calibrate (at least "
                          f"{MIN_LOG_S:g} s; 60 s or more to pin the friction)")
    return log


@dataclass(frozen=True)
class _Reduced:
    """The reduced model's fit of the log (twin/reduced/logfit.py), or None, and what the twin's fit takes from
    it: the dead time its commands are shifted by (whole physics steps) and the end of the fitted window."""

    found: LogIdentification | None
    delay_s: float
    fit_end_s: float
    note: str


def _reduced_fit(log: RobotLog, seed: int, dead_time: DeadTime, step_s: float) -> _Reduced:
    try:
        found = identify_log(log, starts=2, seed=seed, measurement="mean", dead_time=dead_time,
                             holdout_fraction=HOLDOUT_FRACTION)
    except (ConfigError, IdentificationError) as exc:
        # A log the first-order model cannot fit (a robot driven into saturation, say) can still be calibrated:
        # without the dead-time search and without the start from its delta.
        delay = 0.0 if dead_time == "auto" else float(dead_time)
        m = log.measurements
        fit_end = float(m.t_s[0]) + (1.0 - HOLDOUT_FRACTION) * (float(m.t_s[-1]) - float(m.t_s[0]))
        return _Reduced(None, round(delay / step_s) * step_s, fit_end,
                        f"the reduced model was not identified on this log ({exc}); no delta start")
    # One dead time for both channels, the twin's commands carry both: the mean of the two searched ones.
    delay = float(np.mean(list(found.dead_time_s.values())))
    return _Reduced(found, round(delay / step_s) * step_s, found.fit_end_s, "")


def _fit_separable(fit, params, nominal_model, nominal) -> tuple[_Fit, list[str], list[dict]]:
    """The fit of ``params`` with one of each set that cannot be told apart fixed at its nominal value: the
    active parameters and the fixed ones."""
    fixed: list[dict] = []
    active = sorted(params)  # one canonical order: the report's, the starts', the candidates'
    outcome: _Fit | None = None
    # Structure first: odometry sees the physics mostly through delta; parameters that move delta along the
    # same directions cannot be told apart whatever the log, so one of them is fixed at its nominal value.
    while (candidates := structurally_tangled(active, nominal_model)):
        outcome, fixed = _fix_one(fit, active, fixed, candidates, nominal,
                                  "not separable by odometry: the others move delta1..delta4 exactly as it does")
        active = [n for n in active if n != fixed[-1]["name"]]
    if outcome is None:  # the choice above already fitted what is left
        outcome = fit(active, fixed)
    while (tangled := least_separable(outcome.corr, active)) is not None:
        drop, partner, rho, multiple = tangled
        outcome, fixed = _fix_one(fit, active, fixed, [(drop, partner, rho), (partner, drop, rho)], nominal,
                                  f"not separable by this log (correlation {rho:+.3f}, multiple correlation "
                                  f"{multiple:.3f})")
        active = [n for n in active if n != fixed[-1]["name"]]
    return outcome, active, fixed


def _check_identified(sigma: np.ndarray, active: list[str]) -> None:
    for i, name in enumerate(active):
        if not 1.96 * sigma[i] <= math.log(UNIDENTIFIABLE_FACTOR):
            spread = math.exp(min(1.96 * sigma[i], 50.0)) if math.isfinite(sigma[i]) else math.inf
            raise ParameterError("params", f"{name}: this log does not identify it (its 95 % interval spans a "
                                           f"factor {spread:.3g} either way); excite what it acts on, or leave it out")


def _estimates(active, values, nominal, sigma, shift: dict | None) -> dict[str, ParameterEstimate]:
    """Each fitted parameter with its 95 % interval: the statistical one, widened by the held dead time's."""
    estimates = {}
    for i, name in enumerate(active):
        statistical = 1.96 * sigma[i]
        half = math.hypot(statistical, shift["half_spread_log"][name] if shift else 0.0)
        value = values[name]
        estimates[name] = ParameterEstimate(nominal[name], value, (value * math.exp(-half), value * math.exp(half)),
                                            TUNABLE[name].unit,
                                            (value * math.exp(-statistical), value * math.exp(statistical)))
    return estimates


def _held_out(drive: LogDrive, calibrated_model, nominal_model, found) -> tuple[dict[str, float], dict]:
    """The calibrated and the nominal twin over the whole log: their fits of the held-out part beside the log's
    own delta's, and the velocity series of the three."""
    v_cal, w_cal = predict(build_twin(calibrated_model), drive, drive.end_s)
    v_nom, w_nom = predict(build_twin(nominal_model), drive, drive.end_s)
    hold = drive.window("holdout") & np.isfinite(v_cal) & np.isfinite(v_nom)
    validation = {
        "fit_v_percent": fit_percent(drive.meas_v[hold], v_cal[hold]),
        "fit_omega_percent": fit_percent(drive.meas_w[hold], w_cal[hold]),
        "nominal_fit_v_percent": fit_percent(drive.meas_v[hold], v_nom[hold]),
        "nominal_fit_omega_percent": fit_percent(drive.meas_w[hold], w_nom[hold]),
        "identified_delta_fit_v_percent": found.validation.get("fit_v_percent", math.nan) if found else math.nan,
        "identified_delta_fit_omega_percent": (found.validation.get("fit_omega_percent", math.nan) if found
                                               else math.nan),
    }
    t = drive.meas_t + drive.t0_s
    series = {"velocity/log/v": (t, drive.meas_v), "velocity/log/omega": (t, drive.meas_w),
              "velocity/nominal/v": (t, v_nom), "velocity/nominal/omega": (t, w_nom),
              "velocity/calibrated/v": (t, v_cal), "velocity/calibrated/omega": (t, w_cal)}
    return validation, series


def _write_model(out_dir, passed: bool, model_path: Path, values, nominal_model, log: RobotLog) -> Path | None:
    if out_dir is None:
        return None
    target = Path(out_dir) / "calibrated_model.xml"
    if not passed:
        target.unlink(missing_ok=True)  # no model of an earlier run may stand beside this run's failed report
        return None
    return write_calibrated_model(model_path, values, nominal_model, target, comment=_provenance(log, values))


def _dead_time_report(reduced: _Reduced, dead_time: DeadTime, shift: dict | None) -> dict:
    found = reduced.found
    return {"estimate": reduced.delay_s, "per_channel": found.dead_time_s if found else None,
            "ci95": ({k: (list(v) if v else None) for k, v in found.dead_time_ci95.items()} if found else None),
            "source": ("given" if dead_time != "auto" else
                       "the reduced model's search on the same log" if found else "none (see notes)"),
            "propagated": (None if shift is None else
                           {"ends_s": shift["ends_s"],
                            "factor": {n: math.exp(h) for n, h in shift["half_spread_log"].items()}})}


#: An estimate within this factor of an end of its range is "at the bound": the fit wanted to go further.
NEAR_BOUND = 1.01
#: The calibrated physics' delta must lie within this of the log's own identified delta, or inside that
#: delta's 95 % interval where the interval is wider (docs/calibration.md: 0.06 % on a twin-made log).
DELTA_AGREEMENT = 0.01
#: The calibrated twin may predict the held-out part worse than the log's own delta by at most this many
#: points of fit (the twin ties delta1 to delta2 through one D gain per wheel; the reduced model does not).
HOLDOUT_MARGIN_POINTS = 2.0


def calibration_checks(estimates: dict[str, ParameterEstimate], delta_calibrated: Delta,
                       found: LogIdentification | None, validation: dict[str, float]) -> list[Check]:
    """The checks a calibration must pass to be a result (docs/calibration.md, "Checks")."""
    checks = []
    for name, p in estimates.items():
        spec = TUNABLE[name]
        at_low = spec.low > 0 and p.estimate <= spec.low * NEAR_BOUND
        at_high = p.estimate >= spec.high / NEAR_BOUND
        checks.append(Check(f"{name} inside its range", not (at_low or at_high),
                            f"{p.estimate:.6g} {p.unit} is at the {'lower' if at_low else 'upper'} end of its range "
                            f"[{spec.low:g}, {spec.high:g}]: the fit pushed it there, so the log wants what this "
                            f"parameter set cannot give (a fixed partner, a missing parameter)"
                            if at_low or at_high else f"{p.estimate:.6g} in [{spec.low:g}, {spec.high:g}]"))
        inside = spec.low <= p.ci95[0] and p.ci95[1] <= spec.high
        checks.append(Check(f"{name} interval inside its range", inside,
                            f"95 % interval [{p.ci95[0]:.5g}, {p.ci95[1]:.5g}] {p.unit}"
                            + ("" if inside else f" leaves the physical range [{spec.low:g}, {spec.high:g}]")))
    if found is not None:
        worst_key, worst, allowed = "", 0.0, DELTA_AGREEMENT
        for key, want in found.result.delta.as_dict().items():
            got = getattr(delta_calibrated, key)
            lo, hi = found.result.ci95[key]
            tolerance = max(DELTA_AGREEMENT, (hi - lo) / (2.0 * abs(want)))
            off = abs(got / want - 1.0)
            if off / tolerance >= worst / allowed:
                worst_key, worst, allowed = key, off, tolerance
        delta_detail = (f"the calibrated physics implies {worst_key} {100 * worst:.2f} % from the log's own "
                        f"(allowed {100 * allowed:.2f} %: 1 % or its 95 % interval)")
        holdout = []
        for channel in ("v", "omega"):
            got, own = validation[f"fit_{channel}_percent"], validation[f"identified_delta_fit_{channel}_percent"]
            if math.isfinite(own):
                holdout.append(Check(f"held-out {channel} fit", got >= own - HOLDOUT_MARGIN_POINTS,
                                     f"{got:.2f} % against {own:.2f} % for the log's own delta (at most "
                                     f"{HOLDOUT_MARGIN_POINTS:g} points worse)"))
        agrees = worst <= allowed
        if not agrees and holdout and all(c.passed for c in holdout):
            # The twin's structure (delta1 tied to delta2 by one D gain per wheel, the rest nominal) cannot take
            # this robot's delta, yet predicts the held-out part as well as that delta does: the best twin of this
            # structure, and said so (the MRCLAM Creates: docs/calibration.md).
            checks.append(Check("delta agrees with the log's", False, delta_detail + "; the twin's structure cannot "
                                "take this robot's delta, but predicts the held-out part as well as it does",
                                fatal=False))
        else:
            checks.append(Check("delta agrees with the log's", agrees, delta_detail))
        checks += holdout
    return checks


@dataclass
class _Fit:
    """One LM fit of the active parameters, from several starts, and its covariance at the best."""

    best: object
    runs: list
    sigma: np.ndarray
    corr: np.ndarray
    evaluator: _Evaluator
    problem: Problem

    @property
    def cost(self) -> float:
        return float(self.best.cost)


def _bounds(active, nominal) -> tuple[np.ndarray, np.ndarray]:
    low = np.array([math.log(TUNABLE[n].low / nominal[n]) if TUNABLE[n].low > 0 else -math.log(1e3) for n in active])
    high = np.array([math.log(TUNABLE[n].high / nominal[n]) for n in active])
    return low, high


def _fit(nominal_model, nominal, active, fixed, drive, pool, identified, starts, rng, progress=None) -> _Fit:
    problem = Problem(nominal_model, tuple(active), tuple(nominal[n] for n in active),
                      {f["name"]: f["value"] for f in fixed}, drive)
    evaluator = _Evaluator(problem, pool)
    x_starts = _starts(active, nominal_model, identified, starts, rng)
    if "battery_V" in active:
        x_starts = _battery_scan(evaluator, active, x_starts, nominal["battery_V"])
    _check_sensitivity(evaluator, active, x_starts[0][1])
    low, high = _bounds(active, nominal)
    runs = []
    if progress is not None:
        progress.start_count(f"fitting {', '.join(active)}" + (f" ({len(fixed)} fixed)" if fixed else ""),
                             len(x_starts), "start")
    for label, x0 in x_starts:
        x0 = np.clip(x0, low + 1e-9, high - 1e-9)
        sol = least_squares(evaluator.fun, x0, jac=evaluator.jac, bounds=(low, high), method="trf",
                            x_scale=1.0, max_nfev=MAX_EVALUATIONS, xtol=1e-6, ftol=1e-9)
        runs.append((label, x0, sol))
        if progress is not None:
            progress.advance(1, f"start {label}: cost {sol.cost:.3g}")
    best = min(runs, key=lambda r: r[2].cost)[2]
    J = evaluator.jac(best.x)
    _check_columns(J, best.fun, active)
    cov, _ = sandwich_covariance(J, best.fun)
    sigma = np.sqrt(np.maximum(np.diag(cov), 0.0))
    corr = cov / np.outer(np.where(sigma > 0, sigma, 1.0), np.where(sigma > 0, sigma, 1.0))
    return _Fit(best, runs, sigma, corr, evaluator, problem)


#: Two ways of fixing one of a tangled set whose costs differ by less than this (relative) fit the log equally
#: well; the prior then decides.
TIE_COST = 1e-3


def _fix_one(fit, active, fixed, candidates, nominal, why: str) -> tuple[_Fit, list[dict]]:
    """Fix one of a tangled set at its nominal value: each candidate in turn, the rest refitted; the one whose
    nominal value the log contradicts least wins: the lowest cost, and among costs within TIE_COST, the fit
    whose other estimates stay closest to their nominal values. Never the order the parameters were named in."""
    trials = []
    for name, partner, corr in candidates:
        entry = {"name": name, "value": nominal[name], "partner": partner, "correlation": corr}
        try:
            outcome = fit([n for n in active if n != name], [*fixed, entry])
        except ConfigError:
            continue  # fixing this one leaves a set the log cannot identify: not a way out
        prior = float(np.sum(np.asarray(outcome.best.x) ** 2))
        trials.append((outcome.cost, prior, name, entry, outcome))
    if not trials:
        raise ParameterError("params", f"{', '.join(c[0] for c in candidates)}: {why}, and fixing any one of "
                                       f"them leaves a set this log does not identify; leave them out")
    lowest = min(t[0] for t in trials)
    tied = [t for t in trials if t[0] <= lowest * (1 + TIE_COST)]
    cost, prior, name, entry, outcome = min(tied, key=lambda t: (t[1], t[2]))
    others = [t for t in trials if t[2] != name]
    if len(tied) > 1:
        choice = ("fixing it fits the log as well as fixing " + " or ".join(t[2] for t in tied if t[2] != name)
                  + f" and keeps the fitted values closest to nominal (sum of squared log-deviations {prior:.3g})")
    elif others:
        choice = ("fixing it fits the log best (cost " + f"{cost:.4g} against "
                  + ", ".join(f"{t[0]:.4g} fixing {t[2]}" for t in others) + ")")
    else:
        choice = "fixing any other leaves a set this log does not identify"
    entry["reason"] = f"{why} with {entry['partner']}; fixed at its nominal value: {choice}"
    return outcome, [*fixed, entry]


def _dead_time_shift(log, found, delay, fit_end, step_s, problem, x_best, pool) -> dict | None:
    """How far the estimates move when the held dead time moves to the ends of its 95 % interval (the mean of
    the two channels' intervals, to whole physics steps): {name: half the spread in log-parameter}, or None
    when the dead time was given or its interval is unknown."""
    if found is None:
        return None
    intervals = [ci for ci in found.dead_time_ci95.values() if ci]
    if len(intervals) != len(found.dead_time_ci95) or not intervals:
        return None
    ends = [round(float(np.mean([ci[k] for ci in intervals])) / step_s) * step_s for k in (0, 1)]
    low, high = _bounds(problem.names, dict(zip(problem.names, problem.nominal, strict=True)))
    moved = []
    for end in ends:
        if abs(end - delay) < 0.5 * step_s:
            moved.append(np.asarray(x_best, dtype=float))
            continue
        shifted = dataclasses.replace(problem, drive=LogDrive.from_log(log, max(end, 0.0), step_s, fit_end))
        ev = _Evaluator(shifted, pool)
        sol = least_squares(ev.fun, np.clip(x_best, low + 1e-9, high - 1e-9), jac=ev.jac, bounds=(low, high),
                            method="trf", max_nfev=MAX_EVALUATIONS // 2, xtol=1e-6, ftol=1e-9)
        moved.append(np.asarray(sol.x))
    half = np.abs(moved[1] - moved[0]) / 2.0
    return {"ends_s": ends, "half_spread_log": dict(zip(problem.names, map(float, half), strict=True))}


def _starts(names, nominal_model, identified: Delta | None, n: int, rng) -> list[tuple[str, np.ndarray]]:
    out = [("from the log's delta", _delta_start(names, nominal_model, identified))] if identified else []
    out.append(("nominal", np.zeros(len(names))))
    while len(out) < n:
        out.append((f"random {len(out)}", rng.normal(0.0, 0.3, len(names))))
    return out[:n]


def _check_columns(J: np.ndarray, r: np.ndarray, names) -> None:
    scale = np.linalg.norm(r) + 1e-12
    for i, name in enumerate(names):
        # a 1 % change that moves no prediction by more than rounding: the log cannot see it
        if np.linalg.norm(J[:, i]) * FD_STEP < 1e-9 * scale:
            raise ParameterError("params", f"{name}: this log does not identify it (a {100 * FD_STEP:g} % change "
                                           f"in it changes no prediction{_why_blind(name)}); leave it out")


def _check_sensitivity(evaluator: _Evaluator, names, x0: np.ndarray) -> None:
    """Before any fit: a parameter the log cannot see at the first start (the battery of a log that never
    saturates) is refused at the cost of one Jacobian, not after the fits."""
    _check_columns(evaluator.jac(x0), evaluator.fun(x0), names)


#: The battery scan's voltages [V]: the Kobuki pack's range, 9.6 to 16.8 V (turtlebot2-parameters.md).
BATTERY_SCAN_V = (9.6, 10.8, 12.0, 13.2, 14.4, 15.6, 16.8)


def _battery_scan(evaluator: _Evaluator, names, x_starts, nominal_V: float):
    """The battery acts only where a motor saturates, so the cost is flat in it above the log's highest demand
    and a start there never moves. Each start takes the scanned voltage of lowest cost (ties: the nominal one)."""
    i = list(names).index("battery_V")
    out = []
    for label, x in x_starts:
        costs = []
        for volts in BATTERY_SCAN_V:
            trial = np.array(x, dtype=float)
            trial[i] = math.log(volts / nominal_V)
            r = residuals(evaluator.problem, trial)
            costs.append(float(r @ r))
        if np.ptp(costs) == 0.0:  # never saturates over the pack's range: the sensitivity check refuses it
            out.append((label, x))
            continue
        # The plateau starts at the lowest voltage that no longer saturates; the optimum lies below it, above the
        # scanned voltage before it: a bounded 1-D search there, to 10 mV.
        plateau = min(costs[-1], min(costs))
        first_flat = next(k for k, c in enumerate(costs) if c <= plateau * (1 + 1e-9))
        low = BATTERY_SCAN_V[max(first_flat - 1, 0)]
        high = BATTERY_SCAN_V[first_flat]

        def cost_at(volts, x=x):
            trial = np.array(x, dtype=float)
            trial[i] = math.log(volts / nominal_V)
            r = residuals(evaluator.problem, trial)
            return float(r @ r)

        found = minimize_scalar(cost_at, bounds=(low, high), method="bounded", options={"xatol": 0.01})
        scanned = np.array(x, dtype=float)
        scanned[i] = math.log(float(found.x) / nominal_V)
        out.append((label, scanned))
    return out


def _why_blind(name: str) -> str:
    return {"battery_V": ": the motors never reach the battery's voltage over the log"}.get(name, "")


class _no_pool:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def _provenance(log: RobotLog, values: dict[str, float]) -> str:
    fitted = ", ".join(f"{k} = {v:.6g}" for k, v in values.items())
    return f"Calibrated by `twin calibrate` to {log.source}: {fitted}."


def write_calibrated_model(model_path: Path, values: dict[str, float], nominal_model, target: Path,
                           comment: str = "") -> Path:
    """The source MJCF with the calibrated values, as one self-contained file (atomically)."""
    spec = read_spec(Path(model_path))
    remove_drive(spec)
    spec_edit(values, nominal_model)(spec)
    spec.compile()
    xml = spec.to_xml()
    if comment:
        xml = xml.replace("<mujoco", f"<!-- {comment} -->\n<mujoco", 1)
    return write_text(target, xml)




def check_output_folder(out_dir: str | Path) -> Path:
    """Refuse, before the fit, a folder that cannot be written."""
    out = Path(out_dir)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".twin-calibrate-{os.getpid()}.probe"
        probe.write_text("")
        probe.unlink()
        if created:
            out.rmdir()  # made again when the results are written: a failed fit leaves nothing behind
    except OSError as exc:
        raise ParameterError("out_dir", f"{out}: cannot be written ({exc.strerror or exc})") from None
    return out

