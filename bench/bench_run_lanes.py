"""The 120 s run's two lanes (the twin, the reduced plant) on two threads instead of one loop (issue #27).

    python bench/bench_run_lanes.py [--pairs 4] [--switch-interval-s 0.005 0.0002]

One paper_circle run in process (run_tracking, no bodies recorded) as it is, against the same run with each plant's
loop on its own thread (the twin's in the caller, with the run's hooks, which read the twin only), taken in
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
import threading
import time
from pathlib import Path

import numpy as np

import twin.control.loop as loop
import twin.studies.tracking as tracking
from twin.io.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
SERIAL = loop.run_loop


def threaded_loop(plants, controllers, references, t, period_s, *, dynamic, before_tick=(), after_tick=(),
                  logger=None):
    """run_loop's ticks, one thread per plant; the hooks run on the twin's lane."""
    if any(isinstance(c, loop.Sensing) for c in controllers.values()):
        raise SystemExit("bench_run_lanes: a controller that reads sensors is not handled here (paper_circle has none)")
    logger = logger if logger is not None else loop.TraceLogger(t.size, list(plants), dynamic)
    last = t.size - 1
    record = logger.record

    def lane(name: str, hooks: bool) -> None:
        plant = plants[name]
        measure, command, tick, advance = plant.measure, plant.command, controllers[name].tick, plant.advance
        previous = (0.0, 0.0)
        for k, t_k in enumerate(t.tolist()):
            if hooks:
                for hook in before_tick:
                    hook(k, t_k)
            obs = measure()
            if k == last:
                record(name, k, obs, None)
            else:
                out = tick(t_k, references[k], obs.measured, previous)
                record(name, k, obs, out)
                command(*out.command)
                previous = out.command
            if hooks:
                for hook in after_tick:
                    hook(k, t_k)
            if k < last:
                advance(period_s)

    others = [threading.Thread(target=lane, args=(name, False)) for name in plants if name != "twin"]
    for thread in others:
        thread.start()
    lane("twin", True)
    for thread in others:
        thread.join()
    return logger.traces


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
