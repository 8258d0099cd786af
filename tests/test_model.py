"""The compiled model carries the documented parameters; bad models fail with one clear line."""

import copy
import dataclasses
import json
import shutil

import mujoco
import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli

from twin.robot.build import DEFAULT_MODEL, load_twin


def _wheel_forces(model, qvel_wheels, ctrl, qacc_wheels=None):
    """qfrc_actuator (the loop's P part) and M qacc (inertia, the D part included) at the two wheel dofs."""
    m = model.mj
    d = mujoco.MjData(m)
    dofs = list(model.wheel_dof)
    d.qvel[dofs] = qvel_wheels
    d.ctrl[list(model.loop_actuators)] = ctrl
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    acc = np.zeros(m.nv)
    if qacc_wheels is not None:
        acc[dofs] = qacc_wheels
    return d.qfrc_actuator[dofs].copy(), (full @ acc)[dofs]


def test_the_compiled_loop_applies_the_firmware_law(nominal_model):
    """Measured on the compiled model: the actuators put k_a/R_a k_PT (v_d - v) on each wheel (eqs. 15, 17),
    and the tendon armature adds k_a/R_a (k_DT v' -/+ k_DR w') of inertia torque, i.e. the D term."""
    model, drive, plant = nominal_model, nominal_model.drive, nominal_model.plant
    r, h, g = model.firmware_radius_m, plant.half_track_m, drive.torque_per_volt_N_m_per_V
    # forward: both wheels at v = 0.1 m/s, command 0.3 m/s
    p_forward, _ = _wheel_forces(model, [0.1 / r, 0.1 / r], [0.3, 0.0])
    np.testing.assert_allclose(p_forward, [g * drive.kPT * 0.2] * 2, rtol=1e-12)
    # turn: w = 0.5 rad/s, command 1.5 rad/s: the right wheel pushed forward, the left back
    spin = 0.5 * h / r
    p_turn, _ = _wheel_forces(model, [-spin, spin], [0.0, 1.5])
    np.testing.assert_allclose(p_turn, [-g * drive.kPR * 1.0, g * drive.kPR * 1.0], rtol=1e-12)
    # D part: the same accelerations on the driven model and on one without the loop's armature
    bare_mj = copy.deepcopy(model.mj)
    bare_mj.tendon_armature[:] = 0.0
    bare = dataclasses.replace(model, mj=bare_mj)
    accel = np.array([2.0 / r, 3.0 / r])  # v' = 2.5 m/s^2, w' = 0.5 r/(2h) ... from the wheel accelerations
    v_dot, w_dot = r * accel.sum() / 2, r * (accel[1] - accel[0]) / (2 * h)
    _, driven = _wheel_forces(model, [0.0, 0.0], [0.0, 0.0], accel)
    _, physical = _wheel_forces(bare, [0.0, 0.0], [0.0, 0.0], accel)
    np.testing.assert_allclose(driven - physical, [g * (drive.kDT * v_dot - drive.kDR * w_dot),
                                                   g * (drive.kDT * v_dot + drive.kDR * w_dot)], rtol=1e-10)


def test_parameters_arrive_in_the_compiled_model(nominal_model):
    m, plant, drive = nominal_model.mj, nominal_model.plant, nominal_model.drive
    for dof in nominal_model.wheel_dof:  # back-EMF is folded into joint damping
        assert m.dof_damping[dof] == pytest.approx(plant.viscous_friction_N_m_s + drive.back_emf_damping_N_m_s)
    # Mass: every mass the MJCF declares (geom masses and explicit inertials), summed from the spec.
    spec = mujoco.MjSpec.from_file(str(DEFAULT_MODEL))
    declared = sum(g.mass for g in spec.geoms if g.mass is not None and not np.isnan(g.mass)) + sum(
        b.mass for b in spec.bodies if b.explicitinertial)
    assert plant.mass_kg == pytest.approx(declared, rel=1e-9)
    ticks = float(spec.numeric("encoder_ticks_per_motor_rev").data[0]) * float(spec.numeric("gear_ratio").data[0])
    assert drive.encoder_ticks_per_wheel_rev == pytest.approx(ticks, rel=1e-12)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_a_payload_changes_delta_by_itself(nominal_model):
    def add_payload(spec):
        body = spec.body("base").add_body(name="payload", pos=[0, 0, 0.42])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.02], mass=3.0)

    heavy = load_twin(edit=add_payload)
    assert heavy.plant.mass_kg == pytest.approx(nominal_model.plant.mass_kg + 3.0)
    assert heavy.delta.delta1 > nominal_model.delta.delta1
    assert heavy.delta.delta2 > nominal_model.delta.delta2  # the box has yaw inertia too
    assert heavy.delta.delta3 == nominal_model.delta.delta3


def test_twin_model_json(nominal_model):
    proc = run_cli("model", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    keys = {"mass_kg", "yaw_inertia_kg_m2", "wheel_radius_m", "half_track_m", "wheel_inertia_kg_m2",
            "viscous_friction_N_m_s", "torque_constant_N_m_per_A", "back_emf_V_s_per_rad", "resistance_ohm",
            "kPT", "kDT", "kPR", "kDR", "battery_V"}
    assert keys <= set(out["params"])
    assert all(isinstance(v, float) for v in out["params"].values())
    assert out["delta"] == nominal_model.delta.as_dict()
    assert out["params"]["kDT"] == nominal_model.drive.kDT and out["params"]["mass_kg"] == nominal_model.plant.mass_kg


def _copy_models(tmp_path, old=None, new=None):
    target = tmp_path / "models"
    shutil.copytree(DEFAULT_MODEL.parent, target)
    if old is not None:
        robot = target / "turtlebot2.xml"
        text = robot.read_text()
        assert old in text
        robot.write_text(text.replace(old, new, 1))
    return target / "scene.xml"


def test_a_wheel_placed_through_a_frame_gets_the_same_drive(tmp_path, nominal_model):
    """load_twin builds the drive from the spec's wheel positions before its one compile; a wheel placed
    through a <frame> has a spec position that is not its compiled one, and the drive must follow the
    compiled track: the same robot written two ways compiles to the same loop."""
    robot_text = (DEFAULT_MODEL.parent / "turtlebot2.xml").read_text()
    start = robot_text.index('<body name="wheel_left" pos="0 0.115 0.025">')
    end = robot_text.index('<body name="wheel_right"')
    block = robot_text[start:end].replace('pos="0 0.115 0.025"', 'pos="0 0.065 0.025"', 1)
    scene = _copy_models(tmp_path, robot_text[start:end], f'<frame pos="0 0.05 0">{block}</frame>\n')
    framed = load_twin(scene)
    assert framed.plant == nominal_model.plant and framed.delta == nominal_model.delta
    for field in ("wrap_prm", "tendon_armature", "actuator_gainprm", "actuator_biasprm", "dof_damping"):
        np.testing.assert_array_equal(getattr(framed.mj, field), getattr(nominal_model.mj, field), err_msg=field)


def test_missing_model_file(tmp_path):
    assert_one_line_error(run_cli("model", "--model", str(tmp_path / "nope.xml")), "nope.xml", "not found")


def test_malformed_mjcf(tmp_path):
    scene = _copy_models(tmp_path, "<worldbody>", "<worldbody><body")
    assert_one_line_error(run_cli("model", "--model", str(scene)), "malformed MJCF")


def test_negative_mass(tmp_path):
    scene = _copy_models(tmp_path, 'mass="2.2"', 'mass="-2.2"')
    assert_one_line_error(run_cli("model", "--model", str(scene)), "chassis", "mass must be >= 0")


def test_zero_wheel_radius(tmp_path):
    scene = _copy_models(tmp_path, '<geom type="sphere" size="0.035"', '<geom type="sphere" size="0"')
    assert_one_line_error(run_cli("model", "--model", str(scene)), "wheel_left", "radius must be > 0")


def test_unstable_firmware_gain(tmp_path):
    scene = _copy_models(
        tmp_path, 'name="firmware_kDT_V_s2_per_m" data="20"', 'name="firmware_kDT_V_s2_per_m" data="-50"'
    )
    assert_one_line_error(run_cli("model", "--model", str(scene)), "kDT", "unstable")


def test_missing_drive_constant(tmp_path):
    scene = _copy_models(tmp_path, '<numeric name="battery_V" data="14.8"/>', "")
    assert_one_line_error(run_cli("model", "--model", str(scene)), "battery_V", "missing")


def test_help_is_fast_and_complete():
    proc = run_cli("--help")
    assert proc.returncode == 0 and "model" in proc.stdout
    proc = run_cli("model", "--help")
    assert proc.returncode == 0 and "--json" in proc.stdout
