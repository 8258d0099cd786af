"""Scenario files (YAML) become typed, validated dataclasses here, at the edge.

Every error names the key path, e.g. ``controller.kinematic.zeta: must be in
(0, 1), got 1.5``. Unknown keys are errors: a typo is never ignored. Each
field's default, valid range, unit and meaning are declared once, on the
dataclass field (twin/schema.py); the reader takes them from there, and the
schema tables in scenarios/README.md are generated from the same fields
(:func:`schema_markdown`; a test fails when the README is stale).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from twin.control.laws import KINEMATIC_MODES
from twin.control.trajectory import ORIGIN_LIMIT_M, TRAJECTORIES, Curve
from twin.errors import ConfigError
from twin.io.atomic import write_text
from twin.io.config import Section, read_yaml
from twin.io.datafiles import load_delta
from twin.limits import MAX_DURATION_S
from twin.reduced.model import DELTA_KEYS, PAPER_TABLE2_DELTA, Delta
from twin.robot.perturb import Perturbation
from twin.schema import param, schema_rows

DeltaSourceKind = Literal["analytic", "file", "paper_table2", "inline"]
PoseSource = Literal["odometry", "ground_truth"]
KinematicMode = Literal["klancar", "paper"]
OdometryRadius = Literal["nominal", "calibrated"]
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

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_Hz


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
    raw: dict = field(default_factory=dict)
    payload_step: PayloadStep | None = None

    @property
    def odometry_radii(self) -> str | tuple[float, float]:
        """What twin.robot.sim.Twin takes as odometry_radii_m: "nominal", "calibrated" or (left, right) [m]."""
        r = self.odometry_radius
        return r if isinstance(r, str) else (r, r)

    def kinematic_law(self):
        """A fresh instance of the scenario's kinematic law."""
        k = self.controller.kinematic
        return KINEMATIC_MODES[k.mode](k.zeta, k.b)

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
def _trajectory(sec: Section) -> tuple[Curve, dict]:
    kind = sec.choice("type", tuple(TRAJECTORIES))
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
        sec.done()
        return DeltaSource(source, inline=Delta(**values))
    sec.done()
    return DeltaSource(source)


def _controller(sec: Section, base: Path) -> ControllerSpec:
    top = sec.read(ControllerSpec)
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
    return ControllerSpec(**top, kinematic=kinematic, dynamic=dynamic, limits=limits)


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
    trajectory, traj_spec = _trajectory(root.section("trajectory"))
    pose = root.section("initial_pose")
    initial = InitialPose(**pose.read(InitialPose))
    pose.done()
    controller = _controller(root.section("controller"), base)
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
    root.done()
    return Scenario(name=scenario_name, path=path, **top, trajectory=trajectory, trajectory_spec=traj_spec,
                    initial_pose=initial, controller=controller, model=model, odometry_radius=odometry,
                    metrics=metrics, raw=dict(data), payload_step=step)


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
        lines += _table([("trajectory.type", "string", "required", " \\| ".join(TRAJECTORIES), "the reference curve")]
                        + schema_rows(cls, "trajectory.")) + [""]
    sections = [("initial_pose", InitialPose), ("controller", ControllerSpec), ("controller.kinematic", KinematicSpec),
                ("controller.dynamic", DynamicSpec), ("controller.dynamic.delta", DeltaSource),
                ("controller.limits", LimitsSpec), ("metrics", MetricsSpec), ("payload_step", PayloadStep)]
    for prefix, cls in sections:
        rows = schema_rows(cls, prefix + ".")
        if cls is DeltaSource:
            rows += [("controller.dynamic.delta.path", "string", "-", "", "with source: file; relative to the scenario "
                                                                          "file or the working directory"),
                     ("controller.dynamic.delta.delta1 .. delta4", "number", "-", f"(0, {DELTA_LIMIT:g}]",
                      "with source: inline [s, s, -, -]")]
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
