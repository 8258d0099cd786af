"""Trajectories, controllers and the two-plant tracking loop."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli

from twin.control.laws import Klancar, inverse_dynamics, regressors, robot_frame_errors
from twin.control.trajectory import Circle, Eq12, FigureEight, Line
from twin.errors import ConfigError
from twin.io.scenario import load_scenario
from twin.reduced.model import Delta, ReducedPlant
from twin.robot.sim import Twin, build_twin
from twin.state import PlanarState, Signals
from twin.studies.tracking import run_tracking

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module")
def calibrated_twin():
    return Twin.load(odometry_radii_m="calibrated")


def _run(name, twin, duration=60.0):
    return run_tracking(load_scenario(SCENARIOS / f"{name}.yaml"), duration_s=duration, twin=twin,
                        record_bodies=False)


@pytest.mark.parametrize(
    "curve",
    [Eq12(), Circle(), FigureEight(), Line(0.2, 0.3), Circle(reverse=True), Eq12(reverse=True)],
    ids=lambda c: f"{type(c).__name__}{'-rev' if c.reverse else ''}",
)
def test_reference_derivatives_are_consistent(curve):
    """theta' = w, v' and w' match central differences of the analytic v and w; the pose moves as a unicycle."""
    t = np.linspace(2.0, 40.0, 3801)
    h = t[1] - t[0]
    s = curve.sample_many(t)
    inner = slice(1, -1)
    np.testing.assert_allclose(np.gradient(s.theta, h)[inner], s.omega[inner], atol=2e-4)
    np.testing.assert_allclose(np.gradient(s.v, h)[inner], s.v_dot[inner], atol=2e-4)
    np.testing.assert_allclose(np.gradient(s.omega, h)[inner], s.omega_dot[inner], atol=2e-4)
    np.testing.assert_allclose(np.gradient(s.x, h)[inner], (s.v * np.cos(s.theta))[inner], atol=2e-4)
    np.testing.assert_allclose(np.gradient(s.y, h)[inner], (s.v * np.sin(s.theta))[inner], atol=2e-4)
    if curve.reverse:
        assert np.all(s.v < 0)


def test_circle_is_the_one_the_text_describes():
    ref = Circle(radius_m=1.0, omega_rad_s=0.1)
    pts = ref.sample_many(np.linspace(0, 62.8, 200))
    np.testing.assert_allclose(np.hypot(pts.x, pts.y - 1.0), 1.0, atol=1e-12)
    np.testing.assert_allclose(pts.v, 0.1)
    np.testing.assert_allclose(pts.omega, 0.1)


def test_klancar_on_the_reference_is_pure_feed_forward():
    ref = Circle().sample(3.0)
    out = Klancar(0.9, 800)(ref, PlanarState(ref.x, ref.y, ref.theta, ref.v, ref.omega))
    assert (out.v, out.omega) == pytest.approx((ref.v, ref.omega), abs=1e-12)
    assert (out.v_dot, out.omega_dot) == pytest.approx((ref.v_dot, ref.omega_dot), abs=1e-12)


def test_kinematic_output_rate_is_its_true_derivative():
    """Along a moving robot, d/dt of (u_kv, u_kw) by central differences equals the analytic rate."""
    law, curve = Klancar(0.7, 50), FigureEight()
    def at(t):
        # a robot on a known smooth path near the reference
        x, y = 0.05 * math.sin(t), -0.03 + 0.02 * t
        dx, dy = 0.05 * math.cos(t), 0.02
        return PlanarState(
            x, y, math.atan2(dy, dx), math.hypot(dx, dy), (-0.05 * math.sin(t) * 0.02) / (dx * dx + dy * dy) * -1
        )

    for t in (1.0, 2.5, 4.0):
        h = 1e-5
        m = at(t)
        # omega must be the heading rate of the measured path for the chain rule to hold
        def th(s):
            return at(s).theta
        m = PlanarState(m.x, m.y, m.theta, m.v, (th(t + h) - th(t - h)) / (2 * h))
        out = law(curve.sample(t), m)
        plus, minus = law(curve.sample(t + h), at(t + h)), law(curve.sample(t - h), at(t - h))
        assert out.v_dot == pytest.approx((plus.v - minus.v) / (2 * h), rel=1e-4, abs=1e-7)
        assert out.omega_dot == pytest.approx((plus.omega - minus.omega) / (2 * h), rel=1e-4, abs=1e-7)


def test_inverse_dynamics_makes_the_velocity_error_decay_at_k():
    delta = Delta(0.5, 0.3, 1.2, 1.1)
    plant = ReducedPlant(delta, PlanarState(v=0.0, omega=0.0), substep_s=1e-4)
    from twin.control.laws import KinematicOutput
    target = KinematicOutput(0.2, 0.3, 0.0, 0.0)
    for _ in range(100):  # 1 ms control, 0.1 s
        s = plant.state
        m = PlanarState(s.x, s.y, s.theta, s.v, s.omega)
        plant.advance(*inverse_dynamics(delta, *regressors(target, m, 4.0, 4.0), m), 0.001)
    s = plant.state
    # continuous-time prediction exp(-k t), sampled control adds O(k h) = 0.4 %
    assert 0.2 - s.v == pytest.approx(0.2 * math.exp(-0.4), rel=0.01)
    assert 0.3 - s.omega == pytest.approx(0.3 * math.exp(-0.4), rel=0.01)


def test_robot_frame_errors():
    ref = Circle().sample(0.0)
    e1, e2, e3 = robot_frame_errors(ref, PlanarState(0.0, -0.05, 0.0, 0, 0))
    assert (e1, e2, e3) == pytest.approx((0.0, 0.05, 0.0))


def test_signals_are_read_by_column_name_only():
    """Named columns and .array; a row index or numpy's conversion is an error that points to .array, not a
    silent read of a plain array."""
    s = Signals(("x", "y"), np.arange(6.0).reshape(3, 2))
    assert list(s.y) == [1.0, 3.0, 5.0] and list(s["x"]) == [0.0, 2.0, 4.0] and len(s) == 3
    s["x"] = 7.0
    assert list(s.array[:, 0]) == [7.0, 7.0, 7.0]
    for read in (lambda: s[-1], lambda: s[:, 0], lambda: np.asarray(s), lambda: list(s)):
        with pytest.raises(TypeError, match=r"use \.array"):
            read()
    assert not np.array_equal(s, s.array)  # numpy sees no array in it
    with pytest.raises(KeyError, match="no signal 'z'"):
        s["z"]


def test_reduced_plant_converges_with_its_own_delta(calibrated_twin):
    r = _run("paper_circle", calibrated_twin)
    reduced = r.plants["reduced"].metrics["settled"]
    assert reduced["max_position_error_m"] < 1e-9  # measured 5e-15: the plant is the controller's model
    assert r.delta_used == calibrated_twin.model.delta


def test_paper_circle_on_the_twin(calibrated_twin):
    """Settled (second half of a 60 s run): measured 0.55 mm and 0.58 mrad; held to 1.5 mm and 1.5 mrad.
    The regulation time (measured 2.16 s) is held to the paper's 3.5 s."""
    m = _run("paper_circle", calibrated_twin).plants["twin"].metrics
    assert m["settled"]["max_position_error_m"] <= 0.0015
    assert m["settled"]["max_abs"]["e_theta_rad"] <= 0.0015
    assert m["regulated"] and m["regulation_time_s"] <= 3.5


def test_kinematic_only_is_worse_where_delta3_is_not_one(calibrated_twin):
    dyn = _run("paper_circle", calibrated_twin)
    kin = _run("kinematic_only", calibrated_twin)
    assert calibrated_twin.model.delta.delta3 > 1.1
    for plant in ("twin", "reduced"):
        assert kin.plants[plant].metrics["settled"]["max_position_error_m"] > \
            2 * dyn.plants[plant].metrics["settled"]["max_position_error_m"]
    # The kinematic-only reduced plant lags: its steady speed is v_d/delta3 unless the loop closes the gap.
    assert kin.plants["reduced"].metrics["mean_position_error_m"] > 1e-3


def test_paper_mode_and_paper_delta_run_and_report(calibrated_twin):
    """No claim that they match the paper: as printed, eq. (9)'s signs do not track at all."""
    printed = _run("paper_as_printed", calibrated_twin, duration=30.0)
    for plant in ("twin", "reduced"):
        m = printed.plants[plant].metrics
        assert not m["regulated"]
        assert all(math.isfinite(v) for v in m["max_abs"].values())
    table2 = _run("paper_table2_delta", calibrated_twin, duration=30.0)
    assert table2.delta_used == Delta(3.47, 4.58, 0.87, 0.25)
    assert all(math.isfinite(v) for v in table2.plants["twin"].metrics["max_abs"].values())


def test_the_controllers_frame_tells_an_odometry_failure_from_a_control_failure():
    """odometry_nominal.yaml: the controller reads odometry that assumes the nominal wheel radius, which the
    twin's tyres do not roll at. In its own frame it tracks (measured 0.04 mm over the second half), in the
    true frame it drifts by the radius error (3.5 mm at 20 s). With ground truth read, the two frames are one."""
    from twin.control.metrics import plant_metrics

    result = run_tracking(load_scenario(SCENARIOS / "odometry_nominal.yaml"), duration_s=20.0)
    m = result.plants["twin"].metrics
    seen, true = m["controller_frame"]["settled"]["max_position_error_m"], m["settled"]["max_position_error_m"]
    assert seen < 1e-4 < 2e-3 < true, (seen, true)
    errors = result.plants["twin"].errors.array
    same = plant_metrics(result.t, errors, 0.01, 0.02, errors)
    assert same.controller_frame.settled.as_dict() == same.settled.as_dict()
    assert same.controller_frame.regulation_time_s == same.regulation_time_s


def test_backward_driving_tracks(calibrated_twin):
    r = _run("reverse", calibrated_twin)
    assert np.all(r.reference.v < 0)
    twin = r.plants["twin"]
    assert np.all(twin.velocity.v[r.t > 5] < 0)
    assert twin.metrics["settled"]["max_position_error_m"] <= 0.004  # measured 1.45 mm
    assert r.plants["reduced"].metrics["settled"]["max_position_error_m"] < 1e-9


def test_same_scenario_same_metrics_bit_for_bit(calibrated_twin):
    a = _run("figure8", calibrated_twin, duration=20.0)
    b = _run("figure8", build_twin(calibrated_twin.model, odometry_radii_m="calibrated"), duration=20.0)
    assert json.dumps(a.results_dict()) == json.dumps(b.results_dict())
    assert np.array_equal(a.plants["twin"].pose.array, b.plants["twin"].pose.array)


def test_the_twin_alone_runs_as_in_the_full_run(calibrated_twin):
    """A sweep leaves out the reduced plant and the twin's telemetry (twin.studies.sweep): the twin's lane is
    independent of them, so its traces and metrics are those of the full run, bit for bit, and the left-out
    parts are absent rather than zero."""
    scenario = load_scenario(SCENARIOS / "paper_circle.yaml")
    full = run_tracking(scenario, duration_s=10.0, twin=calibrated_twin, record_bodies=False)
    alone = run_tracking(scenario, duration_s=10.0, twin=calibrated_twin, record_bodies=False, plants=("twin",),
                         telemetry=False)
    assert list(alone.plants) == ["twin"]
    for field in ("pose", "velocity", "measured_pose", "measured_velocity", "kinematic", "command", "errors"):
        assert np.array_equal(getattr(alone.plants["twin"], field).array, getattr(full.plants["twin"], field).array)
    assert alone.results_dict()["twin"] == full.results_dict()["twin"]
    assert alone.plants["twin"].drive is None and full.plants["twin"].drive is not None
    with pytest.raises(ValueError, match="plants must include twin"):
        run_tracking(scenario, duration_s=1.0, twin=calibrated_twin, plants=("reduced",))


def test_every_scenario_parses():
    files = sorted(SCENARIOS.glob("*.yaml"))
    names = {f.stem for f in files}
    assert {"paper_eq12", "paper_circle", "paper_as_printed", "paper_table2_delta", "kinematic_only",
            "figure8", "reverse"} <= names
    for f in files:
        assert f.read_text().startswith("#"), f"{f.name} needs a comment saying what it shows"
        load_scenario(f)


def test_cli_run_json(tmp_path):
    proc = run_cli("run", str(SCENARIOS / "paper_circle.yaml"), "--duration", "10", "--json", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["scenario"] == "paper_circle"
    for plant in ("twin", "reduced"):
        res = doc["results"][plant]
        assert set(res["max_abs"]) == {"e_x_m", "e_y_m", "e_theta_rad", "e_v_m_s", "e_omega_rad_s"}
        assert set(res["rms"]) == set(res["max_abs"])
        assert "mean_position_error_m" in res and "regulation_time_s" in res
    assert set(doc["delta_used"]) == {"delta1", "delta2", "delta3", "delta4"}
    # where the run came from: the scenario, the model file (whose physics gave the analytic delta), the profile
    prov = doc["provenance"]
    assert Path(prov["scenario"]).resolve() == (SCENARIOS / "paper_circle.yaml").resolve()
    assert Path(prov["model"]).name == "scene.xml" and prov["drive_profile"] == "paper"
    assert prov["delta_source"] == f"analytic: the physics of {prov['model']}" == doc["delta_source"]
    assert all(Path(p).is_file() for p in doc["outputs"])
    from twin.io.results import load_npz
    run = load_npz(next(p for p in doc["outputs"] if p.endswith(".npz")))
    assert run["twin/pose"].shape == (501, 3)
    # the CLI is a shell over the API: the same run in-process gives the same numbers
    in_process = run_tracking(load_scenario(SCENARIOS / "paper_circle.yaml"), duration_s=10.0, record_bodies=False)
    assert json.loads(json.dumps(in_process.results_dict())) == doc["results"]
    assert np.array_equal(run["twin/pose"], in_process.plants["twin"].pose.array)


# ------------------------------------------------------------------ bad input
BASE = """
duration_s: 10
trajectory: {type: circle, radius_m: 1.0}
initial_pose: {x_m: 0.0, y_m: 0.0}
controller:
  kinematic: {mode: klancar, zeta: 0.9, b: 800}
  dynamic: {enabled: true, k_v: 5, k_omega: 5, delta: {source: analytic}}
"""


def _scenario(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "old,new,fragments",
    [
        ("zeta: 0.9", "zetta: 0.9", ("controller.kinematic.zetta", "unknown key")),
        ("duration_s: 10", "duration_s: ten", ("duration_s", "must be a number")),
        ("zeta: 0.9", "zeta: 1.5", ("controller.kinematic.zeta: must be in (0, 1), got 1.5",)),
        ("k_v: 5", "k_v: -1", ("controller.dynamic.k_v", "must be in (0, 1000], got -1")),
        (
            "{source: analytic}",
            "{source: file, path: nowhere.yaml}",
            ("controller.dynamic.delta.path", "nowhere.yaml", "not found"),
        ),
        ("duration_s: 10", "duration_s: 0", ("duration_s: must be in (0, 3600], got 0",)),
        ("duration_s: 10", "duration_s: 1.0e+9", ("duration_s: must be in (0, 3600], got 1e+09",)),
        ("duration_s: 10", "duration_s: .inf", ("duration_s: must be finite, got inf",)),
        ("duration_s: 10", "duration_s: 0.001", ("duration_s", "shorter than one control period (0.02 s)")),
        ("controller:\n", "controller:\n  rate_Hz: 1000\n", ("controller.rate_Hz", "must be in (0, 500]")),
        ("controller:\n", "controller:\n  rate_Hz: 30\n", ("controller.rate_Hz", "whole number")),
        ("{x_m: 0.0", "{x_m: 1e5", ("initial_pose.x_m", "[-1000, 1000]")),
        ("radius_m: 1.0", "radius_m: 1e3", ("trajectory.radius_m", "(0, 100]")),
        (
            "{source: analytic}",
            "{source: inline, delta1: 0.2, delta2: 0.2, delta3: 1.1, delta4: -1}",
            ("controller.dynamic.delta.delta4", "(0, 1e+06]"),
        ),
        ("{source: analytic}", "{source: file, path: .}", ("controller.dynamic.delta.path", "is a folder")),
        ("type: circle", "type: spiral", ("trajectory.type", "must be one of")),
        ("enabled: true", "enabled: yes please", ("controller.dynamic.enabled", "true or false")),
    ],
)
def test_bad_scenarios(tmp_path, old, new, fragments):
    assert old in BASE
    assert_one_line_error(run_cli("run", str(_scenario(tmp_path, BASE.replace(old, new, 1))), "--out", str(tmp_path)),
                          *fragments)
    assert not list(tmp_path.glob("*.npz"))


def test_yaml_1_2_exponents_are_numbers(tmp_path):
    """YAML 1.1 reads 1e1 as a string; a user means ten."""
    assert "duration_s: 10" in BASE
    scenario = load_scenario(_scenario(tmp_path, BASE.replace("duration_s: 10", "duration_s: 1e1", 1)))
    assert scenario.duration_s == 10.0


def test_scenario_that_is_not_utf8(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_bytes(b"name: \xff\xfe\n")
    assert_one_line_error(run_cli("run", str(path), "--out", str(tmp_path)), "s.yaml", "not a UTF-8 text file")


def test_scenario_readme_schema_is_generated_from_the_dataclasses():
    """scenarios/README.md holds the schema tables that scenarios/make_readme.py generates."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_readme", SCENARIOS / "make_readme.py")
    make_readme = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_readme)
    text = (SCENARIOS / "README.md").read_text()
    assert make_readme.BEGIN in text and make_readme.END in text
    assert make_readme.updated(text) == text, "scenarios/README.md is stale: regenerate it with " \
                                              "python scenarios/make_readme.py"


def test_a_delta_file_is_read_once_when_the_scenario_loads(tmp_path):
    """The loaded scenario carries the file's delta and dead times: the run reads no file (here, none is left)."""
    from twin.io.datafiles import save_delta
    from twin.io.scenario_schema import DeadTime

    saved = Delta(0.25, 0.22, 1.1, 1.05)
    save_delta(tmp_path / "d.yaml", saved, source={"test": True}, dead_time_s={"v": 0.04, "omega": 0.02})
    scenario = load_scenario(_scenario(tmp_path, BASE.replace("{source: analytic}", "{source: file, path: d.yaml}")))
    (tmp_path / "d.yaml").unlink()
    src = scenario.controller.dynamic.delta
    assert src.value(Delta(1.0, 1.0, 1.0, 1.0)) == saved and src.dead_time == DeadTime(0.04, 0.02)
    result = run_tracking(scenario, duration_s=0.2, record_bodies=False)
    assert result.delta_used == saved and result.delta_source == f"file {tmp_path / 'd.yaml'}"


def test_an_analytic_delta_is_the_models_and_a_bad_delta_file_fails_at_load(tmp_path):
    analytic = Delta(0.3, 0.3, 1.0, 1.0)
    src = load_scenario(_scenario(tmp_path, BASE)).controller.dynamic.delta
    assert src.value(analytic) == analytic and src.description == "analytic (twin model)"
    path = tmp_path / "d.yaml"
    path.write_text("delta: {delta1: 0.2, delta2: 0.2, delta3: 1.0, delta4: 1.0}\ndead_time_s: {v: 5, omega: 0}\n")
    with pytest.raises(ConfigError, match=r"s.yaml: controller.dynamic.delta.path: .*dead_time_s.v must be"):
        load_scenario(_scenario(tmp_path, BASE.replace("{source: analytic}", "{source: file, path: d.yaml}")))


def test_a_users_law_is_built_once_at_load(tmp_path):
    """Whether the user's object is a whole controller is decided when the scenario loads, not on each use."""
    (tmp_path / "counted_law.py").write_text(
        "class Held:\n    made = 0\n\n    def __init__(self):\n        Held.made += 1\n\n"
        "    def tick(self, t_s, ref, measured, previous_command):\n        raise AssertionError\n")
    path = tmp_path / "s.yaml"
    path.write_text("duration_s: 4\ntrajectory: {type: circle}\ncontroller: {law: 'counted_law:Held'}\n")
    law = load_scenario(path).controller.law
    assert law.factory.made == 1
    assert law.is_controller and law.is_controller
    assert law.factory.made == 1


def test_bad_duration_override(tmp_path):
    assert_one_line_error(run_cli("run", str(_scenario(tmp_path, BASE)), "--duration", "-3", "--out", str(tmp_path)),
                          "--duration")


def test_missing_scenario(tmp_path):
    assert_one_line_error(run_cli("run", str(tmp_path / "nope.yaml")), "nope.yaml", "not found")


def _table_results(transient_s: float):
    """Both plants' metrics of made-up errors: a position and heading that drop to their steady values at 1 s,
    and an e_omega whose transient decays with ``transient_s`` from there (0: none at all)."""
    from twin.control.metrics import plant_metrics

    t = np.arange(0.0, 20.0 + 1e-9, 0.02)
    e = np.zeros((t.size, 5))
    e[:, 0] = np.where(t < 1.0, 0.05, 1e-4)
    e[:, 2] = np.where(t < 1.0, 0.3, -2e-4)
    e[:, 4] = 1e-3 + (0.2 * np.exp(-(t - 1.0) / transient_s) if transient_s else 0.0)
    m = plant_metrics(t, e, 0.01, 0.02).as_dict()
    return {"twin": m, "reduced": m}


def test_the_metrics_table_names_its_windows_as_the_json_and_expect_do():
    """One vocabulary: the table's rows are 'from t_reg' and 'settled', and the legend under it says what each
    window is (with this run's numbers) and which --json keys, also valid expect: paths, hold it."""
    from twin.control.metrics import WINDOWS, format_metrics_table
    from twin.io.expectations import METRICS, parse_scenario_expectations

    results = _table_results(transient_s=1.0)
    lines = format_metrics_table(results, duration_s=20.0).splitlines()
    row = {line[:36].strip(): line[36:].split() for line in lines[2:] if line[:36].strip()}
    m = results["twin"]
    assert [float(x) for x in row["twin, from t_reg"][:5]] == pytest.approx(list(m["max_abs"].values()), abs=1e-5)
    assert [float(x) for x in row["twin, settled"]] == pytest.approx(list(m["settled"]["max_abs"].values()), abs=1e-5)
    assert float(row["twin, from t_reg"][5]) == pytest.approx(m["regulation_time_s"], abs=0.01)
    legend = {line.split()[0] if not line.startswith("from t_reg") else "from t_reg": line for line in lines
              if line.startswith(("from t_reg", "settled ", "t_reg ", "paper "))}
    assert set(legend) == {"from t_reg", "settled", "t_reg", "paper"}
    assert "t >= 10 s" in legend["settled"] and "t >= 15 s" in legend["from t_reg"]  # halves and quarters of 20 s
    assert "10 mm" in legend["t_reg"] and "0.02 rad" in legend["t_reg"]
    for window, keys in WINDOWS.items():
        assert window in legend and keys in legend[window]
        for key in keys.split(", "):
            assert key in METRICS and key in m  # a --json key of the plant, and a metric expect: takes
    parse_scenario_expectations({"twin": {"settled": {"max_abs": {"e_omega_rad_s": {"max": 1}}},
                                          "max_abs": {"e_omega_rad_s": {"max": 1}}}})


def test_the_table_says_when_from_t_reg_still_holds_the_transient():
    """e_omega's transient outlasts t_reg (which bounds position and heading only): the table says so for e_omega
    and for no other error; without that transient it says nothing."""
    from twin.control.metrics import format_metrics_table

    slow = format_metrics_table(_table_results(transient_s=1.0), duration_s=20.0)
    note = [line for line in slow.splitlines() if line.startswith("note")]
    assert len(note) == 1 and note[0].split("maximum in ")[1].startswith("twin e_omega; reduced e_omega. ")
    assert not [line for line in format_metrics_table(_table_results(transient_s=0.0)).splitlines()
                if line.startswith("note")]
