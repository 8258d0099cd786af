"""What `twin calibrate` costs, and which parameter sets a command-plus-odometry log identifies.

    python bench/bench_calibrate.py [--part speed|sets|figure|all] [--figure docs/figures/calibration_holdout.png]

The "robot" is the twin with k_DT x 1.3, viscous friction x 2 and a 13 V battery (tests/test_calibrate.py),
driven by 60 s of random steps; a second log drives it at the Kobuki's limits (0.7 m/s, 3 rad/s), where the motors
saturate. Markdown tables on stdout, for docs/calibration.md.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from twin.errors import ConfigError
from twin.reduced.events import RobotLog, Stream
from twin.reduced.excitation import ExcitationSpec
from twin.robot.build import load_twin
from twin.robot.sim import build_twin
from twin.robot.tunable import read_values, spec_edit
from twin.studies.calibration import calibrate, model_for
from twin.studies.excitation_run import run_excitation
from twin.studies.log_replay import LogDrive, predict

TRUTH = {"kDT": 26.0, "viscous_friction_N_m_s": 0.0108, "battery_V": 13.0}
SETS = [("kDT",), ("viscous_friction_N_m_s",), ("kDT", "viscous_friction_N_m_s"),
        ("kDT", "viscous_friction_N_m_s", "yaw_inertia_kg_m2"), ("kDT", "mass_kg"),
        ("kDT", "mass_kg", "yaw_inertia_kg_m2"), ("kPT", "kDT"), ("kDT", "resistance_ohm"),
        ("kDT", "viscous_friction_N_m_s", "battery_V")]


def robot_log(nominal, *, v=0.3, w=1.5, seed=5) -> tuple[RobotLog, int]:
    robot = load_twin(edit=spec_edit(TRUTH, nominal))
    twin = build_twin(robot)
    rec = run_excitation(twin, ExcitationSpec(kind="steps", duration_s=60.0, seed=seed, v_amplitude_m_s=v,
                                              omega_amplitude_rad_s=w)).record
    return RobotLog(Stream(rec.t, rec.v_cmd, rec.omega_cmd), Stream(rec.t, rec.v, rec.omega), "twin robot"), \
        twin.saturated_steps


def part_speed(nominal) -> None:
    log, _ = robot_log(nominal)
    drive = LogDrive.from_log(log, 0.0, nominal.timestep_s, 42.0)
    twin = build_twin(nominal)
    times = []
    for _ in range(5):
        tic = time.perf_counter()
        predict(twin, drive, drive.end_s)
        times.append(time.perf_counter() - tic)
    rollout = statistics.median(times)
    # bare physics: mj_step over the same steps on the same compiled model, commands written into ctrl
    m, d = nominal.mj, mujoco.MjData(nominal.mj)
    steps = int(np.ceil(drive.end_s / nominal.timestep_s))
    cmd_at = dict(zip(drive.cmd_steps.tolist(), zip(drive.cmd_v, drive.cmd_w, strict=True), strict=False))
    bare = []
    for _ in range(5):
        mujoco.mj_resetData(m, d)
        tic = time.perf_counter()
        for k in range(0, steps, 10):
            if k in cmd_at:
                d.ctrl[list(nominal.loop_actuators)] = cmd_at[k]
            mujoco.mj_step(m, d, nstep=10)
        bare.append(time.perf_counter() - tic)
    bare_s = statistics.median(bare)
    builds = []
    for i in range(5):
        tic = time.perf_counter()
        model_for(nominal, {"kDT": 20.0 + i})
        builds.append(time.perf_counter() - tic)
    print("| what | seconds | against bare mj_step |")
    print("|---|---|---|")
    print(f"| one rollout of the 60 s log (the twin, its odometry) | {rollout:.3f} | {rollout / bare_s:.2f} |")
    print(f"| bare mj_step over the same 30 000 steps, same model | {bare_s:.3f} | 1.00 |")
    print(f"| building one parameter set's model (two compiles) | {statistics.median(builds):.3f} | |")
    for workers in (1, 2):
        tic = time.perf_counter()
        result = calibrate(None, log=log, workers=workers)
        wall = time.perf_counter() - tic
        print(f"| `twin calibrate` of the 60 s log, default set, {workers} worker(s) | {wall:.1f} | "
              f"({len(result.costs)} evaluations + Jacobians) |")


def part_sets(nominal) -> None:
    calm, _ = robot_log(nominal)
    fast, saturated = robot_log(nominal, v=0.7, w=3.0)
    truth = read_values(load_twin(edit=spec_edit(TRUTH, nominal)), ["kPT", "resistance_ohm", "mass_kg",
                                                                    "yaw_inertia_kg_m2"])
    truth.update(TRUTH)
    print(f"(the fast log saturates a motor in {100 * saturated / 30000:.0f} % of its steps; the calm one never)")
    print("| parameters | log | result | estimate (truth) and 95 % interval |")
    print("|---|---|---|---|")
    for names in SETS:
        for label, log in (("calm", calm), ("fast", fast)):
            if "battery_V" not in names and label == "fast":
                continue
            try:
                r = calibrate(None, params=names, log=log, starts=2)
            except ConfigError as exc:
                print(f"| {', '.join(names)} | {label} | refused | {str(exc).split(': ', 2)[-1]} |")
                continue
            cells = []
            for name, p in r.parameters.items():
                cells.append(f"{name} {p.estimate:.5g} ({truth[name]:.5g}) [{p.ci95[0]:.5g}, {p.ci95[1]:.5g}]")
            for f in r.fixed:
                cells.append(f"{f['name']} fixed: {f['reason']}")
            print(f"| {', '.join(names)} | {label} | {'fixed one' if r.fixed else 'fitted'} | {'; '.join(cells)} |")


def part_figure(nominal, path: str) -> None:
    """The held-out 30 % of the calm log: the robot's odometry, the nominal twin and the calibrated twin, drawn as
    `twin calibrate` draws its calibration.png (twin.io.figures.write_calibration_figure)."""
    from twin.io.figures import write_calibration_figure

    log, _ = robot_log(nominal)
    result = calibrate(None, log=log)
    print(f"wrote {write_calibration_figure(result, path)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("speed", "sets", "figure", "all"), default="all")
    parser.add_argument("--figure", default="docs/figures/calibration_holdout.png")
    args = parser.parse_args()
    nominal = load_twin()
    if args.part in ("speed", "all"):
        part_speed(nominal)
    if args.part in ("sets", "all"):
        part_sets(nominal)
    if args.part in ("figure", "all"):
        part_figure(nominal, args.figure)


if __name__ == "__main__":
    main()
