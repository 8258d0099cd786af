"""A sweep's variants as batches: the rows of :func:`twin.studies.variant.run_variant`, every stage of every variant
of a batch stepped together (twin/studies/batch_runs.py).

Per variant, as unbatched: its perturbed model, analytic delta, identification twin and tracking twin; the fits on
the reduced model (Levenberg-Marquardt from random starts) one variant at a time. Stepped together: the two
excitations, then (a) the stale delta, (b) the re-identified one, (c) on-line adaptation. A variant that fails at a
stage gets the row it would get unbatched (the fields filled before the failure, the one-line error) and leaves the
batch; the others go on.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from twin.batch.lanes import TwinBatch, unbatchable
from twin.errors import one_line
from twin.io.scenario import Scenario, load_scenario
from twin.reduced.identify import identify, validate
from twin.robot.build import DEFAULT_MODEL, read_drive, read_spec
from twin.robot.perturb import Perturbation, odometry_radii, perturbed_twin_model
from twin.robot.sim import build_twin
from twin.robot.steps import whole_steps
from twin.studies.batch_runs import controller_unbatchable, excite, track
from twin.studies.identification import excitation_specs
from twin.studies.tracking import scenario_twin
from twin.studies.variant import VariantTask, run_variant, save_traces, tracking_metrics

STUDIES = ("a_stale", "b_reidentified", "c_online")


def scenario_unbatchable(scenario: Scenario, record_variants: bool = False, model_path=None) -> str | None:
    """Why a sweep of ``scenario`` (on ``model_path``, else the scenario's model) cannot run as a batch (None: it
    can), before any twin is built."""
    spec = scenario.controller
    path = Path(model_path or scenario.model or DEFAULT_MODEL)
    packet_Hz = read_drive(read_spec(path), path).odometry_rate_Hz
    if abs(spec.rate_Hz - packet_Hz) > 1e-9:
        return f"controller.rate_Hz ({spec.rate_Hz:g} Hz) is not the sensor packets' rate ({packet_Hz:g} Hz)"
    if scenario.drive.kobuki is not None:
        return "drive.profile is not paper"
    if scenario.drive.latency_s:
        return "drive.command_latency_s is set"
    if scenario.sensors.any:
        return "the scenario switches sensors on"
    reason = controller_unbatchable(spec)
    if reason is not None:
        return reason
    if record_variants:
        return "the sweep records every variant's runs (record_variants)"
    return None


def _fail(row: dict, exc: Exception) -> None:
    """The row of a variant that failed, as run_variant writes it."""
    row.update(status="error", error=one_line(exc))


def run_batch(tasks: list[VariantTask], threads: int = 1, timings: dict | None = None) -> list[dict]:
    """Every variant of ``tasks`` (one sweep's: one scenario, identification and adaptation), stepped together;
    their rows, in order. A variant whose twin cannot run in a batch runs unbatched (run_variant). ``timings``, when
    given, receives the wall time of each stage [s]: build (models and twins), excite, fit, track (its twins' builds
    included), alone (variants run unbatched)."""
    tic = time.perf_counter()
    clock = _Clock(timings)
    if not tasks:
        return []
    first = tasks[0]
    scenario = load_scenario(first.scenario_path)
    rows = [{"variant": t.key, **t.perturbation, "status": "ok", "error": ""} for t in tasks]
    ident = first.identification
    lanes: list[int] = []
    models, radii, ident_twins = {}, {}, {}
    period_steps = None
    alone: list[int] = []
    for i, task in enumerate(tasks):
        try:
            perturbation = Perturbation.from_mapping(task.perturbation)
            # No textures: nothing renders a batch's variants, and they were 99 % of each model's memory.
            model = perturbed_twin_model(perturbation, task.model_path, task.world_path, textures=False)
            for k, v in model.delta.as_dict().items():
                rows[i][f"{k}_analytic"] = v
            radii[i] = odometry_radii(perturbation, scenario.odometry_radii)
            twin = build_twin(model, scenario.drive.kobuki, odometry_radii_m=odometry_radii(perturbation))
            if period_steps is None:
                period_steps = whole_steps(scenario.controller.period_s, twin.model.timestep_s, "controller.rate_Hz")
            if unbatchable(twin, period_steps) is not None:
                alone.append(i)
                continue
            models[i], ident_twins[i] = model, twin
            lanes.append(i)
        except Exception as exc:  # a variant's failure must not stop the others (run_variant's rule)
            _fail(rows[i], exc)
    clock("build")
    for i in alone:
        rows[i] = run_variant(tasks[i])
    clock("alone")
    identified = _identify(tasks, rows, lanes, ident_twins, ident, period_steps, threads, clock)
    ident_twins.clear()  # the identification twins' memory, before the tracking twins are built
    lanes = [i for i in lanes if i in identified]
    _track(tasks, rows, lanes, scenario, models, radii, identified, period_steps, threads)
    clock("track")
    share = (time.perf_counter() - tic) / len(tasks)
    for i, row in enumerate(rows):
        if i not in alone:
            row["seconds"] = share
    return rows


class _Clock:
    """Stage times into a dict, each call the time since the last."""

    def __init__(self, into: dict | None):
        self.into, self.last = into, time.perf_counter()

    def __call__(self, stage: str) -> None:
        now = time.perf_counter()
        if self.into is not None:
            self.into[stage] = self.into.get(stage, 0.0) + now - self.last
        self.last = now


def _identify(tasks, rows, lanes, twins, ident, period_steps, threads, clock) -> dict[int, np.ndarray]:
    """The Table 2 protocol on every lane's twin: both excitations stepped together, then each fit. Returns each
    surviving lane's identified delta."""
    if not lanes:
        return {}
    batch = TwinBatch([twins[i] for i in lanes], period_steps, threads)
    try:
        fit_spec, val_spec = excitation_specs(ident["signal"], ident["validation_signal"], ident["duration_s"],
                                              ident["starts"], ident["seed"])
        fitted = excite(batch, fit_spec)
        held = excite(batch, val_spec)
    except Exception as exc:  # a setting every variant shares: each variant's row says so, as unbatched
        for i in lanes:
            _fail(rows[i], exc)
        return {}
    finally:
        batch.close()
    clock("excite")
    out = {}
    for j, i in enumerate(lanes):
        if fitted[j] is None or held[j] is None:
            rows[i].update(status="error", error=batch.errors[j])
            continue
        try:
            result = identify(fitted[j], starts=ident["starts"], seed=ident["seed"], measurement="mean")
            validation = validate(held[j], result.delta, "mean")
        except Exception as exc:
            _fail(rows[i], exc)
            continue
        for k, v in result.delta.as_dict().items():
            rows[i][f"{k}_identified"] = v
        rows[i]["fit_v_percent"] = validation.fit_v_percent
        rows[i]["fit_omega_percent"] = validation.fit_omega_percent
        out[i] = result.delta.as_array()
    clock("fit")
    return out


def _track(tasks, rows, lanes, scenario, models, radii, identified, period_steps, threads) -> None:
    """(a), (b), (c) on every lane's tracking twin, then the rows' metrics and each variant's traces."""
    twins = []
    built = []
    for i in lanes:
        try:
            twins.append(scenario_twin(scenario, models[i], odometry_radii_m=radii[i]))
            built.append(i)
        except Exception as exc:
            _fail(rows[i], exc)
    if not built:
        return
    nominal = np.array([tasks[i].nominal_delta for i in built], float)
    adaptation = tasks[built[0]].adaptation
    batch = TwinBatch(twins, period_steps, threads)
    duration = tasks[built[0]].tracking_duration_s
    try:
        runs = {"a_stale": track(batch, scenario, nominal, duration_s=duration),
                "b_reidentified": track(batch, scenario, np.array([identified[i] for i in built]),
                                        duration_s=duration),
                "c_online": track(batch, scenario, nominal, adaptation, duration_s=duration)}
    except Exception as exc:  # as in _identify
        for i in built:
            _fail(rows[i], exc)
        return
    finally:
        batch.close()
    for j, i in enumerate(built):
        if not batch.alive[j]:
            rows[i].update(status="error", error=batch.errors[j])
            continue
        mine = {study: runs[study][j] for study in STUDIES}
        for study, result in mine.items():
            for metric, value in tracking_metrics(result).items():
                rows[i][f"{study}_{metric}"] = value
        if tasks[i].trace_path:
            save_traces(tasks[i].trace_path, mine)
