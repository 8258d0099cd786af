"""The largest terminal voltage the firmware asks for under random commands within the Kobuki's limits.

    python bench/bench_peak_voltage.py [--seeds 10] [--duration 60]

Commands: random levels of v in [-0.7, 0.7] m/s and omega in [-pi, pi] rad/s, each held
0.1-1 s, at 50 Hz (the same generator as tests/test_twin_physics.py). Reports the
peak |V| per seed and how many physics steps ran saturated.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from twin.robot.sim import Twin  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    twin = Twin.load()
    rows = []
    for seed in range(args.seeds):
        twin.reset()
        rng = np.random.default_rng(seed)
        peak, t_next, cmd = 0.0, 0.0, (0.0, 0.0)
        while twin.time_s < args.duration - 1e-9:
            if twin.time_s >= t_next - 1e-9:
                cmd = (rng.uniform(-0.7, 0.7), rng.uniform(-math.pi, math.pi))
                t_next += rng.choice([0.1, 0.2, 0.5, 1.0])
            twin.command(*cmd)
            twin.advance(0.02)
            ds = twin.drive_state()
            peak = max(peak, abs(ds.voltage_left_V), abs(ds.voltage_right_V))
        rows.append({"seed": seed, "peak_V": round(peak, 2), "saturated_steps": twin.saturated_steps})
    print(json.dumps({"battery_V": twin.model.drive.battery_V, "runs": rows,
                      "max_peak_V": max(r["peak_V"] for r in rows)}, indent=2))


if __name__ == "__main__":
    main()
