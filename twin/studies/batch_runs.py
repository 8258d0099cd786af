"""An excitation and a tracking run of every twin of a :class:`~twin.batch.lanes.TwinBatch` at once: the batch's
forms of twin/studies/excitation_run.py's ``run_excitation`` and twin/studies/tracking.py's ``run_tracking`` (the
twin alone, the delta given, no telemetry: what a sweep's rows read), with the same records per twin."""

from __future__ import annotations

import time

import numpy as np

from twin.batch.lanes import TwinBatch
from twin.batch.numerics import ESTIMATORS
from twin.control.loop import POSE, VELOCITY, PlantTrace
from twin.control.trajectory import stack as stack_references
from twin.errors import ConfigError
from twin.io.scenario import Scenario
from twin.reduced.excitation import ExcitationSpec, generate
from twin.reduced.model import DELTA_KEYS, Delta
from twin.reduced.record import VelocityRecord
from twin.robot.steps import whole_steps
from twin.state import Signals
from twin.studies.tracking import TrackingResult, _errors_and_metrics, check_control_period, run_duration


def excite(batch: TwinBatch, spec: ExcitationSpec) -> list[VelocityRecord | None]:
    """run_excitation on every twin: the records the identifier reads (None for a twin that stopped)."""
    t, v_cmd, w_cmd = generate(spec)
    rate = batch.twins[0].model.drive.odometry_rate_Hz
    if abs(spec.rate_Hz - rate) > 1e-9:
        raise ConfigError(f"excitation.rate_Hz: must equal the odometry rate ({rate} Hz) on the twin")
    n = batch.n
    batch.reset(0.0, 0.0, 0.0)
    v, w = np.zeros((t.size, n)), np.zeros((t.size, n))
    for k in range(t.size):
        if k > 0:
            batch.advance()
            v[k], w[k] = batch.odometry.v, batch.odometry.omega
        batch.command(np.full(n, float(v_cmd[k])), np.full(n, float(w_cmd[k])))
    return [VelocityRecord(t, v_cmd, w_cmd, v[:, i].copy(), w[:, i].copy(),
                           source=f"twin excitation ({spec.kind}, seed {spec.seed})",
                           meta={"model": str(twin.model.path), "excitation": spec.kind, "seed": spec.seed,
                                 "duration_s": spec.duration_s}) if batch.alive[i] else None
            for i, twin in enumerate(batch.twins)]


#: The columns recorded per tick, as the loop's TraceLogger has them.
_TRUTH, _MEASURED, _KINEMATIC, _COMMAND, _DELTA = slice(0, 5), slice(5, 10), slice(10, 12), slice(12, 14), slice(14, 18)


def controller_unbatchable(spec) -> str | None:
    """Why the scenario's controller cannot run on arrays (None: it can): the built-in kinematic laws only, without
    behaviours or layers."""
    if spec.law is not None:
        return "controller.law is the user's own"
    if spec.behaviour != "track" or spec.scan_guard.enabled or spec.safety.enabled:
        return "controller.behaviour, scan_guard or safety is on"
    return None


def track(batch: TwinBatch, scenario: Scenario, deltas: np.ndarray, estimator: str = "fixed", *,
          duration_s: float | None = None) -> list[TrackingResult | None]:
    """run_tracking of ``scenario`` on every twin with the controller's delta given per twin (``deltas``: N x 4) and
    ``estimator`` (fixed, rls, martins) from it; the twin plant alone, no telemetry. None for a twin that stopped."""
    tic = time.perf_counter()
    spec = scenario.controller
    reason = controller_unbatchable(spec)
    if reason is not None:
        raise ValueError(f"batch track: {reason}")
    duration = run_duration(scenario, duration_s)
    period = check_control_period(spec.rate_Hz, batch.dt)
    if whole_steps(period, batch.dt, "controller.rate_Hz") != batch.period_steps:
        raise ValueError("batch track: the control period is not the batch's")
    n_ticks = int(round(duration * spec.rate_Hz))
    t = np.arange(n_ticks + 1) * period
    law = scenario.kinematic_law()
    zeta, b, arrays = law.zeta, law.b, type(law).arrays
    dynamic = spec.dynamic.enabled
    k_v, k_w = spec.dynamic.k_v, spec.dynamic.k_omega
    v_max, w_max = spec.limits.v_max_m_s, spec.limits.omega_max_rad_s
    deltas = np.asarray(deltas, float).reshape(batch.n, 4)
    est = ESTIMATORS[estimator](*deltas.T, period)
    x0, y0, th0 = scenario.initial_pose.as_tuple()
    batch.reset(x0, y0, th0)
    refs = [scenario.trajectory.sample(float(tk)) for tk in t]
    rec = np.zeros((t.size, 18, batch.n))
    previous = (np.zeros(batch.n), np.zeros(batch.n))
    ground_truth = spec.pose_source == "ground_truth"
    last = t.size - 1
    with np.errstate(all="ignore"):  # a stopped twin's stale numbers may overflow; its row is an error
        for k, t_k in enumerate(t.tolist()):
            truth = batch.truth
            odo = batch.odometry
            measured = truth if ground_truth else (odo.x, odo.y, odo.theta, odo.v, odo.omega)
            row = rec[k]
            row[_TRUTH] = truth
            row[_MEASURED] = measured
            if k == last:  # the last tick sends nothing: the loop repeats the last command
                row[10:] = rec[k - 1, 10:] if k else 0.0
                break
            mx, my, mth, mv, mw = measured
            u_v, u_w, u_vd, u_wd = arrays(refs[k], mx, my, mth, mv, mw, zeta, b, np.cos, np.sin)
            if dynamic:
                sigma_v, sigma_w = u_vd + k_v * (u_v - mv), u_wd + k_w * (u_w - mw)
                est.update(mv, mw, previous, (sigma_v, sigma_w), (u_v - mv, u_w - mw))
                d1, d2, d3, d4 = est.current()
                v_cmd, w_cmd = d1 * sigma_v + d3 * mv, d2 * sigma_w + d4 * mw
                row[_DELTA] = (d1, d2, d3, d4)
            else:
                v_cmd, w_cmd = u_v, u_w
            bad = ~(np.isfinite(v_cmd) & np.isfinite(w_cmd)) & batch.alive
            for i in np.flatnonzero(bad).tolist():
                batch.fail(i, f"the controller produced a non-finite command at t = {t_k:.2f} s")
            command = (np.minimum(np.maximum(v_cmd, -v_max), v_max), np.minimum(np.maximum(w_cmd, -w_max), w_max))
            row[_KINEMATIC] = (u_v, u_w)
            row[_COMMAND] = command
            batch.command(*command)
            previous = command
            batch.advance()
    reference = stack_references(refs)
    wall = time.perf_counter() - tic
    results: list[TrackingResult | None] = []
    for i, twin in enumerate(batch.twins):
        if not batch.alive[i]:
            results.append(None)
            continue
        lane = rec[:, :, i]
        trace = PlantTrace(pose=Signals(POSE, lane[:, 0:3].copy()), velocity=Signals(VELOCITY, lane[:, 3:5].copy()),
                           measured_pose=Signals(POSE, lane[:, 5:8].copy()),
                           measured_velocity=Signals(VELOCITY, lane[:, 8:10].copy()),
                           kinematic=Signals(VELOCITY, lane[:, _KINEMATIC].copy()),
                           command=Signals(VELOCITY, lane[:, _COMMAND].copy()),
                           delta_estimates=Signals(DELTA_KEYS, lane[:, _DELTA].copy()) if dynamic else None)
        _errors_and_metrics(trace, reference, t, scenario)
        results.append(TrackingResult(scenario, t, reference, {"twin": trace}, Delta(*deltas[i]), "given",
                                      twin.model.delta, wall / batch.n, {}, [], twin.model.drive, twin.model.path))
    return results
