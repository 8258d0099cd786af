"""A scenario on the MuJoCo twin and the reduced model, through the control loop (twin/control/loop.py).

The same controller code drives both plants in the same run: the twin, and the
reduced model of eqs. (3) + (5) with the delta the controller uses. Errors are
always measured against each plant's ground truth.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from twin.control.behaviours import RandomWalker, SafetyLayer, ScanGuard
from twin.control.interfaces import ControllerTick, Observation
from twin.control.loop import (
    DRIVE,
    ERRORS,
    ODOMETRY,
    WHEEL_ANGLES,
    CommandLimits,
    Controller,
    DynamicCompensation,
    PlantTrace,
    TraceLogger,
    run_loop,
)
from twin.control.metrics import navigation_metrics, plant_metrics, tracking_errors
from twin.control.trajectory import Reference
from twin.control.trajectory import stack as stack_references
from twin.errors import ConfigError, ParameterError
from twin.io.config import check_range
from twin.io.provenance import provenance, shown
from twin.io.scenario import Scenario
from twin.io.scenario_schema import ControllerSpec, PoseSource
from twin.limits import MAX_DURATION_S
from twin.reduced.adaptive import FixedDelta
from twin.reduced.model import Delta, ReducedPlant
from twin.robot.assemble import RadiiChoice
from twin.robot.build import TwinModel, load_twin
from twin.robot.channel import CommandChannel
from twin.robot.clearance import Clearance
from twin.robot.params import DriveParams
from twin.robot.sim import Twin, build_twin
from twin.robot.steps import whole_steps
from twin.state import Frame, PlanarState, SensorTrace, Signals, float_rows

PLANTS = ("twin", "reduced")
#: The switch sensors and how many of their reading's first fields are switches (1.0 on): the navigation
#: metrics count their events.
SWITCHES = {"bumpers": 3, "cliffs": 3, "wheel_drops": 2}
BODY_POSE = ("x", "y", "z", "qw", "qx", "qy", "qz")


@dataclass
class TrackingResult:
    scenario: Scenario
    t: np.ndarray
    reference: Signals
    """x, y, theta (unwrapped), v, omega, v_dot, omega_dot of the reference at each tick."""
    plants: dict[str, PlantTrace]
    delta_used: Delta
    delta_source: str
    delta_analytic: Delta
    wall_s: float
    body_poses: dict[str, Signals] = field(default_factory=dict)
    """Twin bodies' world poses at each tick: name -> position x, y, z [m] and quaternion qw..qz."""
    frames: list[Frame] = field(default_factory=list)
    """The twin's fixed frames (/tf_static): the footprint to the base, the base to each sensor's site."""
    drive: DriveParams | None = None
    """The twin's drive parameters (battery, encoders, motors), for what a bag's core state reports."""
    model_path: Path | None = None
    """The MJCF the twin was compiled from."""

    def provenance(self) -> dict:
        """The model file, the scenario, the drive profile and delta's source (twin.io.provenance)."""
        return provenance(model=self.model_path, scenario=self.scenario.path,
                          drive_profile=self.scenario.drive.profile, delta_source=self.delta_source)

    def results_dict(self) -> dict:
        return {name: trace.metrics.as_dict() for name, trace in self.plants.items()}


def _errors_and_metrics(trace: PlantTrace, reference: Signals, t: np.ndarray, scenario: Scenario) -> None:
    """A plant's theta unwrapped, its errors against ground truth and its metrics (and those of what it measured)."""
    trace.pose["theta"] = np.unwrap(trace.pose["theta"])
    trace.errors = Signals(ERRORS, tracking_errors(reference.array, trace.pose.array, trace.velocity.array))
    measured = np.asarray(trace.measured_pose.array, dtype=float).copy()
    measured[:, 2] = np.unwrap(measured[:, 2])
    measured_errors = tracking_errors(reference.array, measured, trace.measured_velocity.array)
    trace.metrics = plant_metrics(t, trace.errors.array, scenario.metrics.regulation_band_m,
                                  scenario.metrics.regulation_band_rad, measured_errors)


@dataclass
class LiveRun:
    """A run as it goes, for a live view (twin/io/live.py and the views beside it). Read it, never change it: the
    twin is the one being run. At each tick the rows have grown by that tick before the watchers are shown it."""

    scenario: Scenario
    twin: Twin
    t: np.ndarray
    """Every tick's time [s]."""
    references: list[Reference]
    """The reference at every tick (known before the run)."""
    period_s: float
    plants: tuple[str, ...]
    """The plants run ("twin", and "reduced" unless left out)."""
    logger: TraceLogger
    """Each plant's rows so far: ``logger.latest("twin")["pose"]`` is the twin's ground-truth (x, y, theta) now."""
    sensor_rows: dict[str, list]
    """Each of the twin's sensors' reports so far, by sensor name (empty lists without telemetry)."""


class Watcher(Protocol):
    """What watches a run live: started with the run, shown each tick (index, time [s]), closed at its end."""

    def start(self, run: LiveRun) -> None: ...

    def tick(self, k: int, t_s: float) -> None: ...

    def close(self) -> None: ...


@contextlib.contextmanager
def _watching(watchers: Sequence[Watcher], run: LiveRun):
    """Start each watcher; yield their tick hooks; close those started, last first, whatever happens."""
    started: list[Watcher] = []
    try:
        for watcher in watchers:
            watcher.start(run)
            started.append(watcher)
        yield [watcher.tick for watcher in watchers]
    finally:
        for watcher in reversed(started):
            watcher.close()


class TwinPlant:
    """The MuJoCo twin as a :class:`~twin.control.interfaces.Plant`: the controller reads its odometry or
    its ground truth. A command's latency is the twin's own (its command channel, twin/robot/channel.py)."""

    def __init__(self, twin: Twin, pose_source: PoseSource):
        self.twin = twin
        self.pose_source = pose_source

    def measure(self) -> Observation:
        truth = self.twin.ground_truth()
        return Observation(truth if self.pose_source == "ground_truth" else self.twin.odometry(), truth)

    def command(self, v_m_s: float, omega_rad_s: float) -> None:
        self.twin.command(v_m_s, omega_rad_s)

    def advance(self, duration_s: float) -> None:
        self.twin.advance(duration_s)

    def readings(self) -> dict[str, object]:
        return self.twin.readings()


class ReducedModelPlant:
    """The reduced plant as a :class:`~twin.control.interfaces.Plant`: it measures its own exact state. With
    input delays (per channel, from an identified delta file) each command reaches it that much later, through
    the same command channel as the twin's (twin/robot/channel.py), on a clock in seconds."""

    #: Instants closer than this [s] are one: the delays and the control period are written in decimal.
    SLACK_S = 1e-12

    def __init__(self, plant: ReducedPlant, dead_time_s: dict[str, float] | None = None):
        self.plant = plant
        delay = dead_time_s or {"v": 0.0, "omega": 0.0}
        self.channel = CommandChannel(delay=(delay["v"], delay["omega"]), slack=self.SLACK_S)
        self._now = 0.0

    @property
    def cmd(self) -> tuple[float, float]:
        return (self.channel.target.v, self.channel.target.omega)

    def measure(self) -> Observation:
        state = self.plant.state
        return Observation(state, state)

    def command(self, v_m_s: float, omega_rad_s: float) -> None:
        self.channel.command(self._now, v_m_s, omega_rad_s)

    def advance(self, duration_s: float) -> None:
        channel, slack = self.channel, self.SLACK_S
        if channel.line.immediate:
            self.plant.advance(*self.cmd, duration_s)
            return
        end = self._now + duration_s
        while True:
            due = channel.line.next_arrival()
            arriving = due is not None and due < end - slack
            at = due if arriving else end
            if at > self._now + slack:
                self.plant.advance(*self.cmd, at - self._now)
                self._now = at
            if not arriving:
                break
            channel.receive(at)
        self._now = end


def sensor_trace(topic: str | None, reading: type, rows: list, info: object = None) -> SensorTrace:
    """One sensor's reports at each tick as a trace: float fields as columns, array fields (a scan's ranges)
    as (ticks, length) arrays."""
    first = rows[0] if rows else None
    array_fields = [f for i, f in enumerate(reading._fields) if first is not None and np.ndim(first[i]) > 0]
    scalar_fields = [f for f in reading._fields if f not in array_fields]
    if not array_fields:
        return SensorTrace(topic, reading, Signals(reading._fields, float_rows(rows, len(reading._fields))), info=info)
    index = {f: i for i, f in enumerate(reading._fields)}
    scalars = np.array([[row[index[f]] for f in scalar_fields] for row in rows], dtype=float)
    arrays = {f: np.array([row[index[f]] for row in rows], dtype=float) for f in array_fields}
    return SensorTrace(topic, reading, Signals(tuple(scalar_fields), scalars.reshape(len(rows), len(scalar_fields))),
                       arrays, info)


def scenario_twin(scenario: Scenario, model: TwinModel | None = None, *,
                  odometry_radii_m: RadiiChoice | None = None) -> Twin:
    """The twin a scenario describes: its model (or ``model``, already compiled), drive profile, command
    latency and odometry (or ``odometry_radii_m``: a sweep variant's worn wheels)."""
    model = model if model is not None else load_twin(scenario.model, world=scenario.world)
    radii = scenario.odometry_radii if odometry_radii_m is None else odometry_radii_m
    return build_twin(model, scenario.drive.kobuki, odometry_radii_m=radii, command_latency_s=scenario.drive.latency_s,
                      sensors=scenario.sensors)


def with_layers(spec: ControllerSpec, controller: ControllerTick, twin: Twin) -> ControllerTick:
    """``controller`` behind the layers the scenario switches on (twin/control/behaviours.py): the scan guard,
    then the Kobuki's safety controller, which has the last word (the cmd_vel mux's priority)."""
    sensors = twin.sensors
    events = [name for name in ("bumpers", "cliffs", "wheel_drops") if name in sensors]
    if spec.behaviour == "random_walker" and not ({"bumpers", "cliffs"} & set(events)):
        raise ConfigError("controller.behaviour: random_walker turns on bumpers and cliffs: switch on "
                          "sensors.bumpers or sensors.cliffs")
    if spec.scan_guard.enabled:
        if "scan" not in sensors:
            raise ConfigError("controller.scan_guard.enabled: the scan guard reads the laser: switch on sensors.scan")
        geometry = sensors["scan"].info
        origin = next(f.xyz_m for f in twin.physics.static_frames() if f.child == geometry.frame)
        angles = geometry.angle_min_rad + geometry.angle_increment_rad * np.arange(geometry.rays)
        controller = ScanGuard(controller, spec.scan_guard, angles, sensor_x_m=origin[0])
    if spec.safety.enabled:
        if not events:
            raise ConfigError("controller.safety.enabled: the safety controller reads the bumpers, cliffs and wheel "
                              "drops: switch on at least one of them under sensors")
        controller = SafetyLayer(controller, spec.safety, spec.rate_Hz)
    return controller


def check_control_period(rate_Hz: float, physics_step_s: float) -> float:
    """The control period [s], refused unless it is a whole number of physics steps."""
    period = 1.0 / rate_Hz
    if period < physics_step_s - 1e-12:
        raise ConfigError(f"controller.rate_Hz: {rate_Hz:g} Hz is above the physics rate ({1 / physics_step_s:g} Hz)")
    whole_steps(period, physics_step_s, "controller.rate_Hz")
    return period


def _check_run_options(record_bodies: bool, telemetry: bool, plants: tuple[str, ...]) -> None:
    if record_bodies and not telemetry:
        raise ValueError("run_tracking: record_bodies needs telemetry")
    unknown = sorted(set(plants) - set(PLANTS))
    if unknown or "twin" not in plants:
        raise ValueError(f"run_tracking: plants must include twin, from {PLANTS}; got {plants!r}")


def run_duration(scenario: Scenario, duration_s: float | None) -> float:
    """A run's duration [s] (the scenario's when None), checked: positive, within the limit, at least one control
    period."""
    duration = scenario.duration_s if duration_s is None else duration_s
    check_range("duration_s", duration, 0.0, MAX_DURATION_S, low_open=True)
    period = scenario.controller.period_s
    if duration < period:
        raise ParameterError("duration_s", f"{duration:g} s is shorter than one control period ({period:g} s)")
    return duration


def run_tracking(scenario: Scenario, *, duration_s: float | None = None, twin: Twin | None = None,
                 record_bodies: bool = True, adapter=None, events=(), controller_delta: Delta | None = None,
                 plants: tuple[str, ...] = PLANTS, telemetry: bool = True,
                 watchers: Sequence[Watcher] = ()) -> TrackingResult:
    """Run a scenario on both plants. ``twin`` may be passed to reuse a compiled model.

    ``adapter(plant_name, initial_delta, period_s)`` makes a per-plant delta estimator
    (twin.reduced.adaptive) that the dynamic law then uses tick by tick; by default delta is
    fixed. ``events`` are (time_s, callable(twin)) run once at the first tick at or
    after their time (a payload added mid-run, say). ``controller_delta`` overrides
    the scenario's delta source (a sweep's stale or re-identified delta). ``plants`` names the plants to run
    (the twin always): a sweep, which reads only the twin's metrics, leaves the reduced plant out.
    ``telemetry=False`` leaves out the twin's drive, odometry and wheel-angle traces (None), which only the
    files and recordings read; ``record_bodies`` needs them. ``watchers`` (:class:`Watcher`: a live view, a
    pacer) are started before the first tick, shown each tick after it is logged, and closed at the end; they only
    read, so the result is the one without them.
    """
    tic = time.perf_counter()
    _check_run_options(record_bodies, telemetry, plants)
    spec = scenario.controller
    duration = run_duration(scenario, duration_s)
    if twin is None:
        twin = scenario_twin(scenario)
    dt_phys = twin.model.timestep_s
    period = check_control_period(spec.rate_Hz, dt_phys)
    if controller_delta is not None:
        delta, delta_source = controller_delta, "given"
    else:
        delta, delta_source = spec.dynamic.delta.value(twin.model.delta), spec.dynamic.delta.description
        if spec.dynamic.delta.source == "analytic":
            delta_source = f"analytic: the physics of {shown(twin.model.path)}"
    n = int(round(duration * spec.rate_Hz))
    t = np.arange(n + 1) * period

    x0, y0, th0 = scenario.initial_pose.as_tuple()
    twin.reset(x0, y0, th0)
    dead_time = spec.dynamic.delta.dead_time.as_dict() if controller_delta is None else {"v": 0.0, "omega": 0.0}
    running = {"twin": TwinPlant(twin, spec.pose_source)}
    if "reduced" in plants:
        running["reduced"] = ReducedModelPlant(ReducedPlant(delta, PlanarState(x0, y0, th0), substep_s=dt_phys),
                                               dead_time)
    dynamic = DynamicCompensation(spec.dynamic.k_v, spec.dynamic.k_omega) if spec.dynamic.enabled else None
    limits = CommandLimits(spec.limits.v_max_m_s, spec.limits.omega_max_rad_s)
    law = scenario.controller.law
    if spec.behaviour == "random_walker":
        controllers = {name: RandomWalker(spec.random_walker, spec.rate_Hz) for name in running}
    elif law is not None and law.is_controller:  # the user's whole controller, one instance per plant
        controllers = {name: law.make() for name in running}
    else:
        controllers = {name: Controller(scenario.kinematic_law(), adapter(name, delta, period) if adapter is not None
                                        else FixedDelta(delta), dynamic, limits) for name in running}
    controllers = {name: with_layers(spec, controller, twin) for name, controller in controllers.items()}
    ref_rows = [scenario.trajectory.sample(float(tk)) for tk in t]

    pending = sorted(events, key=lambda e: e[0])

    def apply_events(k: int, t_k: float) -> None:
        while pending and pending[0][0] <= t[k] + 1e-12:
            pending.pop(0)[1](twin)

    # Rows as tuples per tick, arrays once at the end (cheaper than numpy row writes at every tick).
    drive_rows, wheel_rows, xpos_rows, xquat_rows = [], [], [], []
    sensor_rows: dict[str, list] = {name: [] for name in twin.sensors}

    probe = Clearance(twin.physics) if telemetry else None
    clearance_rows: list[float] | None = [] if probe is not None and probe.has_obstacles else None

    def log_twin(k: int, t_k: float) -> None:
        ds = twin.drive_state()
        drive_rows.append((ds.voltage_left_V, ds.voltage_right_V, ds.torque_left_N_m, ds.torque_right_N_m,
                           ds.wheel_speed_left_rad_s, ds.wheel_speed_right_rad_s))
        for name, rows in sensor_rows.items():
            rows.append(twin.read(name))
        wheel_rows.append(twin.wheel_angles())
        if clearance_rows is not None:
            clearance_rows.append(probe.measure())
        if record_bodies:
            xpos, xquat = twin.body_poses()
            xpos_rows.append(xpos)
            xquat_rows.append(xquat)

    logger = TraceLogger(t.size, list(running), dynamic is not None)
    with _watching(watchers, LiveRun(scenario, twin, t, ref_rows, period, tuple(running), logger,
                                           sensor_rows)) as hooks:
        traces = run_loop(running, controllers, ref_rows, t, period, dynamic=dynamic is not None,
                          before_tick=[apply_events], after_tick=([log_twin] if telemetry else []) + hooks,
                          logger=logger)
    reference = stack_references(ref_rows)
    if telemetry:
        traces["twin"].drive = Signals(DRIVE, float_rows(drive_rows, len(DRIVE)))
        traces["twin"].sensors = {name: sensor_trace(sensor.topic, sensor.reading, sensor_rows[name],
                                                     getattr(sensor, "info", None))
                                  for name, sensor in twin.sensors.items()}
        odometry = traces["twin"].sensors["odometry"].signals
        traces["twin"].odometry = Signals(ODOMETRY, odometry.array[:, :len(ODOMETRY)])
        traces["twin"].wheel_angles = Signals(WHEEL_ANGLES, float_rows(wheel_rows, len(WHEEL_ANGLES)))
    bodies = {}
    if record_bodies:  # every body's (n, 3) positions and (n, 4) quaternions, split by body once
        xpos, xquat = np.array(xpos_rows), np.array(xquat_rows)
        bodies = {twin.mj.body(i).name: Signals(BODY_POSE, np.hstack([xpos[:, i], xquat[:, i]]))
                  for i in range(1, twin.mj.nbody)}
    for trace in traces.values():
        _errors_and_metrics(trace, reference, t, scenario)
    twin_trace = traces["twin"]
    if telemetry and (clearance_rows is not None or set(SWITCHES) & set(twin_trace.sensors)):
        columns = {name: twin_trace.sensors[name].signals.array[:, :n]
                   for name, n in SWITCHES.items() if name in twin_trace.sensors}
        twin_trace.metrics = dataclasses.replace(twin_trace.metrics, navigation=navigation_metrics(
            t, twin_trace.pose.array[:, :2], bumpers=columns.get("bumpers"), cliffs=columns.get("cliffs"),
            wheel_drops=columns.get("wheel_drops"),
            clearance_m=np.array(clearance_rows) if clearance_rows is not None else None))
    return TrackingResult(scenario, t, reference, traces, delta, delta_source, twin.model.delta,
                          time.perf_counter() - tic, bodies, twin.physics.static_frames(), twin.model.drive,
                          twin.model.path)
