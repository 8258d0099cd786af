"""The ratios of issue #15, each measured in one run against bare mj_step on the same machine, interleaved.

    python bench/bench_performance.py [--repeats 5] [--part variant run twin process model | all]

- variant: the marginal cost of one more sweep variant (scenarios/sweeps/payload.yaml, 2 kg: 3 x 60 s of
  tracking, 30 s + 30 s of identification, 240 s of twin time) over bare mj_step for 240 s on the same
  perturbed, driven model;
- run: one 120 s paper_circle run in process (run_tracking: twin, reduced plant, both controllers, no files)
  over bare mj_step for 120 s;
- twin: the twin alone (a command at 50 Hz, advance, ground truth; bench/bench_twin.py's circle) over bare
  mj_step;
- process: `twin run scenarios/paper_circle.yaml --no-record` as a process (files written) over a bare
  process that imports MuJoCo, loads models/scene.xml and steps it 120 s; and the run's real-time factor;
- model: `twin model` as a process, beside `python -c "import mujoco"` (the floor of any command that
  compiles an MJCF), with and without MuJoCo's GL backend, `import numpy` and a bare Python; and the import
  of the twin's own modules that `twin run` needs;
- io: a 120 s run's results file written compressed (as before) and plain (as now).

This machine's speed drifts by 20 % from minute to minute, so every figure is a median over pairs taken
back to back (the twin, then its bare physics), and every ratio is the median of the per-pair ratios.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).parent))
from bench_twin import settled_data  # noqa: E402

BARE_PROCESS = """
import sys, mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1])
d = mujoco.MjData(m)
d.ctrl[:2] = (0.1, 0.1)
for _ in range(int(round(float(sys.argv[2]) / m.opt.timestep)) // 10):
    mujoco.mj_step(m, d, nstep=10)
"""


def bare(twin, simulated_s: float, ctrl: tuple[float, float] = (0.1, 0.1)) -> float:
    """mj_step over simulated_s on the twin's model from the settled robot it starts from, ten steps per call,
    the loop's ctrl held (the robot drives a circle, as in the runs)."""
    mj, d = twin.mj, settled_data(twin)
    d.ctrl[list(twin.model.loop_actuators)] = ctrl
    steps = int(round(simulated_s / mj.opt.timestep))
    tic = time.perf_counter()
    for _ in range(steps // 10):
        mujoco.mj_step(mj, d, nstep=10)
    return time.perf_counter() - tic


def _collected(fn):
    """fn, after a full garbage collection: one side's garbage must not be collected on the other's clock."""
    gc.collect()
    return fn()


def paired(job, baseline, repeats: int) -> dict:
    """Both figures of ``repeats`` pairs: the ratio of the best times (interference here only ever slows a
    run down, so the best of each is its cost without it, as timeit reasons) and the median of the per-pair
    ratios with their range (which shows how much the machine drifted)."""
    pairs = [(_collected(job), _collected(baseline)) for _ in range(repeats)]
    ratios = sorted(a / b for a, b in pairs)
    best, bare_best = min(a for a, _ in pairs), min(b for _, b in pairs)
    return {"wall_s_best": round(best, 4), "bare_s_best": round(bare_best, 4),
            "ratio_of_best": round(best / bare_best, 3),
            "ratio_median": round(statistics.median(ratios), 3),
            "ratio_range": [round(ratios[0], 3), round(ratios[-1], 3)]}


def timed(fn) -> float:
    tic = time.perf_counter()
    fn()
    return time.perf_counter() - tic


def part_variant(repeats: int) -> dict:
    from twin.robot.perturb import Perturbation, perturbed_twin_model
    try:
        from twin.robot.sim import build_twin
    except ImportError:  # a commit before issue #23, measured by bench_history.py: the constructor built it
        from twin.robot.sim import Twin as build_twin
    from twin.studies.sweep import VariantTask, run_variant
    from twin.studies.sweep_spec import load_sweep

    spec = load_sweep(ROOT / "scenarios" / "sweeps" / "payload.yaml")
    fields = {**spec.variants[0], "payload_kg": 2.0}
    nominal = perturbed_twin_model(Perturbation()).delta
    task = VariantTask("bench", fields, str(spec.scenario_path), spec.tracking_duration_s,
                       spec.identification.__dict__, spec.adaptation, tuple(nominal.as_array()), None)

    twin = build_twin(perturbed_twin_model(Perturbation.from_mapping(fields)))
    simulated = 3 * spec.tracking_duration_s + 2 * spec.identification.duration_s
    run_variant(task)  # imports, caches: the marginal cost is of one more variant
    out = paired(lambda: timed(lambda: run_variant(task)), lambda: bare(twin, simulated), repeats)
    # what one sweep worker holds: the maximum resident set of this process, which has run variants
    rss_GB = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    return {"simulated_s": simulated, **out, "max_resident_GB": round(rss_GB, 3)}


def part_run(repeats: int) -> dict:
    from twin.io.scenario import load_scenario
    from twin.studies.tracking import run_tracking

    scenario = load_scenario(ROOT / "scenarios" / "paper_circle.yaml")
    run_tracking(scenario, duration_s=2.0, record_bodies=False)
    from twin.robot.sim import Twin

    twin = Twin.load()
    return {"simulated_s": 120.0, **paired(lambda: timed(lambda: run_tracking(scenario, record_bodies=False)),
                                           lambda: bare(twin, 120.0), repeats)}


def part_twin(repeats: int) -> dict:
    from bench_twin import PROFILES, bare_run, twin_run

    from twin.robot.sim import Twin

    twin = Twin.load()
    return {"simulated_s": 120.0, **paired(lambda: twin_run(twin, 120.0, PROFILES["circle"]),
                                           lambda: bare_run(twin, 120.0, PROFILES["circle"]), repeats)}


#: The command line, as `python -m` so that PYTHONPATH picks the checkout under test (bench/bench_history.py).
TWIN = (sys.executable, "-m", "twin.cli")


def _process(*argv: str, gl: bool = False) -> float:
    """Wall time of one process. MUJOCO_GL=disable unless ``gl``, as `twin` sets it for itself: the baseline
    must not pay for the glfw import that the twin skips."""
    env = {**os.environ, "RERUN_ANALYTICS": "0", "MUJOCO_GL": "disable"}
    if gl:
        env.pop("MUJOCO_GL")
    tic = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    return time.perf_counter() - tic


def part_process(repeats: int) -> dict:
    dont_write = _compile_bytecode()
    with tempfile.TemporaryDirectory() as out:
        job = lambda: _process(*TWIN, "run", str(ROOT / "scenarios" / "paper_circle.yaml"),  # noqa: E731
                               "--no-record", "--out", out)
        baseline = lambda: _process(sys.executable, "-c", BARE_PROCESS,  # noqa: E731
                                    str(ROOT / "models" / "scene.xml"), "120")
        job()
        result = paired(job, baseline, repeats)
    result["real_time_factor_best"] = round(120.0 / result["wall_s_best"], 1)
    return {"simulated_s": 120.0, "dont_write_bytecode_set": dont_write, **result}


def _compile_bytecode() -> bool:
    """Compile the package's bytecode (into its __pycache__, which git ignores) before timing processes, as
    a non-editable pip install does: with PYTHONDONTWRITEBYTECODE set, as on this machine, an editable
    checkout is otherwise compiled from source by every process. Returns whether it was set."""
    import compileall

    import twin

    compileall.compile_dir(str(Path(twin.__file__).parent), quiet=1)
    return bool(os.environ.get("PYTHONDONTWRITEBYTECODE"))


TWIN_RUN_IMPORTS = """
import time, mujoco, numpy, yaml
tic = time.perf_counter()
import twin.cli, twin.studies.run, twin.io.expectations, twin.control.metrics, twin.io.scenario
print(time.perf_counter() - tic)
"""


def part_model(repeats: int) -> dict:
    """`twin model` as a process, beside the processes that only import what it must: numpy, MuJoCo (with and
    without its GL backend); and the import of the twin's own modules that `twin run` needs, in process."""
    _compile_bytecode()
    _process(*TWIN, "model")
    rows = []
    for _ in range(repeats):
        rows.append((_process(*TWIN, "model"), _process(sys.executable, "-c", "import mujoco"),
                     _process(sys.executable, "-c", "import mujoco", gl=True),
                     _process(sys.executable, "-c", "import numpy"), _process(sys.executable, "-c", "pass"),
                     float(subprocess.run([sys.executable, "-c", TWIN_RUN_IMPORTS], check=True, capture_output=True,
                                          text=True, env={**os.environ, "MUJOCO_GL": "disable"}).stdout)))
    names = ("twin_model", "import_mujoco_process", "import_mujoco_with_gl_process", "import_numpy_process",
             "python_process", "twin_run_modules_import")
    out = {}
    for i, name in enumerate(names):
        column = [row[i] for row in rows]
        out[f"{name}_s_best"] = round(min(column), 3)
        out[f"{name}_s_median"] = round(statistics.median(column), 3)
    return out


def part_io(repeats: int) -> dict:
    """Writing a 120 s run's results file compressed (np.savez_compressed, as before) and plain (np.savez)."""
    import io

    import numpy as np

    from twin.io.results import save_npz
    from twin.io.scenario import load_scenario
    from twin.studies.tracking import run_tracking

    result = run_tracking(load_scenario(ROOT / "scenarios" / "paper_circle.yaml"))
    with tempfile.TemporaryDirectory() as tmp:
        arrays = dict(np.load(save_npz(result, Path(tmp) / "run.npz")))
    out = {}
    for name, write in (("compressed", np.savez_compressed), ("plain", np.savez)):
        times, size = [], 0
        for _ in range(repeats):
            buffer = io.BytesIO()
            times.append(timed(lambda buffer=buffer, write=write: write(buffer, **arrays)))
            size = buffer.tell()
        out[name] = {"write_s_best": round(min(times), 4), "size_MB": round(size / 1e6, 2)}
    return out


PARTS = {"variant": part_variant, "run": part_run, "twin": part_twin, "process": part_process, "model": part_model,
         "io": part_io}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--part", choices=(*PARTS, "all"), nargs="+", default=["all"])
    args = parser.parse_args()
    names = list(PARTS) if "all" in args.part else args.part
    report = {name: PARTS[name](args.repeats) for name in names}
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
