"""Benchmark: paper_circle on the twin (steady-state errors, regulation time) and the real-time factor.

    python bench/bench_tracking.py [--repeats 3]

Runs scenarios/paper_circle.yaml for its full 120 s on both plants (the twin
and the reduced model, in the same run), best wall time of N repeats.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from twin.io.scenario import load_scenario
from twin.studies.tracking import run_tracking

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "paper_circle.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario(SCENARIO)
    runs = [run_tracking(scenario) for _ in range(args.repeats)]
    best = min(runs, key=lambda r: r.wall_s)
    twin = best.plants["twin"].metrics
    print(json.dumps({
        "scenario": scenario.name,
        "simulated_s": float(best.t[-1]),
        "wall_s_both_plants": round(best.wall_s, 3),
        "real_time_factor": round(best.t[-1] / best.wall_s, 1),
        "twin_regulation_time_s": twin["regulation_time_s"],
        "twin_after_regulation_max_abs": {k: round(v, 6) for k, v in twin["max_abs"].items()},
        "twin_second_half_max_abs": {k: round(v, 6) for k, v in twin["settled"]["max_abs"].items()},
        "twin_mean_position_error_m": round(twin["mean_position_error_m"], 6),
        "reduced_second_half_max_position_error_m": best.plants["reduced"].metrics["settled"]["max_position_error_m"],
        "paper_simulation": {"e_x_m": 0.031, "e_y_m": 0.025, "e_theta_rad": 0.014, "regulation_time_s": 3.5},
    }, indent=2))


if __name__ == "__main__":
    main()
