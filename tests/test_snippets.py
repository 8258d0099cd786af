"""Every snippet of the README and the docs runs as shown.

What is read: the fenced blocks of README.md, docs/*.md, scenarios/README.md and examples/**/*.md (a fence may
be indented, as in a list item). ```python blocks run whole, each in its own `python` process. ```bash, ```sh
and ```console blocks are cut into commands: continued lines (a trailing backslash) joined, `# ...` comments
dropped, a console block's `$ ` prompts stripped (there only prompted lines are commands), and `a && b` chains
cut into their parts, each part judged by the rules below. Blocks in any other language (yaml, text, none) are
not run.

How they run: each block in a temporary folder of its own holding an empty recordings/ and links to the
checkout's top-level files and folders (scenarios/, models/, examples/, ...), the block's commands one after
another in it, as a reader would type them; so what a snippet writes (recordings/, a bag by a bare name) lands
there and never in the checkout. `twin` is this checkout's `python -m twin.cli`, `python` the interpreter
running the tests, and the checkout is first on PYTHONPATH. A failure names the doc file and line.

Expected output: a Python line ending in `# -> 0.74 0.96...` says what it prints. The snippet's output must
hold a line whose numbers are those, each within one unit of the last digit written.

Skipped by rule (a command, or a whole Python block, that matches one):
- installs and system set-up: `pip`, `python -m pip`, `sudo`, `apt-get`, `git clone`, `python -m venv`, and
  activating a venv (`. .../activate`, `source`): they need the network, root, or change the environment;
- ROS: `roscore`, `rosmaster`, `roslaunch`, `rosrun`, `rostopic`, `rosbag`, `ros2`, and `twin ros ...`,
  `twin ros2 ...`: they need a master or a DDS peer (tests/test_ros.py and tests/test_ros2.py run them);
- `python -m pytest` and `pytest`: the suite itself;
- viewers: `twin view`, `python -m mujoco.viewer`;
- Ray clusters: `ray ...`, and any command with `--ray-address`;
- the reader's own data: a command or Python block naming a `my_...` file (my_turtlebot.bag, recordings/my_robot/):
  it stands for a log only the reader has;
- a block whose fence follows `<!-- snippet: skip (REASON) -->`: the reason is required.
A `twin` command skipped by the ROS, viewer or Ray rule, or in a skipped block, is still parsed by twin's own
argument parser in such a folder: its flags exist and the files it names are there; a Python block not run
still compiles. A command left to run in the background (a trailing `&`) must match a rule: the test refuses it
otherwise.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ["README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")), "scenarios/README.md",
        *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "examples").rglob("*.md"))]
SHELL = ("bash", "sh", "console")
MARKER = re.compile(r"<!--\s*snippet:(.*?)-->")
SKIP_MARKER = re.compile(r"^\s*skip\s*\((.*\S.*)\)\s*$")
EXPECTED = re.compile(r"#\s*->\s*((?:[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?=[\s,:;)]|$)[\s,]*)+)")
NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
ROS_TOOLS = {"roscore", "rosmaster", "roslaunch", "rosrun", "rostopic", "rosbag", "rosnode", "rosservice", "ros2"}
PARSED_RULES = ("ROS", "viewer", "Ray")  # a `twin` command these skip is still parsed


class SnippetError(ValueError):
    """A doc snippet the test cannot take as written (a bad marker, a background command no rule covers)."""


@dataclass
class Command:
    line: int  # in the doc
    text: str  # as written, comment dropped, continuations joined
    parts: list[tuple[str, str | None]]  # each part of an && chain and the rule that skips it (None: it runs)

    @property
    def runnable(self) -> str:
        return " && ".join(part for part, why in self.parts if why is None)


@dataclass
class Snippet:
    doc: str
    line: int  # the opening fence's line
    lang: str
    lines: list[str]  # the block's text, the fence's indentation removed
    skip: str | None = None  # the marker's reason
    commands: list[Command] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}"

    @property
    def code(self) -> str:
        return "\n".join(self.lines) + "\n"


def _strip_comment(line: str) -> str:
    """The line without its `# ...` comment: a # at the start or after a blank, outside quotes."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def _split_chain(command: str) -> list[str]:
    """`a && b` as [a, b], outside quotes."""
    parts, start, quote, i = [], 0, None, 0
    while i < len(command):
        ch = command[i]
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif command.startswith("&&", i):
            parts.append(command[start:i].strip())
            start = i = i + 2
            continue
        i += 1
    return [*parts, command[start:].strip()]


def skip_rule(command: str) -> str | None:
    """Why a command (one part of a chain) is not run, or None; the rules of the module's docstring."""
    words = _words(command)
    if not words:
        return None
    head = words[0] if words[0] in (".", "source") else Path(words[0]).name
    python = head.startswith("python")
    if head in ("pip", "pip3") or (python and words[1:3] == ["-m", "pip"]):
        return "install: an install needs the network"
    if head in ("sudo", "apt-get", "apt") or (head == "git" and words[1:2] == ["clone"]):
        return "install: system packages or a clone"
    if (python and words[1:3] == ["-m", "venv"]) or head in (".", "source"):
        return "install: a venv made or activated"
    if head in ROS_TOOLS or (head == "twin" and words[1:2] in (["ros"], ["ros2"])):
        return "ROS: needs a master or a DDS peer (tests/test_ros.py, tests/test_ros2.py)"
    if head == "pytest" or (python and words[1:3] == ["-m", "pytest"]):
        return "tests: the suite itself"
    if (head == "twin" and words[1:2] == ["view"]) or (python and words[1:3] == ["-m", "mujoco.viewer"]):
        return "viewer: opens a window"
    if head == "ray" or "--ray-address" in words:
        return "Ray: needs a Ray cluster"
    if _own_data(words):
        return "data: the reader's own log"
    return None


def _words(command: str) -> list[str]:
    """The command's words up to its first redirection, pipe or background `&`."""
    lexer = shlex.shlex(command, posix=True, punctuation_chars=True)
    lexer.whitespace_split = True
    words = []
    for word in lexer:
        if set(word) <= set("();<>|&"):
            break
        words.append(word)
    return words


def _own_data(words: list[str]) -> bool:
    return any(re.search(r"(^|[/=])my_", w) for w in words)


def _marker(doc: str, lines: list[str], fence: int) -> str | None:
    """The skip reason of the marker on the last non-blank line before the fence at index ``fence``."""
    i = fence - 1
    while i >= 0 and not lines[i].strip():
        i -= 1
    if i < 0:
        return None
    found = MARKER.search(lines[i])
    if found is None:
        return None
    reason = SKIP_MARKER.match(found.group(1))
    if reason is None:
        raise SnippetError(f"{doc}:{i + 1}: a snippet marker is `<!-- snippet: skip (REASON) -->`, with a reason; "
                           f"found {found.group(0)!r}")
    return reason.group(1).strip()


def _commands(snippet: Snippet) -> list[Command]:
    commands, pending, start = [], "", 0
    for offset, raw in enumerate(snippet.lines):
        number = snippet.line + 1 + offset
        if snippet.lang == "console" and not pending:
            if not raw.lstrip().startswith("$ "):
                continue
            raw = raw.lstrip()[2:]
        if not pending:
            start = number
        if raw.rstrip().endswith("\\"):
            pending += raw.rstrip()[:-1] + " "
            continue
        text = _strip_comment(pending + raw).strip()
        pending = ""
        if not text:
            continue
        parts = [(part, skip_rule(part)) for part in _split_chain(text)]
        if text.endswith("&") and not text.endswith("&&") and parts[-1][1] is None:
            raise SnippetError(f"{snippet.doc}:{start}: `{text}` runs in the background and no rule skips it: "
                               f"run it in the foreground or mark the block <!-- snippet: skip (REASON) -->")
        commands.append(Command(start, text, parts))
    return commands


def extract(doc: str, text: str) -> list[Snippet]:
    """The fenced blocks of a Markdown text, with their language, lines and skip marker."""
    lines = text.splitlines()
    snippets, i = [], 0
    while i < len(lines):
        opening = re.match(r"^(\s*)(`{3,})\s*([\w+-]*)", lines[i])
        if opening is None:
            i += 1
            continue
        indent, ticks, lang = opening.group(1), opening.group(2), opening.group(3).lower()
        body, j = [], i + 1
        while j < len(lines) and not re.match(rf"^\s*{ticks}\s*$", lines[j]):
            line = lines[j]
            body.append(line[len(indent):] if line.startswith(indent) else line.lstrip())
            j += 1
        if j == len(lines):
            raise SnippetError(f"{doc}:{i + 1}: a fence that is never closed")
        snippet = Snippet(doc, i + 1, lang, body, _marker(doc, lines, i))
        if lang in SHELL:
            snippet.commands = _commands(snippet)
        snippets.append(snippet)
        i = j + 1
    return snippets


def _all_snippets() -> list[Snippet]:
    return [s for doc in DOCS for s in extract(doc, (ROOT / doc).read_text())]


def python_skip(snippet: Snippet) -> str | None:
    """The rule that skips a whole Python block: the reader's own data."""
    return "data: the reader's own log" if re.search(r"[\"'/]my_", snippet.code) else None


def runs(snippet: Snippet) -> bool:
    """Whether any of the block runs."""
    if snippet.skip is not None:
        return False
    if snippet.lang == "python":
        return python_skip(snippet) is None
    return any(command.runnable for command in snippet.commands)


def folder(tmp_path: Path) -> Path:
    """A folder as the checkout looks to a reader, where a block runs: links to the checkout's top-level entries,
    an empty recordings/, and `twin` and `python` on PATH as this checkout's."""
    work = tmp_path / "work"
    work.mkdir(parents=True)
    for entry in ROOT.iterdir():
        if not entry.name.startswith(".") and entry.name != "recordings":
            (work / entry.name).symlink_to(entry, target_is_directory=entry.is_dir())
    (work / "recordings").mkdir()
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(parents=True)
    for name, run in (("twin", f'"{sys.executable}" -m twin.cli'), ("python", f'"{sys.executable}"')):
        (bin_dir / name).write_text(f'#!/bin/sh\nexec {run} "$@"\n')
        (bin_dir / name).chmod(0o755)
    return work


def environment(tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(tmp_path / "bin"), str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env["MPLBACKEND"] = "Agg"
    return env


def expectations(snippet: Snippet) -> list[tuple[int, list[str]]]:
    """The `# -> numbers` a Python block states, with their doc lines."""
    found = []
    for offset, line in enumerate(snippet.lines):
        match = EXPECTED.search(line)
        if match:
            found.append((snippet.line + 1 + offset, NUMBER.findall(match.group(1))))
    return found


def _matches(expected: list[str], printed: list[str]) -> bool:
    if len(expected) != len(printed):
        return False
    for want, got in zip(expected, printed, strict=True):
        digits = len(want.split("e")[0].split("E")[0].partition(".")[2])
        exponent = int(want.lower().split("e")[1]) if "e" in want.lower() else 0
        if abs(float(got) - float(want)) > 10.0 ** (exponent - digits) * (1 + 1e-9):
            return False
    return True


def check_output(snippet: Snippet, stdout: str) -> list[str]:
    """A message for each `# ->` of the block that no line of ``stdout`` shows."""
    printed = [NUMBER.findall(line) for line in stdout.splitlines()]
    return [f"{snippet.doc}:{line}: the comment says it prints {' '.join(want)}; the output was:\n{stdout}"
            for line, want in expectations(snippet) if not any(_matches(want, got) for got in printed)]


def _doc_line(snippet: Snippet, script: Path, stderr: str) -> int:
    """The doc line of the deepest traceback frame in the block's own script, else the fence's."""
    frames = re.findall(rf'File "{re.escape(str(script))}", line (\d+)', stderr)
    return snippet.line + int(frames[-1]) if frames else snippet.line


def run_snippet(snippet: Snippet, tmp_path: Path) -> list[str]:
    """Run a block as the module's docstring says; the failures, each naming the doc file and line."""
    work = folder(tmp_path)
    env = environment(tmp_path)
    if snippet.lang == "python":
        script = tmp_path / f"snippet_{snippet.line}.py"
        script.write_text(snippet.code)
        proc = subprocess.run([sys.executable, str(script)], cwd=work, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            return [f"{snippet.doc}:{_doc_line(snippet, script, proc.stderr)}: the Python block of line "
                    f"{snippet.line} exited {proc.returncode}:\n{proc.stderr[-3000:]}"]
        return check_output(snippet, proc.stdout)
    for command in snippet.commands:
        if not command.runnable:
            continue
        proc = subprocess.run(["bash", "-o", "pipefail", "-c", command.runnable], cwd=work, env=env,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            return [f"{snippet.doc}:{command.line}: `{command.runnable}` exited {proc.returncode}:\n"
                    f"{(proc.stdout + proc.stderr)[-3000:]}"]
    return []


def parse_failures(snippet: Snippet, work: Path) -> list[str]:
    """For each `twin` command of the block that is not run but parsed (the module's docstring), the argument
    parser's complaint, if any, in the folder ``work``."""
    from twin.cli import _parser

    failures = []
    for command in snippet.commands:
        for part, why in command.parts:
            if not (snippet.skip or (why and why.startswith(PARSED_RULES))):
                continue
            words = _words(part)
            if Path(words[0]).name != "twin" or _own_data(words):
                continue
            err = io.StringIO()
            cwd = os.getcwd()
            try:
                os.chdir(work)
                with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                    _parser().parse_args(words[1:])
            except SystemExit as exc:
                # A skipped block's files may be made by its own earlier lines (a run, then its recording) or
                # lie outside the checkout (a data set): its flags are checked, not its files.
                if snippet.skip and "not found" in err.getvalue():
                    continue
                failures.append(f"{snippet.doc}:{command.line}: `{part}` does not parse (exit {exc.code}): "
                                f"{err.getvalue().strip()}")
            finally:
                os.chdir(cwd)
    return failures


SNIPPETS = _all_snippets()


@pytest.mark.parametrize("snippet", [s for s in SNIPPETS if runs(s)], ids=lambda s: s.id)
def test_a_snippet_runs_as_shown(snippet, tmp_path):
    failures = run_snippet(snippet, tmp_path)
    assert not failures, "\n".join(failures)


def test_what_is_not_run_is_still_checked(tmp_path):
    """The ROS, viewer and Ray commands, and those of skipped blocks: twin's parser takes their flags and finds
    the files they name. A Python block that is not run compiles."""
    work = folder(tmp_path)
    failures = [f for s in SNIPPETS if s.lang in SHELL for f in parse_failures(s, work)]
    assert not failures, "\n".join(failures)
    for snippet in SNIPPETS:
        if snippet.lang == "python" and not runs(snippet):
            compile(snippet.code, snippet.id, "exec")


def test_the_docs_snippets_are_found_and_most_run():
    """The extraction sees the blocks a reader sees: a vacuous pass (nothing found, everything skipped) fails."""
    readme = [s for s in SNIPPETS if s.doc == "README.md"]
    assert sum(s.lang == "python" for s in readme) >= 5
    assert any(c.runnable == "twin run scenarios/paper_circle.yaml" for s in readme for c in s.commands)
    kobuki = [s for s in readme if "KobukiProfile" in s.code]
    assert len(kobuki) == 1 and runs(kobuki[0]) and expectations(kobuki[0])
    ran = [c for s in SNIPPETS if runs(s) for c in s.commands if c.runnable]
    assert len(ran) >= 5
    assert sum(s.skip is not None for s in SNIPPETS) <= 3, "skip markers are for the rare block no rule covers"


# ------------------------------------------------------------------ the checker itself, on made-up docs

def _one(text: str, doc: str = "made.md") -> Snippet:
    (snippet,) = extract(doc, text)
    return snippet


def test_a_failing_python_block_names_its_doc_line(tmp_path):
    snippet = _one("# T\n\n```python\nx = 1\nraise SystemExit('no')\n```\n")
    (failure,) = run_snippet(snippet, tmp_path / "a")
    assert failure.startswith("made.md:3:") and "no" in failure
    raising = _one("text\n```python\nx = 1\n\n1 / 0\n```\n")
    (failure,) = run_snippet(raising, tmp_path / "b")
    assert failure.startswith("made.md:5:") and "ZeroDivisionError" in failure


def test_printed_numbers_are_held_to_the_comment(tmp_path):
    right = _one('```python\nprint(f"{0.7441:.2f} {0.9575:.2f}")  # -> 0.74 0.96: the creep\n```\n')
    assert run_snippet(right, tmp_path / "a") == []
    wrong = _one('```python\nprint(f"{0.0102:.2f} {0.0101:.2f}")  # -> 0.74 0.96: the creep\n```\n')
    (failure,) = run_snippet(wrong, tmp_path / "b")
    assert failure.startswith("made.md:2:") and "0.74 0.96" in failure
    assert _matches(["0.74"], ["0.75"]) and not _matches(["0.74"], ["0.76"]) and not _matches(["1"], ["1", "2"])
    assert _matches(["5.2e-4"], ["5.3e-4"]) and not _matches(["5.2e-4"], ["5.4e-4"])


def test_a_failing_command_names_its_line_and_rules_skip_what_cannot_run(tmp_path):
    snippet = _one("```bash\npip install -e '.[test]' && twin model   # the part after the install runs\n"
                   "sudo apt-get install nothing\ntwin ros base &\ntwin run \\\n  nowhere.yaml\n```\n")
    install, apt, ros, run = snippet.commands
    assert install.runnable == "twin model" and install.parts[0][1].startswith("install")
    assert not apt.runnable and not ros.runnable and ros.parts[0][1].startswith("ROS")
    assert run.line == 5 and run.runnable.split() == ["twin", "run", "nowhere.yaml"]
    (failure,) = run_snippet(snippet, tmp_path)
    assert failure.startswith("made.md:5:") and "nowhere.yaml" in failure
    assert skip_rule("twin calibrate my_turtlebot.bag").startswith("data")
    assert skip_rule("twin run s.yaml --model recordings/my_robot/m.xml").startswith("data")
    assert skip_rule(". .ros-venv/bin/activate").startswith("install")
    assert skip_rule("python -m pytest -q").startswith("tests") and skip_rule("twin view").startswith("viewer")
    assert skip_rule("twin sweep s.yaml --ray-address H:1").startswith("Ray") and skip_rule("twin run s.yaml") is None
    console = _one("```console\n$ twin model\noutput, not a command\n```\n")
    assert [c.text for c in console.commands] == ["twin model"]


def test_markers_need_a_reason_and_backgrounds_a_rule():
    assert _one("<!-- snippet: skip (needs a robot) -->\n\n```bash\ntwin run x.yaml\n```\n").skip == "needs a robot"
    for marker in ("<!-- snippet: skip -->", "<!-- snippet: skip () -->", "<!-- snippet: skipp (x) -->"):
        with pytest.raises(SnippetError, match="with a reason"):
            extract("made.md", f"{marker}\n```bash\ntwin model\n```\n")
    with pytest.raises(SnippetError, match="made.md:3: .*background"):
        extract("made.md", "```bash\n\ntwin model &\n```\n")


def test_a_twin_command_not_run_is_still_parsed(tmp_path):
    work = folder(tmp_path)
    good = _one("```bash\ntwin ros2 base --lockstep --scenario scenarios/paper_circle.yaml\n```\n")
    assert parse_failures(good, work) == []
    bad = _one("```bash\ntwin ros base --lock-step\ntwin ros2 base --scenario scenarios/nowhere.yaml\n```\n")
    flag, missing = parse_failures(bad, work)
    assert flag.startswith("made.md:2:") and "--lock-step" in flag
    assert missing.startswith("made.md:3:") and "file not found" in missing


# ------------------------------------------------------------------ one apt list for ROS 1

def test_the_ros1_apt_list_is_one_list():
    """README's "ROS 1", docs/ros.md, .ci/run and the error of `twin ros base` without rospy name the same
    Debian packages (.ci/run checks python3-venv on its own)."""
    from twin.ros.runtime import DEBIAN_PACKAGES, INSTALL

    installs = {}
    for snippet in SNIPPETS:
        for command in snippet.commands:
            words = shlex.split(command.text)
            if words[:3] == ["sudo", "apt-get", "install"]:
                installs[f"{snippet.doc}:{command.line}"] = [w for w in words[3:] if not w.startswith("-")]
    assert {doc.split(":")[0] for doc in installs} == {"README.md", "docs/ros.md"}
    for where, packages in installs.items():
        assert packages == list(DEBIAN_PACKAGES), where
    assert INSTALL.startswith(f"apt-get install {' '.join(DEBIAN_PACKAGES)},")
    ci = (ROOT / ".ci" / "run").read_text()
    rospy_line = next(line for line in ci.splitlines() if "import rosbag" in line and 'need="$need' in line)
    ci_packages = rospy_line.split('need="$need', 1)[1].split('"', 1)[0].split()
    assert set(ci_packages) == set(DEBIAN_PACKAGES) - {"python3-venv"}
    assert re.search(r'import ensurepip.*need="\$need python3-venv"', ci)
