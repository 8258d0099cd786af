import subprocess
import sys

import pytest

from twin.robot.build import load_twin


@pytest.fixture(scope="session")
def nominal_model():
    """The nominal twin, compiled once. Twins built on it restore every model field they touch."""
    return load_twin()


def run_cli(*args, cwd=None, hang_guard_s=None):
    """Run the installed CLI in a subprocess, as a user would. ``hang_guard_s`` turns a hang into a failure
    (TimeoutExpired); it is no speed requirement."""
    return subprocess.run([sys.executable, "-m", "twin.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=hang_guard_s)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode == 2, proc.stderr + proc.stdout
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
