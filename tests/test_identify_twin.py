"""Identification on the twin, from CSV files, and the CLI's bad-input handling."""

import csv
import json

import numpy as np
import pytest
import yaml
from conftest import assert_one_line_error, run_cli

from twin.io.datafiles import load_delta, read_velocity_csv, save_delta
from twin.reduced.identify import identify
from twin.robot.sim import build_twin
from twin.studies.identification import identify_data, identify_twin


@pytest.fixture(scope="module")
def twin_report(nominal_model):
    return identify_twin(twin=build_twin(nominal_model), starts=4, seed=0, duration_s=60.0)


#: Measured on the twin (60 s, 4 starts, seed 0): delta3, delta4 +0.10 %, the time constants -0.09 %
#: and -0.10 % from the analytic values: a model bias the same on every seed (docs/identification.md).
#: Three times that:
TWIN_REL = 3e-3


def test_identified_delta_agree_with_physics(twin_report):
    got, want = twin_report.result.delta, twin_report.delta_analytic
    assert got.delta3 == pytest.approx(want.delta3, rel=TWIN_REL)
    assert got.time_constant_v_s == pytest.approx(want.time_constant_v_s, rel=TWIN_REL)
    assert got.delta4 == pytest.approx(want.delta4, rel=TWIN_REL)
    assert got.time_constant_omega_s == pytest.approx(want.time_constant_omega_s, rel=TWIN_REL)
    assert not twin_report.result.warnings


@pytest.mark.parametrize("seed,duration", [(25, 60.0), (0, 5.0), (0, 3.0)])
def test_starts_that_once_diverged_now_converge(nominal_model, seed, duration):
    """These settings stopped `twin identify` with delta ~ 1e52 or 1e32 before LM's first step was bounded."""
    report = identify_twin(twin=build_twin(nominal_model), starts=4, seed=seed, duration_s=duration)
    assert [s.status for s in report.result.starts] == ["converged"] * 4
    np.testing.assert_allclose(report.result.delta.as_array(), report.delta_analytic.as_array(), rtol=0.005)


def test_held_out_fit_on_the_twin(twin_report):
    assert twin_report.validation.fit_v_percent >= 98.0
    assert twin_report.validation.fit_omega_percent >= 98.0
    assert twin_report.source["validation_excitation"] != twin_report.source["excitation"]


def test_starts_converge_on_twin_data(twin_report):
    values = np.array([s.identified.as_array() for s in twin_report.result.starts])
    assert np.max(np.abs(values / values.mean(axis=0) - 1)) < 1e-6


def test_ground_truth_is_kept_beside_the_record_not_in_it(twin_report):
    run = twin_report.excitation_runs["fit"]
    # odometry (what was fitted) and MuJoCo's velocity differ by quantisation and sinkage
    assert not np.array_equal(run.record.v, run.truth_v)
    assert np.max(np.abs(run.record.v[1:] - run.truth_v[1:])) < 0.05


def _write_csv(path, record, keep=None):
    keep = np.arange(record.n) if keep is None else keep
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t", "v_cmd", "omega_cmd", "v", "omega", "note"])
        for k in keep:
            writer.writerow([repr(float(record.t[k])), repr(float(record.v_cmd[k])), repr(float(record.omega_cmd[k])),
                             repr(float(record.v[k])), repr(float(record.omega[k])), "x"])


def test_csv_from_a_robot_with_uneven_sampling(tmp_path, twin_report):
    """Drop a random 30 % of the twin's rows: uneven sampling, as lost messages make it.

    The file no longer says what happened between kept rows (a dropped row's
    command is lost, and each kept v is still a 20 ms odometry mean), so the
    model is wrong there: measured, delta3 moves by +1.0 % and delta1 by -8 %.
    Only the gain is held, to 3 %. Exact uneven sampling is tested on synthetic
    data in test_identify.py.
    """
    run = twin_report.excitation_runs["fit"]
    path = tmp_path / "robot.csv"
    rng = np.random.default_rng(0)
    keep = np.sort(np.r_[0, rng.choice(np.arange(1, run.record.n), size=int(0.7 * run.record.n), replace=False)])
    _write_csv(path, run.record)  # first, evenly sampled: the file holds the record exactly (repr floats)
    report = identify_data(path, starts=2, dead_time=0.0)
    fit_rows = int(np.count_nonzero(run.record.t <= report.found.fit_end_s + 1e-9))
    in_memory = identify(run.record.slice(0, fit_rows), starts=2)
    # the log path (commands as held events, exact between breakpoints) equals the grid path to round-off
    np.testing.assert_allclose(report.result.delta.as_array(), in_memory.delta.as_array(), rtol=1e-9)
    _write_csv(path, run.record, keep)
    uneven = read_velocity_csv(path)
    assert np.ptp(np.diff(uneven.t)) > 0.01
    report = identify_data(path, starts=2)
    assert report.result.delta.delta3 == pytest.approx(twin_report.delta_analytic.delta3, rel=0.03)


def test_delta_file_round_trip(tmp_path, twin_report):
    path = save_delta(tmp_path / "d.yaml", twin_report.result.delta, source=twin_report.source,
                      ci95=twin_report.result.ci95)
    assert load_delta(path) == twin_report.result.delta
    doc = yaml.safe_load(path.read_text())
    assert {"model", "excitation", "seed", "date"} <= set(doc["source"])
    assert not list(tmp_path.glob(".*part"))


def test_cli_identify_json(tmp_path):
    out = tmp_path / "delta.yaml"
    proc = run_cli("identify", "--json", "--duration", "20", "--starts", "3", "--save", str(out), "--form", "eq5")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert set(doc["delta_analytic"]) == {"delta1", "delta2", "delta3", "delta4"}
    # printed as eq. (5) (delta4 / delta2), compared with Table 2 as printed; the saved delta stays eq. (21)'s
    assert doc["form"] == "eq5"
    assert doc["delta_in_form"]["delta4"] == pytest.approx(doc["mean"]["delta4"] / doc["mean"]["delta2"], rel=1e-12)
    assert doc["relative_difference"]["identified_vs_paper"]["delta4"] == pytest.approx(
        doc["delta_in_form"]["delta4"] / 0.25 - 1, rel=1e-9)
    assert len(doc["starts"]) == 3
    for start in doc["starts"]:
        assert set(start) >= {"start", "identified", "cost", "iterations", "seconds"}
        assert all(0 < v < 1 for v in start["start"].values())
    for key, (lo, hi) in doc["ci95"].items():
        assert lo < doc["mean"][key] < hi
    assert doc["ci_method"] == "sandwich-arma11"
    assert doc["status_counts"] == {"converged": 3, "local_minimum": 0, "diverged": 0, "max_iterations": 0}
    assert all(s["status"] == "converged" for s in doc["starts"])
    assert set(doc["validation"]) == {"fit_v_percent", "fit_omega_percent"}
    assert load_delta(out).delta3 == pytest.approx(doc["mean"]["delta3"])
    assert load_delta(out).delta4 == pytest.approx(doc["mean"]["delta4"])


# ------------------------------------------------------------------ bad input
def _csv(tmp_path, rows, header="t,v_cmd,omega_cmd,v,omega"):
    path = tmp_path / "data.csv"
    path.write_text(header + "\n" + "\n".join(",".join(str(x) for x in row) for row in rows) + "\n")
    return path


def _good_rows(n=50):
    t = np.arange(n) * 0.02
    return [[t[k], 0.1 * (k // 10 % 2), 0.2 * (k // 7 % 2), 0.05 * (k // 10 % 2), 0.1 * (k // 7 % 2)] for k in range(n)]


def test_bad_csv_missing_file(tmp_path):
    assert_one_line_error(run_cli("identify", "--data", str(tmp_path / "none.csv")), "none.csv", "not found")


def test_bad_csv_missing_column(tmp_path):
    path = _csv(tmp_path, [row[:4] for row in _good_rows()], header="t,v_cmd,omega_cmd,v")
    assert_one_line_error(run_cli("identify", "--data", str(path)), "column omega is missing")


@pytest.mark.parametrize("value", ["nan", "inf"])
def test_bad_csv_non_finite(tmp_path, value):
    rows = _good_rows()
    rows[20][3] = value
    assert_one_line_error(run_cli("identify", "--data", str(_csv(tmp_path, rows))), "column v", "non-finite", "row 21")


def test_bad_csv_time_not_increasing(tmp_path):
    rows = _good_rows()
    rows[30][0] = rows[29][0]
    assert_one_line_error(run_cli("identify", "--data", str(_csv(tmp_path, rows))), "column t must increase", "row 31")


def test_bad_csv_too_few_samples(tmp_path):
    assert_one_line_error(
        run_cli("identify", "--data", str(_csv(tmp_path, _good_rows()[:6]))), "too few", "4 parameters"[2:]
    )


def test_bad_csv_constant_command(tmp_path):
    rows = _good_rows()
    for row in rows:
        row[1] = 0.2
    assert_one_line_error(
        run_cli("identify", "--data", str(_csv(tmp_path, rows))), "v_cmd is constant", "cannot be told"
    )


def test_bad_csv_non_positive_delta(tmp_path):
    rows = _good_rows(200)
    for row in rows:
        row[4] = -row[4]
    assert_one_line_error(run_cli("identify", "--data", str(_csv(tmp_path, rows))), "delta4", "non-positive")


def test_bad_csv_not_a_number(tmp_path):
    rows = _good_rows()
    rows[5][2] = "fast"
    assert_one_line_error(
        run_cli("identify", "--data", str(_csv(tmp_path, rows))), "line 7", "omega_cmd", "not a number"
    )


def test_bad_starts():
    assert_one_line_error(run_cli("identify", "--starts", "0"), "--starts")
