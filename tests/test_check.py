"""Scenario runs as CI checks: expectations, exit codes, JUnit reports, many files at once, the CI recipes."""

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from conftest import assert_one_line_error, run_cli

ROOT = Path(__file__).resolve().parent.parent
BASE = """duration_s: 10
trajectory: {type: circle, radius_m: 1.0, omega_rad_s: 0.1}
initial_pose: {x_m: 0.0, y_m: -0.05}
controller: {pose_source: ground_truth}
"""


def _scenario(tmp_path, expect, name="s"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(BASE + "expect:\n" + expect)
    return path


def test_an_expectation_that_holds_exits_0(tmp_path):
    path = _scenario(tmp_path, "  twin: {settled: {max_position_error_m: {max: 0.01}}, regulated: {equals: true}}\n")
    proc = run_cli("run", str(path), "--out", str(tmp_path), "--no-record", "--junit", str(tmp_path / "r.xml"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 passed, 0 failed" in proc.stdout
    suite = ET.parse(tmp_path / "r.xml").getroot().find("testsuite")
    assert suite.get("tests") == "2" and suite.get("failures") == "0"


def test_a_failing_expectation_exits_1_and_reports_its_value(tmp_path):
    """A bound the twin cannot meet: regulated within 1 s (measured 2.16 s)."""
    path = _scenario(tmp_path, "  twin:\n    regulation_time_s: {max: 1.0}\n    regulated: {equals: true}\n")
    proc = run_cli("run", str(path), "--out", str(tmp_path), "--no-record", "--junit", str(tmp_path / "r.xml"))
    assert proc.returncode == 1, proc.stderr
    assert "FAIL" in proc.stdout and "1 passed, 1 failed" in proc.stdout
    root = ET.parse(tmp_path / "r.xml").getroot()
    failures = root.findall(".//failure")
    assert len(failures) == 1 and root.get("failures") == "1"
    message = failures[0].get("message")
    assert message.startswith("twin.regulation_time_s = 2.16") and "expected <= 1" in message
    # --no-expect runs without checking
    assert run_cli("run", str(path), "--out", str(tmp_path), "--no-record", "--no-expect").returncode == 0


@pytest.mark.parametrize("expect,fragments", [
    ("  twin: {settled: {max_pos: {max: 1}}}\n", ("expect.twin.settled.max_pos", "unknown metric",
                                                  "max_abs, max_position_error_m")),
    ("  robot: {regulated: {equals: true}}\n", ("expect.robot", "unknown plant", "twin, reduced")),
    ("  twin: {regulation_time_s: {max: soon}}\n", ("expect.twin.regulation_time_s.max", "must be a finite number")),
    ("  twin: {regulation_time_s: {min: 4, max: 3}}\n", ("expect.twin.regulation_time_s", "min (4) is above max (3)")),
    ("  twin: {regulation_time_s: {approx: 2}}\n", ("expect.twin.regulation_time_s.approx", "needs a tolerance")),
    ("  twin: {regulated: {max: 1}}\n", ("expect.twin.regulated", "takes {equals: true}")),
    ("  twin: {regulation_time_s: {below: 3}}\n", ("expect.twin.regulation_time_s.below", "unknown bound")),
    # expectations that check nothing would report "passed"
    ("  {}\n", ("expect: names no plant", "checks nothing")),
    ("  twin: {}\n", ("expect.twin: names no metric", "checks nothing")),
    ("  twin: {settled: {}}\n", ("expect.twin.settled: names no metric",)),
    ("  twin: {max_position_error_m: {equals: .nan}}\n", ("expect.twin.max_position_error_m.equals",
                                                          "must be a finite number")),
    # a later line would loosen the bound above it
    ("  twin:\n    max_position_error_m: {max: 0.001}\n    max_position_error_m: {max: 10}\n",
     ("s.yaml", "max_position_error_m: given twice (lines 7 and 8)")),
])
def test_bad_expectations_exit_2(tmp_path, expect, fragments):
    path = _scenario(tmp_path, expect)
    assert_one_line_error(run_cli("run", str(path), "--out", str(tmp_path), "--no-record"), *fragments)
    assert not list(tmp_path.glob("*.npz"))


def test_sweep_expectations_that_check_nothing_are_refused():
    from twin.errors import ConfigError
    from twin.io.expectations import parse_sweep_expectations

    with pytest.raises(ConfigError, match="expect: names no check"):
        parse_sweep_expectations({}, ["variant", "fit_v_percent"], ["payload_kg"])
    with pytest.raises(ConfigError, match="expect.every_variant: must be a mapping"):
        parse_sweep_expectations({"every_variant": {}}, ["variant", "fit_v_percent"], ["payload_kg"])


def test_junit_into_a_missing_folder(tmp_path):
    path = _scenario(tmp_path, "  twin: {regulated: {equals: true}}\n")
    assert_one_line_error(run_cli("run", str(path), "--junit", str(tmp_path / "no" / "r.xml")), "--junit",
                          "does not exist")
    assert_one_line_error(run_cli("check", str(path), "--junit", str(tmp_path / "no" / "r.xml")), "--junit",
                          "does not exist")


def test_approx_bounds(tmp_path):
    from twin.io.expectations import parse_bound

    bound = parse_bound({"approx": 2.0, "rel": 0.1}, "k")
    assert bound.holds(2.15) and not bound.holds(2.25)
    assert parse_bound({"approx": 0.0, "abs": 1e-3}, "k").holds(-5e-4)


def test_check_runs_many_files_and_reports_each(tmp_path):
    good = _scenario(tmp_path, "  twin: {regulated: {equals: true}}\n", "good")
    bad = _scenario(tmp_path, "  twin: {settled: {max_position_error_m: {max: 1.0e-9}}}\n", "bad")
    proc = run_cli("check", str(good), str(bad), "--out", str(tmp_path / "out"), "--junit", str(tmp_path / "r.xml"),
                   "--workers", "2")
    assert proc.returncode == 1, proc.stderr
    assert "1 passed, 1 failed" in proc.stdout
    suites = {s.get("name"): s for s in ET.parse(tmp_path / "r.xml").getroot()}
    assert suites["good"].get("failures") == "0" and suites["bad"].get("failures") == "1"
    # a bad file stops the job before anything runs
    (tmp_path / "broken.yaml").write_text(BASE + "expect: {twin: {nothing: {max: 1}}}\n")
    assert_one_line_error(run_cli("check", str(tmp_path), "--out", str(tmp_path / "out2")), "broken.yaml",
                          "unknown metric")
    assert not (tmp_path / "out2").exists()


def test_sweep_expectations(tmp_path):
    sweep = tmp_path / "sw.yaml"
    sweep.write_text(
        f"name: sw\nscenario: {ROOT / 'scenarios' / 'sweep_circle.yaml'}\ntracking_duration_s: 20\n"
        "identification: {duration_s: 10, starts: 1}\ngrid: {payload_kg: [0, 5]}\n"
        "expect:\n  monotonic: {delta1_identified: {with: payload_kg, direction: increasing}}\n"
        "  less_than: {b_reidentified_max_position_error_m: a_stale_max_position_error_m}\n"
        "  every_variant: {delta3_identified: {approx: 1.16, rel: 0.01}}\n")
    proc = run_cli("sweep", str(sweep), "--out", str(tmp_path / "o"), "--workers", "1", "--junit",
                   str(tmp_path / "r.xml"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "3 passed, 0 failed" in proc.stdout
    wrong = sweep.read_text().replace("direction: increasing", "direction: decreasing")
    sweep.write_text(wrong)
    proc = run_cli("sweep", str(sweep), "--out", str(tmp_path / "o2"), "--workers", "1")
    assert proc.returncode == 1 and "2 passed, 1 failed" in proc.stdout
    sweep.write_text(wrong.replace("with: payload_kg", "with: mass"))
    assert_one_line_error(run_cli("sweep", str(sweep), "--out", str(tmp_path / "o3")), "expect.monotonic",
                          "not a swept field")


def _ci_commands(path: Path) -> list[str]:
    doc = yaml.safe_load(path.read_text())
    if "jobs" in doc:
        return [step["run"] for job in doc["jobs"].values() for step in job["steps"] if "run" in step]
    return [line for job in doc.values() if isinstance(job, dict) for line in job.get("script", [])]


def test_the_ci_recipes_run_the_readmes_commands_and_pass_on_the_projects_scenarios(tmp_path):
    """The GitHub and GitLab recipes run the same install as the README's quick start, and `twin check
    scenarios/`; that check, run here as the recipes run it (in a copy of the project's scenarios), passes."""
    github = _ci_commands(ROOT / "examples" / "ci" / "github-actions.yml")
    gitlab = _ci_commands(ROOT / "examples" / "ci" / "gitlab-ci.yml")
    assert github == gitlab
    install, check = github
    quick_start = (ROOT / "README.md").read_text().split("## Quick start", 1)[1]
    assert install.split("&&")[0].strip().replace("'.[test]'", ".") in quick_start.replace("'.[test]'", ".")
    assert check.startswith("twin check scenarios/")
    shutil.copytree(ROOT / "scenarios", tmp_path / "scenarios")
    argv = check.split()
    argv[argv.index("--junit") + 1] = str(tmp_path / "twin-check.xml")
    proc = subprocess.run([sys.executable, "-m", "twin.cli", *argv[1:], "--workers", "2"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    root = ET.parse(tmp_path / "twin-check.xml").getroot()
    assert root.get("failures") == "0" and root.get("errors") == "0" and int(root.get("tests")) >= 25
