"""The 120 s run's two lanes (the twin, the reduced plant) on two threads instead of one loop (issue #27).

    python bench/bench_run_lanes.py [--pairs 4] [--switch-interval-s 0.005 0.0002]

One paper_circle run in process (run_tracking, no bodies recorded) as it is, against the same run with
twin.control.loop.run_loop run once per plant, each on its own thread (the twin's in the caller, with the run's
hooks, which read the twin only), taken in
alternation; for each of Python's GIL switch intervals given (sys.setswitchinterval; 0.005 s is CPython's default).
The two lanes share no state, so the threaded run's traces are checked equal to the serial one's. MuJoCo's calls
release the GIL, so the reduced lane's Python can run during the twin's mj_step; but a thread coming back from
mj_step waits while the other lane holds the GIL, which CPython asks the holder to drop only after the switch
interval has passed. Not built into the twin: see docs/performance.md, "What stands in the way".
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import twin.control.loop as loop
import twin.studies.tracking as tracking
from twin.io.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
SERIAL = loop.run_loop


def threaded_loop(plants, controllers, references, t, period_s, *, dynamic, before_tick=(), after_tick=(),
                  logger=None):
    """run_loop itself once per plant, each on its own thread (the twin's in the caller, with the run's hooks, which
    read the twin only); each lane keeps its own logger, so the caller's (read only by watchers, none here) is not
    filled."""
    def lane(name: str, hooks: bool) -> dict:
        return loop.run_loop({name: plants[name]}, {name: controllers[name]}, references, t, period_s,
                             dynamic=dynamic, before_tick=before_tick if hooks else (),
                             after_tick=after_tick if hooks else ())

    others = [name for name in plants if name != "twin"]
    with ThreadPoolExecutor(max(1, len(others))) as pool:
        futures = [pool.submit(lane, name, False) for name in others]
        traces = lane("twin", True)
        for future in futures:
            traces.update(future.result())  # a lane's error is raised here
    return {name: traces[name] for name in plants}


def _timed(scenario, run_loop):
    tracking.run_loop = run_loop
    gc.collect()
    tic = time.perf_counter()
    result = tracking.run_tracking(scenario, record_bodies=False)
    return time.perf_counter() - tic, result


def _same(a, b) -> bool:
    """Every trace of every plant equal, bit for bit (the lanes share no state, so threads change nothing)."""
    def arrays(result):
        out = []
        for name in sorted(result.plants):
            trace = result.plants[name]
            for field in ("pose", "velocity", "measured_pose", "measured_velocity", "kinematic", "command", "drive",
                          "delta_estimates", "errors", "odometry", "wheel_angles"):
                signals = getattr(trace, field)
                out.append(None if signals is None else signals.array)
        return out
    return all((x is None and y is None) or (x is not None and y is not None and np.array_equal(x, y))
               for x, y in zip(arrays(a), arrays(b), strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=4)
    parser.add_argument("--switch-interval-s", type=float, nargs="+", default=[0.005, 0.0002])
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "scenarios" / "paper_circle.yaml")
    tracking.run_tracking(scenario, duration_s=2.0, record_bodies=False)  # imports and caches
    default = sys.getswitchinterval()
    rows = []
    try:
        for interval in args.switch_interval_s:
            sys.setswitchinterval(interval)
            pairs = [(_timed(scenario, SERIAL), _timed(scenario, threaded_loop)) for _ in range(args.pairs)]
            equal = all(_same(serial, threaded) for (_, serial), (_, threaded) in pairs)
            rows.append({"switch_interval_s": interval, "serial_s": [round(a, 3) for (a, _), _ in pairs],
                         "threaded_s": [round(b, 3) for _, (b, _) in pairs],
                         "threaded_over_serial_median": round(statistics.median(b / a for (a, _), (b, _) in pairs), 3),
                         "traces_equal": equal})
    finally:
        sys.setswitchinterval(default)
        tracking.run_loop = SERIAL
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
