"""Physically consistent perturbations of the twin: payload, wear, friction, motors, battery, odometry.

A :class:`Perturbation` is applied to the MJCF through ``MjSpec`` before it is
compiled (twin/build.py's ``edit``), so masses, inertias and contact geometry
stay consistent; drive changes replace fields of the DriveParams. The analytic
delta of a perturbed twin then follows from what is compiled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import mujoco

from twin.build import WHEELS, TwinModel, load_twin
from twin.errors import ConfigError

#: Kobuki payload limit on a hard floor [kg] (specifications.rst).
PAYLOAD_LIMIT_KG = 5.0
#: Radius of the wheel hub under the tyre [m]: wear cannot go below it. An
#: estimate (the Kobuki's 35 mm wheel carries a tyre of a few mm).
HUB_RADIUS_M = 0.030
#: Radius of the top plate [m] (the model's plate_top), where a payload can sit.
TOP_PLATE_RADIUS_M = 0.16
PAYLOAD_HALF_SIZE_M = (0.06, 0.06, 0.03)  # half sizes of the payload box


@dataclass(frozen=True)
class Perturbation:
    """What differs from the nominal robot. Field names carry their units."""

    payload_kg: float = 0.0
    """A box on the top plate [kg], 0 to 5."""
    payload_x_m: float = 0.0
    """Payload position on the top plate, forward of the axle [m]."""
    payload_y_m: float = 0.0
    """Payload position on the top plate, to the left [m]."""
    wheel_wear_left_mm: float = 0.0
    """Loss of tyre radius of the left wheel [mm]."""
    wheel_wear_right_mm: float = 0.0
    """Loss of tyre radius of the right wheel [mm]."""
    tyre_friction: float | None = None
    """Tyre-floor sliding friction coefficient [-] (nominal 1)."""
    viscous_friction_N_m_s: float | None = None
    """Bearing and gear friction B_e at each wheel [N m s/rad] (nominal 0.0054)."""
    torque_constant_scale: float = 1.0
    """Motor torque and back-EMF constants times this (< 1: a weakened, hot magnet) [-]."""
    resistance_scale: float = 1.0
    """Armature resistance times this (> 1: hot copper, +0.39 %/K) [-]."""
    battery_V: float | None = None
    """Terminal voltage limit [V] (nominal 14.8; a sagging battery is lower)."""
    odometry_wheel_radius_m: float | None = None
    """The radius the odometry assumes [m], when it is mis-calibrated (default: the nominal radius)."""

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, mapping: dict, where: str = "perturbation") -> "Perturbation":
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
        def bad(key, why):
            raise ConfigError(f"{where}.{key}: {why}, got {getattr(self, key)}")

        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None and not math.isfinite(value):
                bad(f.name, "must be finite")
        if self.payload_kg < 0:
            bad("payload_kg", "a mass cannot be negative")
        if self.payload_kg > PAYLOAD_LIMIT_KG:
            bad("payload_kg", f"beyond the Kobuki's {PAYLOAD_LIMIT_KG:g} kg payload limit")
        if math.hypot(self.payload_x_m, self.payload_y_m) > TOP_PLATE_RADIUS_M:
            bad("payload_x_m", f"the payload must sit on the top plate (within {TOP_PLATE_RADIUS_M} m of its centre)")
        max_wear_mm = (0.035 - HUB_RADIUS_M) * 1000.0
        for key in ("wheel_wear_left_mm", "wheel_wear_right_mm"):
            wear = getattr(self, key)
            if wear < 0:
                bad(key, "wear cannot be negative")
            if wear >= max_wear_mm:
                bad(key, f"the tyre would be worn below the hub ({max_wear_mm:g} mm of tyre)")
        if self.tyre_friction is not None and self.tyre_friction <= 0:
            bad("tyre_friction", "friction must be > 0 (the robot cannot drive on ice-free nothing)")
        if self.viscous_friction_N_m_s is not None and self.viscous_friction_N_m_s < 0:
            bad("viscous_friction_N_m_s", "friction cannot be negative")
        for key in ("torque_constant_scale", "resistance_scale"):
            if not getattr(self, key) > 0:
                bad(key, "must be > 0")
        if self.battery_V is not None and self.battery_V <= 0:
            bad("battery_V", "must be > 0")
        if self.odometry_wheel_radius_m is not None and self.odometry_wheel_radius_m <= 0:
            bad("odometry_wheel_radius_m", "must be > 0")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    # ------------------------------------------------------------- applying
    def edit_spec(self, spec: mujoco.MjSpec) -> None:
        """Change the robot in the spec: payload body, worn wheels, tyre friction, bearing friction."""
        if self.payload_kg > 0:
            top = spec.geom("plate_top")
            z = top.pos[2] + top.size[1] + PAYLOAD_HALF_SIZE_M[2]
            body = spec.body("base").add_body(name="payload", pos=[self.payload_x_m, self.payload_y_m, z])
            body.add_geom(name="payload", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PAYLOAD_HALF_SIZE_M),
                          mass=self.payload_kg, rgba=[0.8, 0.2, 0.2, 1], contype=0, conaffinity=0)
        for name, wear_mm in zip(WHEELS, (self.wheel_wear_left_mm, self.wheel_wear_right_mm)):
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


def perturbed_twin_model(perturbation: Perturbation, model_path=None) -> TwinModel:
    """Compile the twin with a perturbation; its analytic delta follows from the compiled physics."""
    from twin.build import read_drive, _read_spec, DEFAULT_MODEL
    from pathlib import Path

    perturbation.validate()
    path = Path(model_path) if model_path is not None else DEFAULT_MODEL
    base_drive = read_drive(_read_spec(path), path)
    return load_twin(path, edit=perturbation.edit_spec, drive_overrides=perturbation.drive_overrides(base_drive) or None)


def odometry_radii(perturbation: Perturbation, default: str | tuple[float, float] = "nominal"):
    """What to tell the Twin about its odometry radii: the mis-calibration if there is one, else ``default``."""
    if perturbation.odometry_wheel_radius_m is not None:
        return (perturbation.odometry_wheel_radius_m,) * 2
    return default
