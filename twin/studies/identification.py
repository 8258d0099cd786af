"""The ``twin identify`` job as a Python API: excite (or load), fit, validate, compare.

The identifier itself (twin/reduced/identify.py) is pure numerics; this module wires it
to the twin or to a user's CSV and returns one result object that the CLI, the
JSON, the YAML file and the recording all consume.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.errors import ParameterError
from twin.io.bags import LogSource, command_timeout_text, read_log
from twin.io.config import check_range
from twin.limits import MAX_DURATION_S, MAX_SEED, MAX_STARTS, MIN_IDENTIFICATION_DURATION_S
from twin.reduced.events import RobotLog
from twin.reduced.excitation import ExcitationKind, ExcitationSpec
from twin.reduced.firstorder import Measurement
from twin.reduced.identify import (
    CHANNELS,
    IdentificationResult,
    Validation,
    identify,
    predict,
    relative_difference,
    validate,
)
from twin.reduced.logfit import ChannelData, DeadTime, LogIdentification, identify_log
from twin.reduced.model import DELTA_KEYS, PAPER_TABLE2_DELTA, Delta, Form
from twin.reduced.record import VelocityRecord
from twin.robot.sim import Twin
from twin.studies.excitation_run import run_excitation

#: With --data, the last part of the record is held out for validation.
HOLDOUT_FRACTION = 0.3
#: A dead time given instead of searched [s].
MAX_FIXED_DEAD_TIME_S = 1.0


@dataclass
class IdentifyReport:
    result: IdentificationResult
    validation: Validation
    fit_record: VelocityRecord
    validation_record: VelocityRecord
    delta_analytic: Delta | None
    source: dict
    timings_s: dict = field(default_factory=dict)
    excitation_runs: dict = field(default_factory=dict)
    """name -> twin.studies.excitation_run.ExcitationRun, for twin runs (ground truth for diagnosis)."""
    form: Form = "eq21"
    """How the comparison prints delta (twin.reduced.model.Form); the result itself is always eq21."""

    def as_dict(self) -> dict:
        r = self.result.as_dict()
        out = {}
        if self.delta_analytic is not None:
            out["delta_analytic"] = self.delta_analytic.as_dict()
        out.update({
            "starts": r["starts"],
            "mean": r["mean"],
            "variance": r["variance"],
            "std": r["std"],
            "status_counts": r["status_counts"],
            "consensus_starts": r["consensus_starts"],
            "ci95": r["ci95"],
            "ci_method": r["ci_method"],
            "noise_model": r["noise_model"],
            "validation": self.validation.as_dict(),
            "correlation": r["correlation"],
            "equation_error": r["equation_error"],
            "delta_paper_table2": PAPER_TABLE2_DELTA.as_dict(),
            "form": self.form,
            "delta_in_form": self.result.delta.in_form(self.form).as_dict(),
            "relative_difference": self.comparison(),
            "warnings": r["warnings"],
            "measurement": r["measurement"],
            "source": self.source,
            "timings_s": self.timings_s,
        })
        return out

    def tables(self) -> str:
        """The Table-2-shaped table and the comparison, as the terminal prints them."""
        return format_table2(self) + "\n\n" + format_comparison(self)

    def series(self) -> dict:
        """part (fit, validation) -> channel (v, omega) -> {measured, predicted, command: (t [s], values)}."""
        out = {}
        for part, record in (("fit", self.fit_record), ("validation", self.validation_record)):
            v_hat, w_hat = predict(record, self.result.delta, self.result.measurement)
            out[part] = {key: {"measured": (record.t, meas), "predicted": (record.t[1:], pred),
                               "command": (record.t, cmd)}
                         for key, meas, cmd, pred in (("v", record.v, record.v_cmd, v_hat),
                                                      ("omega", record.omega, record.omega_cmd, w_hat))}
        return out

    def comparison(self) -> dict:
        """Relative differences of the four numbers as ``form`` prints them (Table 2 as printed)."""
        mine = self.result.delta.in_form(self.form)
        out = {"identified_vs_paper": relative_difference(mine, PAPER_TABLE2_DELTA)}
        if self.delta_analytic is not None:
            out["identified_vs_analytic"] = relative_difference(mine, self.delta_analytic.in_form(self.form))
        return out


def identify_twin(model_path=None, *, starts: int = 4, seed: int = 0, duration_s: float = 60.0,
                  signal: ExcitationKind = "multisine", validation_signal: ExcitationKind = "steps",
                  measurement: Measurement = "mean",
                  twin=None) -> IdentifyReport:
    """Excite the twin, identify from its odometry, validate on another signal and seed."""
    if signal == validation_signal:
        raise ParameterError("validation_signal", f"must differ from the fitted signal ({signal}) to be held out")
    check_range("duration_s", duration_s, MIN_IDENTIFICATION_DURATION_S, MAX_DURATION_S)
    check_range("starts", starts, 1, MAX_STARTS)
    check_range("seed", seed, 0, MAX_SEED)
    tic = time.perf_counter()
    twin = twin or Twin.load(model_path)
    fit_spec = ExcitationSpec(kind=signal, duration_s=duration_s, seed=seed)
    val_spec = ExcitationSpec(kind=validation_signal, duration_s=duration_s, seed=seed + 1)
    fit_run = run_excitation(twin, fit_spec)
    val_run = run_excitation(twin, val_spec)
    t_sim = time.perf_counter() - tic
    result = identify(fit_run.record, starts=starts, seed=seed, measurement=measurement)
    t_fit = time.perf_counter() - tic - t_sim
    validation = validate(val_run.record, result.delta, measurement)
    profile = getattr(twin, "profile", None)
    source = {"kind": "identified", "model": str(twin.model.path),
              "drive_profile": "paper" if profile is None else "kobuki", "excitation": signal, "seed": seed,
              "duration_s": duration_s, "validation_excitation": validation_signal,
              "validation_seed": seed + 1, "measurement": measurement}
    return IdentifyReport(result, validation, fit_run.record, val_run.record, twin.model.delta, source,
                          {"excitation_runs": t_sim, "fit": t_fit, "total": time.perf_counter() - tic},
                          {"fit": fit_run, "validation": val_run})


@dataclass
class LogValidation:
    fit_v_percent: float
    fit_omega_percent: float

    def as_dict(self) -> dict:
        return {"fit_v_percent": self.fit_v_percent, "fit_omega_percent": self.fit_omega_percent}


@dataclass
class LogIdentifyReport(IdentifyReport):
    """``twin identify --data``: a robot's log, its dead time, its segments and the held-out fit."""

    log: RobotLog | None = None
    found: LogIdentification | None = None

    def as_dict(self) -> dict:
        out = super().as_dict()
        f = self.found
        out.update({
            "dead_time_s": dict(f.dead_time_s),
            "dead_time_ci95": {k: (list(v) if v is not None else None) for k, v in f.dead_time_ci95.items()},
            "validation_without_dead_time": f.validation_without_dead_time,
            "measurement_evidence": f.measurement_evidence,
            "data": {**{k: self.log.meta.get(k) for k in ("path", "format", "cmd_topic", "odom_topic", "time_source",
                                                          "n_cmd", "n_odom", "command_timeout_s")},
                     "duration_s": self.log.duration_s,
                     "segments": [{"start_s": s.start_s, "end_s": s.end_s, "samples": s.n} for s in f.segments],
                     "gaps": [{"stream": g[0], "at_s": g[1], "length_s": g[2]} for g in f.gaps],
                     "fit_end_s": f.fit_end_s, "measurement": f.measurement},
        })
        return out

    def tables(self) -> str:
        f = self.found
        lines = [super().tables(), ""]
        meta = self.log.meta
        lines.append(f"log: {meta.get('path')} ({meta.get('format')}), commands {meta.get('cmd_topic')} "
                     f"({meta.get('n_cmd')}), odometry {meta.get('odom_topic')} ({meta.get('n_odom')}), "
                     f"time from {meta.get('time_source')}")
        lines.append(command_timeout_text(self.log.timeout_s))
        lines.append(f"segments: {len(f.segments)} ({len(f.gaps)} gaps over the limit); fitted up to "
                     f"{f.fit_end_s:.2f} s, held out after; measurement model: {f.measurement} "
                     f"({self.source.get('measurement_chosen', 'given')})")
        for name, value in f.dead_time_s.items():
            ci = f.dead_time_ci95[name]
            interval = f" (95 % CI {1e3 * ci[0]:.1f} .. {1e3 * ci[1]:.1f} ms)" if ci else " (given)"
            lines.append(f"dead time {name}: {1e3 * value:.1f} ms{interval}")
        if f.validation_without_dead_time:
            w = f.validation_without_dead_time
            lines.append(f"held-out fit without dead time: v {w['fit_v_percent']:.2f} %, "
                         f"omega {w['fit_omega_percent']:.2f} %")
        ev = f.measurement_evidence
        if ev:
            better = min(ev, key=ev.get)
            lines.append("measurement models: residual sum of squares " + ", ".join(
                f"{k} {v:.4g}" for k, v in ev.items()) + f": the data prefer '{better}'")
        return "\n".join(lines)

    def series(self) -> dict:
        f, delta = self.found, self.result.delta
        fit = [s for s in f.segments if s.end_s <= f.fit_end_s + 1e-9]
        hold = [s for s in f.segments if s.start_s >= f.fit_end_s - 1e-9]
        out = {}
        for part, segments in (("fit", fit), ("validation", hold)):
            out[part] = {}
            for name, _, _, keys in CHANNELS:
                data = ChannelData(self.log, name, segments, f.measurement)
                if not data.parts:
                    continue
                predicted = data.residuals(f.dead_time_s[name], getattr(delta, keys[0]), getattr(delta, keys[1]))
                predicted = predicted + data.target
                t_pred = np.concatenate([t[1:] for t, _ in data.parts])
                t_meas = np.concatenate([t for t, _ in data.parts])
                measured = np.concatenate([y for _, y in data.parts])
                c = self.log.commands
                out[part][name] = {"measured": (t_meas, measured), "predicted": (t_pred, predicted),
                                   "command": (c.t_s, c.channel(name))}
        return out


def default_measurement(log: RobotLog) -> Measurement:
    """The model the log itself records (a two-stream CSV's header, twin/io/streamcsv.py); else interval means
    for Kobuki odometry (the twin's, or a child frame base_footprint), instants otherwise."""
    if log.meta.get("measurement") is not None:
        return log.meta["measurement"]
    return "mean" if log.meta.get("kobuki_odometry") else "instant"


def identify_data(source: LogSource | str | Path, *, starts: int = 4, seed: int = 0,
                  measurement: Measurement | None = None, dead_time: DeadTime = "auto") -> LogIdentifyReport:
    """Identify delta and the dead time from a robot's log (CSV or bag; a path reads it with LogSource's
    defaults); the last 30 % is held out."""
    source = LogSource.of(source)
    check_range("starts", starts, 1, MAX_STARTS)
    check_range("seed", seed, 0, MAX_SEED)
    if dead_time != "auto":
        check_range("dead_time_s", float(dead_time), 0.0, MAX_FIXED_DEAD_TIME_S)
    tic = time.perf_counter()
    log = read_log(source)
    t_read = time.perf_counter() - tic
    chosen = measurement or default_measurement(log)
    found = identify_log(log, starts=starts, seed=seed, measurement=chosen, dead_time=dead_time,
                         holdout_fraction=HOLDOUT_FRACTION)
    validation = LogValidation(found.validation.get("fit_v_percent", float("nan")),
                               found.validation.get("fit_omega_percent", float("nan")))
    source = {"kind": "identified", "data": str(source.path), "seed": seed, "measurement": chosen,
              "measurement_chosen": "given" if measurement else (
                  "recorded in the log" if log.meta.get("measurement") else "default for this odometry"),
              "dead_time": "searched" if dead_time == "auto" else "given", "dead_time_s": found.dead_time_s}
    total = time.perf_counter() - tic
    return LogIdentifyReport(found.result, validation, None, None, None, source,
                             {"read": t_read, "fit": total - t_read, "total": total}, log=log, found=found)


# --------------------------------------------------------------------- tables
def format_table2(report: IdentifyReport) -> str:
    """Shaped like the paper's Table 2: per start, the start and identified values and the time."""
    res = report.result
    head = (f"{'No. of test':<12}{'':<18}" + "".join(f"{k:>11}" for k in DELTA_KEYS) + f"{'time [ms]':>11}{'iter':>6}"
            + f"  {'status'}")
    lines = [head, "-" * len(head)]
    for i, s in enumerate(res.starts, start=1):
        lines.append(f"{i:<12}{'start values':<18}" + "".join(f"{x:>11.4f}" for x in s.start.as_array()))
        lines.append(f"{'':<12}{'identified values':<18}" + "".join(f"{x:>11.4f}" for x in s.identified.as_array())
                     + f"{s.seconds * 1e3:>11.2f}{s.iterations:>6}  {_status_cell(s)}")
    mean_ms = 1e3 * sum(s.seconds for s in res.starts) / len(res.starts)
    lines.append("-" * len(head))
    counts = ", ".join(f"{k} {n}" for k, n in res.consensus.items())
    lines.append(
        f"{'Consensus (' + counts + ')':<30}"
        + "".join(f"{x:>11.4f}" for x in res.delta.as_array())
        + f"{mean_ms:>11.2f}"
    )
    lines.append(f"{'Variance':<30}" + "".join(f"{x:>11.2e}" for x in res.variance.as_array()))
    lines.append(f"{'Standard deviation':<30}" + "".join(f"{x:>11.2e}" for x in res.std.as_array()))
    lines.append(f"{'95 % CI half-width':<30}" + "".join(f"{(res.ci95[k][1] - res.ci95[k][0]) / 2:>11.2e}"
                                                         for k in DELTA_KEYS))
    return "\n".join(lines)


def _status_cell(start) -> str:
    if start.status == "converged":
        return "converged"
    return ", ".join(f"{k}: {v}" for k, v in start.channel_status.items() if v != "converged")


def format_comparison(report: IdentifyReport) -> str:
    res = report.result
    form = report.form
    # Every row in eq21, the project's form; Table 2's printed numbers read in the chosen form.
    rows = [("identified (consensus)", res.delta), ("equation error", res.equation_error)]
    if report.delta_analytic is not None:
        rows.append(("analytic (twin model)", report.delta_analytic))
    rows.append(("paper Table 2", Delta.from_form(PAPER_TABLE2_DELTA.as_array(), form)))
    lines = []
    if form != "eq21":
        lines.append("delta as eq. (5) prints it (dw/dt = -delta4 w + w_d/delta2: tau_w = 1/delta4, gain_w = "
                     "1/(delta2 delta4)); Table 2's numbers read the same way")
    head = (f"{'':<26}" + "".join(f"{k:>11}" for k in DELTA_KEYS)
            + f"{'tau_v [s]':>11}{'tau_w [s]':>11}{'gain_v':>9}{'gain_w':>9}")
    lines += [head, "-" * len(head)]
    for name, d in rows:
        if d is None:
            continue
        lines.append(f"{name:<26}" + "".join(f"{x:>11.4f}" for x in d.in_form(form).as_array())
                     + f"{d.time_constant_v_s:>11.4f}{d.time_constant_omega_s:>11.4f}{d.gain_v:>9.3f}"
                     f"{d.gain_omega:>9.3f}")
    for name, diff in report.comparison().items():
        label = "rel. diff " + name.split("_vs_")[1]
        lines.append(f"{label:<26}" + "".join(f"{100 * diff[k]:>10.2f}%" for k in DELTA_KEYS))
    v = report.validation
    lines += ["", f"held-out fit: v {v.fit_v_percent:.2f} %, omega {v.fit_omega_percent:.2f} %"]
    corr = res.correlation
    lines.append(f"correlation: delta1-delta3 {corr[0, 2]:+.3f}, delta2-delta4 {corr[1, 3]:+.3f}")
    for note in res.warnings:
        lines.append(f"warning: {note}")
    return "\n".join(lines)
