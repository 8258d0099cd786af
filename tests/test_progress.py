"""Progress on stderr (twin/io/progress.py): plain lines where the output is not a terminal, so a CI log shows
the stages and the counts of a long job; and `twin check` and `twin sweep` report through it."""

from __future__ import annotations

import io

from conftest import run_cli

from twin.io.progress import Progress


def test_plain_lines_name_each_stage_and_the_count():
    out = io.StringIO()
    p = Progress("twin job", stream=out, terminal=False, every_s=0.0)
    p.stage("reading")
    p.start_count("variants", 3, "variant")
    for _ in range(3):
        p.advance(1, "ok")
    p.close("done")
    lines = out.getvalue().splitlines()
    assert [line.split("] ", 1)[1] for line in lines][:2] == ["reading", "variants: 0 of 3"]
    assert lines[-2].endswith("variants: 3 of 3 (ok)") and lines[-1].endswith("done")
    assert all(line.startswith("twin job: [") for line in lines)
    assert "s left" in lines[2]  # an estimate while items remain


def test_plain_lines_are_rate_limited():
    out = io.StringIO()
    p = Progress("job", stream=out, terminal=False, every_s=3600.0)
    p.start_count("files", 100)
    for _ in range(100):
        p.advance()
    assert out.getvalue().count("\n") == 2  # the start and the end only


def test_check_reports_each_file_on_stderr(tmp_path):
    proc = run_cli("check", "scenarios/reverse.yaml", "--out", str(tmp_path))
    assert "twin check: [" in proc.stderr and "1 of 1 (reverse" in proc.stderr, proc.stderr
