"""Scenario files (YAML) become typed, validated dataclasses here, at the edge.

Every error names the key path, e.g. ``controller.kinematic.zeta: must be in
(0, 1), got 1.5``. Unknown keys are errors: a typo is never ignored. Each
field's default, valid range, unit and meaning are declared once, on the
dataclass field (twin/schema.py); the reader takes them from there, and the
schema tables in scenarios/README.md are generated from the same fields
(:func:`schema_markdown`; a test fails when the README is stale).
"""

from __future__ import annotations

import csv
import dataclasses
import importlib
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from twin.control.interfaces import ControllerTick, KinematicLaw
from twin.control.laws import KINEMATIC_MODES
from twin.control.trajectory import ORIGIN_LIMIT_M, TRAJECTORIES, Circle, Curve, Waypoints
from twin.errors import ConfigError
from twin.io.atomic import write_text
from twin.io.config import Section, read_yaml
from twin.io.datafiles import load_dead_time, load_delta
from twin.io.expectations import parse_scenario_expectations
from twin.limits import MAX_DURATION_S
from twin.reduced.model import DELTA_KEYS, PAPER_TABLE2_DELTA, Delta
from twin.robot.kobuki import (
    KOBUKI_COMMAND_LATENCY_S,
    AccelerationLimits,
    GyroSpec,
    KobukiProfile,
    PidGains,
    SmootherSpec,
)
from twin.robot.perturb import Perturbation
from twin.schema import param, schema_rows
from twin.state import PlanarState

DeltaSourceKind = Literal["analytic", "file", "paper_table2", "inline"]
PoseSource = Literal["odometry", "ground_truth"]
KinematicMode = Literal["klancar", "paper"]
OdometryRadius = Literal["nominal", "calibrated"]
DriveProfileName = Literal["paper", "kobuki"]
DELTA_SOURCES: tuple[str, ...] = DeltaSourceKind.__args__
POSE_SOURCES: tuple[str, ...] = PoseSource.__args__
ODOMETRY_RADII: tuple[str, ...] = OdometryRadius.__args__
#: Delta values a file or an inline block may hold [s or -]: any robot's, with room to spare.
DELTA_LIMIT = 1e6
#: The physics runs at 500 Hz (2 ms steps); a controller cannot tick faster.
MAX_CONTROL_RATE_HZ = 500.0


# ------------------------------------------------------------------ schema
@dataclass(frozen=True)
class DeltaSource:
    source: DeltaSourceKind = param("analytic", doc="where the dynamic law's delta comes from: the twin's physics, "
                                                    "a `twin identify --save` file, the paper's Table 2, or inline")
    path: Path | None = None
    inline: Delta | None = None
    inline_dead_time_s: dict | None = None


@dataclass(frozen=True)
class DriveSpec:
    profile: DriveProfileName = param("paper", doc="paper: the PD loop of the paper's Appendix 1, commands taken as "
                                                   "real numbers; kobuki: the real base's command path, wheel PID, "
                                                   "gyro and sensor clock (docs/kobuki.md)")
    command_latency_s: float | None = param(
        None, low=0.0, high=1.0, unit="s",
        doc=f"the twin acts on each command this much later (transport and firmware delay; a whole number of 2 ms "
            f"physics steps); default 0 on the paper profile, {KOBUKI_COMMAND_LATENCY_S:g} on kobuki (kobuki issue "
            f"389, a user report)")
    kobuki: KobukiProfile | None = None
    """The kobuki profile's parts (None on the paper profile)."""

    @property
    def latency_s(self) -> float:
        """The command latency in force [s]: the given one, else the profile's default."""
        if self.command_latency_s is not None:
            return self.command_latency_s
        return KOBUKI_COMMAND_LATENCY_S if self.profile == "kobuki" else 0.0


@dataclass(frozen=True)
class KinematicSpec:
    mode: KinematicMode = param("klancar", doc="klancar (with feed-forward) or paper (eqs. 8-9 as printed)")
    zeta: float = param(
        0.9, low=0.0, high=1.0, low_open=True, high_open=True, doc="damping of eq. (10), the paper's epsilon"
    )
    b: float = param(800.0, low=0.0, high=1e6, low_open=True, unit="1/m^2", doc="b of eq. (10)")


@dataclass(frozen=True)
class DynamicSpec:
    enabled: bool = param(True, doc="false: the kinematic-only ablation")
    k_v: float = param(5.0, low=0.0, high=1000.0, low_open=True, unit="1/s",
                       doc="velocity-loop gain of eq. (11); below 2 rate_Hz")
    k_omega: float = param(5.0, low=0.0, high=1000.0, low_open=True, unit="1/s",
                           doc="yaw-rate-loop gain of eq. (11); below 2 rate_Hz")
    delta: DeltaSource = field(default_factory=DeltaSource)


@dataclass(frozen=True)
class LimitsSpec:
    v_max_m_s: float = param(0.7, low=0.0, high=2.0, low_open=True, unit="m/s", doc="command limit (Kobuki: 0.7)")
    omega_max_rad_s: float = param(math.pi, low=0.0, high=4 * math.pi, low_open=True, unit="rad/s",
                                   doc="command limit (Kobuki: pi)")


@dataclass(frozen=True)
class ControllerSpec:
    rate_Hz: float = param(50.0, low=0.0, high=MAX_CONTROL_RATE_HZ, low_open=True, unit="Hz",
                           doc="control rate; its period must be a whole number of 2 ms physics steps")
    pose_source: PoseSource = param("odometry", doc="what the controller reads")
    kinematic: KinematicSpec = field(default_factory=KinematicSpec)
    dynamic: DynamicSpec = field(default_factory=DynamicSpec)
    limits: LimitsSpec = field(default_factory=LimitsSpec)
    law: UserLaw | None = None
    """The user's own kinematic law or whole controller (``controller.law``), instead of ``kinematic``."""

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_Hz


@dataclass(frozen=True)
class UserLaw:
    """``controller.law: "module:Name"`` with ``controller.params``: ``Name(**params)`` is either a
    :class:`~twin.control.interfaces.KinematicLaw` (the paper's dynamic compensation then runs on it) or
    a :class:`~twin.control.interfaces.ControllerTick`, which replaces the whole controller."""

    path: str
    params: dict
    factory: object

    def make(self):
        return self.factory(**self.params)

    @property
    def is_controller(self) -> bool:
        return hasattr(self.make(), "tick")


@dataclass(frozen=True)
class InitialPose:
    x_m: float = param(0.0, low=-ORIGIN_LIMIT_M, high=ORIGIN_LIMIT_M, unit="m", doc="the robot's start")
    y_m: float = param(0.0, low=-ORIGIN_LIMIT_M, high=ORIGIN_LIMIT_M, unit="m", doc="the robot's start")
    theta_rad: float = param(0.0, low=-2 * math.pi, high=2 * math.pi, unit="rad", doc="the robot's heading")

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x_m, self.y_m, self.theta_rad)


@dataclass(frozen=True)
class MetricsSpec:
    regulation_band_m: float = param(0.01, low=0.0, high=10.0, low_open=True, unit="m",
                                     doc="position band of the regulation time")
    regulation_band_rad: float = param(0.02, low=0.0, high=math.pi, low_open=True, unit="rad",
                                       doc="heading band of the regulation time")


@dataclass(frozen=True)
class PayloadStep:
    """A payload put on the top plate while the robot drives (the study of twin/studies/payload_step.py)."""

    time_s: float = param(low=0.0, high=MAX_DURATION_S, low_open=True, unit="s", doc="when; before the end of the run")
    payload_kg: float = param(low=0.0, high=5.0, low_open=True, unit="kg", doc="the Kobuki's limit is 5 kg")
    x_m: float = param(0.0, low=-0.16, high=0.16, unit="m", doc="forward of the axle, on the top plate")
    y_m: float = param(0.0, low=-0.16, high=0.16, unit="m", doc="to the left, on the top plate")


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path | None
    duration_s: float = param(low=0.0, high=MAX_DURATION_S, low_open=True, unit="s",
                              doc="simulated time; at least one control period")
    description: str = param("", doc="free text")
    trajectory: Curve = field(default=None)
    trajectory_spec: dict = field(default_factory=dict)
    initial_pose: InitialPose = field(default_factory=InitialPose)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    model: Path | None = None
    odometry_radius: str | float = "nominal"
    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    drive: DriveSpec = field(default_factory=DriveSpec)
    raw: dict = field(default_factory=dict)
    payload_step: PayloadStep | None = None
    expectations: list = field(default_factory=list)
    """twin.io.expectations.Expectation: what the run must show (the file's ``expect:``)."""

    @property
    def odometry_radii(self) -> str | tuple[float, float]:
        """What twin.robot.sim.Twin takes as odometry_radii_m: "nominal", "calibrated" or (left, right) [m]."""
        r = self.odometry_radius
        return r if isinstance(r, str) else (r, r)

    def kinematic_law(self):
        """A fresh instance of the scenario's kinematic law (the user's own, or a built-in one)."""
        if self.controller.law is not None:
            return self.controller.law.make()
        k = self.controller.kinematic
        return KINEMATIC_MODES[k.mode](k.zeta, k.b)

    def resolve_dead_time(self) -> dict[str, float]:
        """The reduced plant's input delays {v, omega} [s]: from the delta file or the inline block (0 else)."""
        src = self.controller.dynamic.delta
        if src.source == "file":
            return load_dead_time(src.path, where="controller.dynamic.delta.path")
        if src.source == "inline" and src.inline_dead_time_s:
            return dict(src.inline_dead_time_s)
        return {"v": 0.0, "omega": 0.0}

    def resolve_delta(self, analytic: Delta) -> tuple[Delta, str]:
        """The delta the controller and the reduced plant use, and a description of where it came from."""
        src = self.controller.dynamic.delta
        if src.source == "analytic":
            return analytic, "analytic (twin model)"
        if src.source == "paper_table2":
            return PAPER_TABLE2_DELTA, "paper Table 2 means"
        if src.source == "inline":
            return src.inline, "inline"
        return load_delta(src.path, where="controller.dynamic.delta.path"), f"file {src.path}"


# ------------------------------------------------------------------ reading
WAYPOINTS = "waypoints"
#: A waypoint file's columns: x_m, y_m [m] and, optionally, t_s [s] per point.
WAYPOINT_COLUMNS = ("x_m", "y_m")
MAX_WAYPOINTS = 100_000


def _read_waypoint_file(raw: str, base: Path, key: str) -> tuple[list, list | None]:
    path = _relative_file(raw, base)
    if path.is_dir():
        raise ConfigError(f"{key}: {raw}: is a folder, expected a CSV file")
    if not path.is_file():
        raise ConfigError(f"{key}: {raw}: waypoint file not found")
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except UnicodeDecodeError:
        raise ConfigError(f"{key}: {raw}: not a UTF-8 text CSV file") from None
    if not rows:
        raise ConfigError(f"{key}: {raw}: empty file (expected a header with x_m, y_m and optionally t_s)")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in WAYPOINT_COLUMNS if c not in header]
    if missing:
        raise ConfigError(f"{key}: {raw}: column {missing[0]} is missing (header has: {', '.join(header)})")
    cols = [header.index(c) for c in WAYPOINT_COLUMNS] + ([header.index("t_s")] if "t_s" in header else [])
    points, times = [], []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        try:
            values = [float(row[i]) for i in cols]
        except (ValueError, IndexError):
            raise ConfigError(f"{key}: {raw}: line {line}: not a number") from None
        if not all(math.isfinite(v) and abs(v) <= ORIGIN_LIMIT_M * (1 if i < 2 else 10) for i, v in enumerate(values)):
            raise ConfigError(f"{key}: {raw}: line {line}: a value is not finite or beyond {ORIGIN_LIMIT_M:g} m")
        points.append(values[:2])
        if len(values) == 3:
            times.append(values[2])
    return points, (times if "t_s" in header else None)


@dataclass(frozen=True)
class WaypointSpec:
    """A smooth path (a cubic spline) through given points: ``points: [[x, y], ...]`` or ``file: path.csv``."""

    speed_m_s: float = param(0.2, low=0.0, high=2.0, low_open=True, unit="m/s",
                             doc="sets the times from the chord lengths, unless the file has a t_s column")
    closed: bool = param(False, doc="a periodic spline that returns to the first point: a lap that repeats")
    reverse: bool = param(False, doc="drive the path backwards")


def _waypoints(sec: Section, base: Path) -> tuple[Curve, dict]:
    has_points, has_file = "points" in sec.data, "file" in sec.data
    if has_points == has_file:
        raise ConfigError(f"{sec.key('points')}: give exactly one of points (a list of [x, y]) or file (a CSV)")
    times = None
    if has_file:
        raw = sec.get("file", kind=str)
        points, times = _read_waypoint_file(raw, base, sec.key("file"))
    else:
        raw_points = sec.get("points", kind=list)
        if not isinstance(raw_points, list):
            raise ConfigError(f"{sec.key('points')}: must be a list of [x, y] pairs in m")
        points = []
        for i, p in enumerate(raw_points):
            ok = (
                isinstance(p, list)
                and len(p) == 2
                and all(
                    isinstance(v, (int, float))
                    and not isinstance(v, bool)
                    and math.isfinite(v)
                    and abs(v) <= ORIGIN_LIMIT_M
                    for v in p
                )
            )
            if not ok:
                raise ConfigError(f"{sec.key('points')}[{i}]: must be [x, y] in m within {ORIGIN_LIMIT_M:g}, got {p!r}")
            points.append([float(v) for v in p])
    if not 3 <= len(points) <= MAX_WAYPOINTS:
        raise ConfigError(f"{sec.key('points')}: need 3 to {MAX_WAYPOINTS} points, got {len(points)}")
    options = WaypointSpec(**sec.read(WaypointSpec))
    speed, closed, reverse = options.speed_m_s, options.closed, options.reverse
    sec.done()
    try:
        curve = Waypoints(points, times, speed_m_s=speed, closed=closed, reverse=reverse)
    except ValueError as exc:
        raise ConfigError(f"{sec.key('points')}: {str(exc).removeprefix('waypoints: ')}") from None
    spec = {"type": WAYPOINTS, "points": len(points), "duration_s": curve.duration_s, "speed_m_s": speed,
            "closed": closed, "reverse": reverse}
    return curve, spec


def _trajectory(sec: Section, base: Path) -> tuple[Curve, dict]:
    kind = sec.choice("type", (*TRAJECTORIES, WAYPOINTS))
    if kind == WAYPOINTS:
        return _waypoints(sec, base)
    values = sec.read(TRAJECTORIES[kind])
    sec.done()
    return TRAJECTORIES[kind](**values), {"type": kind, **values}


def _relative_file(raw: str, base: Path) -> Path:
    """A path relative to the scenario file first, then to the working directory."""
    path = Path(raw)
    if not path.is_absolute() and (base / path).is_file():
        return base / path
    return path


def _delta_source(sec: Section, base: Path) -> DeltaSource:
    source = sec.read(DeltaSource)["source"]
    if source == "file":
        raw = sec.get("path", kind=str)
        path = _relative_file(raw, base)
        if path.is_dir():
            raise ConfigError(f"{sec.key('path')}: {raw}: is a folder, expected a delta file")
        if not path.is_file():
            raise ConfigError(f"{sec.key('path')}: {raw}: delta file not found")
        sec.done()
        return DeltaSource(source, path=path)
    if source == "inline":
        values = {k: sec.number(k, ..., 0.0, DELTA_LIMIT, low_open=True) for k in DELTA_KEYS}
        dead = {name: sec.number(f"dead_time_{name}_s", 0.0, 0.0, 1.0) for name in ("v", "omega")}
        sec.done()
        return DeltaSource(source, inline=Delta(**values), inline_dead_time_s=dead)
    sec.done()
    return DeltaSource(source)


def _import_object(text: str, base: Path, key: str):
    """``module:Name`` (a module on the path, or a .py file beside the scenario) -> the object."""
    module_name, sep, attr = text.partition(":")
    if not sep or not module_name or not attr:
        raise ConfigError(f"{key}: must be 'module:Name' (e.g. mypkg.laws:MyLaw), got {text!r}")
    added = str(base) not in sys.path
    if added:
        sys.path.insert(0, str(base))  # a module beside the scenario file
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"{key}: cannot import {module_name!r} ({exc.msg})") from None
    except Exception as exc:  # the user's module raised while importing
        raise ConfigError(f"{key}: importing {module_name!r} raised {type(exc).__name__}: {exc}") from None
    finally:
        if added:
            sys.path.remove(str(base))
    try:
        return getattr(module, attr)
    except AttributeError:
        raise ConfigError(f"{key}: module {module_name!r} has no {attr!r}") from None


def _user_law(sec: Section, base: Path) -> UserLaw | None:
    if "law" not in sec.data:
        if "params" in sec.data:
            raise ConfigError(f"{sec.key('params')}: only with controller.law")
        return None
    if "kinematic" in sec.data:
        raise ConfigError(f"{sec.key('law')}: give either law (your own) or kinematic (a built-in law), not both")
    path = sec.get("law", kind=str)
    params = sec.get("params", {}, kind=dict)
    if not isinstance(params, dict):
        raise ConfigError(f"{sec.key('params')}: must be a mapping of keyword arguments, got {params!r}")
    factory = _import_object(path, base, sec.key("law"))
    law = UserLaw(path, dict(params), factory)
    check_user_law(law, sec.key("law"))
    return law


def check_user_law(law: UserLaw, key: str) -> None:
    """Build the law and call it once on a sample reference and state: the Protocol, checked at load."""
    try:
        obj = law.make()
    except Exception as exc:
        raise ConfigError(f"{key}: {law.path}(**params) raised {type(exc).__name__}: {exc}") from None
    ref, state = Circle().sample(1.0), PlanarState(0.0, -0.05, 0.0, 0.1, 0.1)
    if isinstance(obj, ControllerTick):
        return
    if not isinstance(obj, KinematicLaw):
        raise ConfigError(f"{key}: {law.path} is neither a kinematic law (callable as law(ref, measured)) nor a "
                          f"controller (with tick(t_s, ref, measured, previous_command))")
    try:
        out = obj(ref, state)
        values = [float(getattr(out, k)) for k in ("v", "omega", "v_dot", "omega_dot")]
    except Exception as exc:
        raise ConfigError(f"{key}: {law.path}(ref, measured) must return v, omega, v_dot, omega_dot; it raised "
                          f"{type(exc).__name__}: {exc}") from None
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{key}: {law.path} returned a non-finite command on a sample reference")


def _controller(sec: Section, base: Path) -> ControllerSpec:
    top = sec.read(ControllerSpec)
    law = _user_law(sec, base)
    kin = sec.section("kinematic")
    kinematic = KinematicSpec(**kin.read(KinematicSpec))
    kin.done()
    dyn = sec.section("dynamic")
    dynamic_values = dyn.read(DynamicSpec)
    for name in ("k_v", "k_omega"):
        # The loop is sampled at rate_Hz: a gain past 2 rate (per second) would
        # overshoot each period by more than its own error (|1 - k T| > 1 in discrete time).
        if dynamic_values[name] / top["rate_Hz"] >= 2.0:
            raise ConfigError(f"{dyn.key(name)}: {dynamic_values[name]:g} 1/s is unstable at {top['rate_Hz']:g} Hz "
                              f"(needs < {2 * top['rate_Hz']:g})")
    dynamic = DynamicSpec(**dynamic_values, delta=_delta_source(dyn.section("delta"), base))
    dyn.done()
    lim = sec.section("limits")
    limits = LimitsSpec(**lim.read(LimitsSpec))
    lim.done()
    sec.done()
    return ControllerSpec(**top, kinematic=kinematic, dynamic=dynamic, limits=limits, law=law)


def _odometry_radius(sec: Section) -> str | float:
    raw = sec.get("wheel_radius", "nominal", kind=(str, float))
    if isinstance(raw, str):
        if raw not in ODOMETRY_RADII:
            raise ConfigError(f"{sec.key('wheel_radius')}: must be nominal, calibrated or a radius in m, got {raw!r}")
        sec.done()
        return raw
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ConfigError(f"{sec.key('wheel_radius')}: must be nominal, calibrated or a radius in m, got {raw!r}")
    value = sec.number("wheel_radius", "nominal", 0.0, 1.0, low_open=True)
    sec.done()
    return float(value)


#: The kobuki profile's sub-sections of ``drive``.
KOBUKI_SECTIONS = {"pid": PidGains, "gyro": GyroSpec, "acceleration_limits": AccelerationLimits,
                   "smoother": SmootherSpec}


def _drive(sec: Section) -> DriveSpec:
    top = sec.read(DriveSpec)
    kobuki_keys = [f.name for f in dataclasses.fields(KobukiProfile) if "bounds" in f.metadata] + list(KOBUKI_SECTIONS)
    if top["profile"] != "kobuki":
        given = [k for k in kobuki_keys if k in sec.data]
        if given:
            raise ConfigError(f"{sec.key(given[0])}: only with drive.profile: kobuki")
        sec.done()
        return DriveSpec(**top)
    parts = {}
    for name, cls in KOBUKI_SECTIONS.items():
        sub = sec.section(name)
        parts[name] = cls(**sub.read(cls))
        sub.done()
    spec = DriveSpec(**top)
    profile = KobukiProfile(**sec.read(KobukiProfile), pid=parts["pid"], gyro=parts["gyro"],
                            limits=parts["acceleration_limits"], smoother=parts["smoother"],
                            command_latency_s=spec.latency_s)
    sec.done()
    return dataclasses.replace(spec, kobuki=profile)


def parse_scenario(data: Any, *, name: str = "scenario", path: Path | None = None) -> Scenario:
    base = path.parent if path is not None else Path.cwd()
    root = Section(data, "")
    scenario_name = root.get("name", name, kind=str)
    top = root.read(Scenario)
    model_raw = root.get("model", None, kind=str)
    model = None
    if model_raw is not None:
        model = Path(model_raw) if Path(model_raw).is_absolute() else (base / model_raw)
        if not model.is_file():
            model = Path(model_raw)  # also try relative to the working directory
        if model.is_dir():
            raise ConfigError(f"model: {model_raw}: is a folder, expected an MJCF file")
        if not model.is_file():
            raise ConfigError(f"model: {model_raw}: model file not found")
    trajectory, traj_spec = _trajectory(root.section("trajectory"), base)
    pose = root.section("initial_pose")
    initial = InitialPose(**pose.read(InitialPose))
    pose.done()
    controller = _controller(root.section("controller"), base)
    if isinstance(trajectory, Waypoints) and not trajectory.closed and top["duration_s"] > trajectory.duration_s:
        raise ConfigError(f"duration_s: {top['duration_s']:g} s runs past the end of the waypoint path "
                          f"({trajectory.duration_s:g} s at its speed); shorten it or close the path (closed: true)")
    if top["duration_s"] < controller.period_s:
        raise ConfigError(f"duration_s: {top['duration_s']:g} s is shorter than one control period "
                          f"({controller.period_s:g} s)")
    odometry = _odometry_radius(root.section("odometry"))
    step = None
    if "payload_step" in root.data:
        sec = root.section("payload_step")
        step = PayloadStep(**sec.read(PayloadStep))
        sec.done()
        Perturbation(payload_kg=step.payload_kg, payload_x_m=step.x_m, payload_y_m=step.y_m).validate("payload_step")
        if step.time_s >= top["duration_s"]:
            raise ConfigError(f"payload_step.time_s: must be before the end of the run ({top['duration_s']:g} s), "
                              f"got {step.time_s:g}")
    met = root.section("metrics")
    metrics = MetricsSpec(**met.read(MetricsSpec))
    met.done()
    drive = _drive(root.section("drive"))
    expectations = parse_scenario_expectations(root.get("expect", None, kind=dict))
    if expectations and step is not None:
        raise ConfigError("expect: a payload_step scenario reports a study, not tracking metrics; expectations do "
                          "not apply to it")
    root.done()
    return Scenario(name=scenario_name, path=path, **top, trajectory=trajectory, trajectory_spec=traj_spec,
                    initial_pose=initial, controller=controller, model=model, odometry_radius=odometry,
                    metrics=metrics, drive=drive, raw=dict(data), payload_step=step, expectations=expectations)


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    data = read_yaml(path, "scenario")
    try:
        return parse_scenario(data, name=path.stem, path=path)
    except ConfigError as exc:
        raise ConfigError(f"{path.name}: {exc}") from None


# ------------------------------------------------------------------ documentation
def _table(rows) -> list[str]:
    out = ["| key | type | default | valid | meaning |", "|---|---|---|---|---|"]
    out += [f"| `{key}` | {kind} | {default} | {valid} | {doc} |" for key, kind, default, valid, doc in rows]
    return out


def schema_markdown() -> str:
    """The schema tables of scenarios/README.md, generated from the dataclass fields."""
    lines = []
    lines += ["### Top level", ""] + _table(
        [("name", "string", "the file name", "", "names the outputs")]
        + schema_rows(Scenario)
        + [("model", "string", "models/scene.xml", "", "MJCF scene, relative to the scenario file or the working "
                                                          "directory")]) + [""]
    for kind, cls in TRAJECTORIES.items():
        lines += [f"### `trajectory` with `type: {kind}`", "", (cls.__doc__ or "").strip().splitlines()[0], ""]
        lines += _table(
            [("trajectory.type", "string", "required", " \\| ".join((*TRAJECTORIES, WAYPOINTS)), "the reference curve")]
            + schema_rows(cls, "trajectory.")
        ) + [""]
    lines += [f"### `trajectory` with `type: {WAYPOINTS}`", "", WaypointSpec.__doc__.strip(), ""]
    lines += _table([("trajectory.type", "string", "required", WAYPOINTS, "the reference curve"),
                     ("trajectory.points", "list of [x, y]", "-", f"3 to {MAX_WAYPOINTS} points, each within "
                      f"[-{ORIGIN_LIMIT_M:g}, {ORIGIN_LIMIT_M:g}]", "the waypoints [m]; or:"),
                     ("trajectory.file", "string", "-", "", "a CSV with columns x_m, y_m and optionally t_s [m, m, s], "
                      "relative to the scenario file or the working directory")]
                    + schema_rows(WaypointSpec, "trajectory.")) + [""]
    sections = [("initial_pose", InitialPose), ("controller", ControllerSpec), ("controller.kinematic", KinematicSpec),
                ("controller.dynamic", DynamicSpec), ("controller.dynamic.delta", DeltaSource),
                ("controller.limits", LimitsSpec), ("metrics", MetricsSpec), ("drive", DriveSpec),
                ("drive (profile: kobuki)", KobukiProfile), ("drive.pid", PidGains), ("drive.gyro", GyroSpec),
                ("drive.acceleration_limits", AccelerationLimits), ("drive.smoother", SmootherSpec),
                ("payload_step", PayloadStep)]
    for prefix, cls in sections:
        rows = schema_rows(cls, prefix.split(" ")[0] + ".")
        if cls is DeltaSource:
            rows += [("controller.dynamic.delta.path", "string", "-", "", "with source: file; relative to the scenario "
                                                                          "file or the working directory"),
                     ("controller.dynamic.delta.delta1 .. delta4", "number", "-", f"(0, {DELTA_LIMIT:g}]",
                      "with source: inline [s, s, -, -]"),
                     ("controller.dynamic.delta.dead_time_v_s, dead_time_omega_s", "number", "0", "[0, 1]",
                      "with source: inline: the reduced plant's input delays [s] (a file carries its own)")]
        if cls is ControllerSpec:
            rows += [("controller.law", "string", "-", "module:Name", "your own kinematic law or whole controller "
                      "(twin.control.interfaces), imported from beside the scenario file or the path; instead of "
                      "controller.kinematic"),
                     ("controller.params", "mapping", "{}", "", "keyword arguments for Name, with controller.law")]
        if cls is PayloadStep:
            rows = [(k, t, d, v, m + " (optional section: makes `twin run` the payload-step study)" if i == 0 else m)
                    for i, (k, t, d, v, m) in enumerate(rows)]
        lines += [f"### `{prefix}`", ""] + _table(rows) + [""]
    lines += ["### `odometry`", ""] + _table([("odometry.wheel_radius", "string or number", "nominal",
                                               "nominal \\| calibrated \\| (0, 1]",
                                               "the wheel radius the odometry assumes: the MJCF's, the rolling radius "
                                               "measured on the settled twin, or a radius [m]")])
    return "\n".join(lines).rstrip() + "\n"


README = Path(__file__).resolve().parents[2] / "scenarios" / "README.md"
_BEGIN, _END = "<!-- schema:begin -->\n", "<!-- schema:end -->"


def write_schema_readme(path: Path = README) -> Path:
    """Replace the generated part of scenarios/README.md with :func:`schema_markdown`."""
    text = path.read_text()
    head, rest = text.split(_BEGIN, 1)
    tail = rest.split(_END, 1)[1]
    return write_text(path, head + _BEGIN + schema_markdown() + _END + tail)
