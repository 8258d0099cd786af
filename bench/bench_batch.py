"""Variants stepped as a batch (twin/batch) against bare physics and against the process pool (issue #27).

    python bench/bench_batch.py scan [--sizes 1 10 100 1000] [--tracking 4 --identification 3]
    python bench/bench_batch.py threads [--size 100]
    python bench/bench_batch.py montecarlo [--samples 1000 --workers 2]
    python bench/bench_batch.py inprocess [--size 50]
    python bench/bench_batch.py period [--sizes 100 1000] [--rounds 40]
    python bench/bench_batch.py crossover [--sizes 10 25 50 100] [--rounds 4] [--workers 1]

- scan: N variants of scenarios/sweeps/monte_carlo.yaml's ranges as one batch on one core
  (twin.studies.sweep_batch.run_batch: the builds, both excitations, the fits, (a), (b), (c)), its time per variant
  over the bare physics of one variant
  (mj_step over the variant's simulated time, ten steps per call, on its own driven model from the settled robot,
  for up to 10 of the N variants), and over the bare physics of the same steps (the commands the batch gave up to 10
  of its twins replayed as bare mj_step from each run's start: the same trajectories bit for bit, so the same
  contacts and solver work, which a constant command does not have); each N in its own process, whose maximum
  resident set over N is the memory per variant (beside N = 1's, the process's own).
- threads: one batch on 2 physics threads against 1, beside bare mj_step of the same models on 2 threads against 1
  (the machine's own ceiling).
- inprocess: tracking alone (sweep_circle, 4 s, RLS) on N twins: TwinBatch + track against run_tracking twin by twin,
  and bare mj_step interleaved variant by variant (ten steps each, as the batch steps) against variant after variant,
  each over bare mj_step variant after variant; three sittings.
- period: the marginal cost of a control period: N twins (payloads over 0-5 kg) driving a circle; a round is ten
  periods of every twin as a batch (command + advance), and the same steps as bare mj_step (ten per call) variant
  after variant (what a variant alone costs) and in lock-step (ten steps of each variant in turn), taken in
  alternation round after round (this machine's speed drifts within seconds); for each, the ratio of the sums over
  the variant-after-variant bare physics and the median of the rounds' ratios.
- crossover: `twin sweep` of the Monte-Carlo's first S variants on one worker, batch against the unbatched path,
  alternated round by round, for each S: where batching starts to pay end to end (`--backend auto`'s threshold).
- montecarlo: `twin sweep` of the Monte-Carlo (durations shortened as given) end to end as a process, batch against
  the local process pool, on the same workers; the two results tables compared row by row.

Durations are shortened from the sweep file's (60 s tracking, 30 s identification) so that a thousand variants fit
in minutes on two cores; the ratios are per simulated second. Bytecode is compiled first (the machine sets
PYTHONDONTWRITEBYTECODE).
"""

from __future__ import annotations

import argparse
import compileall
import csv
import json
import math
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
SWEEP = ROOT / "scenarios" / "sweeps" / "monte_carlo.yaml"
sys.path.insert(0, str(Path(__file__).parent))
from bench_twin import replay, settled_data  # noqa: E402


def _sweep_doc(samples: int, tracking_s: float, ident_s: float) -> dict:
    """scenarios/sweeps/monte_carlo.yaml with its scenario's path made absolute, its durations and sample count as
    given."""
    raw = yaml.safe_load(SWEEP.read_text())
    raw.update(scenario=str(SWEEP.parent / raw["scenario"]), tracking_duration_s=tracking_s)
    raw["identification"] = {**raw["identification"], "duration_s": ident_s}
    raw["random"] = {**raw["random"], "samples": samples}
    return raw


def _spec(samples: int, tracking_s: float, ident_s: float):
    from twin.studies.sweep_spec import parse_sweep

    return parse_sweep(_sweep_doc(samples, tracking_s, ident_s))


def _tasks(spec):
    from twin.robot.perturb import Perturbation, perturbed_twin_model
    from twin.studies.sweep import VariantTask

    nominal = tuple(perturbed_twin_model(Perturbation()).delta.as_array())
    return [VariantTask(spec.variant_key(v), v, str(spec.scenario_path), spec.tracking_duration_s,
                        spec.identification.__dict__, spec.adaptation, nominal, None) for v in spec.variants]


def _bare_models(tasks, count: int):
    from twin.robot.perturb import Perturbation, perturbed_twin_model
    from twin.robot.sim import build_twin

    step = max(1, len(tasks) // count)
    twins = [build_twin(perturbed_twin_model(Perturbation.from_mapping(t.perturbation))) for t in tasks[::step][:count]]
    out = []
    for twin in twins:
        d = settled_data(twin)
        d.ctrl[list(twin.model.loop_actuators)] = (0.1, 0.1)
        out.append((twin.mj, d))
    return out


def _bare(pairs, simulated_s: float, threads: int = 1) -> float:
    """Seconds of bare mj_step per variant: each model stepped over simulated_s, ten steps per call."""
    steps = int(round(simulated_s / pairs[0][0].opt.timestep)) // 10

    def run(part):
        for m, d in part:
            for _ in range(steps):
                mujoco.mj_step(m, d, nstep=10)

    tic = time.perf_counter()
    if threads == 1:
        run(pairs)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, [pairs[i::threads] for i in range(threads)]))
    return (time.perf_counter() - tic) / len(pairs)


class _Tape:
    """The commands a batch gave each of up to ten of its twins, period by period, and the pose each run started
    from, so that the same steps can be run again as bare mj_step (see :func:`_replay`). Installed on TwinBatch
    for one run_batch call; it holds only the twins it replays (the batch's memory is measured with it in place)."""

    def __init__(self, count: int):
        from twin.batch.lanes import TwinBatch

        self.count, self.runs = count, []  # runs: (twins, start pose, steps, [command rows (chosen, 2) per period])
        # Per run: the periods the batch put back (over all its twins) and which taped twins were still running,
        # as of the run's last period. A period put back reruns through the drive, which a replay of the native
        # chunk does not (a saturated period steps otherwise), and a stopped twin's commands end early.
        self.put_back, self.alive = {}, {}
        self._saved = (TwinBatch.reset, TwinBatch.advance)
        tape = self

        def reset(batch, x, y, theta):
            tape._saved[0](batch, x, y, theta)
            step = max(1, batch.n // tape.count)
            batch._taped = list(range(0, batch.n, step))[:tape.count]
            tape.runs.append(([batch.twins[i] for i in batch._taped], (x, y, theta), batch.period_steps, []))
            batch._tape, batch._run = tape.runs[-1][3], len(tape.runs) - 1

        def advance(batch):
            batch._tape.append(batch._cmd[batch._taped].copy())
            tape._saved[1](batch)
            tape.put_back[batch._run] = batch.periods_put_back
            tape.alive[batch._run] = batch.alive[batch._taped].tolist()

        TwinBatch.reset, TwinBatch.advance = reset, advance

    def close(self) -> None:
        from twin.batch.lanes import TwinBatch

        TwinBatch.reset, TwinBatch.advance = self._saved


def _replay(tape: _Tape) -> float:
    """Seconds of bare mj_step per variant over the very steps the batch ran: for each run (an excitation, a
    tracking run) and each taped twin, its model from the pose the run started at, the loop's ctrl set to the
    batch's command of each period, then mj_step for the period's steps in one call; nothing else. The same
    commands from the same state give the same trajectory, so the physics has the same contacts and solver
    iterations as in the batch, which a constant command, as _bare steps, need not have (on this machine the two
    came within its drift of each other: an excitation's commands replayed against a constant one, 0.95-1.05). The
    same steps exactly while no period was put back (:attr:`_Tape.put_back`, reported); a twin that stopped is not
    replayed."""
    total, twins_seen = 0.0, set()
    for run, (twins, pose, steps, commands) in enumerate(tape.runs):
        rows = np.array(commands)  # (periods, taped, 2)
        for j, twin in enumerate(twins):
            if not tape.alive.get(run, [True] * len(twins))[j]:
                continue
            twins_seen.add(j)
            total += replay(twin, pose, rows[:, j].tolist(), steps)[0]
    return total / max(1, len(twins_seen))


def one_size(n: int, tracking_s: float, ident_s: float, threads: int = 1) -> dict:
    from twin.studies.sweep_batch import run_batch

    spec = _spec(n, tracking_s, ident_s)
    tasks = _tasks(spec)
    simulated = 3 * tracking_s + 2 * ident_s
    run_batch(_tasks(_spec(1, 2.0, 2.0)))  # imports and caches, off the clock
    stages: dict = {}
    tape = _Tape(min(n, 10))  # it holds ten identification twins the batch would free: about 10 MB more resident
    try:
        tic = time.perf_counter()
        rows = run_batch(tasks, threads, stages)
        wall = time.perf_counter() - tic
    finally:
        tape.close()
    rss_MB = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3
    # The same steps as bare physics, right after the batch and again at the end (the machine drifts): best of both.
    replayed = [_replay(tape)]
    bare = min(_bare(_bare_models(tasks, min(n, 10)), simulated) for _ in range(2))
    replayed.append(_replay(tape))
    same = min(replayed)
    return {"variants": n, "simulated_s_per_variant": simulated, "threads": threads, "wall_s": round(wall, 2),
            "per_variant_s": round(wall / n, 4), "bare_per_variant_s": round(bare, 4),
            "ratio": round(wall / n / bare, 3), "ok": sum(r["status"] == "ok" for r in rows),
            "stages_s_per_variant": {k: round(v / n, 4) for k, v in stages.items()},
            # The stepping alone: both excitations and (a), (b), (c), their tracking twins' builds included.
            "stepping_ratio": round((stages["excite"] + stages["track"]) / n / bare, 3),
            # Over the bare physics of the same steps (the batch's own commands replayed): what the batch adds.
            "same_steps_bare_per_variant_s": round(same, 4), "same_steps_replays_s": [round(r, 4) for r in replayed],
            "ratio_over_same_steps": round(wall / n / same, 3),
            "periods_put_back": sum(tape.put_back.values()),
            "stepping_ratio_over_same_steps": round((stages["excite"] + stages["track"]) / n / same, 3),
            "max_resident_MB": round(rss_MB, 1)}


def _child(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def scan(sizes, tracking_s, ident_s) -> list[dict]:
    rows = []
    for n in sizes:
        row = _child(["one", str(n), str(tracking_s), str(ident_s)])
        rows.append(row)
        print(json.dumps(row), file=sys.stderr)
    base = rows[0]["max_resident_MB"] if rows[0]["variants"] == 1 else None
    for row in rows:
        if base is not None and row["variants"] > 1:
            row["resident_MB_per_variant"] = round((row["max_resident_MB"] - base) / (row["variants"] - 1), 2)
    return rows


def threads(size, tracking_s, ident_s) -> dict:
    one = _child(["one", str(size), str(tracking_s), str(ident_s), "1"])
    two = _child(["one", str(size), str(tracking_s), str(ident_s), "2"])
    pairs = _bare_models(_tasks(_spec(8, tracking_s, ident_s)), 8)
    b1, b2 = _bare(pairs, 20.0, 1), _bare(pairs, 20.0, 2)
    return {"batch_1_thread_s": one["wall_s"], "batch_2_threads_s": two["wall_s"],
            "batch_speedup": round(one["wall_s"] / two["wall_s"], 3), "bare_speedup": round(b1 / b2, 3)}


def crossover(sizes, tracking_s, ident_s, rounds: int, workers: int = 1) -> list[dict]:
    """`twin sweep` of the Monte-Carlo's first S variants on ``workers`` workers, batch against the unbatched path
    (`local`: at one worker the variants one after another in the CLI's own process, else a process pool), for each S
    of ``sizes``, alternated ``rounds`` times (this machine drifts): where batching starts to pay, end to end as a
    process (what `--backend auto`'s AUTO_BATCH_MIN stands for)."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for samples in sizes:
            raw = _sweep_doc(samples, tracking_s, ident_s)
            raw.pop("expect", None)
            path = Path(tmp) / f"mc{samples}.yaml"
            path.write_text(yaml.safe_dump(raw))
            times: dict = {"batch": [], "local": []}
            for r in range(rounds):
                for backend in ("batch", "local") if r % 2 == 0 else ("local", "batch"):
                    folder = Path(tmp) / f"{backend}{samples}-{r}"
                    tic = time.perf_counter()
                    subprocess.run([sys.executable, "-m", "twin.cli", "sweep", str(path), "--backend", backend,
                                    "--workers", str(workers), "--out", str(folder), "--json"], check=True,
                                   capture_output=True)
                    times[backend].append(time.perf_counter() - tic)
            ratios = sorted(a / b for a, b in zip(times["local"], times["batch"], strict=True))
            out.append({"variants": samples, "workers": workers,
                        "simulated_s_per_variant": 3 * tracking_s + 2 * ident_s,
                        "batch_s": [round(t, 2) for t in times["batch"]],
                        "local_s": [round(t, 2) for t in times["local"]],
                        "local_over_batch_median": round(statistics.median(ratios), 3),
                        "local_over_batch_range": [round(ratios[0], 3), round(ratios[-1], 3)]})
            print(json.dumps(out[-1]), file=sys.stderr)
    return out


def montecarlo(samples, workers, tracking_s, ident_s) -> dict:
    raw = _sweep_doc(samples, tracking_s, ident_s)
    raw.pop("expect", None)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mc.yaml"
        path.write_text(yaml.safe_dump(raw))
        tables = {}
        for backend in ("batch", "local"):
            folder = Path(tmp) / backend
            tic = time.perf_counter()
            subprocess.run([sys.executable, "-m", "twin.cli", "sweep", str(path), "--backend", backend, "--workers",
                            str(workers), "--out", str(folder), "--json"], check=True, capture_output=True)
            out[f"{backend}_s"] = round(time.perf_counter() - tic, 1)
            with open(folder / "results.csv") as handle:
                tables[backend] = {r["variant"]: r for r in csv.DictReader(handle)}
        worst, unequal = 0.0, 0
        for key, row in tables["local"].items():
            other = tables["batch"][key]
            for col, value in row.items():
                if col in ("seconds", "variant", "status"):
                    continue
                if col == "error" or value == "" or other[col] == "":
                    unequal += value != other[col]
                    continue
                a, b = float(other[col]), float(value)
                if math.isnan(a) or math.isnan(b):
                    unequal += math.isnan(a) != math.isnan(b)
                    continue
                worst = max(worst, abs(a - b) / max(abs(b), 1e-6))
        out.update(variants=samples, workers=workers, simulated_s_per_variant=3 * tracking_s + 2 * ident_s,
                   local_over_batch=round(out["local_s"] / out["batch_s"], 3), rows_max_relative_difference=worst,
                   cells_unequal_otherwise=unequal,
                   same_status=all(tables["batch"][k]["status"] == r["status"] for k, r in tables["local"].items()))
    return out


def inprocess(size: int) -> list[dict]:
    import numpy as np

    from twin.batch.lanes import TwinBatch
    from twin.io.scenario import load_scenario
    from twin.reduced.adaptive import RecursiveLeastSquares
    from twin.reduced.model import Delta
    from twin.robot.perturb import Perturbation, perturbed_twin_model
    from twin.studies.batch_runs import track
    from twin.studies.tracking import run_tracking, scenario_twin

    scenario = load_scenario(ROOT / "scenarios" / "sweep_circle.yaml")
    twins = [scenario_twin(scenario, perturbed_twin_model(Perturbation(payload_kg=5.0 * i / size)))
             for i in range(size)]
    deltas = np.array([twins[0].model.delta.as_array()] * size)
    nominal = Delta(*deltas[0])
    batch = TwinBatch(twins, 10)
    steps = int(round(4.0 / twins[0].mj.opt.timestep))
    out = []
    for _ in range(3):
        batched = timed(lambda: track(batch, scenario, deltas, "rls", duration_s=4.0))
        alone = timed(lambda: [run_tracking(scenario, duration_s=4.0, twin=t, controller_delta=nominal,
                                            adapter=lambda n, d, period: RecursiveLeastSquares(d, period),
                                            plants=("twin",), telemetry=False, record_bodies=False) for t in twins])
        sequential = timed(lambda: [mujoco.mj_step(t.mj, t.data, nstep=steps) for t in twins])

        def interleave():
            for _ in range(steps // 10):
                for t in twins:
                    mujoco.mj_step(t.mj, t.data, nstep=10)
        interleaved = timed(interleave)
        out.append({"batch": round(batched / sequential, 3), "unbatched": round(alone / sequential, 3),
                    "bare_interleaved": round(interleaved / sequential, 3), "bare_s": round(sequential, 3)})
        print(json.dumps(out[-1]), file=sys.stderr)
    return out


def period(sizes, rounds: int) -> list[dict]:
    out = []
    for n in sizes:
        out.append(_period_one(n, rounds if n <= 100 else max(10, rounds * 100 // n)))
        print(json.dumps(out[-1]), file=sys.stderr)
    return out


def _period_one(n: int, rounds: int) -> dict:
    import numpy as np

    from twin.batch.lanes import TwinBatch
    from twin.robot.perturb import Perturbation, perturbed_twin_model
    from twin.robot.sim import build_twin

    twins = [build_twin(perturbed_twin_model(Perturbation(payload_kg=5.0 * i / n), textures=False)) for i in range(n)]
    batch = TwinBatch(twins, 10)
    batch.reset(0.0, 0.0, 0.0)
    v, w = np.full(n, 0.2), np.full(n, 0.3)
    for _ in range(50):  # past the start's transient, on the circle
        batch.command(v, w)
        batch.advance()
    pairs = [(t.mj, t.data) for t in twins]
    periods = 10  # a round: ten periods of every variant

    def sequential():  # bare physics, variant after variant: what a variant alone costs
        for m, d in pairs:
            for _ in range(periods):
                mujoco.mj_step(m, d, nstep=10)

    def interleaved():  # bare physics in lock-step, ten steps of each variant in turn
        for _ in range(periods):
            for m, d in pairs:
                mujoco.mj_step(m, d, nstep=10)

    def batched():
        batch.sync()  # the bare rounds stepped the twins' data
        for _ in range(periods):
            batch.command(v, w)
            batch.advance()

    times: dict = {"sequential": [], "interleaved": [], "batch": []}
    for _ in range(rounds):
        for name, fn in (("sequential", sequential), ("interleaved", interleaved), ("batch", batched)):
            times[name].append(timed(fn))
    seq = times["sequential"]

    def ratio(name: str) -> tuple[float, float]:
        mine = times[name]
        return (round(sum(mine) / sum(seq), 3),
                round(statistics.median(y / x for x, y in zip(seq, mine, strict=True)), 3))

    per_period_us = sum(seq) / rounds / n / periods * 1e6
    return {"variants": n, "rounds": rounds, "bare_us_per_variant_period": round(per_period_us, 1),
            "batch_over_bare": ratio("batch"), "interleaved_over_bare": ratio("interleaved"),
            "periods_put_back": batch.periods_put_back, "exact_path_steps": batch.saturated_steps}


def timed(fn) -> float:
    tic = time.perf_counter()
    fn()
    return time.perf_counter() - tic


def main() -> None:
    compileall.compile_dir(str(ROOT / "twin"), quiet=1)
    if sys.argv[1] == "one":  # a child: one batch size
        n, tracking, ident = int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
        print(json.dumps(one_size(n, tracking, ident, int(sys.argv[5]) if len(sys.argv) > 5 else 1)))
        return
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("part", choices=["scan", "threads", "montecarlo", "inprocess", "period", "crossover"])
    p.add_argument("--sizes", type=int, nargs="+", default=None)
    p.add_argument("--rounds", type=int, default=40)
    p.add_argument("--size", type=int, default=100)
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--workers", type=int, default=None, help="montecarlo: 2 unless given; crossover: 1")
    p.add_argument("--tracking", type=float, default=4.0)
    p.add_argument("--identification", type=float, default=3.0)
    a = p.parse_args()
    if a.part == "scan":
        result = scan(a.sizes or [1, 10, 100, 1000], a.tracking, a.identification)
    elif a.part == "period":
        result = period(a.sizes or [100, 1000], a.rounds)
    elif a.part == "inprocess":
        result = inprocess(a.size if a.size != 100 else 50)
    elif a.part == "threads":
        result = threads(a.size, a.tracking, a.identification)
    elif a.part == "crossover":
        result = crossover(a.sizes or [10, 25, 50, 100], a.tracking, a.identification, min(a.rounds, 4),
                           a.workers or 1)
    else:
        result = montecarlo(a.samples, a.workers or 2, a.tracking, a.identification)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
