"""Where the time of a run goes: a profile of one 120 s paper_circle run and of one sweep variant, by layer.

    python bench/bench_profile.py [--part run|variant|all]

cProfile over the whole call, then each function's own time (tottime) put in one bucket by where it lives:
physics (MuJoCo's C calls), the twin's per-tick Python (twin/robot), the controller and the loop
(twin/control), the reduced plant (twin/reduced), compiles (MjSpec compile, model loading), fits
(scipy.optimize, the identifier), I/O (numpy saving, Rerun, JSON), and the rest. Beside it the bare
physics: mj_step over the same simulated time on the same driven model. Markdown on stdout, for
docs/performance.md. cProfile's own overhead inflates the Python buckets (it times every call), so the
shares are a map, not a stopwatch; the bare-physics ratio is measured without it.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).parent))
BUCKETS = (
    ("physics (mj_step, mj_forward, mj_implicit, state I/O)", ("mujoco._functions", "{built-in method mujoco.",
                                                             "<built-in method mujoco._functions")),
    ("compiles and model loading", ("mujoco._specs", "twin/robot/build.py", "{method 'compile'")),
    ("fits (identifier, scipy.optimize)", ("scipy/optimize", "twin/reduced/identify.py", "twin/reduced/covariance.py",
                                           "scipy/linalg")),
    ("the twin's per-tick Python (twin/robot)", ("twin/robot/",)),
    ("controller and loop (twin/control)", ("twin/control/",)),
    ("reduced plant and excitations (twin/reduced)", ("twin/reduced/",)),
    ("studies glue (twin/studies)", ("twin/studies/",)),
    ("I/O (numpy files, Rerun, JSON)", ("rerun", "numpy/lib/_npyio", "json/", "twin/io/")),
)


def bucket(key: tuple) -> str:
    filename, _, name = key
    where = f"{filename}:{name}"
    for label, needles in BUCKETS:
        if any(n in where for n in needles):
            return label
    return "the rest (numpy, Python)"


def profile(fn) -> tuple[float, dict[str, float]]:
    prof = cProfile.Profile()
    tic = time.perf_counter()
    prof.runcall(fn)
    wall = time.perf_counter() - tic
    stats = pstats.Stats(prof)
    out: dict[str, float] = {}
    for key, (_, _, tottime, _, _) in stats.stats.items():
        out[bucket(key)] = out.get(bucket(key), 0.0) + tottime
    return wall, out


def bare_physics(simulated_s: float) -> float:
    from bench_performance import bare

    from twin.robot.sim import Twin

    return bare(Twin.load(), simulated_s)


def table(title: str, wall: float, buckets: dict[str, float], unprofiled: float, bare: float) -> None:
    total = sum(buckets.values())
    print(f"\n{title}: {unprofiled:.2f} s unprofiled, {bare:.2f} s of bare mj_step over the same simulated time "
          f"(ratio {unprofiled / bare:.2f}); profiled {wall:.2f} s")
    print("| bucket | own time [s] | share |")
    print("|---|---|---|")
    for label, seconds in sorted(buckets.items(), key=lambda kv: -kv[1]):
        print(f"| {label} | {seconds:.3f} | {100 * seconds / total:.1f} % |")


def part_run() -> None:
    from twin.io.scenario import load_scenario
    from twin.studies.tracking import run_tracking

    scenario = load_scenario(ROOT / "scenarios" / "paper_circle.yaml")
    run_tracking(scenario, duration_s=2.0, record_bodies=False)  # warm imports and caches
    tic = time.perf_counter()
    run_tracking(scenario, record_bodies=False)
    unprofiled = time.perf_counter() - tic
    wall, buckets = profile(lambda: run_tracking(scenario, record_bodies=False))
    table("one 120 s paper_circle run in process (no recording)", wall, buckets, unprofiled, bare_physics(120.0))


def part_variant() -> None:
    from twin.robot.perturb import Perturbation, perturbed_twin_model
    from twin.studies.sweep import VariantTask, run_variant
    from twin.studies.sweep_spec import load_sweep

    spec = load_sweep(ROOT / "scenarios" / "sweeps" / "payload.yaml")
    nominal = perturbed_twin_model(Perturbation()).delta
    task = VariantTask("profile", spec.variants[0], str(spec.scenario_path), spec.tracking_duration_s,
                       spec.identification.__dict__, spec.adaptation, tuple(nominal.as_array()), None)
    tic = time.perf_counter()
    run_variant(task)
    unprofiled = time.perf_counter() - tic
    wall, buckets = profile(lambda: run_variant(task))
    simulated = 3 * (spec.tracking_duration_s or 60.0) + 2 * spec.identification.duration_s
    table(f"one sweep variant of sweeps/payload.yaml ({simulated:.0f} s simulated)", wall, buckets, unprofiled,
          bare_physics(simulated))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("run", "variant", "all"), default="all")
    args = parser.parse_args()
    if args.part in ("run", "all"):
        part_run()
    if args.part in ("variant", "all"):
        part_variant()


if __name__ == "__main__":
    main()
