"""The ``twin run`` job as a Python API: run a loaded scenario on both plants, write the outputs."""

from __future__ import annotations

import dataclasses
import datetime as _dt
from dataclasses import dataclass, field
from pathlib import Path

from twin.io.atomic import write_text
from twin.io.results import save_npz
from twin.io.scenario import Scenario
from twin.studies.tracking import TrackingResult, run_tracking

DEFAULT_OUT = Path("recordings")


@dataclass
class RunOutputs:
    result: TrackingResult
    paths: list[Path] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            "scenario": self.result.scenario.name,
            "outputs": [str(p) for p in self.paths],
            "results": self.result.results_dict(),
            "delta_used": self.result.delta_used.as_dict(),
            "delta_source": self.result.delta_source,
            "provenance": self.result.provenance(),
            "delta_analytic": self.result.delta_analytic.as_dict(),
            "wall_s": self.result.wall_s,
            "real_time_factor": float(self.result.t[-1] / self.result.wall_s),
        }


def utc_stamp() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")


def run_scenario(scenario: Scenario, *, out_dir: str | Path | None = None, duration_s: float | None = None,
                 write: bool = True, recorders=(), model: str | Path | None = None, watchers=()) -> RunOutputs:
    """Run a scenario (``twin.io.scenario.load_scenario``'s). Writes ``<out>/<scenario>-<UTC>.npz`` and ``.json``
    unless ``write`` is False. ``model`` replaces the scenario's MJCF (a calibrated robot, say).

    ``recorders`` are callables (result, stem) -> list of paths, run after the
    arrays are written (the Rerun recording is one). ``watchers`` watch the run live
    (twin.studies.tracking.Watcher).
    """
    import json

    if model is not None:
        scenario = dataclasses.replace(scenario, model=Path(model))
    result = run_tracking(scenario, duration_s=duration_s, watchers=watchers)
    outputs = RunOutputs(result)
    if not write:
        return outputs
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    stem = out / f"{scenario.name}-{utc_stamp()}"
    outputs.paths.append(save_npz(result, stem.with_suffix(".npz")))
    for record in recorders:
        outputs.paths.extend(record(result, stem))
    summary = outputs.as_dict()
    outputs.paths.append(write_text(stem.with_suffix(".json"), json.dumps(summary, indent=2) + "\n"))
    return outputs
