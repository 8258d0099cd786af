"""Benchmark: would a native batch stepper (mujoco.rollout) beat processes for sweeps?

    python bench/bench_batch_stepper.py [--variants 20] [--seconds 60]

A sweep's controller is a Python closed loop at 50 Hz, so a batch stepper
would be called once per control tick, for all variants at once, with the
tick's commands as its controls (10 physics steps of 2 ms). Compared here on
the raw physics alone (no controller, no saturation check, no odometry):

- sequential: each variant's MjData stepped with mj_step(nstep=10) per tick;
- rollout: mujoco.rollout.Rollout(nthread=2), one call per tick for all variants.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time

import mujoco
import numpy as np
from mujoco import rollout

from twin.robot.perturb import Perturbation, perturbed_twin_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    # rollout needs MjData sized for every model it is given: vary a field, not the structure
    base = perturbed_twin_model(Perturbation()).mj
    models = []
    for extra in np.linspace(0, 5, args.variants):
        m = copy.copy(base)
        m.body_mass[m.body("base").id] += extra
        mujoco.mj_setConst(m, mujoco.MjData(m))
        models.append(m)
    ticks = int(args.seconds * 50)
    nstep = 10
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    datas = [mujoco.MjData(m) for m in models]

    tic = time.perf_counter()
    for _k in range(ticks):
        for m, d in zip(models, datas, strict=True):
            d.ctrl[0], d.ctrl[1] = 0.1, 0.1
            mujoco.mj_step(m, d, nstep=nstep)
    sequential = time.perf_counter() - tic

    datas = [mujoco.MjData(m) for m in models]
    states = np.array([np.zeros(mujoco.mj_stateSize(m, spec)) for m in models])
    for i, (m, d) in enumerate(zip(models, datas, strict=True)):
        mujoco.mj_getState(m, d, states[i], spec)
    control = np.tile(np.array([0.1, 0.1, 0.0, 0.0]), (len(models), nstep, 1))
    threads = min(2, os.cpu_count() or 1)
    with rollout.Rollout(nthread=threads) as runner:
        tic = time.perf_counter()
        for _k in range(ticks):
            out_state, _ = runner.rollout(models, datas[:threads], states, control)
            states = out_state[:, -1, :]
        batched = time.perf_counter() - tic
    print(json.dumps({"variants": args.variants, "simulated_s": args.seconds, "ticks": ticks,
                      "sequential_s": round(sequential, 3), "rollout_s": round(batched, 3),
                      "rollout_threads": threads, "rollout_speedup": round(sequential / batched, 2)}, indent=2))


if __name__ == "__main__":
    main()
