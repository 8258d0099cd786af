"""Benchmark: reading and identifying a 10-minute 50 Hz robot log, and writing the bag of a 120 s run.

    python bench/bench_logs.py

The log is the twin's own: a 10 min multisine excitation written as a bag in each format (30 000
commands, 30 000 odometry messages and the other topics). Reported: the bag read time (read_log) and
the identification time with the dead time searched (the default with --data) and fixed at 0. Then the
paper circle's 120 s run, and the time to write it as each bag format, as a share of the run's wall time.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

from twin.io import bags
from twin.io.scenario import load_scenario
from twin.reduced.excitation import ExcitationSpec
from twin.reduced.logfit import identify_log
from twin.robot.sim import Twin
from twin.studies.excitation_run import run_excitation
from twin.studies.tracking import run_tracking

ROOT = Path(__file__).resolve().parent.parent


def _best(f, repeats=3):
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - tic)
    return min(times), statistics.median(times), out


def main() -> None:
    out = {"log": {}, "run_bag": {}}
    run = run_excitation(Twin.load(), ExcitationSpec(kind="multisine", duration_s=600.0, seed=3))
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".bag", ".mcap", ".db3"):
            path = bags.write_excitation_bag(run, Path(tmp) / f"log{suffix}")
            read_min, read_med, log = _best(lambda p=path: bags.read_log(p))
            fit_auto, _, found = _best(lambda lg=log: identify_log(lg, measurement="mean"), repeats=1)
            fit_zero, _, _ = _best(lambda lg=log: identify_log(lg, measurement="mean", dead_time=0.0), repeats=1)
            out["log"][suffix] = {"messages": sum(1 for _ in [0]) and log.commands.n + log.measurements.n,
                                  "read_s": round(read_min, 3), "read_median_s": round(read_med, 3),
                                  "identify_dead_time_auto_s": round(fit_auto, 3),
                                  "identify_dead_time_0_s": round(fit_zero, 3),
                                  "total_auto_s": round(read_min + fit_auto, 3),
                                  "total_fixed_s": round(read_min + fit_zero, 3),
                                  "dead_time_found_s": found.dead_time_s}
        scenario = load_scenario(ROOT / "scenarios" / "paper_circle.yaml")
        twin = Twin.load(odometry_radii_m="calibrated")
        walls = []
        for _ in range(3):
            result = run_tracking(scenario, twin=twin, record_bodies=False)
            walls.append(result.wall_s)
        wall = statistics.median(walls)
        out["run_bag"]["run_wall_s"] = round(wall, 3)
        for suffix in (".mcap", ".db3", ".bag"):
            write_min, _, _ = _best(lambda s=suffix: bags.write_run_bag(result, Path(tmp) / f"run{s}"))
            out["run_bag"][suffix] = {"write_s": round(write_min, 3), "share_of_run": round(write_min / wall, 3),
                                      "size_MB": round((Path(tmp) / f"run{suffix}").stat().st_size / 1e6, 1)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
