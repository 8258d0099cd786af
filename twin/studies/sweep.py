"""Perturbation sweeps: for every variant, analytic and re-identified delta and tracking with
(a) the nominal robot's delta (stale), (b) re-identified delta, (c) on-line adaptation.

Execution is local (a process pool over every core) or on Ray; each variant is a
pure function of its spec, so both give the same rows. The results table is
appended one complete, flushed and fsynced line per finished variant, keyed by
a hash of the variant's spec: ``--resume`` skips keys already present and a
sweep killed at any moment ends, once resumed, with every variant exactly once.
"""

from __future__ import annotations

import csv
import io
import json
import os
import socket
import time
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

from twin.errors import ConfigError, ParameterError
from twin.io.atomic import write_text
from twin.io.progress import Progress
from twin.io.provenance import provenance, shown
from twin.io.scenario import load_scenario
from twin.limits import MAX_WORKERS
from twin.robot.build import DEFAULT_MODEL
from twin.robot.perturb import Perturbation, perturbed_twin_model
from twin.studies.pool import WORKER_ENV, process_pool
from twin.studies.sweep_batch import run_batch, scenario_unbatchable
from twin.studies.sweep_report import write_plots, write_sweep_recording
from twin.studies.sweep_spec import (
    FIELD_UNITS,
    RESULTS,
    SIDECAR,
    TRACE_DIR,
    SweepSpec,
    columns,
)
from twin.studies.variant import VariantTask, run_variant

COLUMN_DOCS = {
    "variant": "hash of the variant's spec (perturbation + sweep settings): the resume key",
    "delta1_analytic": "delta1 [s] from the perturbed twin's physics (likewise delta2 [s], delta3, delta4 [-])",
    "delta1_identified": "delta1 [s] re-identified on the perturbed twin by the Table 2 protocol",
    "fit_v_percent": "held-out fit of the re-identified model, v [%] (likewise omega)",
    "a_stale_max_position_error_m": "(a) the nominal robot's analytic delta: max position error, settled (the 2nd "
                                    "half) [m]",
    "b_reidentified_max_position_error_m": "(b) re-identified delta: the same [m]",
    "c_online_max_position_error_m": "(c) on-line adaptation from the nominal delta: the same [m]",
    "*_mean_position_error_m": "mean position error from t_reg (the regulation time) on [m]",
    "*_max_e_theta_rad": "max heading error, settled (the 2nd half) [rad]",
    "*_rms_e_v_m_s": "RMS speed error from t_reg on [m/s]",
    "*_controller_frame_max_position_error_m": "max position error, settled (the 2nd half), against the pose the "
                                               "controller was given (its odometry, or ground truth) [m]",
    "status": "ok or error",
    "error": "the one-line error of a failed variant",
    "seconds": "wall time of the variant [s] (the only column that differs between runs; in a batch, the batch's "
               "time over its variants)",
}


# ------------------------------------------------------------------ the table
class ResultsTable:
    """results.csv, appended durably one complete line per variant."""

    def __init__(self, path: Path, cols: list[str]):
        self.path = path
        self.cols = cols

    def read_done(self) -> dict[str, dict]:
        """Rows already present, keyed by variant. A partial last line (a kill mid-write) is dropped."""
        if not self.path.exists():
            return {}
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            data = data[: data.rfind(b"\n") + 1]
            with open(self.path, "r+b") as handle:
                handle.truncate(len(data))
                os.fsync(handle.fileno())
        reader = csv.DictReader(io.StringIO(data.decode()))
        if reader.fieldnames and list(reader.fieldnames) != self.cols:
            raise ConfigError(f"{self.path}: its columns do not match this sweep (another sweep's results?)")
        return {row["variant"]: row for row in reader}

    def start(self) -> None:
        if not self.path.exists() or self.path.stat().st_size == 0:
            self._write_line(self.cols)

    def append(self, row: dict) -> None:
        self._write_line([_cell(row.get(c, "")) for c in self.cols])

    def _write_line(self, cells: list) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        with open(self.path, "a", newline="") as handle:
            handle.write(buf.getvalue())  # one write of one whole line
            handle.flush()
            os.fsync(handle.fileno())


def _cell(value) -> str:
    if isinstance(value, float):
        return repr(value)
    return "" if value is None else str(value)


# ------------------------------------------------------------------ backends
Backend = Literal["auto", "local", "batch", "ray"]
"""Where the variants run: one variant per task of a local process pool; batches of variants stepped together in
each worker process of that pool (twin/batch: the paper profile without sensors,
twin.studies.sweep_batch.scenario_unbatchable; the same rows, 1.46x faster than the pool on a thousand shortened
variants on a 2-core machine: docs/performance.md); or one variant per task of a Ray cluster. ``auto`` (the
default) is ``batch`` where the scenario allows it and the sweep has at least AUTO_BATCH_MIN variants per worker,
else ``local``."""
#: The fewest variants per worker for which ``auto`` batches: a judgment, not a measured optimum. The batch is faster
#: from ten variants a worker on (end to end 1.2x on one worker, 1.1x on two: bench/bench_batch.py crossover); below
#: this the unbatched path is kept for its rows, which land one by one (progress, and what a kill loses), where a
#: batch's land together when it ends (docs/performance.md).
AUTO_BATCH_MIN = 100
#: The most variants one batch steps together: a batch's rows land together, so a kill loses the batches in flight
#: (one per worker, each at most this many).
MAX_BATCH = 250


def _check_ray_address(address: str, timeout_s: float = 3.0) -> None:
    """Fail fast, with a clear line, when nothing answers at a Ray address (host:port)."""
    target = address.split("://")[-1]
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        raise ParameterError("ray_address", f"{address}: expected host:port (e.g. 10.0.0.5:6379)")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ParameterError(
            "ray_address", f"{address}: no Ray cluster answers there ({exc.strerror or exc})"
        ) from None


def _run_local(tasks, workers, on_row):
    if workers == 1:
        for task in tasks:
            on_row(run_variant(task))
        return
    with process_pool(workers, preload=("twin.studies.sweep", "twin.studies.identification", "twin.studies.tracking",
                                        "twin.robot.sim")) as pool:
        futures = [pool.submit(run_variant, t) for t in tasks]
        for future in as_completed(futures):
            on_row(future.result())


def _run_batches(tasks, workers, threads, on_rows):
    size = min(MAX_BATCH, -(-len(tasks) // workers))
    batches = [tasks[i:i + size] for i in range(0, len(tasks), size)]
    if workers == 1 or len(batches) == 1:
        for batch in batches:
            on_rows(run_batch(batch, threads))
        return
    with process_pool(min(workers, len(batches)), preload=("twin.studies.sweep_batch",)) as pool:
        futures = [pool.submit(run_batch, batch, threads) for batch in batches]
        for future in as_completed(futures):
            on_rows(future.result())


def check_backend(backend: Backend, scenario, record_variants: bool, model_path: str | None,
                  variants: int = 0, workers: int = 1) -> Backend:
    """The backend that runs: ``batch`` refused, naming why, where the scenario (on ``model_path``) does not allow
    it; ``auto`` resolved (``batch`` where allowed with at least AUTO_BATCH_MIN of ``variants`` per worker)."""
    if backend not in ("batch", "auto"):
        return backend
    reason = scenario_unbatchable(scenario, record_variants, model_path)
    if backend == "auto":
        return "batch" if reason is None and variants >= AUTO_BATCH_MIN * workers else "local"
    if reason is not None:
        raise ParameterError("backend", f"batch: {reason}; run it with --backend local")
    return backend


def _run_ray(tasks, workers, address, on_row):
    try:
        import ray
    except ImportError:
        raise ParameterError("backend", "ray: Ray is not installed (pip install 'twin[ray]' or 'ray>=2.60')") from None
    if address:
        _check_ray_address(address)
    started = False
    if not ray.is_initialized():
        kwargs = dict(include_dashboard=False, log_to_driver=False, logging_level="ERROR",
                      runtime_env={"env_vars": dict(WORKER_ENV)})
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=workers, **kwargs)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(run_variant)
        pending = [remote.remote(t) for t in tasks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            on_row(ray.get(done[0]))
    finally:
        if started:
            ray.shutdown()


# ------------------------------------------------------------------ the sweep
@dataclass
class SweepOutcome:
    spec: SweepSpec
    out_dir: Path
    rows: list[dict]
    skipped: int
    ran: int
    wall_s: float
    outputs: list[Path]
    provenance: dict = field(default_factory=dict)
    """The scenario, the model every variant perturbs, its drive profile and the three studies' delta
    (twin.io.provenance)."""

    def as_dict(self) -> dict:
        return {"sweep": self.spec.name, "out": str(self.out_dir), "variants": len(self.rows), "ran": self.ran,
                "skipped": self.skipped, "wall_s": self.wall_s, "outputs": [str(p) for p in self.outputs],
                "provenance": self.provenance, "rows": self.rows}


def run_sweep(spec: SweepSpec, out_dir: str | Path, *, workers: int | None = None, backend: Backend = "auto",
              ray_address: str | None = None, resume: bool = False, progress: Progress | None = None,
              plots: bool = True, record: bool = True, model_path: str | Path | None = None,
              threads: int = 1) -> SweepOutcome:
    """Run every variant of ``spec``; ``model_path`` replaces the scenario's model (a calibrated robot, say).
    ``threads``: the physics threads of each batch (the batch backend)."""
    tic = time.perf_counter()
    out = Path(out_dir)
    if workers is None:
        workers = os.cpu_count() or 1
    if not 1 <= workers <= MAX_WORKERS:
        raise ParameterError("workers", f"must be in [1, {MAX_WORKERS}], got {workers}")
    if backend not in get_args(Backend):
        raise ParameterError("backend", f"must be one of {', '.join(get_args(Backend))}, got {backend!r}")
    requested = backend
    if not 1 <= threads <= MAX_WORKERS:
        raise ParameterError("threads", f"must be in [1, {MAX_WORKERS}], got {threads}")
    if ray_address and backend != "ray":
        raise ParameterError("ray_address", "only with the ray backend")
    if backend == "ray" and ray_address:
        _check_ray_address(ray_address)
    cols = columns(spec)
    table = ResultsTable(out / RESULTS, cols)
    if (out / RESULTS).exists() and not resume:
        raise ParameterError("resume", f"{out / RESULTS} exists: resume to continue that sweep, or choose another "
                                       f"output folder")
    scenario = load_scenario(spec.scenario_path)
    if model_path is None:
        model_path = scenario.model
    model_path = None if model_path is None else str(model_path)
    backend = check_backend(backend, scenario, spec.record_variants, model_path, len(spec.variants), workers)
    if threads > 1 and backend != "batch":
        raise ParameterError("threads", "only with the batch backend (auto chose local here)" if backend == "local"
                             and requested == "auto" else "only with the batch backend")
    out.mkdir(parents=True, exist_ok=True)
    done = table.read_done() if resume else {}
    world_path = None if scenario.world is None else str(scenario.world)
    nominal = perturbed_twin_model(Perturbation(), model_path, world_path).delta
    tasks = []
    keys = []
    for variant in spec.variants:
        key = spec.variant_key(variant)
        keys.append(key)
        if key in done:
            continue
        trace = str(out / TRACE_DIR / f"{key}.npz") if record else None
        recordings = str(out / "variants") if spec.record_variants else None
        tasks.append(VariantTask(key, variant, str(spec.scenario_path), spec.tracking_duration_s,
                                 spec.identification.__dict__, spec.adaptation, tuple(nominal.as_array()), trace,
                                 recordings, model_path, world_path))
    table.start()
    sidecar = {
        "sweep": spec.name, "file": str(spec.path) if spec.path else None, "raw": spec.raw,
        "scenario": str(spec.scenario_path), "model": model_path,
        "swept_fields": {f: FIELD_UNITS[f] for f in spec.swept_fields},
        "fixed_fields": {f: FIELD_UNITS[f] for f in spec.fixed_fields},
        "variants": len(spec.variants), "nominal_delta": nominal.as_dict(), "backend": backend, "workers": workers,
        "columns": cols, "column_docs": COLUMN_DOCS,
    }
    write_text(out / SIDECAR, json.dumps(sidecar, indent=2) + "\n")

    if progress is not None:
        if tasks:
            progress.start_count(f"{spec.name}: variants on {workers} {backend} worker{'s' * (workers > 1)}",
                                 len(tasks), "variant")
        else:
            progress.stage(f"{spec.name}: every variant already done")

    def on_row(row):
        table.append(row)
        if progress is not None:
            progress.advance(1)

    try:
        if tasks:
            if backend == "ray":
                _run_ray(tasks, workers, ray_address, on_row)
            elif backend == "batch":
                _run_batches(tasks, workers, threads, lambda rows: [on_row(row) for row in rows])
            else:
                _run_local(tasks, workers, on_row)
    finally:
        if progress is not None:
            progress.close()
    all_rows = table.read_done()
    rows = [all_rows[k] for k in keys if k in all_rows]
    outputs = [out / RESULTS, out / SIDECAR]
    if plots:
        if progress is not None:
            progress.stage("plots and the recording")
        outputs += write_plots(spec, rows, out, nominal)
    if record:
        outputs += write_sweep_recording(spec, rows, out)
    ident = spec.identification
    model_file = model_path if model_path is not None else DEFAULT_MODEL
    where = provenance(model=model_file, scenario=spec.scenario_path, drive_profile=scenario.drive.profile,
                         delta_source=f"(a) the nominal robot's analytic delta, the physics of {shown(model_file)}; "
                                      f"(b) re-identified on each variant ({ident.signal}, {ident.duration_s:g} s, "
                                      f"seed {ident.seed}); (c) adapted on line ({spec.adaptation}) from (a)'s")
    return SweepOutcome(
        spec, out, rows, len(spec.variants) - len(tasks), len(tasks), time.perf_counter() - tic, outputs, where
    )
