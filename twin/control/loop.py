"""The tracking loop, in the shape of dm_control's ``Environment.step``: a controller tick, a logger and a
loop of a few lines over typed parts (twin/control/interfaces.py).

At each control tick the same controller reads each plant's measured state, computes the kinematic law
(eqs. 8-10) and, unless disabled, the inverse-dynamics law (eq. 11) with its estimator's delta, limits the
result and sends it as a held command; then every plant advances by one control period. Hooks run before
each tick (timed events: a payload added mid-run) and after it (telemetry of one plant). Pure numerics.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from twin.control.interfaces import (
    ControllerTick,
    DeltaEstimator,
    HasSensors,
    KinematicLaw,
    Observation,
    Plant,
    Sensing,
    TickResult,
)
from twin.control.laws import inverse_dynamics, regressors
from twin.control.metrics import PlantMetrics
from twin.control.trajectory import Reference
from twin.errors import PhysicsError
from twin.reduced.adaptive import EstimatorTick
from twin.reduced.model import DELTA_KEYS
from twin.state import SensorTrace, Signals, float_rows

POSE = ("x", "y", "theta")
VELOCITY = ("v", "omega")
DRIVE = ("voltage_left_V", "voltage_right_V", "torque_left_N_m", "torque_right_N_m", "wheel_speed_left_rad_s",
         "wheel_speed_right_rad_s")
ERRORS = ("e_x_m", "e_y_m", "e_theta_rad", "e_v_m_s", "e_omega_rad_s")
ODOMETRY = ("x", "y", "theta", "v", "omega")
WHEEL_ANGLES = ("left_rad", "right_rad")
Hook = Callable[[int, float], None]


@dataclass(frozen=True)
class DynamicCompensation:
    """The inverse-dynamics law's velocity-loop gains k_v, k_omega [1/s] (eq. 11)."""

    k_v: float
    k_omega: float


@dataclass(frozen=True)
class CommandLimits:
    v_max_m_s: float
    omega_max_rad_s: float


class Controller:
    """One controller: a kinematic law, optional inverse dynamics with a delta estimator, command limits."""

    def __init__(self, law: KinematicLaw, estimator: DeltaEstimator, dynamic: DynamicCompensation | None,
                 limits: CommandLimits):
        self.law, self.estimator, self.dynamic, self.limits = law, estimator, dynamic, limits

    def tick(self, t_s: float, ref: Reference, measured, previous_command: tuple[float, float]) -> TickResult:
        u = self.law(ref, measured)
        delta = None
        if self.dynamic is not None:
            sigma_v, sigma_w = regressors(u, measured, self.dynamic.k_v, self.dynamic.k_omega)
            self.estimator.update(EstimatorTick(t_s, measured, previous_command, (sigma_v, sigma_w),
                                                (u.v - measured.v, u.omega - measured.omega)))
            delta = self.estimator.current()
            v_cmd, w_cmd = inverse_dynamics(delta, sigma_v, sigma_w, measured)
        else:
            v_cmd, w_cmd = u.v, u.omega
        if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
            raise PhysicsError(f"the controller produced a non-finite command at t = {t_s:.2f} s")
        v_max, w_max = self.limits.v_max_m_s, self.limits.omega_max_rad_s
        return TickResult(u, (min(max(v_cmd, -v_max), v_max), min(max(w_cmd, -w_max), w_max)), delta)


@dataclass
class PlantTrace:
    """One plant over the control ticks t[0..n], column by name (``trace.pose.x``, ``trace.errors["e_x_m"]``).

    pose, velocity: ground truth; measured_*: what the controller read; kinematic: the kinematic law's
    output; command: what was sent (the last row repeats the one before: nothing is sent at the end)."""

    pose: Signals
    velocity: Signals
    measured_pose: Signals
    measured_velocity: Signals
    kinematic: Signals
    command: Signals
    drive: Signals | None = None
    """Wheel voltages [V], motor torques at the wheel [N m], wheel speeds [rad/s] (the twin only)."""
    delta_estimates: Signals | None = None
    """The delta the dynamic law used at each tick (None without dynamic compensation)."""
    errors: Signals | None = None
    metrics: PlantMetrics | None = None
    odometry: Signals | None = None
    """What the robot's odometry reported at each tick (x, y, theta, v, omega), whatever the controller read."""
    wheel_angles: Signals | None = None
    """Wheel joint angles [rad] (the twin only)."""
    sensors: dict[str, SensorTrace] = dataclasses.field(default_factory=dict)
    """Each of the twin's sensors' reports at each tick, by sensor name (twin/robot/sensors)."""


class TraceLogger:
    """The traces, row by row: plain tuples appended per tick and turned into arrays once at the end
    (a numpy row assignment per column and tick cost more than the controller's arithmetic)."""

    _FIELDS = ("pose", "velocity", "measured_pose", "measured_velocity", "kinematic", "command")

    def __init__(self, n_ticks: int, names: Sequence[str], dynamic: bool):
        self.n_ticks, self.dynamic = n_ticks, dynamic
        self._rows = {name: {field: [] for field in self._FIELDS + ("delta_estimates",)} for name in names}

    def record(self, name: str, k: int, obs: Observation, out: TickResult | None) -> None:
        rows = self._rows[name]
        m, g = obs.measured, obs.truth
        rows["pose"].append((g.x, g.y, g.theta))
        rows["velocity"].append((g.v, g.omega))
        rows["measured_pose"].append((m.x, m.y, m.theta))
        rows["measured_velocity"].append((m.v, m.omega))
        if out is None:  # the last tick sends nothing: repeat the last command
            for field in ("kinematic", "command", "delta_estimates"):
                column = rows[field]
                column.append(column[-1] if column else (0.0,) * (4 if field == "delta_estimates" else 2))
            return
        rows["kinematic"].append((out.kinematic.v, out.kinematic.omega))
        rows["command"].append(out.command)
        d = out.delta
        rows["delta_estimates"].append((d.delta1, d.delta2, d.delta3, d.delta4) if d is not None else (0.0,) * 4)

    def latest(self, name: str) -> dict[str, tuple]:
        """Plant ``name``'s last recorded row of each trace (pose, velocity, measured_*, kinematic, command),
        for a live view during the run; empty before the first tick."""
        rows = self._rows[name]
        return {field: column[-1] for field, column in rows.items() if column}

    @property
    def traces(self) -> dict[str, PlantTrace]:
        out = {}
        for name, rows in self._rows.items():
            def signals(names, field, rows=rows, plant=name):
                data = rows[field]
                if len(data) != self.n_ticks:
                    raise ValueError(f"trace {plant}/{field}: {len(data)} rows for {self.n_ticks} ticks")
                return Signals(names, float_rows(data, len(names)))

            out[name] = PlantTrace(
                pose=signals(POSE, "pose"), velocity=signals(VELOCITY, "velocity"),
                measured_pose=signals(POSE, "measured_pose"),
                measured_velocity=signals(VELOCITY, "measured_velocity"),
                kinematic=signals(VELOCITY, "kinematic"), command=signals(VELOCITY, "command"),
                delta_estimates=signals(DELTA_KEYS, "delta_estimates") if self.dynamic else None)
        return out


def _no_readings() -> dict:
    return {}


def run_loop(plants: Mapping[str, Plant], controllers: Mapping[str, ControllerTick], references: Sequence[Reference],
             t: np.ndarray, period_s: float, *, dynamic: bool, before_tick: Sequence[Hook] = (),
             after_tick: Sequence[Hook] = (), logger: TraceLogger | None = None) -> dict[str, PlantTrace]:
    """Drive every plant with its controller over the ticks t[0..n]; returns each plant's trace. ``logger`` (one
    made for these plants and ticks) lets a hook read the rows recorded so far."""
    logger = logger if logger is not None else TraceLogger(t.size, list(plants), dynamic)
    last = t.size - 1
    # Each plant's parts bound once: this loop runs at the control rate, where lookups add up.
    lanes = [(name, plant.measure, plant.command, controllers[name].tick) for name, plant in plants.items()]
    # A controller that reads sensors gets its plant's readings before its tick (none: a plant without them).
    sensing = [(controllers[name].sense, plant.readings if isinstance(plant, HasSensors) else _no_readings)
               for name, plant in plants.items() if isinstance(controllers[name], Sensing)]
    previous = {name: (0.0, 0.0) for name in plants}
    advances = [plant.advance for plant in plants.values()]
    record = logger.record
    for k, t_k in enumerate(t.tolist()):
        for hook in before_tick:
            hook(k, t_k)
        for sense, readings in sensing:
            sense(readings())
        for name, measure, command, tick in lanes:
            obs = measure()
            if k == last:
                record(name, k, obs, None)
                continue
            out = tick(t_k, references[k], obs.measured, previous[name])
            record(name, k, obs, out)
            command(*out.command)
            previous[name] = out.command
        for hook in after_tick:
            hook(k, t_k)
        if k < last:
            for advance in advances:
                advance(period_s)
    return logger.traces
