"""`twin calibrate` (docs/calibration.md): a robot made by the twin with known non-nominal physics is calibrated
back from its log, through a bag and the CLI, with and without a dead time; a pair that odometry cannot
separate is reported and one of it fixed; the calibrated model is an MJCF that plain MuJoCo loads and every
command takes.

The "robot": k_DT x 1.3 (26 V s^2/m, with k_DR = d k_DT), viscous friction x 2 (0.0108 N m s/rad), a 13.0 V
battery, 60 s of random steps (0.3 m/s, 1.5 rad/s), its odometry from the encoder ticks as the Kobuki's is.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import pytest

from tests.conftest import assert_one_line_error, error_lines, run_cli
from twin.io.bags import write_log_bag
from twin.reduced.events import RobotLog, Stream
from twin.reduced.excitation import ExcitationSpec
from twin.robot.build import load_twin
from twin.robot.sim import build_twin
from twin.robot.tunable import spec_edit
from twin.studies.calibration import calibrate
from twin.studies.excitation_run import run_excitation

TRUTH = {"kDT": 26.0, "viscous_friction_N_m_s": 0.0108, "battery_V": 13.0}


def _robot_log(nominal_model, *, dead_time_s: float = 0.0, seed: int = 5, v_m_s: float = 0.3,
               omega_rad_s: float = 1.5) -> RobotLog:
    robot = load_twin(edit=spec_edit(TRUTH, nominal_model))
    run = run_excitation(build_twin(robot), ExcitationSpec(kind="steps", duration_s=60.0, seed=seed,
                                                           v_amplitude_m_s=v_m_s, omega_amplitude_rad_s=omega_rad_s))
    rec = run.record
    # A dead time: the commands were sent (and logged) that much before the robot acted on them.
    return RobotLog(Stream(rec.t - dead_time_s, rec.v_cmd, rec.omega_cmd), Stream(rec.t, rec.v, rec.omega),
                    f"twin robot (dead time {dead_time_s:g} s)")


@pytest.fixture(scope="module")
def robot_bag(nominal_model, tmp_path_factory):
    return write_log_bag(_robot_log(nominal_model), tmp_path_factory.mktemp("robot") / "robot.bag",
                         child_frame="base_footprint")


@pytest.fixture(scope="module")
def calibrated(robot_bag, tmp_path_factory):
    out = tmp_path_factory.mktemp("calibrated")
    proc = run_cli("calibrate", str(robot_bag), "--out", str(out), "--json", "--starts", "2")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out


def test_calibration_recovers_the_robots_physics(calibrated):
    """Each identifiable parameter within 3 % (measured: k_DT -0.01 %, friction +0.03 %), inside its own interval;
    the held-out 30 % predicted to 98 % or better (measured 99.2 / 98.7 %), as well as the log's own delta do
    (99.2 / 98.6 %), where the nominal twin manages 95.4 / 93.2 %."""
    doc, _ = calibrated
    for name in ("kDT", "viscous_friction_N_m_s"):
        p = doc["parameters"][name]
        assert p["estimate"] == pytest.approx(TRUTH[name], rel=0.03), name
        assert p["ci95"][0] <= TRUTH[name] <= p["ci95"][1], name
        assert p["nominal"] != pytest.approx(TRUTH[name], rel=0.1), name  # the robot really differs
    v = doc["validation"]
    assert v["fit_v_percent"] >= 98.0 and v["fit_omega_percent"] >= 98.0
    assert v["fit_v_percent"] >= v["identified_delta_fit_v_percent"] - 0.05
    assert v["fit_omega_percent"] >= v["identified_delta_fit_omega_percent"] - 0.05
    assert v["nominal_fit_v_percent"] < v["fit_v_percent"] - 2.0
    assert doc["dead_time_s"]["estimate"] == 0.0
    assert set(doc) >= {"parameters", "fixed", "correlation", "validation", "dead_time_s", "model",
                        "delta_calibrated", "delta_identified", "seconds"}
    # the delta the calibrated physics implies is the one the log's identification finds
    for key, value in doc["delta_calibrated"].items():
        assert value == pytest.approx(doc["delta_identified"][key], rel=0.01), key


def test_the_calibrated_model_is_an_mjcf_every_command_takes(calibrated, tmp_path):
    doc, out = calibrated
    path = doc["model"]
    assert path == str(out / "calibrated_model.xml")
    mujoco.MjModel.from_xml_path(path)  # plain MuJoCo
    shown = run_cli("model", "--model", path, "--json")
    assert shown.returncode == 0, shown.stderr
    params = json.loads(shown.stdout)["params"]
    for name in ("kDT", "viscous_friction_N_m_s"):
        # MuJoCo's MJCF writer keeps 6 significant digits
        assert params[name] == pytest.approx(doc["parameters"][name]["estimate"], rel=1e-5), name
    assert params["kDR"] == pytest.approx(params["kDT"] * params["half_track_m"], rel=1e-5)
    assert params["mass_kg"] == pytest.approx(4.9, abs=1e-5)  # what was not calibrated is untouched
    ran = run_cli("run", "scenarios/paper_circle.yaml", "--model", path, "--duration", "2", "--no-record",
                  "--out", str(tmp_path), "--json")
    assert ran.returncode in (0, 1), ran.stderr  # runs (a 2 s run may fail the scenario's expectations)
    assert json.loads(ran.stdout)["delta_analytic"]["delta1"] == pytest.approx(doc["delta_calibrated"]["delta1"],
                                                                                rel=1e-5)
    # the run names the model it ran, and that its delta is that model's physics
    prov = json.loads(ran.stdout)["provenance"]
    assert Path(prov["model"]).resolve() == Path(path).resolve() and prov["model"] in prov["delta_source"]
    assert json.loads((out / "calibration.json").read_text())["parameters"] == doc["parameters"]
    from twin.io.viewer import check_recording

    assert check_recording(out / "calibration.rrd") == out / "calibration.rrd"
    assert (out / "calibration.png").stat().st_size > 10_000  # its picture, beside it


def test_the_report_reads_without_the_docs(calibrated, robot_bag):
    """Provenance (the log, the model started from) and a reading of the held-out table in --json, the same that
    the text prints: the points gained over the nominal twin and the distance to the log's own delta, from the
    validation's own numbers; the steps log is not barely excited where it was held out."""
    doc, _ = calibrated
    assert doc["provenance"]["log"] == str(robot_bag) and Path(doc["provenance"]["model"]).name == "scene.xml"
    reading, v = doc["reading"], doc["validation"]
    for c in ("v", "omega"):
        assert reading["fit"]["gain_over_nominal_points"][c] == pytest.approx(
            v[f"fit_{c}_percent"] - v[f"nominal_fit_{c}_percent"])
        assert reading["fit"]["behind_the_logs_own_delta_points"][c] == pytest.approx(
            v[f"identified_delta_fit_{c}_percent"] - v[f"fit_{c}_percent"])
        assert not reading["excitation"][c]["barely_excited"] and reading["excitation"][c]["variation"] > 0.5
    notes = " ".join(reading["notes"])
    assert f"{reading['fit']['gain_over_nominal_points']['v']:+.1f} (v)" in notes and "t >= 42.00 s" in notes
    assert not any(n.startswith("warning") for n in reading["notes"])


def test_calibration_through_a_dead_time(nominal_model):
    """Commands logged 100 ms before the robot acts: the dead time is found (to the 2 ms physics step) and the
    physics is recovered as without it."""
    result = calibrate(None, log=_robot_log(nominal_model, dead_time_s=0.1), starts=1)
    assert result.dead_time_s["estimate"] == pytest.approx(0.1, abs=0.004)
    # the dead time's own interval is propagated into the parameters' (widening them, never narrowing)
    assert result.dead_time_s["propagated"] is not None
    for p in result.parameters.values():
        assert p.ci95[0] <= p.ci95_statistical[0] and p.ci95[1] >= p.ci95_statistical[1]
    for name in ("kDT", "viscous_friction_N_m_s"):
        assert result.parameters[name].estimate == pytest.approx(TRUTH[name], rel=0.03), name
    assert min(result.validation["fit_v_percent"], result.validation["fit_omega_percent"]) >= 98.0


def test_each_channel_is_weighed_by_its_own_spread(nominal_model):
    """The residuals are each channel's output error over that channel's spread in the fitted window, so that
    v [m/s] and omega [rad/s] weigh alike: the norm of each half, over the square root of its count, is then
    1 - fit/100 of the nominal twin's prediction of that channel (MATLAB's NRMSE fit, fit_percent)."""
    import numpy as np

    from twin.reduced.identify import fit_percent
    from twin.robot.tunable import read_values
    from twin.studies.calibration import Problem, residuals
    from twin.studies.log_replay import LogDrive, predict

    drive = LogDrive.from_log(_robot_log(nominal_model), 0.0, nominal_model.timestep_s, 40.0)
    nominal = read_values(nominal_model, ("kDT",))
    r = residuals(Problem(nominal_model, ("kDT",), (nominal["kDT"],), {}, drive), np.zeros(1))
    fit = drive.window("fit")
    v, w = predict(build_twin(nominal_model), drive, drive.fit_end_s)
    n = int(fit.sum())
    for half, measured, predicted in ((r[:n], drive.meas_v[fit], v[fit]), (r[n:], drive.meas_w[fit], w[fit])):
        assert np.linalg.norm(half) / np.sqrt(n) == pytest.approx(1 - fit_percent(measured, predicted) / 100,
                                                                   rel=1e-9)
    assert np.std(drive.meas_v[fit]) < 0.5 * np.std(drive.meas_w[fit])  # unequal spreads: a swap would show


def test_mass_and_d_gain_are_not_separable_from_odometry_and_the_data_decide_which_is_fixed(nominal_model):
    """Mass and k_DT both set delta1: the fit says so (correlation measured -0.996). Which one is fixed does not
    depend on the order they are named in: each is fixed in turn and the rest refitted, and fixing the mass fits
    this log (k_DT 26, mass nominal) far better (cost measured 0.374 against 6.94); named mass first, k_DT used to
    be the one fixed, and the mass went to its bound."""
    log = _robot_log(nominal_model)
    result = calibrate(None, params=("mass_kg", "kDT"), log=log, starts=1)
    other = calibrate(None, params=("kDT", "mass_kg"), log=log, starts=1)
    assert other.starts == result.starts and other.fixed == result.fixed  # the same fits
    assert [f["name"] for f in result.fixed] == ["mass_kg"]
    assert result.fixed[0]["partner"] == "kDT" and abs(result.fixed[0]["correlation"]) > 0.98
    assert "not separable" in result.fixed[0]["reason"] and "fits the log best" in result.fixed[0]["reason"]
    assert result.parameters["kDT"].estimate == pytest.approx(TRUTH["kDT"], rel=0.03)
    assert result.passed


def test_the_tangled_choice_takes_the_lower_cost_and_then_the_prior(nominal_model):
    """The rule itself, on made-up fits: the lowest cost wins whatever the order; within TIE_COST the fit whose
    other estimates stay nearest nominal wins, and the reason says which rule decided."""
    from types import SimpleNamespace

    from twin.studies.calibration import TIE_COST, _fix_one

    nominal = {"a": 1.0, "b": 2.0}

    def fake(costs, xs):
        def fit(active, fixed):
            name = fixed[-1]["name"]
            return SimpleNamespace(cost=costs[name], best=SimpleNamespace(x=xs[name]))
        return fit

    for order in (["a", "b"], ["b", "a"]):
        candidates = [(n, next(m for m in order if m != n), 0.99) for n in order]
        _, fixed = _fix_one(fake({"a": 5.0, "b": 1.0}, {"a": [0.0], "b": [0.3]}), order, [], candidates, nominal,
                            "tangled")
        assert fixed[-1]["name"] == "b" and "fits the log best" in fixed[-1]["reason"], order
        _, fixed = _fix_one(fake({"a": 1.0, "b": 1.0 + TIE_COST / 2}, {"a": [0.5], "b": [0.1]}), order, [],
                            candidates, nominal, "tangled")
        assert fixed[-1]["name"] == "b" and "closest to nominal" in fixed[-1]["reason"], order


def test_a_calibration_that_fails_its_own_checks_exits_1_and_writes_no_model(robot_bag, tmp_path):
    """k_PT alone cannot give this robot's delta (its k_DT is 26): the fit settles at k_PT 82 with delta2 23 % off
    the log's own and held-out fits 2.1 and 5.4 points below the log's delta (measured). That is no result: exit
    1, the failed check named on stderr, the report written with passed false, and no calibrated model."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "calibrated_model.xml").write_text("<mujoco/>")  # an earlier run's model must not stay beside it
    proc = run_cli("calibrate", str(robot_bag), "--params", "kPT", "--out", str(out), "--starts", "1")
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and len(error_lines(proc.stderr)) == 1
    assert "fails 3 of its own checks" in proc.stderr and "delta agrees with the log's" in proc.stderr
    assert "FAILED held-out omega fit" in proc.stdout
    doc = json.loads((out / "calibration.json").read_text())
    assert doc["passed"] is False and doc["model"] is None
    assert [c["name"] for c in doc["checks"] if not c["passed"]] == ["delta agrees with the log's",
                                                                      "held-out v fit", "held-out omega fit"]
    assert not (out / "calibrated_model.xml").exists()


def test_the_checks_catch_an_estimate_at_its_bound_and_an_interval_past_the_range():
    """The issue's case, as numbers: a mass of 19.99999998 kg (its range ends at 20) with the interval [13.4, 29.9]."""
    from twin.robot.tunable import TUNABLE
    from twin.studies.calibration import calibration_checks
    from twin.studies.calibration_result import ParameterEstimate

    high = TUNABLE["mass_kg"].high
    estimate = ParameterEstimate(4.9, high * (1 - 1e-9), (13.4, high * 1.5), "kg")
    checks = {c.name: c for c in calibration_checks({"mass_kg": estimate}, None, None, {})}
    assert not checks["mass_kg inside its range"].passed and "upper end" in checks["mass_kg inside its range"].detail
    assert not checks["mass_kg interval inside its range"].passed
    inside = ParameterEstimate(4.9, 5.0, (4.8, 5.2), "kg")
    assert all(c.passed for c in calibration_checks({"mass_kg": inside}, None, None, {}))


def test_the_calibration_goes_on_when_the_reduced_model_cannot_be_identified(nominal_model, monkeypatch):
    """docs/calibration.md: without the reduced model (no start converged, not only a configuration error) the
    calibration goes on, without the dead-time search and the delta start, and says so."""
    import twin.studies.calibration as calibration
    from twin.errors import IdentificationError

    def refuse(*args, **kwargs):
        raise IdentificationError("no start of the v channel converged")

    monkeypatch.setattr(calibration, "identify_log", refuse)
    result = calibrate(None, params=("kDT",), log=_robot_log(nominal_model), starts=1)
    assert result.parameters["kDT"].estimate == pytest.approx(TRUTH["kDT"], rel=0.03)
    assert result.delta_identified is None and "no start of the v channel converged" in result.notes[0]
    assert result.dead_time_s["source"] == "none (see notes)" and result.passed


def test_the_battery_from_a_log_at_the_kobukis_limits(nominal_model):
    """Driven at 0.7 m/s and 3 rad/s, the robot's motors reach its 13.0 V in 3 % of the steps: the battery is
    found by a scan over the pack's range and then fitted with the rest (measured 12.9999 V, k_DT 26.0005,
    friction 0.0108003), and the calibrated twin predicts the held-out part better than the log's own delta,
    which has no saturation (measured 99.7 / 99.3 % against 99.2 / 98.4 %)."""
    result = calibrate(None, params=("kDT", "viscous_friction_N_m_s", "battery_V"),
                       log=_robot_log(nominal_model, v_m_s=0.7, omega_rad_s=3.0), starts=1)
    for name, value in TRUTH.items():
        assert result.parameters[name].estimate == pytest.approx(value, rel=0.03), name
        assert result.parameters[name].ci95[0] <= value <= result.parameters[name].ci95[1], name
    v = result.validation
    assert v["fit_v_percent"] > v["identified_delta_fit_v_percent"]
    assert v["fit_omega_percent"] > v["identified_delta_fit_omega_percent"]


def test_a_log_that_never_saturates_cannot_calibrate_the_battery(robot_bag, tmp_path):
    """The battery only matters where a motor reaches its voltage; this log never does, at any voltage of the
    pack's range (9.6 to 16.8 V)."""
    proc = run_cli("calibrate", str(robot_bag), "--params", "kDT,battery_V", "--out", str(tmp_path / "o"))
    assert_one_line_error(proc, "battery_V", "does not identify it", "never reach the battery")
    assert not (tmp_path / "o").exists()


def test_a_log_too_short(nominal_model, tmp_path):
    log = _robot_log(nominal_model)
    short = RobotLog(log.commands.window(0.0, 5.0), log.measurements.window(0.0, 5.0), "five seconds")
    bag = write_log_bag(short, tmp_path / "short.bag", child_frame="base_footprint")
    assert_one_line_error(run_cli("calibrate", str(bag), "--out", str(tmp_path / "o")), "too short to calibrate")


def test_a_worker_gets_the_problem_by_the_models_path(nominal_model):
    """A Problem travels to a worker process with its model's path, not the compiled model (5 MB pickled), and
    the worker's copy, compiled again from the file, gives the same residuals bit for bit."""
    import pickle

    import numpy as np

    from twin.robot.tunable import read_values
    from twin.studies.calibration import Problem, residuals
    from twin.studies.log_replay import LogDrive

    drive = LogDrive.from_log(_robot_log(nominal_model), 0.0, nominal_model.timestep_s, 20.0)
    problem = Problem(nominal_model, ("kDT",), (read_values(nominal_model, ("kDT",))["kDT"],), {}, drive)
    blob = pickle.dumps(problem)
    assert len(blob) < len(pickle.dumps(nominal_model.mj)) / 10
    copy = pickle.loads(blob)
    assert copy.nominal_model is not nominal_model and copy.nominal_model.path == nominal_model.path
    x = np.array([0.1])
    np.testing.assert_array_equal(residuals(copy, x), residuals(problem, x))


def test_an_output_folder_that_cannot_be_written(robot_bag, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert_one_line_error(run_cli("calibrate", str(robot_bag), "--out", str(blocker / "sub")), "--out",
                          "cannot be written")


def test_unknown_and_tied_parameters(robot_bag):
    assert_one_line_error(run_cli("calibrate", str(robot_bag), "--params", "kDT,spring_rate"), "spring_rate",
                          "unknown parameter")
    assert_one_line_error(run_cli("calibrate", str(robot_bag), "--params", "top_speed_m_s"),
                          "no calibratable parameter")
    assert_one_line_error(run_cli("calibrate", str(robot_bag), "--params", "kDR"), "set with kDT")


def test_the_twin_refuses_a_d_gain_pair_it_cannot_build(tmp_path):
    """MuJoCo adds tendon armature only between a joint and its ancestors; the two wheels are siblings, so the twin
    can only build k_DR = d k_DT (one PD per wheel). Measured on MuJoCo's mass matrix: with k_DT = 26 and the
    nominal k_DR the wheel-wheel entry is 0 where the loop needs 0.033 kg m^2, and a spin responded to k_DT."""
    import shutil
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "models"
    for name in ("scene.xml", "turtlebot2.xml", "turtlebot2_driven.xml"):
        shutil.copy(root / name, tmp_path / name)
    robot = tmp_path / "turtlebot2.xml"
    robot.write_text(robot.read_text().replace('name="firmware_kDR_V_s2_per_rad" data="2.3"',
                                               'name="firmware_kDR_V_s2_per_rad" data="3.0"'))
    assert_one_line_error(run_cli("model", "--model", str(tmp_path / "scene.xml")), "kDR = 3", "must be d kDT")


def test_parameters_that_move_delta_alike_are_found_before_any_rollout(nominal_model):
    """From the analytic delta alone: k_DT moves delta1 and delta2, the mass delta1, the yaw inertia delta2, so any
    two of them make the third (each is a candidate; the fit decides which to fix); the default set and the P gains
    are separable."""
    from twin.studies.separability import structurally_tangled

    assert {c[0] for c in structurally_tangled(["kDT", "mass_kg", "yaw_inertia_kg_m2"], nominal_model)} == {
        "kDT", "mass_kg", "yaw_inertia_kg_m2"}
    for names in (["kDT", "viscous_friction_N_m_s"], ["kDT", "mass_kg"], ["kPT", "kPR", "viscous_friction_N_m_s"],
                  ["kDT", "viscous_friction_N_m_s", "battery_V"]):
        assert structurally_tangled(names, nominal_model) == [], names


@pytest.mark.parametrize("robot", [1, 2, 3])
def test_real_robots(robot, tmp_path):
    """Two minutes of each real iRobot Create (MRCLAM): the TurtleBot twin's D gain calibrated to it. Where the log
    pins it (robots 1 and 3: k_DT 12.6 and 31.0 V s^2/m), the calibrated twin predicts the held-out yaw rate better
    than the nominal twin (measured 49.3 against 46.0 %, 57.3 against 55.1 %) and within 1.5 points of the
    log's own four-parameter delta (50.4, 58.7 %), which, unlike the twin, may give the two channels different
    time constants and gains. On robot 2 the log leaves k_DT uncertain by a factor 1.78: refused, with the reason."""
    from tests.test_logs import MRCLAM
    from twin.errors import ConfigError
    from twin.io.mrclam import read_mrclam

    if not MRCLAM.is_dir():
        pytest.skip("the MRCLAM logs are not beside the project (../shared/data/mrclam or shared/data/mrclam); "
                    "set TWIN_MRCLAM_DIR to their folder")
    log = read_mrclam(MRCLAM, robot, start_s=60.0, duration_s=120.0)
    if robot == 2:
        with pytest.raises(ConfigError, match="kDT: this log does not identify it"):
            calibrate(None, log=log, params=("kDT",), starts=1)
        return
    result = calibrate(None, log=log, params=("kDT",), starts=1, out_dir=tmp_path / "o")
    v = result.validation
    assert result.model_path == tmp_path / "o" / "calibrated_model.xml" and result.model_path.is_file()
    # A Create's delta has delta1 != delta2 and its own delta3, delta4, which one D gain per wheel cannot give:
    # a warning, not a failure, because the twin predicts the held-out part as well as that delta does.
    assert result.passed
    assert [(c.name, c.fatal) for c in result.checks if not c.passed] == [("delta agrees with the log's", False)]
    assert v["fit_omega_percent"] > v["nominal_fit_omega_percent"] + 1.0
    assert v["fit_omega_percent"] > v["identified_delta_fit_omega_percent"] - 1.5
