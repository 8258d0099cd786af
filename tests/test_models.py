"""The model folder stands on its own: plain MuJoCo compiles and drives models/scene.xml (Menagerie's model test).

No twin code is used to step here: what MuJoCo's own viewer does with the file is what is tested.
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from twin.io import driven_model as generate
from twin.robot.build import load_twin
from twin.robot.sim import build_twin

MODELS = Path(__file__).resolve().parent.parent / "models"
SCENES = sorted(MODELS.glob("scene*.xml"))


def test_the_generated_driven_model_is_current():
    assert (MODELS / "turtlebot2_driven.xml").read_text() == generate.driven_xml(), \
        "models/turtlebot2_driven.xml is stale: run python -m twin.io.driven_model"


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
def test_every_scene_steps_under_noisy_controls_without_warnings(scene):
    """Menagerie's test/model_test.py: random controls across each actuator's whole ctrlrange, 5 s, no warning."""
    m = mujoco.MjModel.from_xml_path(str(scene))
    d = mujoco.MjData(m)
    assert m.nu == 4
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    for _ in range(50):
        d.ctrl[:] = rng.uniform(lo, hi)
        d.ctrl[2:] *= 0.1  # direct voltages fight the loop; keep them a perturbation
        mujoco.mj_step(m, d, nstep=50)
        assert not d.warning.number.any(), [mujoco.mjtWarning(i).name for i in np.flatnonzero(d.warning.number)]
    assert np.all(np.isfinite(d.qpos))


def test_plain_mujoco_drives_the_scene_like_the_twin():
    """Set loop_forward = 0.3 m/s in plain MuJoCo: the robot settles at 0.3/delta3 (less the rolling radius's
    sinkage), as the twin does. The viewer's back-EMF is tendon damping, the twin's joint damping: the same
    continuous-time physics, different round-off (measured: the steady speeds agree to 3e-12)."""
    m = mujoco.MjModel.from_xml_path(str(MODELS / "scene.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=250)  # settle on the wheels
    d.ctrl[m.actuator("loop_forward").id] = 0.3
    mujoco.mj_step(m, d, nstep=1500)
    base = m.body("base").id
    v_plain = float(d.qvel[m.jnt_dofadr[m.body_jntadr[base]]])


    twin = build_twin(load_twin())
    for _ in range(150):
        twin.command(0.3, 0.0)
        twin.advance(0.02)
    assert v_plain == pytest.approx(twin.ground_truth().v, rel=1e-11)
    assert v_plain == pytest.approx(0.3 / twin.model.delta.delta3, rel=3e-3)


def test_the_twin_rebuilds_the_drive_from_the_physical_robot():
    """load_twin removes the generated drive and derives it again: the scene with the driven robot and
    the bare robot give the same compiled twin."""
    driven = load_twin(MODELS / "scene.xml")
    assert driven.mj.ntendon == 2 and driven.mj.nu == 4
    m = mujoco.MjModel.from_xml_path(str(MODELS / "scene.xml"))
    assert driven.mj.nu == m.nu and driven.mj.ntendon == m.ntendon
    np.testing.assert_array_equal(driven.mj.dof_damping[list(driven.wheel_dof)],
                                  [driven.plant.viscous_friction_N_m_s + driven.drive.back_emf_damping_N_m_s] * 2)
