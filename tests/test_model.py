"""The compiled model carries the documented parameters; bad models fail with one clear line."""

import json
import shutil

import mujoco
import numpy as np
import pytest

from conftest import assert_one_line_error, run_cli
from twin.build import DEFAULT_MODEL, load_twin


def test_parameters_arrive_in_the_compiled_model(nominal_model):
    m, plant, drive = nominal_model.mj, nominal_model.plant, nominal_model.drive
    # Drive: back-EMF is folded into joint damping; the D gains became tendon armature.
    for dof in nominal_model.wheel_dof:
        assert m.dof_damping[dof] == pytest.approx(plant.viscous_friction_N_m_s + drive.back_emf_damping_N_m_s)
    r, d, ka_R = plant.wheel_radius_m, plant.half_track_m, drive.torque_per_volt_N_m_per_V
    np.testing.assert_allclose(m.tendon_armature[list(nominal_model.tendons)],
                               [2 * ka_R * drive.kDT / r, 2 * d * ka_R * drive.kDR / r])
    np.testing.assert_allclose(m.actuator_gainprm[list(nominal_model.loop_actuators), 0],
                               [2 * ka_R * drive.kPT / r, 2 * d * ka_R * drive.kPR / r])
    # Mass: the sum of the documented parts (models/README.md, rows P4-P13).
    assert plant.mass_kg == pytest.approx(2.2 + 2 * 0.1 + 3 * 0.52 + 0.376 + 0.564, abs=1e-3)
    assert drive.encoder_ticks_per_wheel_rev == pytest.approx(2578.33, abs=0.01)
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


def test_twin_model_json():
    proc = run_cli("model", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    keys = {"mass_kg", "yaw_inertia_kg_m2", "wheel_radius_m", "half_track_m", "wheel_inertia_kg_m2",
            "viscous_friction_N_m_s", "torque_constant_N_m_per_A", "back_emf_V_s_per_rad", "resistance_ohm",
            "kPT", "kDT", "kPR", "kDR", "battery_V"}
    assert keys <= set(out["params"])
    assert all(isinstance(v, float) for v in out["params"].values())
    assert set(out["delta"]) == {"delta1", "delta2", "delta3", "delta4"}
    assert out["delta"]["delta3"] > 1


def _copy_models(tmp_path, old=None, new=None):
    target = tmp_path / "models"
    shutil.copytree(DEFAULT_MODEL.parent, target)
    if old is not None:
        robot = target / "turtlebot2.xml"
        text = robot.read_text()
        assert old in text
        robot.write_text(text.replace(old, new, 1))
    return target / "scene.xml"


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
    scene = _copy_models(tmp_path, 'name="firmware_kDT_V_s2_per_m" data="20"', 'name="firmware_kDT_V_s2_per_m" data="-50"')
    assert_one_line_error(run_cli("model", "--model", str(scene)), "kDT", "unstable")


def test_missing_drive_constant(tmp_path):
    scene = _copy_models(tmp_path, '<numeric name="battery_V" data="14.8"/>', "")
    assert_one_line_error(run_cli("model", "--model", str(scene)), "battery_V", "missing")


def test_help_is_fast_and_complete():
    proc = run_cli("--help")
    assert proc.returncode == 0 and "model" in proc.stdout
    proc = run_cli("model", "--help")
    assert proc.returncode == 0 and "--json" in proc.stdout
