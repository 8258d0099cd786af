"""Scenario files (YAML) become typed, validated dataclasses here, at the edge.

Every error names the key path, e.g. ``controller.kinematic.zeta: must be in
(0, 1), got 1.5``. Unknown keys are errors: a typo is never ignored. The schema
is documented in scenarios/README.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twin.config import Section, read_yaml
from twin.errors import ConfigError
from twin.reduced import DELTA_KEYS, PAPER_TABLE2_DELTA, Delta
from twin.trajectory import TRAJECTORIES, Curve

DELTA_SOURCES = ("analytic", "file", "paper_table2", "inline")
POSE_SOURCES = ("odometry", "ground_truth")
ODOMETRY_RADII = ("nominal", "calibrated")


# ------------------------------------------------------------------ schema
@dataclass(frozen=True)
class DeltaSource:
    source: str
    path: Path | None = None
    inline: Delta | None = None


@dataclass(frozen=True)
class ControllerSpec:
    rate_Hz: float = 50.0
    pose_source: str = "odometry"
    kinematic_mode: str = "klancar"
    zeta: float = 0.9
    b: float = 800.0
    dynamic: bool = True
    k_v: float = 5.0
    k_omega: float = 5.0
    delta: DeltaSource = field(default_factory=lambda: DeltaSource("analytic"))
    v_max_m_s: float = 0.7
    omega_max_rad_s: float = math.pi


@dataclass(frozen=True)
class PayloadStep:
    """A payload put on the top plate while the robot drives (the study of twin/payload_study.py)."""

    time_s: float
    payload_kg: float
    x_m: float = 0.0
    y_m: float = 0.0


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path | None
    description: str
    duration_s: float
    trajectory: Curve
    trajectory_spec: dict
    initial_pose: tuple[float, float, float]
    controller: ControllerSpec
    model: Path | None
    odometry_radius: str | float
    regulation_band_m: float
    regulation_band_rad: float
    raw: dict
    payload_step: PayloadStep | None = None

    @property
    def odometry_radii(self) -> str | tuple[float, float]:
        """What twin.sim.Twin takes as odometry_radii_m: "nominal", "calibrated" or (left, right) [m]."""
        r = self.odometry_radius
        return r if isinstance(r, str) else (r, r)

    def resolve_delta(self, analytic: Delta) -> tuple[Delta, str]:
        """The delta the controller and the reduced plant use, and a description of where it came from."""
        from twin.data_io import load_delta

        src = self.controller.delta
        if src.source == "analytic":
            return analytic, "analytic (twin model)"
        if src.source == "paper_table2":
            return PAPER_TABLE2_DELTA, "paper Table 2 means"
        if src.source == "inline":
            return src.inline, "inline"
        return load_delta(src.path, where="controller.dynamic.delta.path"), f"file {src.path}"


_TRAJECTORY_FIELDS = {
    "eq12": ("radius_m", "omega_rad_s", "x0_m", "y0_m"),
    "circle": ("radius_m", "omega_rad_s", "x0_m", "y0_m"),
    "figure8": ("radius_m", "omega_rad_s", "x0_m", "y0_m"),
    "line": ("speed_m_s", "heading_rad", "x0_m", "y0_m"),
}


def _trajectory(sec: Section) -> tuple[Curve, dict]:
    kind = sec.choice("type", tuple(TRAJECTORIES))
    cls = TRAJECTORIES[kind]
    values: dict[str, Any] = {"reverse": sec.get("reverse", False, kind=bool)}
    defaults = {f: getattr(cls, f) for f in _TRAJECTORY_FIELDS[kind]}
    for name in _TRAJECTORY_FIELDS[kind]:
        values[name] = sec.get(name, defaults[name])
    for name in ("radius_m", "omega_rad_s", "speed_m_s"):
        if name in values and not values[name] > 0:
            raise ConfigError(f"{sec.key(name)}: must be > 0, got {values[name]:g}")
    sec.done()
    return cls(**values), {"type": kind, **values}


def _delta_source(sec: Section, base: Path) -> DeltaSource:
    source = sec.choice("source", DELTA_SOURCES, "analytic")
    if source == "file":
        raw = sec.get("path", kind=str)
        path = Path(raw)
        if not path.is_absolute() and (base / path).is_file():
            path = base / path  # relative to the scenario file first, then to the working directory
        if not path.is_file():
            raise ConfigError(f"{sec.key('path')}: {raw}: delta file not found")
        sec.done()
        return DeltaSource(source, path=path)
    if source == "inline":
        values = {k: sec.get(k) for k in DELTA_KEYS}
        sec.done()
        for k, v in values.items():
            if not v > 0:
                raise ConfigError(f"{sec.key(k)}: must be > 0, got {v:g}")
        return DeltaSource(source, inline=Delta(**values))
    sec.done()
    return DeltaSource(source)


def _controller(sec: Section, base: Path) -> ControllerSpec:
    rate = sec.positive("rate_Hz", 50.0)
    pose = sec.choice("pose_source", POSE_SOURCES, "odometry")
    kin = sec.section("kinematic")
    mode = kin.choice("mode", ("klancar", "paper"), "klancar")
    zeta = kin.get("zeta", 0.9)
    if not 0 < zeta < 1:
        raise ConfigError(f"{kin.key('zeta')}: must be in (0, 1), got {zeta:g}")
    b = kin.positive("b", 800.0)
    kin.done()
    dyn = sec.section("dynamic")
    enabled = dyn.get("enabled", True, kind=bool)
    k_v = dyn.positive("k_v", 5.0)
    k_w = dyn.positive("k_omega", 5.0)
    for name, gain in (("k_v", k_v), ("k_omega", k_w)):
        # The loop is sampled at rate_Hz: a gain past rate/2 (per second) would
        # overshoot each period by more than its own error (|1 - k T| > 1 in discrete time).
        if gain * (1.0 / rate) >= 2.0:
            raise ConfigError(f"{dyn.key(name)}: {gain:g} 1/s is unstable at {rate:g} Hz (needs < {2 * rate:g})")
    delta = _delta_source(dyn.section("delta"), base)
    dyn.done()
    lim = sec.section("limits")
    v_max = lim.positive("v_max_m_s", 0.7)
    w_max = lim.positive("omega_max_rad_s", math.pi)
    lim.done()
    sec.done()
    return ControllerSpec(rate, pose, mode, zeta, b, enabled, k_v, k_w, delta, v_max, w_max)


def parse_scenario(data: Any, *, name: str = "scenario", path: Path | None = None) -> Scenario:
    base = path.parent if path is not None else Path.cwd()
    root = Section(data, "")
    scenario_name = root.get("name", name, kind=str)
    description = root.get("description", "", kind=str)
    duration = root.get("duration_s")
    if not duration > 0:
        raise ConfigError(f"duration_s: must be > 0, got {duration:g}")
    model_raw = root.get("model", None, kind=str)
    model = None
    if model_raw is not None:
        model = Path(model_raw) if Path(model_raw).is_absolute() else (base / model_raw)
        if not model.is_file():
            model = Path(model_raw)  # also try relative to the working directory
        if not model.is_file():
            raise ConfigError(f"model: {model_raw}: model file not found")
    trajectory, traj_spec = _trajectory(root.section("trajectory"))
    pose = root.section("initial_pose")
    initial = (pose.get("x_m", 0.0), pose.get("y_m", 0.0), pose.get("theta_rad", 0.0))
    pose.done()
    controller = _controller(root.section("controller"), base)
    odo = root.section("odometry")
    radius_raw = odo.get("wheel_radius", "nominal", kind=(str, float))
    if isinstance(radius_raw, str):
        if radius_raw not in ODOMETRY_RADII:
            raise ConfigError(f"odometry.wheel_radius: must be nominal, calibrated or a radius in m, got {radius_raw!r}")
        radius: str | float = radius_raw
    elif isinstance(radius_raw, (int, float)) and not isinstance(radius_raw, bool) and radius_raw > 0:
        radius = float(radius_raw)
    else:
        raise ConfigError(f"odometry.wheel_radius: must be nominal, calibrated or a radius > 0 in m, got {radius_raw!r}")
    odo.done()
    step = None
    if "payload_step" in root.data:
        sec = root.section("payload_step")
        step = PayloadStep(sec.positive("time_s"), sec.positive("payload_kg"), sec.get("x_m", 0.0), sec.get("y_m", 0.0))
        sec.done()
        from twin.perturb import Perturbation

        Perturbation(payload_kg=step.payload_kg, payload_x_m=step.x_m, payload_y_m=step.y_m).validate("payload_step")
        if step.time_s >= duration:
            raise ConfigError(f"payload_step.time_s: must be before the end of the run ({duration:g} s), got {step.time_s:g}")
    metrics = root.section("metrics")
    band = metrics.positive("regulation_band_m", 0.01)
    band_rad = metrics.positive("regulation_band_rad", 0.02)
    metrics.done()
    root.done()
    return Scenario(scenario_name, path, description, duration, trajectory, traj_spec, initial, controller, model,
                    radius, band, band_rad, dict(data), step)


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    data = read_yaml(path, "scenario")
    try:
        return parse_scenario(data, name=path.stem, path=path)
    except ConfigError as exc:
        raise ConfigError(f"{path.name}: {exc}") from None
