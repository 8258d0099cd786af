"""Perturbations, on-line estimation, sweeps (local and Ray), resume after a kill, the payload step."""

import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_one_line_error, run_cli

from twin.errors import ParameterError
from twin.reduced.adaptive import MartinsAdaptive, RecursiveLeastSquares
from twin.reduced.firstorder import simulate
from twin.reduced.model import Delta
from twin.robot.perturb import Perturbation, perturbed_twin_model
from twin.robot.sim import build_twin
from twin.studies.identification import identify_twin
from twin.studies.sweep import RESULTS, run_sweep
from twin.studies.sweep_spec import parse_sweep

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
TINY = {"scenario": str(SCENARIOS / "sweep_circle.yaml"), "tracking_duration_s": 10.0,
        "identification": {"signal": "multisine", "validation_signal": "steps", "duration_s": 10.0, "starts": 1}}


def tiny_sweep(grid, name="tiny", **extra):
    return parse_sweep({"name": name, **{**TINY, **extra}, "grid": grid})


def test_payload_is_added_consistently_and_delta_follows():
    nominal = perturbed_twin_model(Perturbation())
    heavy = perturbed_twin_model(Perturbation(payload_kg=5.0, payload_x_m=0.05))
    assert heavy.plant.mass_kg == pytest.approx(nominal.plant.mass_kg + 5.0)
    # off-centre payload: yaw inertia grows by more than the box's own (parallel axis)
    assert heavy.plant.yaw_inertia_kg_m2 > nominal.plant.yaw_inertia_kg_m2 + 5.0 * 0.05**2
    assert heavy.delta.delta1 > nominal.delta.delta1 and heavy.delta.delta2 > nominal.delta.delta2
    assert heavy.delta.delta3 == nominal.delta.delta3  # friction and back-EMF do not change with mass


def test_delta1_grows_with_payload_and_reidentification_tracks_it():
    """Re-identified delta within 0.3 % of the analytic ones (measured: 0.08 % at most on 20 s), well
    inside the 1.4 % by which 5 kg moves delta1."""
    previous = None
    for payload in (0.0, 2.5, 5.0):
        model = perturbed_twin_model(Perturbation(payload_kg=payload))
        if previous is not None:
            assert model.delta.delta1 > previous
        previous = model.delta.delta1
        got = identify_twin(twin=build_twin(model), starts=1, duration_s=20.0).result.delta
        assert got.delta3 == pytest.approx(model.delta.delta3, rel=0.003)
        assert got.time_constant_v_s == pytest.approx(model.delta.time_constant_v_s, rel=0.003)
        assert got.delta1 == pytest.approx(model.delta.delta1, rel=0.003)


@pytest.mark.parametrize("worn,turn", [("left", 1.0), ("right", -1.0)])
def test_asymmetric_wear_curves_toward_the_worn_wheel(worn, turn):
    """Equal encoder rates on a smaller wheel cover less ground: the robot turns toward it."""
    p = Perturbation(**{f"wheel_wear_{worn}_mm": 2.0})
    twin = build_twin(perturbed_twin_model(p))
    for _ in range(250):
        twin.command(0.2, 0.0)
        twin.advance(0.02)
    g = twin.ground_truth()
    assert turn * g.theta > 0.05
    assert turn * g.y > 0.01
    # ...while the odometry, which assumes 35 mm wheels, believes it drove straight
    assert abs(twin.odometry().theta) < 1e-3


def test_motor_and_battery_perturbations_reach_the_drive():
    model = perturbed_twin_model(Perturbation(torque_constant_scale=0.8, resistance_scale=1.3, battery_V=12.0))
    nominal = perturbed_twin_model(Perturbation())
    assert model.drive.battery_V == 12.0
    assert model.drive.torque_constant_N_m_per_A == pytest.approx(0.8 * nominal.drive.torque_constant_N_m_per_A)
    assert model.drive.motor_resistance_ohm == pytest.approx(1.3 * nominal.drive.motor_resistance_ohm)
    assert model.delta.delta1 > nominal.delta.delta1  # weaker torque per volt: the inertia term grows


def _synthetic(delta, seed=0, n=3000, h=0.02):
    rng = np.random.default_rng(seed)
    t = np.arange(n + 1) * h
    u = np.repeat(rng.uniform(-0.4, 0.4, n // 25 + 2), 25)[: n + 1]
    w = np.repeat(rng.uniform(-1.5, 1.5, n // 25 + 2), 25)[: n + 1]
    v = np.r_[0, simulate(t, u, delta.time_constant_v_s, 1 / delta.delta3, 0.0, "mean")]
    om = np.r_[0, simulate(t, w, delta.time_constant_omega_s, 1 / delta.delta4, 0.0, "mean")]
    return u, w, v + rng.normal(0, 0.002, v.size), om + rng.normal(0, 0.005, om.size)


def test_rls_converges_on_synthetic_data_with_known_delta():
    truth, start = Delta(0.5338, 0.2168, 0.9560, 1.0590), Delta(0.3, 0.3, 1.2, 1.2)
    u, w, v, om = _synthetic(truth)
    est = RecursiveLeastSquares(start, 0.02)
    for k in range(1, u.size):
        est.observe(v[k], om[k], u[k - 1], w[k - 1])
    np.testing.assert_allclose(est.current().as_array(), truth.as_array(), rtol=0.015)


def test_rls_does_not_update_or_wind_up_without_excitation():
    est = RecursiveLeastSquares(Delta(0.2, 0.2, 1.1, 1.1), 0.02)
    for _ in range(5000):
        est.observe(0.0, 0.0, 0.0, 0.0)
    assert est.v.updates == 0 and est.current() == Delta(0.2, 0.2, 1.1, 1.1)
    assert np.trace(est.v.P) <= est.settings.covariance_trace_max


def test_martins_adaptation_moves_toward_the_plant():
    """Closed loop on the reduced model with true delta3 = 1.3 and an estimate starting at 1.0."""
    from twin.control.interfaces import KinematicOutput
    from twin.control.laws import inverse_dynamics, regressors
    from twin.reduced.adaptive import EstimatorTick
    from twin.reduced.model import ReducedPlant
    from twin.state import PlanarState

    truth = Delta(0.2, 0.2, 1.3, 1.3)
    plant = ReducedPlant(truth, PlanarState(), substep_s=0.002)
    est = MartinsAdaptive(Delta(0.2, 0.2, 1.0, 1.0), 0.02)
    for k in range(3000):
        t = 0.02 * k
        target = KinematicOutput(
            0.2 + 0.1 * math.sin(t), 0.5 * math.cos(0.7 * t), 0.1 * math.cos(t), -0.35 * math.sin(0.7 * t)
        )
        m = plant.state
        sv, sw = regressors(target, m, 5.0, 5.0)
        est.update(EstimatorTick(t, m, (0.0, 0.0), (sv, sw), (target.v - m.v, target.omega - m.omega)))
        plant.advance(*inverse_dynamics(est.current(), sv, sw, m), 0.02)
    assert abs(est.current().delta3 - 1.3) < 0.5 * abs(1.0 - 1.3)


@pytest.fixture(scope="module")
def payload_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("payload")
    outcome = run_sweep(tiny_sweep({"payload_kg": [0.0, 5.0]}, tracking_duration_s=30.0), out, workers=1,
                        plots=True, record=True)
    return outcome


def test_stale_delta_degrade_and_reidentified_and_online_recover(payload_rows):
    rows = {float(r["payload_kg"]): r for r in payload_rows.rows}
    def f(r, k):
        return float(r[k])
    light, heavy = rows[0.0], rows[5.0]
    assert light["status"] == heavy["status"] == "ok"
    stale = f(heavy, "a_stale_max_position_error_m")
    assert stale > 1.2 * f(light, "a_stale_max_position_error_m")
    assert f(heavy, "b_reidentified_max_position_error_m") < stale
    assert f(heavy, "c_online_max_position_error_m") < stale
    assert f(heavy, "delta1_analytic") > f(light, "delta1_analytic")


def test_sweep_outputs(payload_rows):
    out = payload_rows.out_dir
    with open(out / RESULTS) as handle:
        header = next(csv.reader(handle))
    assert header[:2] == ["variant", "payload_kg"]
    for k in ("delta1_analytic", "delta4_identified", "a_stale_max_position_error_m", "c_online_mean_position_error_m",
              "status", "error"):
        assert k in header
    assert (out / "sweep.json").is_file()
    assert (out / "plots" / "delta-vs-payload_kg.png").is_file()
    assert (out / "plots" / "tracking-vs-payload_kg.png").is_file()
    assert (out / "tiny.rrd").is_file()


def test_a_failing_variant_is_recorded_not_fatal(tmp_path):
    """An odometry radius of a nanometre: identification cannot find a first-order response."""
    spec = tiny_sweep({"odometry_wheel_radius_m": [1e-9, 0.035]})
    outcome = run_sweep(spec, tmp_path, workers=2, plots=False, record=False)
    by_radius = {float(r["odometry_wheel_radius_m"]): r for r in outcome.rows}
    assert by_radius[1e-9]["status"] == "error" and "no start of the v channel converged" in by_radius[1e-9]["error"]
    assert by_radius[0.035]["status"] == "ok"


def _rows_without_timing(path):
    with open(path) as handle:
        return sorted(({k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(handle)),
                      key=lambda r: r["variant"])


def test_local_and_ray_backends_give_identical_rows(tmp_path):
    pytest.importorskip("ray", reason="Ray is an extra: pip install -e '.[ray]' (CI installs it)")
    spec = tiny_sweep({"payload_kg": [0.0, 3.0]})
    run_sweep(spec, tmp_path / "local", workers=2, plots=False, record=False)
    run_sweep(spec, tmp_path / "ray", workers=2, backend="ray", plots=False, record=False)
    assert _rows_without_timing(tmp_path / "local" / RESULTS) == _rows_without_timing(tmp_path / "ray" / RESULTS)


def test_killed_sweep_resumes_with_every_variant_exactly_once(tmp_path):
    sweep = tmp_path / "s.yaml"
    sweep.write_text(
        f"name: killme\nscenario: {SCENARIOS / 'sweep_circle.yaml'}\ntracking_duration_s: 4\n"
        "identification: {duration_s: 4, starts: 1}\n"
        "grid: {payload_kg: [0, 1, 2, 3, 4, 5]}\n")
    out = tmp_path / "out"
    # One variant per task (the local pool) lands its rows one by one; a batch lands its variants together.
    args = [sys.executable, "-m", "twin.cli", "sweep", str(sweep), "--out", str(out), "--workers", "2", "--json",
            "--backend", "local"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    results = out / RESULTS
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.exists() and results.read_text().count("\n") >= 3:  # header + 2 rows
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = results.read_text().count("\n") - 1
    assert 2 <= before < 6
    proc = run_cli("sweep", str(sweep), "--out", str(out), "--workers", "2", "--resume", "--json")
    assert proc.returncode == 0, proc.stderr
    with open(results) as handle:
        rows = list(csv.DictReader(handle))
    keys = [r["variant"] for r in rows]
    assert len(keys) == 6 == len(set(keys))
    assert sorted(float(r["payload_kg"]) for r in rows) == [0, 1, 2, 3, 4, 5]
    assert all(r["status"] == "ok" for r in rows)


def test_rerun_without_resume_refuses_to_overwrite(payload_rows):
    """The library names its parameter (the CLI shows it as --resume)."""
    with pytest.raises(ParameterError, match="exists: resume") as refused:
        run_sweep(payload_rows.spec, payload_rows.out_dir, workers=1)
    assert refused.value.parameter == "resume"


def test_payload_step_scenario():
    """Measured: the live change is smooth (the max error in the 10 s after the step is at most 1.8 times
    that of the 10 s before, and no jump); re-identified and on-line delta track better than the fixed one
    afterwards. The on-line delta1 does not follow the step: on this circle v barely changes, so RLS
    cannot see a 1.1 % change of inertia (its delta1 moved by -0.01 %): docs/perturbation.md."""
    from twin.io.scenario import load_scenario
    from twin.studies.payload_step import run_payload_study

    study = run_payload_study(load_scenario(SCENARIOS / "payload_step.yaml"), duration_s=50.0, identification_s=15.0)
    analytic = study.delta_after.delta1 / study.delta_before.delta1 - 1.0
    assert analytic > 0
    w = study.windows
    for name in ("a_fixed", "b_reidentified", "c_online"):
        assert w[name]["during"] < 2.5 * w[name]["before"], name
    assert w["b_reidentified"]["after"] < w["a_fixed"]["after"]
    assert w["c_online"]["after"] < w["a_fixed"]["after"]
    online = study.runs["c_online"]
    t, est = online.t, online.plants["twin"].delta_estimates
    before, after = est.delta1[(t >= 20) & (t < 30)].mean(), est.delta1[t >= 40].mean()
    assert abs(after / before - 1.0) < 0.25 * analytic
    assert study.convergence_s["0.01"] is None


# ------------------------------------------------------------------ bad input
def _sweep_file(tmp_path, body):
    path = tmp_path / "bad.yaml"
    path.write_text(f"scenario: {SCENARIOS / 'sweep_circle.yaml'}\n" + body)
    return path


@pytest.mark.parametrize("body,fragments", [
    ("grid: {payload_kg: [-1, 2]}\n", ("payload_kg", "must be in [0, 5]", "got -1")),
    ("grid: {wheel_wear_left_mm: [0, 6]}\n", ("wheel_wear_left_mm", "below the hub")),
    ("grid: {tyre_friction: [-0.5]}\n", ("tyre_friction", "must be in (0, 10]")),
    ("grid: {battery_V: [1e3]}\n", ("battery_V", "must be in (0, 30]")),
    ("grid: {payload_kg: [2], payload_x_m: [0.5]}\n", ("payload_x_m", "top plate", "0.16 m")),
    ("tracking_duration_s: 1e9\ngrid: {payload_kg: [1]}\n", ("tracking_duration_s", "(0, 3600]")),
    ("identification: {duration_s: 1e9}\ngrid: {payload_kg: [1]}\n", ("identification.duration_s", "[2, 3600]")),
    ("identification: {starts: 0}\ngrid: {payload_kg: [1]}\n", ("identification.starts", "[1, 1000]")),
    ("random: {samples: 1000000, ranges: {payload_kg: [0, 5]}}\n", ("random.samples", "[1, 100000]")),
    ("grid: {payload_kgs: [1, 2]}\n", ("grid.payload_kgs", "unknown perturbation field")),
    ("grid: {}\n", ("grid", "empty")),
    ("random: {samples: 0, ranges: {payload_kg: [0, 5]}}\n", ("random.samples", "empty")),
    ("grid: {payload_kg: [6]}\n", ("payload_kg", "5 kg")),
])
def test_bad_sweeps(tmp_path, body, fragments):
    assert_one_line_error(run_cli("sweep", str(_sweep_file(tmp_path, body)), "--out", str(tmp_path / "o")), *fragments)
    assert not (tmp_path / "o" / RESULTS).exists()


def test_per_variant_recordings_on_request(tmp_path):
    outcome = run_sweep(tiny_sweep({"payload_kg": [2.0]}, record_variants=True, tracking_duration_s=4.0), tmp_path,
                        workers=1, plots=False, record=False)
    key = outcome.rows[0]["variant"]
    assert sorted(p.name for p in (tmp_path / "variants").glob("*.rrd")) == [
        f"{key}-a_stale.rrd", f"{key}-b_reidentified.rrd", f"{key}-c_online.rrd"]


def test_ray_address_needs_the_ray_backend(tmp_path):
    path = _sweep_file(tmp_path, "grid: {payload_kg: [0]}\n")
    assert_one_line_error(run_cli("sweep", str(path), "--ray-address", "127.0.0.1:1", "--out", str(tmp_path / "o")),
                          "--ray-address", "only with the ray backend")


def test_ray_address_that_does_not_answer(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed once the block ends: nothing listens there
    path = _sweep_file(tmp_path, "grid: {payload_kg: [0]}\n")
    proc = run_cli("sweep", str(path), "--backend", "ray", "--ray-address", f"127.0.0.1:{port}", "--out",
                   str(tmp_path / "o"), hang_guard_s=300)
    assert_one_line_error(proc, "--ray-address", "no Ray cluster answers")


def test_the_delta_plot_reads_in_percent_of_the_nominal_delta(tmp_path, monkeypatch):
    """delta-vs-<field>.png: each delta as its change in percent of the nominal robot's, on one scale for the four,
    no axis offset over a label, and a 0.1 % difference between analytic and re-identified drawn small (an axis
    of at least 2 points, and of the largest change)."""
    from twin.studies import sweep_report

    nominal = Delta(0.2, 0.2, 1.16, 1.16)
    rows = []
    for kg in (0.0, 1.0, 2.0, 5.0):
        analytic = {"delta1": 0.2 * (1 + 0.02 * kg), "delta2": 0.2 * (1 + 0.01 * kg), "delta3": 1.16, "delta4": 1.16}
        rows.append({"status": "ok", "payload_kg": kg, **{f"{k}_analytic": v for k, v in analytic.items()},
                     **{f"{k}_identified": v * 1.001 for k, v in analytic.items()},
                     **{f"{s}_max_position_error_m": 1e-4 for s in ("a_stale", "b_reidentified", "c_online")}})
    kept = {}
    save = sweep_report._save

    def keep(fig, target, plt):
        fig.canvas.draw()
        kept[target.name] = [(ax.get_ylabel(), ax.get_ylim(), ax.yaxis.get_offset_text().get_text(),
                              [line.get_ydata() for line in ax.get_lines()]) for ax in fig.axes]
        return save(fig, target, plt)

    monkeypatch.setattr(sweep_report, "_save", keep)
    sweep_report.write_plots(tiny_sweep({"payload_kg": [0.0, 1.0, 2.0, 5.0]}), rows, tmp_path, nominal)
    axes = kept["delta-vs-payload_kg.png"]
    for (label, (lo, hi), offset, lines), key in zip(axes, ("delta1", "delta2", "delta3", "delta4"), strict=True):
        assert label == f"{key}: change [%]" and offset == ""
        assert hi - lo >= 2.0
        analytic, identified = lines[0], lines[1]
        expect = [100 * (r[f"{key}_analytic"] / getattr(nominal, key) - 1) for r in rows]
        np.testing.assert_allclose(analytic, expect, atol=1e-9)
        np.testing.assert_allclose(identified - analytic, 0.1 * (1 + np.asarray(expect) / 100), atol=1e-9)
    assert 10.1 < np.ptp(axes[0][1]) < 13.0  # delta1 moves 0 .. +10 %: the axis is the data's, not the minimum
    assert all(ax[1] == axes[0][1] for ax in axes)  # one scale for the four
