"""The extension points: a user's own kinematic law (or whole controller) by import path, and waypoint paths."""

from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli

from twin.control.interfaces import TickResult
from twin.control.trajectory import Waypoints
from twin.io.scenario import load_scenario
from twin.studies.tracking import run_tracking

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def test_a_users_own_law_tracks_the_circle():
    """Kanayama's law from examples/custom_law/kanayama.py, under the paper's dynamic compensation; measured over
    the second half of 60 s: 0.21 mm and 0.33 mrad on the twin."""
    scenario = load_scenario(EXAMPLES / "custom_law" / "kanayama_circle.yaml")
    assert type(scenario.kinematic_law()).__name__ == "Kanayama"
    result = run_tracking(scenario, record_bodies=False)
    settled = result.plants["twin"].metrics.settled
    assert settled.max_position_error_m < 0.0007
    assert settled.max_abs.e_theta_rad < 0.001


def test_a_waypoint_lap():
    """Eight points of a lab, a closed spline at 0.2 m/s; measured over the second half of 90 s: 0.09 mm."""
    scenario = load_scenario(EXAMPLES / "waypoints" / "lab_loop.yaml")
    assert isinstance(scenario.trajectory, Waypoints) and scenario.trajectory.closed
    result = run_tracking(scenario, record_bodies=False)
    assert result.plants["twin"].metrics.settled.max_position_error_m < 0.0003
    # the path passes through its points, and repeats after one lap
    lap = scenario.trajectory
    ref = lap.sample_many(lap.times_s)
    np.testing.assert_allclose(np.column_stack([ref.x, ref.y]), lap.points, atol=1e-12)
    assert lap.sample(3.0 + lap.duration_s).x == pytest.approx(lap.sample(3.0).x, abs=1e-12)


def test_waypoint_derivatives_are_the_splines(tmp_path):
    """v, omega and their rates from the spline agree with central differences of the sampled path."""
    lap = Waypoints([[0, 0], [1, 0.2], [2, 1], [1, 2], [0, 1.4]], speed_m_s=0.2)
    t = np.linspace(1.0, lap.duration_s - 1.0, 2001)
    h = t[1] - t[0]
    s = lap.sample_many(t)
    inner = slice(1, -1)
    np.testing.assert_allclose(np.gradient(s.theta, h)[inner], s.omega[inner], atol=2e-4)
    np.testing.assert_allclose(np.gradient(s.v, h)[inner], s.v_dot[inner], atol=2e-4)
    np.testing.assert_allclose(np.gradient(s.x, h)[inner], (s.v * np.cos(s.theta))[inner], atol=2e-4)


class Stop:
    """A whole controller that always sends zero: it replaces the paper's controller."""

    def tick(self, t_s, ref, measured, previous_command):
        from twin.control.interfaces import KinematicOutput

        return TickResult(KinematicOutput(0.0, 0.0, 0.0, 0.0), (0.0, 0.0), None)


def test_a_users_whole_controller(tmp_path):
    (tmp_path / "stopper.py").write_text("from test_examples import Stop\n")
    path = tmp_path / "s.yaml"
    path.write_text("duration_s: 4\ntrajectory: {type: circle}\ncontroller: {law: 'stopper:Stop'}\n")
    result = run_tracking(load_scenario(path), record_bodies=False)
    assert np.all(result.plants["twin"].command.array == 0.0)
    assert abs(result.plants["twin"].pose.x[-1]) < 1e-4  # it never moved


BAD_LAWS = [
    ("law: 'nowhere_module:X'", ("controller.law", "cannot import 'nowhere_module'")),
    ("law: 'math:nothing'", ("controller.law", "module 'math' has no 'nothing'")),
    ("law: 'no colon'", ("controller.law", "must be 'module:Name'")),
    ("law: 'math:pi'", ("controller.law", "math:pi(**params) raised TypeError")),
    ("law: 'builtins:dict'", ("controller.law", "neither a kinematic law")),
    ("law: 'kanayama:Kanayama', params: {Kq: 1}", ("controller.law", "raised TypeError")),
    ("law: 'kanayama:Kanayama', kinematic: {mode: klancar}", ("controller.law", "not both")),
    ("params: {Kx: 1}", ("controller.params", "only with controller.law")),
]


@pytest.mark.parametrize("controller,fragments", BAD_LAWS, ids=[b[0] for b in BAD_LAWS])
def test_bad_user_laws(tmp_path, controller, fragments):
    (tmp_path / "kanayama.py").write_text((EXAMPLES / "custom_law" / "kanayama.py").read_text())
    path = tmp_path / "s.yaml"
    path.write_text(f"duration_s: 4\ntrajectory: {{type: circle}}\ncontroller: {{{controller}}}\n")
    assert_one_line_error(run_cli("run", str(path), "--out", str(tmp_path / "o")), *fragments)


BAD_WAYPOINTS = [
    ("{type: waypoints, points: [[0, 0], [1, 0]]}", ("trajectory.points", "need 3 to")),
    ("{type: waypoints, points: [[0, 0], [1, 0], [1, 0]]}", ("trajectory.points", "coincide")),
    ("{type: waypoints, points: [[0, 0], [1, 0], [2, x]]}", ("trajectory.points[2]", "must be [x, y]")),
    ("{type: waypoints, file: none.csv}", ("trajectory.file", "waypoint file not found")),
    ("{type: waypoints, file: bad.csv}", ("trajectory.file", "column y_m is missing")),
    ("{type: waypoints}", ("trajectory.points", "exactly one of points")),
    ("{type: waypoints, points: [[0, 0], [1, 0], [2, 1]], speed_m_s: 0}", ("trajectory.speed_m_s", "(0, 2]")),
]


@pytest.mark.parametrize("trajectory,fragments", BAD_WAYPOINTS, ids=[b[0] for b in BAD_WAYPOINTS])
def test_bad_waypoints(tmp_path, trajectory, fragments):
    (tmp_path / "bad.csv").write_text("x_m,z_m\n0,0\n")
    path = tmp_path / "s.yaml"
    path.write_text(f"duration_s: 4\ntrajectory: {trajectory}\n")
    assert_one_line_error(run_cli("run", str(path), "--out", str(tmp_path / "o")), *fragments)


def test_a_run_past_the_end_of_an_open_path(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("duration_s: 60\ntrajectory: {type: waypoints, points: [[0, 0], [1, 0], [2, 1]]}\n")
    assert_one_line_error(run_cli("run", str(path), "--out", str(tmp_path / "o")), "duration_s", "past the end")
