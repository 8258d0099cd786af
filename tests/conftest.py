import re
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


#: A progress line of a long job (twin/io/progress.py): stderr carries them before an error found late.
PROGRESS_LINE = re.compile(r"^twin [a-z0-9 ]+: \[ *[0-9.]+ s\] ")


def error_lines(stderr: str) -> list[str]:
    """stderr's lines but the progress lines."""
    return [line for line in stderr.splitlines() if line.strip() and not PROGRESS_LINE.match(line)]


def assert_one_line_error(proc, *fragments):
    assert proc.returncode == 2, proc.stderr + proc.stdout
    lines = error_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
