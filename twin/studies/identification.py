"""The ``twin identify`` job as a Python API: excite (or load), fit, validate, compare.

The identifier itself (twin/reduced/identify.py) is pure numerics; this module wires it
to the twin or to a user's CSV and returns one result object that the CLI, the
JSON, the YAML file and the recording all consume.
"""

from __future__ import annotations

import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.errors import ParameterError
from twin.io.bags import LogSource, command_timeout_text, read_log
from twin.io.config import check_range
from twin.io.provenance import provenance, provenance_line
from twin.limits import MAX_DURATION_S, MAX_SEED, MAX_STARTS, MIN_IDENTIFICATION_DURATION_S
from twin.reduced.events import RobotLog
from twin.reduced.excitation import ExcitationKind, ExcitationSpec
from twin.reduced.firstorder import Measurement
from twin.reduced.identify import (
    CHANNELS,
    IdentificationResult,
    Validation,
    fit_percent,
    identify,
    predict,
    relative_difference,
    validate,
)
from twin.reduced.logfit import GAP_LIMIT_S, ChannelData, DeadTime, LogIdentification, identify_log
from twin.reduced.model import DELTA_KEYS, PAPER_TABLE2_DELTA, Delta, Form
from twin.reduced.record import VelocityRecord
from twin.robot.sim import Twin
from twin.studies.excitation_run import run_excitation

#: With --data, the last part of the record is held out for validation.
HOLDOUT_FRACTION = 0.3
#: A dead time given instead of searched [s].
MAX_FIXED_DEAD_TIME_S = 1.0
#: A command whose standard deviation is below this fraction of its RMS holds one level (a constant speed with
#: small corrections): the channel is barely excited there, and a fit% over it measures noise about that level.
BARELY_EXCITED_VARIATION = 0.1
#: A held-out fit this many points below the fitted part's is a warning: the model predicts less than it fitted.
HELD_OUT_SHORTFALL_POINTS = 2.0
#: Two measurement models whose residual sums of squares differ by less than this fraction fit alike.
MEASUREMENT_TIE_RELATIVE = 0.01
#: Why the paper's Table 2 is no yardstick for a fit here (docs/model.md, "Table 2 under the paper's two
#: equations"); the printed line adds this fit's own numbers.
TABLE2_REASON = ("Table 2 is the paper's own laboratory fit, whose delta3, delta4 < 1 no Appendix-1 physics with "
                 "positive parameters gives (docs/model.md, \"Table 2 under the paper's two equations\"): a "
                 "difference of robots and readings of eq. (5), not a failure of this fit")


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
            "provenance": self.provenance(),
            "reading": self.reading(),
            "timings_s": self.timings_s,
        })
        return out

    def tables(self) -> str:
        """The Table-2-shaped table, the comparison and their reading, as the terminal prints them."""
        return self.tables_before_reading() + "\n\n" + format_reading(self)

    def tables_before_reading(self) -> str:
        return format_table2(self) + "\n\n" + format_comparison(self)

    # ------------------------------------------------------------ provenance and reading
    def provenance(self) -> dict:
        """Where the data and delta came from (twin.io.provenance)."""
        s = self.source
        return provenance(model=s.get("model"), scenario=s.get("scenario"), drive_profile=s.get("drive_profile"),
                          delta_source=f"identified here from the twin's {s['excitation']} excitation (seed "
                                       f"{s['seed']}, {s['duration_s']:g} s; held out: {s['validation_excitation']}, "
                                       f"seed {s['validation_seed']})")

    def provenance_text(self) -> str:
        return provenance_line(self.provenance())

    def held_out_text(self) -> str:
        s = self.source
        return f"the twin's {s['validation_excitation']} excitation, seed {s['validation_seed']}"

    def fit_parts(self) -> dict[str, dict[str, float]]:
        """Per channel, the fit [%] on the held-out part and on the fitted part (the fit's own data)."""
        fitted = validate(self.fit_record, self.result.delta, self.result.measurement)
        v = self.validation
        return {"v": {"held_out_percent": v.fit_v_percent, "fitted_part_percent": fitted.fit_v_percent},
                "omega": {"held_out_percent": v.fit_omega_percent, "fitted_part_percent": fitted.fit_omega_percent}}

    def commands(self) -> dict[str, dict[str, np.ndarray]]:
        """Per part (fitted, held_out), per channel, the command in force at each measurement instant."""
        return {part: {"v": record.v_cmd[:-1], "omega": record.omega_cmd[:-1]}
                for part, record in (("fitted", self.fit_record), ("held_out", self.validation_record))}

    def reading(self) -> dict:
        """What the tables mean, as data (``--json`` ``reading``; docs/identification.md): the fits and what they
        measure, how much each channel's command varied, the starts' spread beside the statistical interval, and
        the Table 2 comparison with its reason. ``notes`` are the lines printed under the tables."""
        res = self.result
        fits = self.fit_parts()
        excitation = {part: {name: command_variation(u) for name, u in channels.items()}
                      for part, channels in self.commands().items()}
        excitation = {name: {part: excitation[part][name] for part in excitation} for name in ("v", "omega")}
        half = {k: (res.ci95[k][1] - res.ci95[k][0]) / 2 for k in DELTA_KEYS}
        mine, paper = self.result.delta.in_form(self.form), Delta.from_form(PAPER_TABLE2_DELTA.as_array(), self.form)
        ratio = {"v": paper.time_constant_v_s / mine.time_constant_v_s,
                 "omega": paper.time_constant_omega_s / mine.time_constant_omega_s}
        out = {
            "fit": {"definition": "100 (1 - |y - y_hat| / |y - mean(y)|), y the measured velocity, y_hat the reduced "
                                  "model's prediction from the commands alone",
                    "held_out": self.held_out_text(), **fits},
            "excitation": {"barely_excited_below": BARELY_EXCITED_VARIATION, **excitation},
            "uncertainty": {"spread_across_starts_std": res.std.as_dict(), "ci95_half_width": half,
                            "ci95_half_width_percent": {k: 100 * half[k] / getattr(res.delta, k) for k in DELTA_KEYS},
                            "ci_method": res.ci_method, "converged_starts": dict(res.consensus),
                            "starts": len(res.starts)},
            "table2": {"relative_difference": self.comparison()["identified_vs_paper"],
                       "time_constant_ratio": ratio, "reason": TABLE2_REASON},
        }
        if self.delta_analytic is not None:
            diff = relative_difference(res.delta, self.delta_analytic)
            outside = [k for k in DELTA_KEYS if abs(getattr(res.delta, k) - getattr(self.delta_analytic, k)) > half[k]]
            out["analytic"] = {"relative_difference": diff, "outside_ci95": outside}
        out["notes"] = reading_notes(self, out)
        return out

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


def excitation_specs(signal: ExcitationKind, validation_signal: ExcitationKind, duration_s: float, starts: int,
                     seed: int) -> tuple[ExcitationSpec, ExcitationSpec]:
    """The fitted and the held-out excitation of :func:`identify_twin` (the held-out one on the next seed), its
    settings checked."""
    if signal == validation_signal:
        raise ParameterError("validation_signal", f"must differ from the fitted signal ({signal}) to be held out")
    check_range("duration_s", duration_s, MIN_IDENTIFICATION_DURATION_S, MAX_DURATION_S)
    check_range("starts", starts, 1, MAX_STARTS)
    check_range("seed", seed, 0, MAX_SEED)
    return (ExcitationSpec(kind=signal, duration_s=duration_s, seed=seed),
            ExcitationSpec(kind=validation_signal, duration_s=duration_s, seed=seed + 1))


def identify_twin(model_path=None, *, starts: int = 4, seed: int = 0, duration_s: float = 60.0,
                  signal: ExcitationKind = "multisine", validation_signal: ExcitationKind = "steps",
                  measurement: Measurement = "mean",
                  twin=None, scenario: str | Path | None = None) -> IdentifyReport:
    """Excite the twin, identify from its odometry, validate on another signal and seed. ``scenario`` names the
    file ``twin`` was built from, for the provenance."""
    fit_spec, val_spec = excitation_specs(signal, validation_signal, duration_s, starts, seed)
    tic = time.perf_counter()
    twin = twin or Twin.load(model_path)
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
              "validation_seed": seed + 1, "measurement": measurement,
              "scenario": None if scenario is None else str(scenario)}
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

    def provenance(self) -> dict:
        return provenance(model=None, scenario=None, drive_profile=None, log=self.log.meta.get("path"),
                          delta_source=f"identified here from the log's first {100 * (1 - HOLDOUT_FRACTION):.0f} %")

    def held_out_text(self) -> str:
        return (f"the last {100 * HOLDOUT_FRACTION:.0f} % of the log (t >= {self.found.fit_end_s:.2f} s), which the "
                f"fit did not see")

    def _parts(self) -> dict[str, list]:
        f = self.found
        return {"fitted": [s for s in f.segments if s.end_s <= f.fit_end_s + 1e-9],
                "held_out": [s for s in f.segments if s.start_s >= f.fit_end_s - 1e-9]}

    def fit_parts(self) -> dict[str, dict[str, float]]:
        f, delta = self.found, self.result.delta
        out = {}
        for name, _, _, keys in CHANNELS:
            data = ChannelData(self.log, name, self._parts()["fitted"], f.measurement)
            predicted = data.residuals(f.dead_time_s[name], getattr(delta, keys[0]), getattr(delta, keys[1]))
            out[name] = {"held_out_percent": self.validation.as_dict()[f"fit_{name}_percent"],
                         "fitted_part_percent": fit_percent(data.target, predicted + data.target)}
        return out

    def commands(self) -> dict[str, dict[str, np.ndarray]]:
        m = self.log.measurements
        out = {}
        for part, segments in self._parts().items():
            keep = np.zeros(m.t_s.size, dtype=bool)
            for seg in segments:
                keep |= (m.t_s >= seg.start_s) & (m.t_s <= seg.end_s)
            out[part] = held_commands(self.log, keep)
        return out

    def tables_before_reading(self) -> str:
        f = self.found
        lines = [super().tables_before_reading(), ""]
        meta = self.log.meta
        lines.append(log_text(meta))
        lines.append(command_timeout_text(self.log.timeout_s))
        gaps = len(f.gaps)
        split = (f"{gaps} gap{'' if gaps == 1 else 's'} of over {GAP_LIMIT_S:g} s in a stream split the log" if gaps
                 else f"no gap of over {GAP_LIMIT_S:g} s in either stream")
        lines.append(f"segments: {len(f.segments)} ({split}; fitted up to {f.fit_end_s:.2f} s, held out after, each "
                     f"part simulated from its own first sample); measurement model: {f.measurement} "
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
            lines.append(measurement_evidence_text(ev))
        return lines[0] + "\n\n" + wrapped(lines[2:])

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
    lines.append(f"{'Mean of the converged starts':<30}" + "".join(f"{x:>11.4f}" for x in res.delta.as_array())
                 + f"{mean_ms:>11.2f}")
    lines.append(f"{'Variance across starts':<30}" + "".join(f"{x:>11.2e}" for x in res.variance.as_array()))
    lines.append(f"{'Std. deviation across starts':<30}" + "".join(f"{x:>11.2e}" for x in res.std.as_array()))
    lines.append(f"{'95 % CI half-width (stat.)':<30}" + "".join(f"{(res.ci95[k][1] - res.ci95[k][0]) / 2:>11.2e}"
                                                                 for k in DELTA_KEYS))
    counts = ", ".join(f"{n} of {len(res.starts)} ({k})" for k, n in res.consensus.items())
    lines.append(wrapped([f"converged starts per channel: {counts}; the spread across them says they reached one "
                          f"minimum, the 95 % CI ({res.ci_method}) is delta's statistical uncertainty"]))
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
        rows.append(("analytic (model physics)", report.delta_analytic))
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
    corr = res.correlation
    lines.append("")
    lines.append(wrapped([f"correlation of the estimates: delta1-delta3 {corr[0, 2]:+.3f}, delta2-delta4 "
                          f"{corr[1, 3]:+.3f} (near +/-1: the channel's inertia and gain cannot be told apart)"]))
    lines += [wrapped([f"warning: {note}"]) for note in res.warnings]
    return "\n".join(lines)


# --------------------------------------------------------------------- reading
def command_variation(u: np.ndarray) -> dict:
    """How much a command varies about its level: mean, standard deviation, RMS, their ratio std/RMS (0 for a
    constant command, 1 for one about zero) and whether that is below BARELY_EXCITED_VARIATION; None for no
    samples."""
    u = np.asarray(u, dtype=float)
    if not u.size:  # no samples (a log with nothing held out): nothing to say
        return {"command_mean": None, "command_std": None, "command_rms": None, "variation": None,
                "barely_excited": False}
    rms, std = float(np.sqrt(np.mean(u ** 2))), float(np.std(u))
    variation = std / rms if rms > 0 else 0.0
    return {"command_mean": float(np.mean(u)), "command_std": std, "command_rms": rms, "variation": variation,
            "barely_excited": bool(variation < BARELY_EXCITED_VARIATION)}


def held_commands(log: RobotLog, keep: np.ndarray) -> dict[str, np.ndarray]:
    """Per channel, the last command sent before each measurement instant that ``keep`` selects (0 before the
    first): what the robot was asked to do at the samples a fit compares."""
    c, m = log.commands, log.measurements
    which = np.searchsorted(c.t_s, m.t_s[keep], side="right") - 1
    return {name: np.where(which >= 0, c.channel(name)[np.clip(which, 0, None)], 0.0) for name in ("v", "omega")}


def barely_excited_notes(excitation: dict[str, dict], fits: dict[str, float], where: str) -> list[str]:
    """The warning for each channel whose command held one level in ``where`` (command_variation's per channel)
    and whose fit [%] there (``fits``) therefore says little."""
    lines = []
    for name, held in excitation.items():
        if held["barely_excited"]:
            lines.append(f"warning: {name} is barely excited in {where}: its command varies by "
                         f"{100 * held['variation']:.1f} % of its level (std {held['command_std']:.3g} about "
                         f"{held['command_mean']:.3g} {UNITS[name]}; under {100 * BARELY_EXCITED_VARIATION:g} % counts "
                         f"as barely), so the measured {name} there is mostly noise about one level and its fit "
                         f"({fits[name]:.1f} %) says little about the model: judge it by its 95 % intervals, or hold "
                         f"out a part where the command moves")
    return lines


def _signed_percent(values: dict, digits: int = 0) -> str:
    return ", ".join(f"{100 * values[k]:+.{digits}f} %" for k in DELTA_KEYS)


UNITS = {"v": "m/s", "omega": "rad/s"}


def reading_notes(report: IdentifyReport, reading: dict) -> list[str]:
    """The plain-language lines under the tables, from ``reading`` (IdentifyReport.reading's data)."""
    fit, exc, unc, t2 = reading["fit"], reading["excitation"], reading["uncertainty"], reading["table2"]
    lines = [f"held-out fit: v {fit['v']['held_out_percent']:.2f} %, omega {fit['omega']['held_out_percent']:.2f} % "
             f"(on the fitted part: v {fit['v']['fitted_part_percent']:.2f} %, omega "
             f"{fit['omega']['fitted_part_percent']:.2f} %)",
             f"fit = 100 (1 - |y - y_hat| / |y - mean(y)|) over {fit['held_out']}: the share of the measured "
             f"velocity's swing about its mean that delta predicts from the commands alone (100 %: every sample, "
             f"0 %: no better than the mean); good is close to the fitted part's, delta then predicting data it did "
             f"not see as well as the data it was fitted on"]
    lines += barely_excited_notes({name: exc[name]["held_out"] for name in ("v", "omega")},
                                  {name: fit[name]["held_out_percent"] for name in ("v", "omega")},
                                  "the held-out part")
    for name in ("v", "omega"):
        f = fit[name]
        if exc[name]["held_out"]["barely_excited"]:
            continue
        if f["held_out_percent"] < f["fitted_part_percent"] - HELD_OUT_SHORTFALL_POINTS:
            lines.append(f"warning: the held-out {name} fit is {f['fitted_part_percent'] - f['held_out_percent']:.1f} "
                         f"points below the fitted part's: delta predicts unseen data less well than it fits (the held-"
                         f"out part differs, or the model misses something there)")
    ci = unc["ci95_half_width_percent"]
    spread = max(unc["spread_across_starts_std"].values())
    lines.append("uncertainty: 95 % CI +/-" + ", +/-".join(f"{ci[k]:.2g} %" for k in DELTA_KEYS)
                 + f" of delta1..delta4 ({unc['ci_method']}: from the residuals, their correlation included). The "
                   f"spread across the starts (std up to {spread:.2g}) is not an uncertainty: it only says the "
                   f"starts reached the same minimum.")
    if "analytic" in reading:
        a = reading["analytic"]
        where = (f"{', '.join(a['outside_ci95'])} outside {'its' if len(a['outside_ci95']) == 1 else 'their'} 95 % "
                 f"interval: a bias of the first-order model, which the interval does not cover "
                 f"(docs/identification.md)" if a["outside_ci95"] else "each within its 95 % interval")
        lines.append(f"against the model's physics (analytic delta): {_signed_percent(a['relative_difference'], 2)}; "
                     f"{where}")
    ratio = t2["time_constant_ratio"]
    lines.append(f"paper's Table 2: delta differs by {_signed_percent(t2['relative_difference'])} and its time "
                 f"constants are {ratio['v']:.3g}x (v) and {ratio['omega']:.3g}x (omega) this fit's: {t2['reason']}")
    return lines


def wrapped(notes: list[str], width: int = 116) -> str:
    """Notes as the terminal prints them: each wrapped, its continuation lines indented."""
    return "\n".join(textwrap.fill(note, width=width, subsequent_indent="    ", break_on_hyphens=False)
                     for note in notes)


def format_reading(report: IdentifyReport) -> str:
    return wrapped(report.reading()["notes"])


def log_text(meta: dict) -> str:
    """Which log, which topics (or CSV columns), how many messages, and whose clock, in words."""
    if meta.get("format") == "csv":
        return (f"log: {meta.get('path')} (CSV): columns t, v_cmd, omega_cmd, v, omega, {meta.get('n_cmd')} rows, "
                f"times from its t column")
    clock = meta.get("time_source") or {}
    words = {"header": "header stamps", "receive": "the bag's receive times"}
    return (f"log: {meta.get('path')} ({meta.get('format')}): commands {meta.get('cmd_topic')} ({meta.get('n_cmd')} "
            f"messages, {words.get(clock.get('commands'), clock.get('commands'))}), odometry {meta.get('odom_topic')} "
            f"({meta.get('n_odom')} messages, {words.get(clock.get('odometry'), clock.get('odometry'))})")


def measurement_evidence_text(evidence: dict) -> str:
    """The two measurement models' residual sums of squares, and whether the data tell them apart."""
    best = min(evidence, key=evidence.get)
    worst = max(evidence, key=evidence.get)
    gap = (evidence[worst] - evidence[best]) / evidence[worst] if evidence[worst] > 0 else 0.0
    sums = ", ".join(f"{k} {v:.4g}" for k, v in evidence.items())
    if gap < MEASUREMENT_TIE_RELATIVE:
        verdict = (f"{100 * gap:.2g} % apart, under {100 * MEASUREMENT_TIE_RELATIVE:g} %: the data cannot tell "
                   f"them apart")
    else:
        verdict = f"'{best}' fits {100 * gap:.2g} % better: the data prefer it"
    return f"measurement models (residual sum of squares): {sums}; {verdict}"
