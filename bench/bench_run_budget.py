"""Where each millisecond of a whole `twin run` goes (issue #27): the 120 s paper_circle run as a process, part
by part, beside the bare-`mj_step` process it is measured against.

    pip install py-spy   # a sampling profiler, for this bench only
    python bench/bench_run_budget.py [--repeats 3] [--rate-Hz 250]

`twin run scenarios/paper_circle.yaml --no-record` runs under py-spy, which samples the process's Python stack
``--rate-Hz`` times a second from outside (nothing is added to the run's own work per call, unlike cProfile or a
stopwatch around each call, which on this machine cost more than the calls they timed). It stops the process for
each sample, which slows it down but leaves the shares: a sample is taken of the stack where the process was.
Without stopping it (py-spy's ``--nonblocking``) 3 % of the stacks came back torn on this machine, and others
mixed (a controller calling the reduced plant, which it never does).
Each sample goes into one part by what its stack holds: the imports, the twin's build (compile, settle, odometry
calibration), and inside the loop MuJoCo's C calls (a sample whose innermost Python line is a call into
MuJoCo), the twin's Python per tick (its command path, drive, sensing, ground truth), the reduced plant, the
controllers, the trace and telemetry rows and the loop itself; then the traces and metrics after the loop, the
files and the report. A part's milliseconds are its share of the samples times the best wall time of the same
process run without the profiler, alternated with the bare process (the interpreter, `import mujoco`, the
compile, 120 s of `mj_step` in ten-step calls), whose own parts are timed inside it. The loop's MuJoCo share is
set beside the bare process's stepping and beside the run's own steps replayed as bare `mj_step` (its commands
from its results file: the same trajectory), alone and through the drive's calls with nothing between them; and,
alternated in one process, the run's drive calls (clocked) against that replay: what the physics costs more with
the loop's Python between its calls. The samples are of the run paired with the best unprofiled one; the shares
of the others are given as a range. Markdown on stdout, for docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import linecache
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper_circle.yaml"
SIMULATED_S = 120.0

#: The parts, in the order a sample is tested against them: the first whose frames match takes it. A frame is
#: "function (file:line)" as py-spy writes it; each test is a substring of one frame of the stack.
LOOP = "run_loop (twin/control/loop.py"
TELEMETRY = "log_twin (twin/studies/tracking.py"
PARTS = (
    ("imports", ("_find_and_load (",)),
    ("the twin's build (compile, settle, odometry calibration)", ("scenario_twin (twin/studies/tracking.py",)),
    # The telemetry rows before MuJoCo's calls: the bodies' poses (record_bodies, on under --no-record) call
    # mj_kinematics per tick, which is the rows' cost, not the loop's physics.
    ("loop: the twin's telemetry rows (drive, sensors, wheels, bodies' poses)", (TELEMETRY,)),
    ("loop: MuJoCo (mj_step, mj_forward, mj_implicit, state I/O)", ()),  # by the innermost line: see part()
    ("the traces as arrays and their metrics, after the loop", ("TraceLogger.traces (", "sensor_trace (",
                                                                 "_errors_and_metrics (")),
    ("loop: the reduced plant (plant, command channel)", ("ReducedModelPlant.",)),
    ("loop: the controllers (eqs. 8-11, limits; both lanes)", ("Controller.tick (twin/control/loop.py",)),
    ("loop: trace rows (both lanes)", ("TraceLogger.record (",)),
    ("loop: the twin's Python per tick: command path", ("Twin.command (",)),
    ("loop: the twin's Python per tick: the drive's chunk and screen", ("PaperPD.",)),
    ("loop: the twin's Python per tick: sensors due, odometry packet", ("Twin._sample (",)),
    ("loop: the twin's Python per tick: checks, turns", ("Physics.check (", "Physics.track_turns (")),
    ("loop: the twin's Python per tick: ground truth, measure", ("TwinPlant.measure (",)),
    ("loop: the twin's Python per tick: the chunk loop (Twin.step)", ("Twin.step (", "Twin.advance (")),
    ("loop: the loop itself (run_loop, hooks)", (LOOP,)),
    ("the references, sampled before the loop", ("(twin/control/trajectory.py",)),
    ("files (results .npz, .json)", ("save_npz (", "write_text (")),
    ("run_tracking's own set-up and results", ("run_tracking (twin/studies/tracking.py",)),
    ("expectations and the report", ("_report_checked_run (", "evaluate (")),
    ("the CLI, the scenario", ("main (twin/cli.py",)),
)
PHYSICS = PARTS[3][0]
NO_PYTHON = "no Python frame (the interpreter's start and exit)"


def _calls_mujoco(frame: str) -> bool:
    """Whether the frame's line is a call into MuJoCo's C (py-spy shows a C call as the line that made it)."""
    try:
        where = frame[frame.rindex(" (") + 2:-1]
        path, line = where.rsplit(":", 1)
    except ValueError:
        return False
    text = linecache.getline(str(ROOT / path) if not os.path.isabs(path) else path, int(line))
    return "mujoco.mj_" in text or "step(m, d" in text


def part(stack: list[str]) -> str:
    if any(LOOP in f for f in stack) and not any(TELEMETRY in f for f in stack) and _calls_mujoco(stack[-1]):
        return PHYSICS
    for name, needles in PARTS:
        if needles and any(n in f for f in stack for n in needles):
            return name
    return "the rest"


def shares(raw: str) -> dict[str, float]:
    """Each part's share of the samples. A sample without a Python frame (the interpreter's start and exit) is
    its own part; one whose outermost frame is not the program's ``<module>`` was torn (py-spy read
    the stack while it changed) and is left out of the shares, so that it counts for no part (its count is
    returned)."""
    counts: Counter = Counter()
    torn = 0
    for line in raw.splitlines():
        stack, _, n = line.rpartition(" ")
        frames = [f for f in stack.split(";") if f]
        if not frames:
            counts[NO_PYTHON] += int(n)
        elif not frames[0].startswith(("<module> (", "_run_module_as_main (")):
            torn += int(n)
        else:
            counts[part(frames)] += int(n)
    total = sum(counts.values())
    return {name: n / total for name, n in counts.items()} | {"samples": total, "torn": torn}


BARE_CHILD = """
import json, sys, time
tic = time.perf_counter()
import mujoco
imported = time.perf_counter()
m = mujoco.MjModel.from_xml_path(sys.argv[1])
d = mujoco.MjData(m)
compiled = time.perf_counter()
d.ctrl[:2] = (0.1, 0.1)
for _ in range(int(round(float(sys.argv[2]) / m.opt.timestep)) // 10):
    mujoco.mj_step(m, d, nstep=10)
stepped = time.perf_counter()
print(json.dumps({"import mujoco (and numpy)": imported - tic, "compile models/scene.xml": compiled - imported,
                  "mj_step, 120 s in ten-step calls": stepped - compiled}))
"""


def _env() -> dict:
    return {**os.environ, "MUJOCO_GL": "disable"}


def _timed(argv: list[str]) -> tuple[float, str]:
    tic = time.perf_counter()
    out = subprocess.run(argv, check=True, capture_output=True, text=True, env=_env()).stdout
    return time.perf_counter() - tic, out


def _same_steps(results: Path, repeats: int) -> dict:
    """The run's own steps as bare mj_step, in this process: the twin's model from the scenario's start, the loop's
    ctrl set to the command the run sent at each tick (its results file's twin/command), then the period's steps in
    one call. The same commands from the same state give the run's trajectory (its last pose is compared), so the
    physics has the run's contacts and solver work, which the bare process's constant command need not have. Also
    through the drive's own calls for a chunk (PaperPD.run: mj_getState, mj_forward + mj_implicit, mj_step for the
    rest) with nothing between them, which leaves the Python between the calls as the rest of the loop's physics."""
    import numpy as np
    from bench_twin import replay

    from twin.io.scenario import load_scenario
    from twin.studies.tracking import scenario_twin

    scenario = load_scenario(SCENARIO)
    arrays = np.load(results)
    commands, last_pose = arrays["twin/command"][:-1].tolist(), arrays["twin/pose"][-1]
    twin = scenario_twin(scenario)
    steps = int(round(scenario.controller.period_s / twin.model.timestep_s))
    times, as_drive, worst = [], [], 0.0
    for _ in range(repeats):
        for drive_calls in (False, True):
            seconds, d = replay(twin, scenario.initial_pose.as_tuple(), commands, steps, drive_calls)
            (as_drive if drive_calls else times).append(seconds)
            end = d.qpos[twin.physics.qpos_adr:twin.physics.qpos_adr + 2]
            worst = max(worst, float(np.max(np.abs(end - last_pose[:2]))))
    return {"bare_s": min(times), "drive_calls_s": min(as_drive), "last_xy_difference_m": worst}


def _physics_pairs(pairs: int) -> dict:
    """The loop's physics against the same steps alone, in one process, alternated ``pairs`` times: a 120 s run
    in process (``run_tracking``, as `twin run` calls it) with a clock around the drive's MuJoCo calls only
    (mj_getState, mj_forward, mj_implicit, mj_step in twin/robot/paper_drive.py and physics.py; the bodies' poses'
    mj_kinematics is left out), then the run's own commands replayed through the same calls with nothing between
    them. The median and range of the pairs' ratios: the replay and the run are seconds apart, where the bench's
    process figures are minutes apart (which put the same ratio at 1.13-1.39 in four sittings)."""
    import mujoco
    import numpy as np
    from bench_twin import replay

    import twin.robot.paper_drive as paper_drive
    import twin.robot.physics as physics
    from twin.io.scenario import load_scenario
    from twin.studies.tracking import run_tracking, scenario_twin

    spent = [0.0]
    pc = time.perf_counter

    def clocked(fn):
        def call(*args, **kwargs):
            tic = pc()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[0] += pc() - tic
        return call

    class Clocked:  # the modules' ``mujoco``: the same names, the drive's calls clocked
        pass

    fake = Clocked()
    for name in dir(mujoco):
        setattr(fake, name, getattr(mujoco, name))
    for name in ("mj_step", "mj_forward", "mj_implicit", "mj_getState"):
        setattr(fake, name, clocked(getattr(mujoco, name)))
    scenario = load_scenario(SCENARIO)
    twin = scenario_twin(scenario)
    steps = int(round(scenario.controller.period_s / twin.model.timestep_s))
    ratios, runs, replays = [], [], []
    for _ in range(pairs):
        paper_drive.mujoco, physics.mujoco = fake, fake
        spent[0] = 0.0
        try:
            result = run_tracking(scenario, twin=twin)
        finally:
            paper_drive.mujoco, physics.mujoco = mujoco, mujoco
        in_run = spent[0]
        commands = result.plants["twin"].command.array[:-1].tolist()
        alone, d = replay(twin, scenario.initial_pose.as_tuple(), commands, steps, drive_calls=True)
        a = twin.physics.qpos_adr
        if not np.array_equal(d.qpos[a:a + 2], result.plants["twin"].pose.array[-1, :2]):
            raise SystemExit("bench_run_budget: the replay left the run's trajectory")
        runs.append(in_run)
        replays.append(alone)
        ratios.append(in_run / alone)
    ratios.sort()
    return {"pairs": pairs, "in_run_s": runs, "alone_s": replays, "ratio_median": ratios[len(ratios) // 2],
            "ratio_range": [ratios[0], ratios[-1]]}


def measure(repeats: int, rate_Hz: int) -> dict:
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_performance import TWIN, _compile_bytecode

    spy = shutil.which("py-spy")
    if spy is None:
        raise SystemExit("bench_run_budget: py-spy is not installed: pip install py-spy")
    _compile_bytecode()
    scene = str(ROOT / "models" / "scene.xml")
    rows = []
    with tempfile.TemporaryDirectory() as out:
        run = [*TWIN, "run", str(SCENARIO), "--no-record", "--out", out]
        _timed(run)
        for _ in range(repeats):
            raw = Path(out) / "samples.txt"
            _timed([spy, "record", "-r", str(rate_Hz), "-f", "raw", "-o", str(raw), "--", *run])
            twin_s, _ = _timed(run)
            bare_s, bare_parts = _timed([sys.executable, "-c", BARE_CHILD, scene, str(SIMULATED_S)])
            python_s, _ = _timed([sys.executable, "-c", "pass"])
            rows.append({"twin_run_s": twin_s, "bare_process_s": bare_s, "python_s": python_s,
                         "bare_parts_s": json.loads(bare_parts), "shares": shares(raw.read_text())})
        same_steps = _same_steps(sorted(Path(out).glob("*.npz"))[-1], repeats)
    same_steps["pairs"] = _physics_pairs(max(7, repeats))
    best = min(rows, key=lambda r: r["twin_run_s"])
    return {"same_steps": same_steps, "repeats": repeats, "rate_Hz": rate_Hz, "best": best,
            "twin_run_s": [r["twin_run_s"] for r in rows], "bare_process_s": [r["bare_process_s"] for r in rows],
            "bare_parts_s": {k: min(r["bare_parts_s"][k] for r in rows) for k in best["bare_parts_s"]},
            "python_s": min(r["python_s"] for r in rows),
            "share_ranges": {k: (min(r["shares"].get(k, 0.0) for r in rows), max(r["shares"].get(k, 0.0) for r in rows))
                             for k in best["shares"] if k not in ("samples", "torn")}}


def report(m: dict) -> str:
    bare = min(m["bare_process_s"])
    run = m["best"]["twin_run_s"]
    ms = lambda s: f"{1000 * s:.0f}"  # noqa: E731
    lines = [f"`twin run` as a process: {ms(run)} ms (best of {m['repeats']}: "
             f"{', '.join(ms(s) for s in m['twin_run_s'])}); the bare process: {ms(bare)} ms "
             f"({', '.join(ms(s) for s in m['bare_process_s'])}): **{run / bare:.2f}x**. "
             f"{m['best']['shares']['samples']} whole samples at {m['rate_Hz']} Hz of that run's profiled twin "
             f"({m['best']['shares']['torn']} torn, left out).", "",
             "| the bare process | ms |", "|---|---|",
             f"| interpreter start (`python -c pass`, a process of its own) | {ms(m['python_s'])} |"]
    lines += [f"| {k} | {ms(v)} |" for k, v in m["bare_parts_s"].items()]
    lines += ["", "| `twin run` | ms | share of the samples (range over the repeats) |", "|---|---|---|"]
    shares_ = {k: v for k, v in m["best"]["shares"].items() if k not in ("samples", "torn")}
    for k, v in sorted(shares_.items(), key=lambda kv: -kv[1]):
        lo, hi = m["share_ranges"][k]
        lines.append(f"| {k} | {ms(v * run)} | {100 * v:.1f} % ({100 * lo:.1f}-{100 * hi:.1f}) |")
    physics = shares_.get(PHYSICS, 0.0) * run
    stepping = m["bare_parts_s"]["mj_step, 120 s in ten-step calls"]
    same = m["same_steps"]
    lines += ["", f"MuJoCo's calls in the loop: {ms(physics)} ms against the bare process's {ms(stepping)} ms of "
              f"stepping ({physics / stepping:.2f}x) and {ms(same['bare_s'])} ms for the run's own steps as bare "
              f"mj_step in one process (its commands replayed: last position within "
              f"{same['last_xy_difference_m']:.1g} m of the run's; {physics / same['bare_s']:.2f}x), "
              f"{ms(same['drive_calls_s'])} ms for the same steps through the drive's calls with nothing between "
              f"them (save, the first step split in two, the rest: {same['drive_calls_s'] / same['bare_s']:.2f}x). "
              f"What the loop's physics costs beyond that is the Python between the calls. In one process, "
              f"alternated ({same['pairs']['pairs']} pairs), the run's drive calls cost "
              f"{same['pairs']['ratio_median']:.2f}x (median; {same['pairs']['ratio_range'][0]:.2f}-"
              f"{same['pairs']['ratio_range'][1]:.2f}) the same steps through the same calls alone. What is not "
              f"physics: {ms(run - physics)} ms, where 1.3x the bare process leaves {ms(1.3 * bare - stepping)} ms "
              f"for everything but the bare stepping."]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rate-Hz", type=int, default=250)
    parser.add_argument("--json", action="store_true", help="the measurements as JSON instead of markdown")
    args = parser.parse_args()
    m = measure(args.repeats, args.rate_Hz)
    print(json.dumps(m, indent=2) if args.json else report(m))


if __name__ == "__main__":
    main()
