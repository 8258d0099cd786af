"""``twin check``: many scenario and sweep files as one CI job, their expectations as one JUnit report.

Every file is loaded (and so validated) before anything runs; a bad file is bad input. Then each runs, in
parallel if asked, its outputs go to the output folder, and its expectations are checked. A file whose run
fails (a physics error, say) is an error in the report, not the end of the job.
"""

from __future__ import annotations

import time
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from twin.errors import ConfigError, TwinError
from twin.io.config import read_yaml
from twin.io.expectations import Outcome, evaluate, evaluate_sweep
from twin.io.progress import Progress
from twin.io.scenario import load_scenario
from twin.limits import MAX_WORKERS
from twin.studies.payload_step import run_payload_study
from twin.studies.pool import process_pool
from twin.studies.run import run_scenario
from twin.studies.sweep import run_sweep
from twin.studies.sweep_spec import load_sweep

SWEEP_KEYS = ("grid", "random")
FileKind = Literal["scenario", "sweep"]


@dataclass
class CheckResult:
    file: str
    name: str
    kind: FileKind
    outcomes: list[Outcome] = field(default_factory=list)
    error: str | None = None
    seconds: float = 0.0
    outputs: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return self.error is None and all(o.passed for o in self.outcomes)


def files_of(targets: list[str]) -> list[Path]:
    """The YAML files named, and those directly inside the folders named, sorted."""
    out = []
    for target in targets:
        path = Path(target)
        if path.is_dir():
            found = sorted(path.glob("*.yaml"))
            if not found:
                raise ConfigError(f"{path}: no .yaml files in the folder")
            out += found
        elif path.is_file():
            out.append(path)
        else:
            raise ConfigError(f"{path}: no such scenario file or folder")
    return out


def kind_of(path: Path) -> FileKind:
    data = read_yaml(path, "scenario or sweep")
    return "sweep" if isinstance(data, dict) and any(k in data for k in SWEEP_KEYS) else "scenario"


def validate(paths: list[Path]) -> list[tuple[Path, FileKind]]:
    """Load every file first: a bad one stops the job before anything runs."""
    out = []
    for path in paths:
        kind = kind_of(path)
        (load_sweep if kind == "sweep" else load_scenario)(path)
        out.append((path, kind))
    return out


def check_one(path: str, kind: FileKind, out_dir: str) -> CheckResult:
    tic = time.perf_counter()
    name = Path(path).stem
    result = CheckResult(str(path), name, kind)
    try:
        if kind == "sweep":
            spec = load_sweep(path)
            outcome = run_sweep(spec, Path(out_dir) / "sweeps" / spec.name, workers=1, plots=False, record=False)
            result.outcomes = evaluate_sweep(spec.expectations, outcome.rows)
            result.outputs = [str(p) for p in outcome.outputs]
            result.name = spec.name
        else:
            scenario = load_scenario(path)
            result.name = scenario.name
            if scenario.payload_step is not None:
                run_payload_study(scenario)
            else:
                outputs = run_scenario(scenario, out_dir=out_dir)
                result.outcomes = evaluate(scenario.expectations, outputs.result.results_dict())
                result.outputs = [str(p) for p in outputs.paths]
    except TwinError as exc:
        result.error = str(exc).splitlines()[0]
    except Exception as exc:  # one file's crash is reported, the others still run
        result.error = f"{type(exc).__name__}: {exc}"
    result.seconds = time.perf_counter() - tic
    return result


def run_check(targets: list[str], *, out_dir: str | Path = "recordings/check", workers: int = 1,
              progress: Progress | None = None) -> list[CheckResult]:
    """Every file's result, in the order of the files; ``progress`` hears of each as it finishes."""
    if not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"workers: must be in [1, {MAX_WORKERS}], got {workers}")
    jobs = validate(files_of(targets))
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    if progress is not None:
        progress.start_count(f"{len(jobs)} file{'s' * (len(jobs) > 1)} on {min(workers, len(jobs))} worker"
                             f"{'s' * (min(workers, len(jobs)) > 1)}", len(jobs), "file")

    def done(result: CheckResult) -> CheckResult:
        if progress is not None:
            verdict = "ERROR" if result.error else ("pass" if result.passed else "FAIL")
            progress.advance(1, f"{result.name} {verdict} in {result.seconds:.0f} s")
        return result

    try:
        if workers == 1 or len(jobs) == 1:
            return [done(check_one(str(p), k, str(out_dir))) for p, k in jobs]
        with process_pool(min(workers, len(jobs))) as pool:
            futures = [pool.submit(check_one, str(p), k, str(out_dir)) for p, k in jobs]
            for future in as_completed(futures):
                done(future.result())
            return [f.result() for f in futures]
    finally:
        if progress is not None:
            progress.close()


def format_check(results: list[CheckResult]) -> str:
    width = max(len(r.name) for r in results)
    lines = [f"{'file':<{width + 2}}{'kind':<10}{'expectations':>13}{'failed':>8}{'time [s]':>10}  result",
             "-" * (width + 52)]
    for r in results:
        failed = sum(not o.passed for o in r.outcomes)
        verdict = "ERROR" if r.error else ("pass" if r.passed else "FAIL")
        lines.append(f"{r.name:<{width + 2}}{r.kind:<10}{len(r.outcomes):>13}{failed:>8}{r.seconds:>10.1f}  {verdict}")
        if r.error:
            lines.append(f"    error: {r.error}")
    n_fail = sum(not r.passed for r in results)
    lines.append(f"{len(results) - n_fail} passed, {n_fail} failed")
    return "\n".join(lines)
