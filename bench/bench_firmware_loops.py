"""Benchmark: the native PD loop against a discrete Python firmware loop, for correctness and speed.

    python bench/bench_firmware_loops.py

Both drive the same compiled twin with a 0.3 m/s step for 2 s:

- native (what twin.robot.sim.Twin does): the PD loop in MJCF (velocity actuators
  for P, tendon armature for D), stepped with mj_step(nstep);
- discrete: a Python loop at each 2 ms physics step computing eq. (17),
  V = k_PT (v_d - v) - k_DT dv/dt (and the omega part) with dv/dt by backward
  difference of the last two steps, clipped to the battery, sent through the
  per-wheel voltage actuators (native loop switched off). This is what a
  firmware at the physics rate would do; the D term then acts on a one-step-old
  acceleration.

Reported: steady speed against v_d/delta3, 63 % rise time against
delta1/delta3, the peak wheel-speed oscillation, and the wall time.
"""

from __future__ import annotations

import json
import math
import time

import mujoco
import numpy as np

from twin.robot.sim import Twin


def _metrics(t, v, delta, v_d):
    ss = float(np.mean(v[-50:]))
    rise = float(np.interp((1 - math.exp(-1)) * ss, v, t)) if ss > 0 else float("nan")
    late = v[len(v) // 2:]
    return {"steady_over_prediction": round(ss / (v_d / delta.delta3), 5),
            "rise_over_delta1_delta3": round(rise / delta.time_constant_v_s, 4),
            "late_peak_to_peak_m_s": float(np.ptp(late))}


def native(twin, v_d, steps):
    twin.reset()
    t, v = [], []
    tic = time.perf_counter()
    for _k in range(steps // twin.steps_per_odometry):
        twin.command(v_d, 0.0)
        twin.advance(twin.steps_per_odometry * twin.model.timestep_s)
        g = twin.ground_truth()
        t.append(g.time_s)
        v.append(g.v)
    return np.array(t), np.array(v), time.perf_counter() - tic


def discrete(twin, v_d, steps):
    m, d, drive = twin.mj, twin.data, twin.model.drive
    twin.reset()
    for act in twin.model.loop_actuators:  # switch the native loop off
        m.actuator_gainprm[act, 0] = 0.0
        m.actuator_biasprm[act, 2] = 0.0
    m.tendon_armature[list(twin.model.tendons)] = 0.0
    dl, dr = twin.model.wheel_dof
    r, half = twin.model.firmware_radius_m, twin.model.plant.half_track_m
    prev_v = prev_w = 0.0
    h = m.opt.timestep
    t, v = [], []
    tic = time.perf_counter()
    try:
        for k in range(steps):
            ql, qr = d.qvel[dl], d.qvel[dr]
            vel, om = 0.5 * r * (ql + qr), 0.5 * r * (qr - ql) / half
            u_v = drive.kPT * (v_d - vel) - drive.kDT * (vel - prev_v) / h
            u_w = drive.kPR * (0.0 - om) - drive.kDR * (om - prev_w) / h
            prev_v, prev_w = vel, om
            volts = np.clip([u_v - u_w, u_v + u_w], -drive.battery_V, drive.battery_V)
            d.ctrl[list(twin.model.voltage_actuators)] = volts
            mujoco.mj_step(m, d)
            if (k + 1) % twin.steps_per_odometry == 0:
                g = twin.ground_truth()
                t.append((k + 1) * h)
                v.append(g.v)
    finally:
        twin.drive._native = False
        twin.drive._set_native()
    return np.array(t), np.array(v), time.perf_counter() - tic


def main() -> None:
    twin = Twin.load()
    steps, v_d = 1000, 0.3
    out = {}
    for name, fn in (("native", native), ("discrete_python_loop", discrete)):
        t, v, wall = fn(twin, v_d, steps)
        out[name] = {**_metrics(t, v, twin.model.delta, v_d), "wall_s_per_simulated_s": round(wall / t[-1], 5)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
