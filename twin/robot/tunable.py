"""The physical parameters a calibration may change: how each is read from a compiled twin and set in an MjSpec.

Names are the keys of ``twin model --json``. Every edit goes into the MJCF itself (a ``<custom><numeric>``, a
joint attribute, the base's inertial), so that a calibrated model is an MJCF file like any other, and every
derived quantity (the drive, delta) follows from it as for the nominal robot (twin/robot/build.py).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from twin.errors import ConfigError
from twin.robot.build import BASE_BODY, WHEELS, TwinModel, read_plant
from twin.robot.params import DRIVE_NUMERICS, DriveParams, PlantParams


@dataclass(frozen=True)
class Tunable:
    """One parameter: its unit, the physical range an estimate must stay in, where it lives in a compiled twin
    (``("plant" | "drive", field)``) and its MjSpec edit."""

    name: str
    unit: str
    low: float
    high: float
    where: tuple[str, str]
    edit: Callable[[mujoco.MjSpec, float, TwinModel], None]
    doc: str

    def read(self, model: TwinModel) -> float:
        group, name = self.where
        return float(getattr(getattr(model, group), name))


def _numeric(field: str) -> Callable[[mujoco.MjSpec, float, TwinModel], None]:
    name = DRIVE_NUMERICS[field]

    def edit(spec: mujoco.MjSpec, value: float, nominal: TwinModel) -> None:
        element = spec.numeric(name)
        if element is None:
            raise ConfigError(f"{nominal.path}: <custom><numeric name=\"{name}\"> is missing")
        element.data = [float(value)]

    return edit


def tied_kDR(model: TwinModel, kDT: float) -> float:
    """k_DR = d k_DT: the D part is one per wheel (twin/robot/build.py _check_per_wheel_d)."""
    return model.plant.half_track_m * kDT


def _per_wheel_d(spec: mujoco.MjSpec, value: float, nominal: TwinModel) -> None:
    """k_DT and, with it, k_DR (tied_kDR)."""
    _numeric("kDT")(spec, value, nominal)
    _numeric("kDR")(spec, tied_kDR(nominal, value), nominal)


def _viscous(spec: mujoco.MjSpec, value: float, nominal: TwinModel) -> None:
    for wheel in WHEELS:
        spec.joint(wheel).damping[0] = float(value)


def _base_inertial(spec: mujoco.MjSpec, nominal: TwinModel) -> mujoco.MjsBody:
    """The base body with its inertial made explicit, from the compiled nominal model, so that its mass and
    inertia can be set without touching its geoms (which stay as the robot's shape)."""
    body = spec.body(BASE_BODY)
    if not body.explicitinertial:
        mj = nominal.mj
        b = mj.body(BASE_BODY).id
        body.explicitinertial = True
        body.mass = float(mj.body_mass[b])
        body.ipos = mj.body_ipos[b].copy()
        body.iquat = mj.body_iquat[b].copy()
        body.inertia = mj.body_inertia[b].copy()
    return body


def _mass(spec: mujoco.MjSpec, value: float, nominal: TwinModel) -> None:
    """The whole robot's mass: the base's own mass takes the difference, its inertia scaled with it (the
    same shape, denser or lighter), its centre of mass kept."""
    body = _base_inertial(spec, nominal)
    wheels_and_rest = nominal.plant.mass_kg - float(nominal.mj.body_mass[nominal.mj.body(BASE_BODY).id])
    base = float(value) - wheels_and_rest
    if base <= 0.0:
        raise ConfigError(f"mass_kg: {value:g} kg is not more than the wheels' {wheels_and_rest:g} kg")
    scale = base / body.mass
    body.mass = base
    body.inertia = np.asarray(body.inertia) * scale


def _yaw_inertia(spec: mujoco.MjSpec, value: float, nominal: TwinModel) -> None:
    """The whole robot's yaw inertia: the base's own inertia (about its centre of mass) scaled until the
    composite about the axle's vertical is the value; its mass and centre of mass kept. Compiled once to read
    the composite as it stands (after a mass edit, say)."""
    body = _base_inertial(spec, nominal)
    current = read_plant(spec.compile(), nominal.plant.viscous_friction_N_m_s)[0].yaw_inertia_kg_m2
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.asarray(body.iquat, dtype=float))
    rot = rot.reshape(3, 3)
    own_z = float((rot @ np.diag(np.asarray(body.inertia, dtype=float)) @ rot.T)[2, 2])
    scale = 1.0 + (float(value) - current) / own_z
    if scale <= 0.0:
        raise ConfigError(f"yaw_inertia_kg_m2: {value:g} kg m^2 is below what the wheels and the base's mass "
                          f"offset alone give ({current - own_z:g})")
    body.inertia = np.asarray(body.inertia) * scale


TUNABLE: dict[str, Tunable] = {t.name: t for t in (
    Tunable("kPT", "V s/m", 1.0, 1e4, ("drive", "kPT"), _numeric("kPT"), "firmware P gain on v"),
    Tunable("kDT", "V s^2/m", 0.01, 1e3, ("drive", "kDT"), _per_wheel_d,
            "firmware D gain on v, and with it k_DR = d k_DT (one D per wheel)"),
    Tunable("kPR", "V s/rad", 0.1, 1e3, ("drive", "kPR"), _numeric("kPR"), "firmware P gain on omega"),
    Tunable("battery_V", "V", 6.0, 30.0, ("drive", "battery_V"), _numeric("battery_V"),
            "terminal voltage limit"),
    Tunable("resistance_ohm", "ohm", 0.1, 20.0, ("drive", "motor_resistance_ohm"),
            _numeric("motor_resistance_ohm"), "armature resistance"),
    Tunable("viscous_friction_N_m_s", "N m s/rad", 1e-5, 1.0, ("plant", "viscous_friction_N_m_s"), _viscous,
            "bearing and gear friction at each wheel"),
    Tunable("mass_kg", "kg", 1.0, 20.0, ("plant", "mass_kg"), _mass, "the whole robot's mass"),
    Tunable("yaw_inertia_kg_m2", "kg m^2", 0.005, 2.0, ("plant", "yaw_inertia_kg_m2"), _yaw_inertia,
            "the whole robot's yaw inertia about the axle's vertical"),
)}
#: The order edits are applied in: a mass edit scales the base's inertia, so the yaw inertia comes after it.
_EDIT_ORDER = tuple(TUNABLE)


#: Keys of `twin model --json` that are set through another parameter, and why.
TIED = {"kDR": "set with kDT (k_DR = d k_DT: the wheel loop is one PD per wheel, and MuJoCo keeps no inertia "
               "between the two wheel joints); calibrate kDT, and yaw_inertia_kg_m2 for what delta2 needs beyond it"}


def spec_edit(values: dict[str, float], nominal: TwinModel) -> Callable[[mujoco.MjSpec], None]:
    """An edit for twin.robot.build.load_twin that sets each named parameter to its value."""
    unknown = sorted(set(values) - set(TUNABLE))
    if unknown:
        why = TIED.get(unknown[0], f"not a calibratable parameter (calibratable: {', '.join(TUNABLE)})")
        raise ConfigError(f"{unknown[0]}: {why}")

    def edit(spec: mujoco.MjSpec) -> None:
        for name in _EDIT_ORDER:
            if name in values:
                TUNABLE[name].edit(spec, values[name], nominal)

    return edit


def read_values(model: TwinModel, names: Sequence[str]) -> dict[str, float]:
    return {name: TUNABLE[name].read(model) for name in names}


def replaced_params(model: TwinModel, values: dict[str, float]) -> tuple[PlantParams, DriveParams]:
    """The compiled twin's plant and drive with the named parameters set, as the MjSpec edits would set them
    (k_DR tied to k_DT), without compiling: for the closed-form delta. The mass and yaw inertia are the whole
    robot's, as read_plant reports them."""
    changes: dict[str, dict[str, float]] = {"plant": {}, "drive": {}}
    for name, value in values.items():
        group, field = TUNABLE[name].where
        changes[group][field] = float(value)
    if "kDT" in values:
        changes["drive"]["kDR"] = tied_kDR(model, float(values["kDT"]))
    return (dataclasses.replace(model.plant, **changes["plant"]), dataclasses.replace(model.drive, **changes["drive"]))
