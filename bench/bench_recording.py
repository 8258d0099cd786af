"""Benchmark: wall-time overhead of writing the Rerun recording, and its size per simulated minute.

    python bench/bench_recording.py [--repeats 3]

Runs paper_circle (120 s, both plants), then writes its recording; best of N.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from twin.io.recording import write_tracking_recording
from twin.io.scenario import load_scenario
from twin.robot.sim import Twin
from twin.studies.tracking import run_tracking

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "paper_circle.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario(SCENARIO)
    twin = Twin.load(odometry_radii_m="calibrated")
    run_s, record_s, size = [], [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            result = run_tracking(scenario, twin=twin)
            run_s.append(result.wall_s)
            tic = time.perf_counter()
            path = write_tracking_recording(result, Path(tmp) / f"r{i}.rrd", twin.mj, link_latest=False)[0]
            record_s.append(time.perf_counter() - tic)
            size = path.stat().st_size
    minutes = float(result.t[-1]) / 60.0
    print(json.dumps({
        "simulated_s": float(result.t[-1]),
        "run_wall_s": round(min(run_s), 3),
        "record_wall_s": round(min(record_s), 3),
        "overhead_percent": round(100 * min(record_s) / min(run_s), 1),
        "file_bytes": size,
        "bytes_per_simulated_minute": int(size / minutes),
    }, indent=2))


if __name__ == "__main__":
    main()
