"""What `twin calibrate` found, as named data, and its terminal report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from twin.io.bags import command_timeout_text
from twin.reduced.model import DELTA_KEYS, Delta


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
                           for c in self.checks]}


def format_report(result: CalibrationResult) -> str:
    """The terminal report: each parameter's nominal and calibrated value with its interval, what was fixed and
    why, the held-out fits beside the nominal twin's and the log's own delta's, and the two deltas."""
    lines = [f"{'parameter':<26}{'nominal':>12}{'calibrated':>14}{'95 % interval':>28}  unit", "-" * 90]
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
              f"{v['identified_delta_fit_omega_percent']:>7.2f}", ""]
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
