"""Load the TurtleBot 2 MJCF, read its parameters, and add the drive (eqs. 15-17) natively.

The drive is expressed in MuJoCo's own elements, so that physics steps with
``mj_step(..., nstep=N)`` between controller updates and the PD loop is
integrated implicitly, in continuous time:

- two fixed tendons whose velocities are v = r (q_l + q_r)/2 and
  w = r (q_r - q_l)/(2 d);
- a ``velocity`` actuator on each tendon: the proportional part of the loop,
  k_a/R_a * k_P * (command - velocity), mapped to the wheels by the tendon;
- tendon ``armature``: the derivative part, -k_a/R_a * k_D * acceleration, is
  exactly an added inertia;
- joint ``damping``: viscous friction B_e plus back-EMF k_a k_b / R_a;
- one ``motor`` actuator per wheel with gear k_a / R_a and ctrl in volts, used
  only while a wheel's voltage is saturated (twin/robot/paper_drive.py switches to it).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from twin.errors import ConfigError
from twin.reduced.model import Delta
from twin.robot.delta import analytic_delta
from twin.robot.params import DRIVE_NUMERICS, DriveParams, PlantParams
from twin.robot.world import add_suspension, attach_world, attached_geoms, robot_geoms, world_geoms

BASE_BODY = "base"
WHEELS = ("wheel_left", "wheel_right")  # body, joint and collision geom share the name
#: The body's collision outline (models/turtlebot2.xml, P32): the Kobuki's 351.5 mm disc, massless.
OUTLINE = "outline"
FORWARD_TENDON = "drive_forward"
TURN_TENDON = "drive_turn"
FORWARD_LOOP = "loop_forward"
TURN_LOOP = "loop_turn"
VOLTAGE_ACTUATORS = ("voltage_left", "voltage_right")

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MODEL = REPO_ROOT / "models" / "scene.xml"


@dataclass(frozen=True)
class WheelGeometry:
    """Per-wheel rolling radii [m]; asymmetric wear makes them differ."""

    radius_left_m: float
    radius_right_m: float


@dataclass
class TwinModel:
    """A compiled twin: the MjModel with its drive, and the parameters it was built from."""

    path: Path
    mj: mujoco.MjModel
    plant: PlantParams
    drive: DriveParams
    wheels: WheelGeometry
    delta: Delta
    firmware_radius_m: float = 0.0
    """The wheel radius the firmware and the odometry assume (the MJCF's, before any wear)."""

    # Indices, resolved by name once.
    base_body: int = -1
    wheel_qpos: tuple[int, int] = (0, 0)
    wheel_dof: tuple[int, int] = (0, 0)
    loop_actuators: tuple[int, int] = (0, 0)
    voltage_actuators: tuple[int, int] = (0, 0)
    tendons: tuple[int, int] = (0, 0)

    world: Path | None = None
    """The world file attached to the scene (twin/robot/world.py), None for the scene alone."""
    robot_geoms: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """The robot's geom ids: every geom of the body subtree of ``base`` (for ray casts to exclude, and to tell
    the robot's side of a contact)."""
    world_geoms: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Every other geom id: the scene's floor, and a world's geoms, static or moving."""
    attached_geoms: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """The geom ids the world file brought (a subset of ``world_geoms``; empty without a world)."""

    @property
    def timestep_s(self) -> float:
        return float(self.mj.opt.timestep)


def _first_line(exc: Exception) -> str:
    """MuJoCo's errors run over several lines; the first says what went wrong."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def read_spec(path: Path) -> mujoco.MjSpec:
    if not path.is_file():
        raise ConfigError(f"{path}: model file not found")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with a multi-line parser message
        raise ConfigError(f"{path}: malformed MJCF: {_first_line(exc)}") from None


def _numeric(spec: mujoco.MjSpec, name: str, path: Path) -> float:
    element = spec.numeric(name)
    if element is None:
        raise ConfigError(f"{path}: <custom><numeric name=\"{name}\"> is missing")
    data = element.data  # by index: iterating MuJoCo's vector binding costs 0.3 ms a numeric (measured)
    if len(data) != 1:
        raise ConfigError(f"{path}: numeric {name} must hold one value, got {len(data)}")
    return float(data[0])


def read_drive(spec: mujoco.MjSpec, path: Path) -> DriveParams:
    values = {field: _numeric(spec, numeric, path) for field, numeric in DRIVE_NUMERICS.items()}
    drive = DriveParams(**values)
    drive.validate(str(path))
    return drive


def _require(spec: mujoco.MjSpec, path: Path) -> None:
    if spec.body(BASE_BODY) is None:
        raise ConfigError(f"{path}: body '{BASE_BODY}' is missing")
    for name in WHEELS:
        if spec.body(name) is None or spec.joint(name) is None or spec.geom(name) is None:
            raise ConfigError(f"{path}: wheel '{name}' needs a body, a hinge joint and a collision geom of that name")


def _check_physical(spec: mujoco.MjSpec, path: Path) -> None:
    """Catch impossible values with a message naming them, before MuJoCo's own compile error."""
    for body in spec.bodies:
        if body.name and body.mass < 0:
            raise ConfigError(f"{path}: body '{body.name}' mass must be >= 0, got {body.mass}")
    for geom in spec.geoms:
        if geom.mass is not None and not math.isnan(geom.mass) and geom.mass < 0:
            raise ConfigError(f"{path}: geom '{geom.name}' mass must be >= 0, got {geom.mass}")
    for name in WHEELS:
        radius = spec.geom(name).size[0]
        if not radius > 0:
            raise ConfigError(f"{path}: wheel '{name}' radius must be > 0, got {radius}")
        joint = spec.joint(name)
        if joint.damping[0] < 0:
            raise ConfigError(f"{path}: joint '{name}' damping (viscous friction) must be >= 0, got {joint.damping[0]}")
        if joint.armature < 0:
            raise ConfigError(f"{path}: joint '{name}' armature (rotor inertia) must be >= 0, got {joint.armature}")


def _check_per_wheel_d(drive: DriveParams, half_track_m: float, path: Path) -> None:
    """The D part is tendon armature, and MuJoCo adds a tendon's armature to the mass matrix only between a joint
    and its ancestors in the tree (engine_core_smooth.c, mj_tendonArmature): the two wheels are siblings, so the
    inertia the v and omega tendons put between them is dropped. It cancels exactly when k_DR = d k_DT, where the
    loop is one PD per wheel, as the paper's gains are and as the Kobuki's per-wheel controller must be. Any
    other pair would be built wrong without a word; it is refused instead. The tolerance is MJCF's: MuJoCo writes
    numbers to 6 significant digits (a `twin calibrate` model), 5e-6 relative each."""
    expected = half_track_m * drive.kDT
    if not math.isclose(drive.kDR, expected, rel_tol=1e-5, abs_tol=1e-12):
        raise ConfigError(f"{path}: firmware kDR = {drive.kDR:g} V s^2/rad must be d kDT = {expected:g}: the twin "
                          f"builds the D part per wheel (MuJoCo keeps no inertia between the two wheel joints)")


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise ConfigError(f"{path}: MJCF does not compile: {_first_line(exc)}") from None


def read_plant(mj: mujoco.MjModel, viscous_friction: float) -> tuple[PlantParams, WheelGeometry]:
    """Mass properties and geometry of a compiled model at its reference pose."""
    data = mujoco.MjData(mj)
    mujoco.mj_forward(mj, data)
    base = mj.body(BASE_BODY).id
    full = np.zeros((mj.nv, mj.nv))
    mujoco.mj_fullM(mj, data, full)
    root_dof = mj.body_dofadr[base]
    radii = [float(mj.geom(name).size[0]) for name in WHEELS]
    ys = [float(mj.body(name).pos[1]) for name in WHEELS]
    wheel_inertia = float(np.mean([_spin_inertia(mj, name) for name in WHEELS]))
    # The free joint's 6th dof is yaw about the base frame's z axis, the vertical
    # through the axle midpoint: its diagonal entry is the composite yaw inertia
    # (wheel masses at +/-d included, wheel spin not, since spin is about y).
    yaw_inertia = float(full[root_dof + 5, root_dof + 5])
    com_local = data.xmat[base].reshape(3, 3).T @ (data.subtree_com[base] - data.xpos[base])
    plant = PlantParams(
        mass_kg=float(mj.body_subtreemass[base]),
        yaw_inertia_kg_m2=yaw_inertia,
        wheel_radius_m=float(np.mean(radii)),
        half_track_m=0.5 * abs(ys[0] - ys[1]),
        wheel_inertia_kg_m2=wheel_inertia,
        viscous_friction_N_m_s=viscous_friction,
        com_offset_m=float(com_local[0]),
    )
    return plant, WheelGeometry(radius_left_m=radii[0], radius_right_m=radii[1])


def _spin_inertia(mj: mujoco.MjModel, wheel: str) -> float:
    """Everything that spins with a wheel about its axle: the wheel body's inertia about the hinge
    axis plus the joint's armature (reflected rotor). Read from the model fields, not from the mass
    matrix, which on a driven model also holds the D gain's tendon armature."""
    joint = mj.joint(wheel)
    body = mj.body(wheel)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, body.iquat)
    rot = rot.reshape(3, 3)
    axis = joint.axis
    inertia = rot @ np.diag(body.inertia) @ rot.T
    return float(axis @ inertia @ axis + mj.dof_armature[mj.jnt_dofadr[joint.id]])


def add_drive(spec: mujoco.MjSpec, half_track_m: float, firmware_radius_m: float, drive: DriveParams) -> None:
    """Add tendons, loop actuators and voltage actuators; fold back-EMF into joint damping.

    The tendons measure v and w as the firmware does: from wheel angular speed
    times the radius it assumes (``firmware_radius_m``), not the true one, so a
    worn wheel really does travel less for the same encoder rate.
    """
    d = half_track_m
    ka_over_R = drive.torque_per_volt_N_m_per_V
    rl = rr = firmware_radius_m
    for name in WHEELS:
        joint = spec.joint(name)
        joint.damping[0] = joint.damping[0] + drive.back_emf_damping_N_m_s

    forward = spec.add_tendon(name=FORWARD_TENDON)
    forward.wrap_joint(WHEELS[0], 0.5 * rl)
    forward.wrap_joint(WHEELS[1], 0.5 * rr)
    turn = spec.add_tendon(name=TURN_TENDON)
    turn.wrap_joint(WHEELS[0], -0.5 * rl / d)
    turn.wrap_joint(WHEELS[1], 0.5 * rr / d)

    # A tendon force f puts torque coef * f on each wheel. With coef = r/2 (forward)
    # the wanted wheel torque k_a/R k_PT (v_d - v) needs kv = 2 k_a k_PT / (R r);
    # with coef = r/(2d) (turn) it needs kv = 2 d k_a k_PR / (R r). The D gains
    # become tendon armature by the same mapping.
    r = firmware_radius_m
    kv_forward = 2.0 * ka_over_R * drive.kPT / r
    kv_turn = 2.0 * d * ka_over_R * drive.kPR / r
    forward.armature = 2.0 * ka_over_R * drive.kDT / r
    turn.armature = 2.0 * d * ka_over_R * drive.kDR / r

    for name, tendon, kv in ((FORWARD_LOOP, FORWARD_TENDON, kv_forward), (TURN_LOOP, TURN_TENDON, kv_turn)):
        act = spec.add_actuator(name=name, target=tendon, trntype=mujoco.mjtTrn.mjTRN_TENDON)
        act.set_to_velocity(kv=kv)
    for name, wheel in zip(VOLTAGE_ACTUATORS, WHEELS, strict=True):
        act = spec.add_actuator(name=name, target=wheel, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        # No ctrlrange: for a wheel that is not saturated, ctrl carries only the
        # explicit part of its voltage, which may exceed the battery while the
        # armature part brings the total back within it. twin/robot/paper_drive.py clamps.
        act.gear[0] = ka_over_R


SpecEdit = Callable[[mujoco.MjSpec], None]


def remove_drive(spec: mujoco.MjSpec) -> bool:
    """Delete the drive's tendons and actuators if the spec has them (models/turtlebot2_driven.xml, written by
    twin/io/driven_model.py, adds them to the physical robot for MuJoCo's own viewer). load_twin then adds
    the drive again from the firmware numerics, so the twin's drive is always the one derived here."""
    found = False
    for name in (FORWARD_LOOP, TURN_LOOP, *VOLTAGE_ACTUATORS):
        actuator = spec.actuator(name)
        if actuator is not None:
            spec.delete(actuator)
            found = True
    for name in (FORWARD_TENDON, TURN_TENDON):
        tendon = spec.tendon(name)
        if tendon is not None:
            spec.delete(tendon)
            found = True
    return found


def drop_textures(spec: mujoco.MjSpec) -> None:
    """Remove the spec's textures (and the materials' references to them): pictures only, no physics. The scene's
    skybox and floor are 4.99 MB of a 5 MB compiled model, which a batch of variants would hold for each one."""
    for material in spec.materials:
        material.textures = [""] * len(material.textures)
    for texture in list(spec.textures):
        spec.delete(texture)


def load_twin(path: str | Path | None = None, *, world: str | Path | None = None, drive: DriveParams | None = None,
              edit: SpecEdit | None = None, drive_overrides: dict | None = None) -> TwinModel:
    """Compile the twin from an MJCF scene.

    ``world`` (a path, twin.robot.world.resolve_world resolves a name) is attached to the scene before anything
    is read, and gives the robot its sprung wheels; None is the scene alone, exactly as before worlds.
    ``edit`` changes the spec before anything is read (payloads, wear); ``drive``
    or ``drive_overrides`` replace the file's drive constants. Every derived
    quantity, the analytic delta included, follows from what is compiled.
    """
    path = Path(path) if path is not None else DEFAULT_MODEL
    spec = read_spec(path)
    remove_drive(spec)
    _require(spec, path)
    if world is not None:
        world = Path(world)
        attach_world(spec, world)
        add_suspension(spec, WHEELS, path)
    firmware_radius = float(np.mean([spec.geom(name).size[0] for name in WHEELS]))
    if edit is not None:
        edit(spec)
    _check_physical(spec, path)
    if drive is None:
        drive = read_drive(spec, path)
    if drive_overrides:
        unknown = sorted(set(drive_overrides) - {f.name for f in dataclasses.fields(DriveParams)})
        if unknown:
            raise ConfigError(f"drive.{unknown[0]}: unknown drive parameter")
        drive = dataclasses.replace(drive, **drive_overrides)
    drive.validate(str(path))
    viscous = float(np.mean([spec.joint(name).damping[0] for name in WHEELS]))

    # One compile: the drive's tendons need only the half track, which the spec's wheel positions give
    # before compiling, and the drive changes none of the mass properties read_plant reads (its tendon
    # armature enters the wheels' diagonal only, which read_plant does not use). Should the compiled track
    # differ (wheels placed through frames, say), the drive is rebuilt on the compiled value.
    half_track = 0.5 * abs(float(spec.body(WHEELS[0]).pos[1]) - float(spec.body(WHEELS[1]).pos[1]))
    damping = [float(spec.joint(name).damping[0]) for name in WHEELS]

    def strip_drive() -> None:
        remove_drive(spec)
        for name, value in zip(WHEELS, damping, strict=True):
            spec.joint(name).damping[0] = value

    add_drive(spec, half_track, firmware_radius, drive)
    try:
        mj = _compile(spec, path)
    except ConfigError:
        # A drive MuJoCo refuses (a negative D gain is a negative armature) is first an unstable loop:
        # say that, from the robot's own physics, before MuJoCo's complaint.
        strip_drive()
        plant, _ = read_plant(_compile(spec, path), viscous)
        plant.validate(str(path))
        analytic_delta(plant, drive, firmware_radius)
        raise
    plant, wheels = read_plant(mj, viscous)
    plant.validate(str(path))
    if plant.half_track_m != half_track:
        strip_drive()
        add_drive(spec, plant.half_track_m, firmware_radius, drive)
        mj = _compile(spec, path)
    _check_per_wheel_d(drive, plant.half_track_m, path)
    delta = analytic_delta(plant, drive, firmware_radius)
    base = mj.body(BASE_BODY).id
    return TwinModel(
        path=path, mj=mj, plant=plant, drive=drive, wheels=wheels, delta=delta, firmware_radius_m=firmware_radius,
        base_body=base,
        wheel_qpos=tuple(int(mj.jnt_qposadr[mj.joint(n).id]) for n in WHEELS),
        wheel_dof=tuple(int(mj.jnt_dofadr[mj.joint(n).id]) for n in WHEELS),
        loop_actuators=(mj.actuator(FORWARD_LOOP).id, mj.actuator(TURN_LOOP).id),
        voltage_actuators=tuple(mj.actuator(n).id for n in VOLTAGE_ACTUATORS),
        tendons=(mj.tendon(FORWARD_TENDON).id, mj.tendon(TURN_TENDON).id),
        world=world, robot_geoms=robot_geoms(mj, base), world_geoms=world_geoms(mj, base),
        attached_geoms=attached_geoms(mj) if world is not None else np.zeros(0, dtype=int),
    )
