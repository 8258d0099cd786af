"""What `twin calibrate` found, as named data, and its terminal report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from twin.io.bags import command_timeout_text
from twin.io.provenance import provenance, provenance_line
from twin.reduced.model import DELTA_KEYS, Delta
from twin.studies.identification import BARELY_EXCITED_VARIATION, barely_excited_notes, wrapped


@dataclass
class ParameterEstimate:
    nominal: float
    estimate: float
    ci95: tuple[float, float]
    """The 95 % interval with the held dead time's uncertainty propagated (when it is known)."""
    unit: str
    ci95_statistical: tuple[float, float] | None = None
    """The sandwich interval alone, the dead time taken as exact."""

    def as_dict(self) -> dict:
        return {"nominal": self.nominal, "estimate": self.estimate, "ci95": list(self.ci95), "unit": self.unit,
                "ci95_statistical": None if self.ci95_statistical is None else list(self.ci95_statistical)}


class Check(NamedTuple):
    """One of the checks a calibration must pass to be a result."""

    name: str
    passed: bool
    detail: str
    fatal: bool = True
    """A failed fatal check makes the calibration no result; a failed non-fatal one is a warning."""


def checks_pass(checks: list[Check]) -> bool:
    """A calibration is a result when no fatal check failed (a failed non-fatal one is a warning)."""
    return all(c.passed or not c.fatal for c in checks)


@dataclass
class CalibrationResult:
    """What ``twin calibrate`` found; ``as_dict`` is its JSON."""

    parameters: dict[str, ParameterEstimate]
    fixed: list[dict]
    correlation: dict[str, dict[str, float]]
    validation: dict[str, float]
    dead_time_s: dict
    model_path: Path | None
    delta_calibrated: Delta
    delta_identified: Delta | None
    seconds: float
    starts: list[dict]
    costs: list[float]
    series: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)
    source: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    fit_end_s: float | None = None
    """Where the held-out part of the log begins [s, the log's clock]."""
    excitation: dict = field(default_factory=dict)
    """Per channel, how much the command varied over the held-out part (identification.command_variation)."""

    def provenance(self) -> dict:
        """The log, the model calibrated from, its drive profile and where the compared delta came from."""
        return provenance(model=self.source.get("model"), scenario=None, drive_profile="paper",
                          log=self.source.get("log"),
                          delta_source="implied by the calibrated physics, beside the log's own (twin identify "
                                       "--data on the same log)")

    def reading(self) -> dict:
        """What the held-out table means, as data (``--json`` ``reading``; docs/calibration.md); ``notes`` are the
        lines printed under it."""
        v = self.validation
        gain = {c: v[f"fit_{c}_percent"] - v[f"nominal_fit_{c}_percent"] for c in ("v", "omega")}
        behind = {c: v[f"identified_delta_fit_{c}_percent"] - v[f"fit_{c}_percent"] for c in ("v", "omega")}
        out = {"fit": {"definition": "100 (1 - |y - y_hat| / |y - mean(y)|), y the log's odometry, y_hat the twin "
                                     "driven by the log's commands alone",
                       "held_out": self._held_out_text(),
                       "gain_over_nominal_points": gain, "behind_the_logs_own_delta_points": behind},
               "excitation": {"barely_excited_below": BARELY_EXCITED_VARIATION, **self.excitation},
               "intervals": "each 95 % interval is the fit's sandwich interval, widened by the dead time's own "
                            "95 % interval where it is known (--json parameters.*.ci95; the sandwich alone: "
                            "ci95_statistical)"}
        out["notes"] = calibration_notes(self, out)
        return out

    def _held_out_text(self) -> str:
        start = "" if self.fit_end_s is None else f" (t >= {self.fit_end_s:.2f} s)"
        return f"the last 30 % of the log{start}, which the fit did not see"

    @property
    def passed(self) -> bool:
        return checks_pass(self.checks)

    def as_dict(self) -> dict:
        return {"parameters": {k: p.as_dict() for k, p in self.parameters.items()}, "fixed": self.fixed,
                "correlation": self.correlation, "validation": self.validation, "dead_time_s": self.dead_time_s,
                "model": None if self.model_path is None else str(self.model_path),
                "delta_calibrated": self.delta_calibrated.as_dict(),
                "delta_identified": None if self.delta_identified is None else self.delta_identified.as_dict(),
                "seconds": self.seconds, "starts": self.starts, "timings_s": self.timings_s, "source": self.source,
                "notes": self.notes, "passed": self.passed,
                "checks": [{"name": c.name, "passed": c.passed, "fatal": c.fatal, "detail": c.detail}
                           for c in self.checks],
                "fit_end_s": self.fit_end_s, "provenance": self.provenance(), "reading": self.reading()}


def _against(points_behind: float) -> str:
    if round(points_behind, 1) == 0:
        return "level with"
    return f"{abs(points_behind):.1f} points {'below' if points_behind > 0 else 'above'}"


def calibration_notes(result: CalibrationResult, reading: dict) -> list[str]:
    """The plain-language lines under the held-out table."""
    fit = reading["fit"]
    gain, behind = fit["gain_over_nominal_points"], fit["behind_the_logs_own_delta_points"]
    lines = [f"fit = 100 (1 - |y - y_hat| / |y - mean(y)|) over {fit['held_out']}: the share of the odometry's "
             f"swing about its mean that the twin, driven by the log's commands alone, predicts (100 %: every "
             f"sample). The calibration gained {gain['v']:+.1f} (v) and {gain['omega']:+.1f} (omega) points over the "
             f"nominal twin. The yardstick is the log's own delta, a first-order model fitted to these data with four "
             f"free numbers: the calibrated twin is " + (f"{_against(behind['v'])} it in both channels."
                                                          if _against(behind["v"]) == _against(behind["omega"]) else
                                                          f"{_against(behind['v'])} it in v and "
                                                          f"{_against(behind['omega'])} it in omega.")]
    if result.excitation:
        lines += barely_excited_notes(result.excitation, {c: result.validation[f"fit_{c}_percent"]
                                                          for c in ("v", "omega")}, "the held-out part")
    lines.append(f"intervals: {reading['intervals']}")
    return lines


def format_report(result: CalibrationResult) -> str:
    """The terminal report: each parameter's nominal and calibrated value with its interval, what was fixed and
    why, the held-out fits beside the nominal twin's and the log's own delta's, and the two deltas."""
    lines = [provenance_line(result.provenance()),
             f"{'parameter':<26}{'nominal':>12}{'calibrated':>14}{'95 % interval':>28}  unit", "-" * 90]
    for name, p in result.parameters.items():
        lines.append(f"{name:<26}{p.nominal:>12.5g}{p.estimate:>14.6g}{f'[{p.ci95[0]:.5g}, {p.ci95[1]:.5g}]':>28}"
                     f"  {p.unit}")
    for f in result.fixed:
        lines.append(f"{f['name']:<26}{f['value']:>12.5g}{'(fixed)':>14}  {f['reason']}")
    if len(result.parameters) > 1:
        names = list(result.parameters)
        pairs = ", ".join(f"{a}-{b} {result.correlation[a][b]:+.3f}"
                          for i, a in enumerate(names) for b in names[i + 1:])
        lines.append(f"correlation: {pairs}")
    dt = result.dead_time_s
    lines.append(f"dead time: {1000 * dt['estimate']:.0f} ms ({dt['source']})")
    if "command_timeout_s" in result.source:
        lines.append(command_timeout_text(result.source["command_timeout_s"]))
    v = result.validation
    lines += ["", "held-out fit (last 30 % of the log)        v [%]   omega [%]",
              f"  calibrated twin                       {v['fit_v_percent']:>7.2f}   {v['fit_omega_percent']:>7.2f}",
              f"  nominal twin                          {v['nominal_fit_v_percent']:>7.2f}   "
              f"{v['nominal_fit_omega_percent']:>7.2f}",
              f"  the log's own delta (twin identify)   {v['identified_delta_fit_v_percent']:>7.2f}   "
              f"{v['identified_delta_fit_omega_percent']:>7.2f}", wrapped(result.reading()["notes"]), ""]
    lines.append(f"{'delta':<40}" + "".join(f"{k:>10}" for k in DELTA_KEYS))
    lines.append(f"{'implied by the calibrated physics':<40}"
                 + "".join(f"{x:>10.4f}" for x in result.delta_calibrated.as_array()))
    if result.delta_identified is not None:
        lines.append(f"{'identified from the log (twin identify)':<40}"
                     + "".join(f"{x:>10.4f}" for x in result.delta_identified.as_array()))
    lines += [f"  {note}" for note in result.notes]
    if result.dead_time_s.get("propagated"):
        factors = ", ".join(f"{k} x{v:.3f}" for k, v in result.dead_time_s["propagated"]["factor"].items())
        lines.append(f"the dead time's 95 % interval moves the estimates by {factors} (in the intervals above)")
    lines.append("")
    lines += [f"{'ok    ' if c.passed else 'FAILED' if c.fatal else 'warn  '} {c.name}: {c.detail}"
              for c in result.checks]
    lines.append(f"\ncalibrated in {result.seconds:.1f} s ({len(result.costs)} rollouts in the fits' own evaluations)")
    return "\n".join(lines)
