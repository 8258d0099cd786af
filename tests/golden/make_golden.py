"""Write tests/golden/paper_profile.json: the paper profile's results, to hold refactors to them.

    python tests/golden/make_golden.py

Run it only when a change is *meant* to alter results, and say why in the commit.
For each scenario: the metrics of both plants and a SHA-256 of every trace array
(bit-identical, not approximately equal); for the identification: delta and the
held-out fit of `twin identify` at its defaults, to the last bit.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("paper_profile.json")
#: Shortened runs keep the test quick; paper_circle runs its full 120 s.
SHORT_S = 20.0
SCENARIOS = ["paper_circle", "paper_eq12", "paper_as_printed", "paper_table2_delta", "kinematic_only", "figure8",
             "reverse", "odometry_nominal", "sweep_circle"]


def _digest(array: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(array, dtype=float).tobytes()).hexdigest()


def tracking_fingerprint(name: str) -> dict:
    from twin.io.scenario import load_scenario
    from twin.studies.tracking import run_tracking

    duration = None if name == "paper_circle" else SHORT_S
    result = run_tracking(load_scenario(ROOT / "scenarios" / f"{name}.yaml"), duration_s=duration)
    traces = {}
    for plant, trace in result.plants.items():
        for field in ("pose", "velocity", "measured_pose", "measured_velocity", "kinematic", "command", "errors"):
            traces[f"{plant}/{field}"] = _digest(getattr(trace, field))
        if trace.drive is not None:
            traces[f"{plant}/drive"] = _digest(trace.drive)
    return {"duration_s": duration, "metrics": result.results_dict(), "traces": traces,
            "reference": _digest(result.reference)}


def identification_fingerprint() -> dict:
    from twin.studies.identification import identify_twin

    report = identify_twin(starts=4, seed=0, duration_s=60.0)
    return {"delta": report.result.delta.as_dict(), "validation": report.validation.as_dict(),
            "ci95": {k: list(v) for k, v in report.result.ci95.items()}}


def fingerprint() -> dict:
    return {"tracking": {name: tracking_fingerprint(name) for name in SCENARIOS},
            "identification": identification_fingerprint()}


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(fingerprint(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)
