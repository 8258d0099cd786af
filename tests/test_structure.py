"""The layering the project promises: pure numerics import neither MuJoCo nor Rerun; the CLI is light."""

import subprocess
import sys

PURE = ["twin.reduced.model", "twin.robot.delta", "twin.reduced.firstorder", "twin.reduced.identify", "twin.reduced.record",
        "twin.control.laws", "twin.control.trajectory", "twin.control.metrics", "twin.reduced.excitation", "twin.robot.odometry", "twin.robot.params"]


def _modules_after_import(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys; print(' '.join(sys.modules))"],
                         capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_pure_numerics_import_no_mujoco_and_no_rerun():
    loaded = _modules_after_import("\n".join(f"import {m}" for m in PURE))
    assert "mujoco" not in loaded
    assert "rerun" not in loaded


def test_cli_help_imports_nothing_heavy():
    loaded = _modules_after_import("import sys; sys.argv = ['twin', '--help']\n"
                                   "from twin.cli import _parser\n_parser()")
    assert not {"mujoco", "rerun", "scipy", "numpy", "matplotlib"} & loaded


def test_the_twin_and_the_tracking_loop_do_not_log():
    loaded = _modules_after_import("import twin.robot.sim, twin.studies.tracking, twin.studies.identification")
    assert "rerun" not in loaded
