"""The tracking loop: one controller, two plants, in the same run.

At each control tick (default 50 Hz) the same controller code reads each
plant's measured pose and velocity, computes the kinematic law (eqs. 8-10)
and, unless disabled, the inverse-dynamics law (eq. 11), and sends the result
as a held cmd_vel. The plants are the MuJoCo twin and the reduced model of
eqs. (3) + (5) with the delta the controller uses. Errors are always measured
against each plant's ground truth.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from twin.controllers import KINEMATIC_MODES, Measured, inverse_dynamics, regressors
from twin.config import check_range
from twin.errors import ConfigError, ParameterError, PhysicsError
from twin.limits import MAX_DURATION_S
from twin.metrics import plant_metrics, tracking_errors
from twin.reduced import Delta, ReducedPlant, ReducedState
from twin.scenario import Scenario
from twin.trajectory import stack as stack_references

PLANTS = ("twin", "reduced")


@dataclass
class PlantTrace:
    """Arrays over the control ticks t[0..n] of one plant (ground truth, what the controller read, what it sent)."""

    pose: np.ndarray          # (n+1, 3) x [m], y [m], theta [rad] ground truth
    velocity: np.ndarray      # (n+1, 2) v [m/s], omega [rad/s] ground truth
    measured_pose: np.ndarray  # (n+1, 3) what the controller read (odometry or ground truth)
    measured_velocity: np.ndarray  # (n+1, 2)
    kinematic: np.ndarray     # (n+1, 2) u_kv, u_kw (last row repeats: no command at the end)
    command: np.ndarray       # (n+1, 2) v_d, w_d sent, after the limits
    drive: np.ndarray | None = None  # (n+1, 6) voltage l/r [V], torque l/r [N m], wheel speed l/r [rad/s]
    delta_estimates: np.ndarray | None = None  # (n+1, 4) the delta the dynamic law used at each tick
    errors: np.ndarray | None = None  # (n+1, 5) e_x, e_y, e_theta, e_v, e_omega
    metrics: dict = field(default_factory=dict)


@dataclass
class TrackingResult:
    scenario: Scenario
    t: np.ndarray
    reference: np.ndarray     # (n+1, 7) x, y, theta, v, omega, v_dot, omega_dot
    plants: dict[str, PlantTrace]
    delta_used: Delta
    delta_source: str
    delta_analytic: Delta
    wall_s: float
    body_poses: dict[str, np.ndarray] = field(default_factory=dict)
    """Twin bodies' world poses at each tick: name -> (n+1, 7) position xyz + quaternion wxyz."""

    def results_dict(self) -> dict:
        return {name: trace.metrics for name, trace in self.plants.items()}


class _TwinPlant:
    def __init__(self, twin, pose_source: str):
        self.twin = twin
        self.pose_source = pose_source

    def measure(self) -> tuple[Measured, np.ndarray, np.ndarray]:
        g = self.twin.ground_truth()
        truth = np.array([g.x, g.y, g.theta]), np.array([g.v, g.omega])
        if self.pose_source == "ground_truth":
            return Measured(g.x, g.y, g.theta, g.v, g.omega), *truth
        o = self.twin.odometry()
        return Measured(o.x, o.y, o.theta, o.v, o.omega), *truth

    def command(self, v: float, w: float) -> None:
        self.twin.command(v, w)

    def advance(self, dt: float) -> None:
        self.twin.advance(dt)


class _ReducedPlant:
    def __init__(self, plant: ReducedPlant):
        self.plant = plant
        self.cmd = (0.0, 0.0)

    def measure(self):
        s = self.plant.state
        return Measured(s.x, s.y, s.theta, s.v, s.omega), np.array([s.x, s.y, s.theta]), np.array([s.v, s.omega])

    def command(self, v: float, w: float) -> None:
        self.cmd = (v, w)

    def advance(self, dt: float) -> None:
        self.plant.advance(self.cmd[0], self.cmd[1], dt)


def run_tracking(scenario: Scenario, *, duration_s: float | None = None, twin=None,
                 record_bodies: bool = True, adapter=None, events=(), controller_delta: Delta | None = None
                 ) -> TrackingResult:
    """Run a scenario on both plants. ``twin`` may be passed to reuse a compiled model.

    ``adapter(plant_name, initial_delta, period_s)`` makes a per-plant delta estimator
    (twin.adaptive) that the dynamic law then uses tick by tick; by default delta is
    fixed. ``events`` are (time_s, callable(twin)) run once at the first tick at or
    after their time (a payload added mid-run, say). ``controller_delta`` overrides
    the scenario's delta source (a sweep's stale or re-identified delta).
    """
    from twin.adaptive import FixedDelta
    from twin.sim import Twin

    tic = time.perf_counter()
    spec = scenario.controller
    duration = scenario.duration_s if duration_s is None else duration_s
    check_range("duration_s", duration, 0.0, MAX_DURATION_S, low_open=True)
    if duration < spec.period_s:
        raise ParameterError("duration_s", f"{duration:g} s is shorter than one control period ({spec.period_s:g} s)")
    if twin is None:
        twin = Twin.load(scenario.model, odometry_radii_m=scenario.odometry_radii)
    dt_phys = twin.model.timestep_s
    period = 1.0 / spec.rate_Hz
    if period < dt_phys - 1e-12:
        raise ConfigError(f"controller.rate_Hz: {spec.rate_Hz:g} Hz is above the physics rate ({1 / dt_phys:g} Hz)")
    if abs(period / dt_phys - round(period / dt_phys)) > 1e-6:
        raise ConfigError(f"controller.rate_Hz: its period {period:g} s is not a whole number of "
                          f"{dt_phys:g} s physics steps")
    if controller_delta is not None:
        delta, delta_source = controller_delta, "given"
    else:
        delta, delta_source = scenario.resolve_delta(twin.model.delta)
    n = int(round(duration * spec.rate_Hz))
    t = np.arange(n + 1) * period

    x0, y0, th0 = scenario.initial_pose.as_tuple()
    twin.reset(x0, y0, th0)
    reduced = ReducedPlant(delta, ReducedState(x0, y0, th0), substep_s=dt_phys)
    plants = {"twin": _TwinPlant(twin, spec.pose_source), "reduced": _ReducedPlant(reduced)}
    kinematic = KINEMATIC_MODES[spec.kinematic.mode](spec.kinematic.zeta, spec.kinematic.b)
    estimators = {name: (adapter(name, delta, period) if adapter is not None else FixedDelta(delta)) for name in PLANTS}
    delta_log = {name: np.zeros((n + 1, 4)) for name in PLANTS}
    pending = sorted(events, key=lambda e: e[0])

    ref_rows = [scenario.trajectory.sample(float(tk)) for tk in t]
    reference = stack_references(ref_rows)
    buffers = {name: {key: np.zeros((n + 1, width)) for key, width in
                      (("pose", 3), ("velocity", 2), ("measured_pose", 3), ("measured_velocity", 2),
                       ("kinematic", 2), ("command", 2))} for name in PLANTS}
    drive = np.zeros((n + 1, 6))
    bodies = {}
    body_ids = []
    if record_bodies:
        body_ids = [(twin.mj.body(i).name, i) for i in range(1, twin.mj.nbody)]
        bodies = {name: np.zeros((n + 1, 7)) for name, _ in body_ids}
    v_max, w_max = spec.limits.v_max_m_s, spec.limits.omega_max_rad_s

    for k in range(n + 1):
        ref = ref_rows[k]
        while pending and pending[0][0] <= t[k] + 1e-12:
            pending.pop(0)[1](twin)
        for name, plant in plants.items():
            meas, pose, vel = plant.measure()
            buf = buffers[name]
            buf["pose"][k] = pose
            buf["velocity"][k] = vel
            buf["measured_pose"][k] = (meas.x, meas.y, meas.theta)
            buf["measured_velocity"][k] = (meas.v, meas.omega)
            if k == n:
                buf["kinematic"][k] = buf["kinematic"][k - 1]
                buf["command"][k] = buf["command"][k - 1]
                delta_log[name][k] = delta_log[name][k - 1]
                continue
            u = kinematic(ref, meas)
            if spec.dynamic.enabled:
                sigma_v, sigma_w = regressors(u, meas, spec.dynamic.k_v, spec.dynamic.k_omega)
                prev = buf["command"][k - 1] if k > 0 else (0.0, 0.0)
                estimator = estimators[name]
                estimator.update(float(t[k]), meas.v, meas.omega, float(prev[0]), float(prev[1]), sigma_v, sigma_w,
                                 u.v - meas.v, u.omega - meas.omega)
                d = estimator.current()
                delta_log[name][k] = (d.delta1, d.delta2, d.delta3, d.delta4)
                v_cmd, w_cmd = inverse_dynamics(d, sigma_v, sigma_w, meas)
            else:
                v_cmd, w_cmd = u.v, u.omega
            if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
                raise PhysicsError(f"the controller produced a non-finite command at t = {t[k]:.2f} s")
            v_cmd = min(max(v_cmd, -v_max), v_max)
            w_cmd = min(max(w_cmd, -w_max), w_max)
            buf["kinematic"][k] = (u.v, u.omega)
            buf["command"][k] = (v_cmd, w_cmd)
            plant.command(v_cmd, w_cmd)
        ds = twin.drive_state()
        drive[k] = (ds.voltage_left_V, ds.voltage_right_V, ds.torque_left_N_m, ds.torque_right_N_m,
                    ds.wheel_speed_left_rad_s, ds.wheel_speed_right_rad_s)
        if body_ids:
            xpos, xquat = twin.body_poses()
            for name, i in body_ids:
                bodies[name][k, :3] = xpos[i]
                bodies[name][k, 3:] = xquat[i]
        if k < n:
            for plant in plants.values():
                plant.advance(period)

    traces = {}
    for name in PLANTS:
        buf = buffers[name]
        trace = PlantTrace(**buf, drive=drive if name == "twin" else None,
                           delta_estimates=delta_log[name] if spec.dynamic.enabled else None)
        trace.pose[:, 2] = np.unwrap(trace.pose[:, 2])
        trace.errors = tracking_errors(reference, trace.pose, trace.velocity)
        trace.metrics = plant_metrics(t, trace.errors, scenario.metrics.regulation_band_m,
                                       scenario.metrics.regulation_band_rad)
        traces[name] = trace
    return TrackingResult(scenario, t, reference, traces, delta, delta_source, twin.model.delta,
                          time.perf_counter() - tic, bodies)
