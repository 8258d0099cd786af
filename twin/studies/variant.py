"""One sweep variant, start to finish, unbatched: :func:`run_variant` gives its row (twin/studies/sweep.py runs many;
twin/studies/sweep_batch.py gives the same rows stepping many together)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.errors import one_line
from twin.io.atomic import atomic_path
from twin.io.recording import write_tracking_recording
from twin.io.scenario import load_scenario
from twin.reduced.adaptive import MartinsAdaptive, RecursiveLeastSquares
from twin.reduced.model import Delta
from twin.robot.perturb import Perturbation, odometry_radii, perturbed_twin_model
from twin.robot.sim import build_twin
from twin.studies.identification import identify_twin
from twin.studies.sweep_spec import Adaptation
from twin.studies.tracking import run_tracking, scenario_twin


@dataclass(frozen=True)
class VariantTask:
    """Everything a worker needs, picklable."""

    key: str
    perturbation: dict
    scenario_path: str
    tracking_duration_s: float | None
    identification: dict
    adaptation: Adaptation
    nominal_delta: tuple[float, float, float, float]
    trace_path: str | None
    recording_dir: str | None = None
    """Where to write this variant's own recordings of (a), (b), (c), when the sweep asks for them."""
    model_path: str | None = None
    """The MJCF every variant perturbs (the scenario's model, or ``--model``; None: models/scene.xml)."""
    world_path: str | None = None
    """The scenario's world file (twin/robot/world.py), attached to every variant; None: none."""


def tracking_metrics(result) -> dict:
    m = result.plants["twin"].metrics
    return {"max_position_error_m": m["settled"]["max_position_error_m"],
            "mean_position_error_m": m["mean_position_error_m"],
            "max_e_theta_rad": m["settled"]["max_abs"]["e_theta_rad"],
            "rms_e_v_m_s": m["rms"]["e_v_m_s"],
            "controller_frame_max_position_error_m": m["controller_frame"]["settled"]["max_position_error_m"]}


def run_variant(task: VariantTask) -> dict:
    """One variant, start to finish. Never raises for a variant's own failure: the row says so."""
    tic = time.perf_counter()
    row: dict = {"variant": task.key, **task.perturbation, "status": "ok", "error": ""}
    try:
        perturbation = Perturbation.from_mapping(task.perturbation)
        model = perturbed_twin_model(perturbation, task.model_path, task.world_path)
        for k, v in model.delta.as_dict().items():
            row[f"{k}_analytic"] = v
        scenario = load_scenario(task.scenario_path)
        radii = odometry_radii(perturbation, scenario.odometry_radii)
        ident = task.identification
        # Re-identification sees the robot through its own odometry, mis-calibrated or not.
        ident_twin = build_twin(model, scenario.drive.kobuki, odometry_radii_m=odometry_radii(perturbation))
        report = identify_twin(twin=ident_twin,
                               starts=ident["starts"], seed=ident["seed"],
                               duration_s=ident["duration_s"], signal=ident["signal"],
                               validation_signal=ident["validation_signal"])
        for k, v in report.result.delta.as_dict().items():
            row[f"{k}_identified"] = v
        row["fit_v_percent"] = report.validation.fit_v_percent
        row["fit_omega_percent"] = report.validation.fit_omega_percent
        twin = scenario_twin(scenario, model, odometry_radii_m=radii)
        nominal = Delta(*task.nominal_delta)
        estimator = MartinsAdaptive if task.adaptation == "martins" else RecursiveLeastSquares
        bodies = task.recording_dir is not None
        # The rows read only the twin's metrics: the reduced plant and the twin's telemetry run only for a
        # recording, which shows them.
        plants = ("twin", "reduced") if bodies else ("twin",)
        common = {"duration_s": task.tracking_duration_s, "twin": twin, "record_bodies": bodies, "plants": plants,
                  "telemetry": bodies}
        runs = {
            "a_stale": run_tracking(scenario, controller_delta=nominal, **common),
            "b_reidentified": run_tracking(scenario, controller_delta=report.result.delta, **common),
            "c_online": run_tracking(scenario, controller_delta=nominal,
                                     adapter=lambda name, d, period: estimator(d, period), **common),
        }
        if task.recording_dir is not None:
            for study, result in runs.items():
                write_tracking_recording(result, Path(task.recording_dir) / f"{task.key}-{study}.rrd", twin.mj,
                                         link_latest=False)
        for study, result in runs.items():
            for metric, value in tracking_metrics(result).items():
                row[f"{study}_{metric}"] = value
        if task.trace_path:
            save_traces(task.trace_path, runs)
    except Exception as exc:  # a variant's failure, or its crash, must not stop the sweep; the row carries it
        row.update(status="error", error=one_line(exc))
    row["seconds"] = time.perf_counter() - tic
    return row


def save_traces(path: str, runs: dict) -> None:
    """The paths and position errors of (a), (b), (c), subsampled to 10 Hz, for the sweep's recording."""
    arrays = {}
    for study, result in runs.items():
        step = max(1, int(round(0.1 * result.scenario.controller.rate_Hz)))
        sl = slice(None, None, step)
        trace = result.plants["twin"]
        arrays[f"{study}/t"] = result.t[sl]
        arrays[f"{study}/x"], arrays[f"{study}/y"] = trace.pose.x[sl], trace.pose.y[sl]
        arrays[f"{study}/position_error"] = np.hypot(trace.errors.e_x_m[sl], trace.errors.e_y_m[sl])
        arrays["reference/x"], arrays["reference/y"] = result.reference.x[sl], result.reference.y[sl]
    with atomic_path(path, suffix=".npz") as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **arrays)


