"""Physically consistent perturbations of the twin: payload, wear, friction, motors, battery, odometry.

A :class:`Perturbation` is applied to the MJCF through ``MjSpec`` before it is
compiled (twin/robot/build.py's ``edit``), so masses, inertias and contact geometry
stay consistent; drive changes replace fields of the DriveParams. The analytic
delta of a perturbed twin then follows from what is compiled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco

from twin.errors import ConfigError
from twin.robot.build import DEFAULT_MODEL, WHEELS, TwinModel, drop_textures, load_twin, read_drive, read_spec
from twin.schema import param

#: Kobuki payload limit on a hard floor [kg] (specifications.rst).
PAYLOAD_LIMIT_KG = 5.0
#: Geom the payload sits on; its radius bounds where the payload may go.
TOP_PLATE = "plate_top"
#: The MJCF's <custom><numeric> with the tyre's thickness over the hub [m]; wear cannot exceed it.
TYRE_THICKNESS_NUMERIC = "tyre_thickness_m"
PAYLOAD_HALF_SIZE_M = (0.06, 0.06, 0.03)  # half sizes of the payload box


@dataclass(frozen=True)
class Perturbation:
    """What differs from the nominal robot. Field names carry their units; each field states its range.

    Ranges that depend on the robot (how far a tyre may wear, where on the top
    plate a payload may sit) are checked against the model it is applied to,
    in :meth:`check_model`."""

    payload_kg: float = param(0.0, low=0.0, high=PAYLOAD_LIMIT_KG, unit="kg", doc="a box on the top plate")
    payload_x_m: float = param(0.0, low=-1.0, high=1.0, unit="m", doc="payload position forward of the axle")
    payload_y_m: float = param(0.0, low=-1.0, high=1.0, unit="m", doc="payload position to the left")
    wheel_wear_left_mm: float = param(0.0, low=0.0, high=100.0, unit="mm", doc="loss of tyre radius, left wheel")
    wheel_wear_right_mm: float = param(0.0, low=0.0, high=100.0, unit="mm", doc="loss of tyre radius, right wheel")
    tyre_friction: float | None = param(None, low=0.0, high=10.0, low_open=True, unit="-",
                                        doc="tyre-floor sliding friction (nominal 1)")
    viscous_friction_N_m_s: float | None = param(None, low=0.0, high=1.0, unit="N m s/rad",
                                                 doc="bearing and gear friction B_e at each wheel (nominal 0.0054)")
    torque_constant_scale: float = param(1.0, low=0.0, high=10.0, low_open=True, unit="-",
                                         doc="motor torque and back-EMF constants times this (< 1: a hot magnet)")
    resistance_scale: float = param(1.0, low=0.0, high=10.0, low_open=True, unit="-",
                                    doc="armature resistance times this (> 1: hot copper, +0.39 %/K)")
    battery_V: float | None = param(None, low=0.0, high=30.0, low_open=True, unit="V",
                                    doc="terminal voltage limit (nominal 14.8; the pack's range is 9.6 to 16.8)")
    odometry_wheel_radius_m: float | None = param(None, low=0.0, high=1.0, low_open=True, unit="m",
                                                  doc="the radius a mis-calibrated odometry assumes")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, mapping: dict, where: str = "perturbation") -> Perturbation:
        unknown = sorted(set(mapping) - set(cls.field_names()))
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: unknown perturbation field "
                              f"(expected one of: {', '.join(cls.field_names())})")
        values = {}
        for key, value in mapping.items():
            if value is None:
                values[key] = None
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{where}.{key}: must be a number, got {value!r}")
            values[key] = float(value)
        p = cls(**values)
        p.validate(where)
        return p

    def validate(self, where: str = "perturbation") -> None:
        """Each field within its declared range (the robot-dependent limits: :meth:`check_model`)."""
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            b = f.metadata["bounds"]
            if not b.contains(value):
                extra = f" (the Kobuki's payload limit is {PAYLOAD_LIMIT_KG:g} kg)" if f.name == "payload_kg" else ""
                raise ConfigError(f"{where}.{f.name}: must be in {b.text()}{extra}, got {value:g}")

    def check_model(self, spec: mujoco.MjSpec, where: str = "perturbation") -> None:
        """The limits that depend on the robot: tyre wear within the tyre, the payload on the top plate."""
        numeric = spec.numeric(TYRE_THICKNESS_NUMERIC)
        for key, wheel in (("wheel_wear_left_mm", WHEELS[0]), ("wheel_wear_right_mm", WHEELS[1])):
            wear_m = getattr(self, key) / 1000.0
            radius = float(spec.geom(wheel).size[0])
            limit = float(numeric.data[0]) if numeric is not None else radius
            what = "the tyre's thickness" if numeric is not None else "the wheel's radius"
            if wear_m >= limit:
                raise ConfigError(f"{where}.{key}: must be below {what} ({1000 * limit:g} mm), got "
                                  f"{getattr(self, key):g}: the tyre would be worn below the hub")
        if self.payload_kg > 0:
            plate = spec.geom(TOP_PLATE)
            if plate is None:
                raise ConfigError(f"{where}.payload_kg: the model has no geom '{TOP_PLATE}' to put a payload on")
            radius = float(plate.size[0])
            if math.hypot(self.payload_x_m, self.payload_y_m) > radius:
                raise ConfigError(f"{where}.payload_x_m: the payload must sit on the top plate (within "
                                  f"{radius:g} m of its centre), got ({self.payload_x_m:g}, {self.payload_y_m:g})")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    # ------------------------------------------------------------- applying
    def edit_spec(self, spec: mujoco.MjSpec) -> None:
        """Change the robot in the spec: payload body, worn wheels, tyre friction, bearing friction."""
        self.check_model(spec)
        if self.payload_kg > 0:
            top = spec.geom(TOP_PLATE)
            z = top.pos[2] + top.size[1] + PAYLOAD_HALF_SIZE_M[2]
            body = spec.body("base").add_body(name="payload", pos=[self.payload_x_m, self.payload_y_m, z])
            body.add_geom(name="payload", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PAYLOAD_HALF_SIZE_M),
                          mass=self.payload_kg, rgba=[0.8, 0.2, 0.2, 1], contype=0, conaffinity=0)
        for name, wear_mm in zip(WHEELS, (self.wheel_wear_left_mm, self.wheel_wear_right_mm), strict=True):
            if wear_mm:
                wear = wear_mm / 1000.0
                spec.geom(name).size[0] -= wear
                visual = spec.geom(f"{name}_visual")
                if visual is not None:
                    visual.size[0] -= wear
                # The Kobuki's wheels sit on sprung arms (it has wheel-drop sensors):
                # a smaller wheel keeps touching the floor, its axle a little lower.
                spec.body(name).pos[2] -= wear
        if self.tyre_friction is not None:
            # Friction mixing takes the larger of the two geoms': set both sides of the pair.
            for name in WHEELS:
                spec.geom(name).friction[0] = self.tyre_friction
            floor = spec.geom("floor")
            if floor is not None:
                floor.friction[0] = self.tyre_friction
        if self.viscous_friction_N_m_s is not None:
            for name in WHEELS:
                spec.joint(name).damping[0] = self.viscous_friction_N_m_s

    def drive_overrides(self, base) -> dict:
        out = {}
        if self.torque_constant_scale != 1.0:
            out["motor_torque_constant_N_m_per_A"] = base.motor_torque_constant_N_m_per_A * self.torque_constant_scale
            out["motor_back_emf_V_s_per_rad"] = base.motor_back_emf_V_s_per_rad * self.torque_constant_scale
        if self.resistance_scale != 1.0:
            out["motor_resistance_ohm"] = base.motor_resistance_ohm * self.resistance_scale
        if self.battery_V is not None:
            out["battery_V"] = self.battery_V
        return out


def perturbed_twin_model(perturbation: Perturbation, model_path=None, world=None, *,
                         textures: bool = True) -> TwinModel:
    """Compile the twin with a perturbation (on ``world``, a world file, when given); its analytic delta follows
    from the compiled physics. ``textures=False`` compiles it without the scene's textures (nothing that renders
    it: a batch of variants, twin/batch)."""
    perturbation.validate()
    path = Path(model_path) if model_path is not None else DEFAULT_MODEL
    base_drive = read_drive(read_spec(path), path)

    def edit(spec: mujoco.MjSpec) -> None:
        perturbation.edit_spec(spec)
        if not textures:
            drop_textures(spec)

    return load_twin(path, world=world, edit=edit, drive_overrides=perturbation.drive_overrides(base_drive) or None)


def odometry_radii(perturbation: Perturbation, default: str | tuple[float, float] = "nominal"):
    """What to tell the Twin about its odometry radii: the mis-calibration if there is one, else ``default``."""
    if perturbation.odometry_wheel_radius_m is not None:
        return (perturbation.odometry_wheel_radius_m,) * 2
    return default
