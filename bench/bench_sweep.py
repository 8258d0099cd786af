"""Benchmark: sweep throughput on this machine, 2 workers against 1, and Ray against the local pool.

    python bench/bench_sweep.py [--variants 20]

A payload sweep of N variants (0-5 kg), each with 60 s of tracking for each
of (a), (b), (c) and a 30 s + 30 s identification (fit + held-out run) on the
twin, as scenarios/sweeps/payload.yaml. Plots and recordings are off: this
times the variants.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from twin.studies.sweep import run_sweep
from twin.studies.sweep_spec import parse_sweep

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "sweep_circle.yaml"


def _cpu_task(_):
    """A fixed CPU-bound job (one 60 s tracking run), for the machine's own parallel ceiling."""
    from twin.io.scenario import load_scenario
    from twin.robot.sim import Twin
    from twin.studies.tracking import run_tracking

    tic = time.perf_counter()
    run_tracking(load_scenario(SCENARIO), twin=Twin.load(), record_bodies=False)
    return time.perf_counter() - tic


def _ceiling(jobs: int = 6) -> float:
    """Speed-up of 2 processes over 1 on identical independent jobs: what this machine allows."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        list(pool.map(_cpu_task, range(2)))  # warm the workers
        solo = sum(_cpu_task(i) for i in range(jobs))
        tic = time.perf_counter()
        list(pool.map(_cpu_task, range(jobs)))
        pair = time.perf_counter() - tic
    return solo / pair


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=20)
    parser.add_argument("--skip-ray", action="store_true")
    args = parser.parse_args()
    spec = parse_sweep({"name": "bench", "scenario": str(SCENARIO), "tracking_duration_s": 60.0,
                        "identification": {"duration_s": 30.0, "starts": 2},
                        "grid": {"payload_kg": np.linspace(0, 5, args.variants).tolist()}})
    report = {"variants": args.variants, "per_variant": "3 x 60 s tracking + 2 x 30 s identification runs"}
    walls = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, kwargs in (("local_1_worker", dict(workers=1)), ("local_2_workers", dict(workers=2)),
                              ("ray_2_cpus", dict(workers=2, backend="ray"))):
            if label.startswith("ray") and args.skip_ray:
                continue
            tic = time.perf_counter()
            outcome = run_sweep(spec, Path(tmp) / label, plots=False, record=False, **kwargs)
            walls[label] = time.perf_counter() - tic
            assert all(r["status"] == "ok" for r in outcome.rows), [r["error"] for r in outcome.rows]
            report[label] = {"wall_s": round(walls[label], 2),
                             "variants_per_minute": round(60 * args.variants / walls[label], 1)}
    report["speedup_2_over_1"] = round(walls["local_1_worker"] / walls["local_2_workers"], 2)
    report["machine_ceiling_2_over_1"] = round(_ceiling(), 2)
    if "ray_2_cpus" in walls:
        report["ray_overhead_percent"] = round(100 * (walls["ray_2_cpus"] / walls["local_2_workers"] - 1), 1)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
