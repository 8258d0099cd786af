"""Benchmark: the twin's real-time factor on a 120 s run, and its overhead over bare mj_step.

    python bench/bench_twin.py [--seconds 120] [--repeats 3]

The twin run sends a new (v, w) command at 50 Hz and steps the physics with
its drive, odometry and checks, reading ground truth at every tick. The bare
loop steps the same compiled model the same number of steps, setting ctrl at
50 Hz, with nothing else. The two alternate, N pairs in the same process; this
machine's speed drifts by 20 % from run to run, so the ratio is taken per
pair and reported as the median and range over the pairs.

Two command profiles: "circle" (the paper's 0.1 m/s, 0.1 rad/s, terminal
voltages about 1.5 V) and "sweep" (up to 0.5 m/s and 0.8 rad/s, voltages up to
8 V, where chunks near the saturation band run step by step).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import mujoco
import numpy as np

from twin.robot.sim import Twin

PROFILES = {
    "circle": lambda t: (0.1 + 0.01 * math.sin(0.5 * t), 0.1 + 0.01 * math.cos(0.5 * t)),
    "sweep": lambda t: (0.3 + 0.2 * math.sin(0.2 * t), 0.8 * math.sin(0.13 * t)),
}


def twin_run(twin: Twin, seconds: float, profile) -> float:
    twin.reset()
    n = int(round(seconds * 50))
    start = time.perf_counter()
    for k in range(n):
        twin.command(*profile(k / 50))
        twin.advance(0.02)
        twin.ground_truth()
    return time.perf_counter() - start


def settled_data(twin: Twin) -> mujoco.MjData:
    """A fresh mjData holding the settled robot the twin starts from (reset: at the origin, at rest), so that
    a bare loop has the twin's contacts and cost per step; from a bare qpos0 the robot first drops onto its
    wheels, and the cost of a step then varied by 10 % from run to run (measured)."""
    twin.reset()
    return data_now(twin)


def data_now(twin: Twin) -> mujoco.MjData:
    """A fresh mjData holding the twin's state now (its integration state, then mj_forward)."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(twin.mj, spec))
    mujoco.mj_getState(twin.mj, twin.data, state, spec)
    data = mujoco.MjData(twin.mj)
    mujoco.mj_setState(twin.mj, data, state, spec)
    mujoco.mj_forward(twin.mj, data)
    return data


def replay(twin: Twin, start: tuple, commands: list, steps: int, drive_calls: bool = False):
    """A run's steps again, as bare physics, from ``start`` (the twin reset there): for each period the loop's ctrl
    set to its command, then the period's steps, in one mj_step call or (``drive_calls``) through PaperPD.run's calls
    for a chunk it keeps (the state saved, the first step as mj_forward + mj_implicit, mj_step for the rest), with
    nothing else between the calls. Returns the seconds and the data it ends with."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    saved = np.empty(mujoco.mj_stateSize(twin.mj, spec))
    lv, lw = (int(a) for a in twin.model.loop_actuators)
    twin.reset(*start)
    d = data_now(twin)
    m, ctrl = twin.mj, d.ctrl
    tic = time.perf_counter()
    if drive_calls:
        for v, w in commands:
            ctrl[lv] = v
            ctrl[lw] = w
            mujoco.mj_getState(m, d, saved, spec)
            mujoco.mj_forward(m, d)
            mujoco.mj_implicit(m, d)
            mujoco.mj_step(m, d, nstep=steps - 1)
    else:
        for v, w in commands:
            ctrl[lv] = v
            ctrl[lw] = w
            mujoco.mj_step(m, d, nstep=steps)
    return time.perf_counter() - tic, d


def bare_run(twin: Twin, seconds: float, profile) -> float:
    m = twin.mj
    d = settled_data(twin)
    per = twin.steps_per_odometry
    n = int(round(seconds * 50))
    acts = twin.model.loop_actuators
    start = time.perf_counter()
    for k in range(n):
        d.ctrl[acts[0]], d.ctrl[acts[1]] = profile(k / 50)
        mujoco.mj_step(m, d, nstep=per)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument("--repeats", type=int, default=9)
    args = parser.parse_args()
    twin = Twin.load()
    steps = int(round(args.seconds / twin.model.timestep_s))
    report = {"simulated_s": args.seconds, "physics_steps": steps, "timestep_s": twin.model.timestep_s}
    for name, profile in PROFILES.items():
        pairs = [(twin_run(twin, args.seconds, profile), bare_run(twin, args.seconds, profile))
                 for _ in range(args.repeats)]
        ratios = sorted(t / b for t, b in pairs)
        twin_s = min(t for t, _ in pairs)
        report[name] = {
            "twin_wall_s_best": round(twin_s, 4),
            "twin_real_time_factor_best": round(args.seconds / twin_s, 1),
            "bare_mj_step_wall_s_best": round(min(b for _, b in pairs), 4),
            "ratio_twin_over_bare_median": round(ratios[len(ratios) // 2], 3),
            "ratio_range": [round(ratios[0], 3), round(ratios[-1], 3)],
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
