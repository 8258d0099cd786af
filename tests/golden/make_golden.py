"""Write tests/golden/paper_profile.json and .npz: the paper profile's results, to hold refactors to them.

    python tests/golden/make_golden.py

Run it only when a change is *meant* to alter results, and say why in the commit.
For each scenario: the metrics of both plants (JSON) and every trace array sampled every
``EVERY`` control ticks (the .npz); for the identification: delta, its 95 % intervals and the held-out
fit of `twin identify` at its defaults.

The values are those of the machine that wrote them. On another CPU MuJoCo, numpy and OpenBLAS pick
other SIMD kernels and the last bits differ, so tests/test_golden.py holds them to the tolerance that
bench/golden_spread.py measured across CPUs and dispatch settings, not to the bit. Bit-identity before
and after a refactor is a property of one machine: bench/results_identity.py checks it between two
commits in one sitting.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("paper_profile.json")
TRACES = GOLDEN.with_suffix(".npz")
#: Shortened runs keep the test quick; paper_circle runs its full 120 s.
SHORT_S = 20.0
SCENARIOS = ["paper_circle", "paper_eq12", "paper_as_printed", "paper_table2_delta", "kinematic_only", "figure8",
             "reverse", "odometry_nominal", "sweep_circle"]
TRACE_FIELDS = ("pose", "velocity", "measured_pose", "measured_velocity", "kinematic", "command", "errors", "drive")
#: Stored traces keep every 10th control tick (5 Hz) and the last: the metrics hold the extremes, the
#: samples the shape, in a file of a few hundred kB.
EVERY = 10


def _sample(array: np.ndarray, every: int) -> np.ndarray:
    array = np.ascontiguousarray(array, dtype=float)
    if every == 1:
        return array
    rows = np.r_[np.arange(0, len(array), every), len(array) - 1] if len(array) else np.arange(0)
    return array[np.unique(rows)]


def tracking_fingerprint(name: str, every: int = EVERY) -> dict:
    from twin.io.scenario import load_scenario
    from twin.studies.tracking import run_tracking

    duration = None if name == "paper_circle" else SHORT_S
    result = run_tracking(load_scenario(ROOT / "scenarios" / f"{name}.yaml"), duration_s=duration)
    traces = {"reference": _sample(result.reference.array, every)}
    for plant, trace in result.plants.items():
        for field in TRACE_FIELDS:
            signals = getattr(trace, field)
            if signals is not None:
                traces[f"{plant}/{field}"] = _sample(signals.array, every)
    return {"duration_s": duration, "metrics": json.loads(json.dumps(result.results_dict())), "traces": traces}


def identification_fingerprint() -> dict:
    from twin.studies.identification import identify_twin

    report = identify_twin(starts=4, seed=0, duration_s=60.0)
    return {"delta": report.result.delta.as_dict(), "validation": report.validation.as_dict(),
            "ci95": {k: list(v) for k, v in report.result.ci95.items()}}


def fingerprint(every: int = EVERY) -> dict:
    """Numbers (JSON-able) and traces (arrays under ``fingerprint["tracking"][name]["traces"]``)."""
    return {"tracking": {name: tracking_fingerprint(name, every) for name in SCENARIOS},
            "identification": identification_fingerprint()}


def digest(fp: dict) -> str:
    """SHA-256 over every number and every trace's bytes: equal only when the results are bit-identical."""
    h = hashlib.sha256(json.dumps(split(fp)[0], sort_keys=True).encode())
    for key, array in sorted(split(fp)[1].items()):
        h.update(key.encode())
        h.update(np.ascontiguousarray(array, dtype=float).tobytes())
    return h.hexdigest()


def split(fp: dict) -> tuple[dict, dict[str, np.ndarray]]:
    """The fingerprint as (numbers without traces, {"scenario/plant/field": array})."""
    numbers = {"identification": fp["identification"], "tracking": {}}
    arrays = {}
    for name, run in fp["tracking"].items():
        numbers["tracking"][name] = {k: v for k, v in run.items() if k != "traces"}
        arrays.update({f"{name}/{key}": value for key, value in run["traces"].items()})
    return numbers, arrays


def load() -> dict:
    """The stored fingerprint, in :func:`fingerprint`'s shape."""
    fp = json.loads(GOLDEN.read_text())
    with np.load(TRACES) as stored:
        for key in stored.files:
            name, trace = key.split("/", 1)
            fp["tracking"][name].setdefault("traces", {})[trace] = stored[key]
    return fp


def save(fp: dict) -> None:
    numbers, arrays = split(fp)
    GOLDEN.write_text(json.dumps(numbers, indent=1, sort_keys=True) + "\n")
    np.savez_compressed(TRACES, **arrays)


if __name__ == "__main__":
    save(fingerprint())
    print(f"wrote {GOLDEN} and {TRACES}", file=sys.stderr)
