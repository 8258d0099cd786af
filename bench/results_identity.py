"""Bit-identity of the paper profile's results between commits, on this machine, in one sitting.

    python bench/results_identity.py BEFORE [AFTER]      (AFTER: the working tree when left out)

Run it before landing any change that is meant to keep results (a refactor, a speed-up). Each commit is
checked out into a temporary worktree and runs this checkout's tests/golden/make_golden.py and
make_sweep_golden.py (copied in, so both are measured the same way) with every trace at full rate. Prints
the SHA-256 of each commit's results and, when they differ, the largest relative differences; exits 1
when they differ. Bit-identity holds on one machine only: across CPUs tests/test_golden.py holds the
measured tolerance instead (bench/golden_spread.py).
"""

from __future__ import annotations

import argparse
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from worktree import checked_out, label

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden"
sys.path.insert(0, str(GOLDEN))

import compare  # noqa: E402
import make_golden  # noqa: E402

_CHILD = """
import pickle, sys
sys.path.insert(0, {golden!r})
import make_golden, make_sweep_golden
pickle.dump({{"fingerprint": make_golden.fingerprint(every=1), "sweep": make_sweep_golden.variant_rows()}},
            open({out!r}, "wb"))
"""


def results(tree: Path) -> dict:
    golden = tree / "tests" / "golden"
    if tree != ROOT:  # this checkout's scripts, which find the tree's scenarios beside themselves
        golden.mkdir(parents=True, exist_ok=True)
        for script in GOLDEN.glob("*.py"):
            shutil.copy(script, golden / script.name)
    with tempfile.TemporaryDirectory(prefix="twin-identity-") as tmp:
        out = Path(tmp) / "results.pkl"
        subprocess.run([sys.executable, "-c", _CHILD.format(golden=str(golden), out=str(out))], check=True,
                       cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)})
        return pickle.loads(out.read_bytes())


def _results_at(commit: str | None) -> dict:
    if commit is None:
        return results(ROOT)
    with checked_out(commit) as tree:
        return results(tree)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before")
    parser.add_argument("after", nargs="?")
    args = parser.parse_args()
    runs = {}
    for commit in (args.before, args.after):
        name = label(commit) if commit else "working tree"
        print(f"running {name[:70]} ...", file=sys.stderr, flush=True)
        runs[name] = _results_at(commit)
    (a_name, a), (b_name, b) = runs.items()
    digests = {name: make_golden.digest(run["fingerprint"]) + " " + make_golden.digest({
        "identification": run["sweep"], "tracking": {}}) for name, run in runs.items()}
    for name, d in digests.items():
        print(f"{d[:16]}…  {name[:90]}")
    if len(set(digests.values())) == 1:
        print("bit-identical")
        return
    a_numbers, a_traces = make_golden.split(a["fingerprint"])
    b_numbers, b_traces = make_golden.split(b["fingerprint"])
    for what, diffs in (("numbers", compare.number_differences(b_numbers, a_numbers)),
                        ("traces", compare.trace_differences(b_traces, a_traces)),
                        ("sweep rows", compare.number_differences(b["sweep"], a["sweep"]))):
        moved = sorted((d for d in diffs if d.relative > 0), key=lambda d: -d.relative)
        print(f"{what}: {len(moved)} of {len(diffs)} differ" + (f"; worst {moved[0].relative:.2e} at "
                                                              f"{moved[0].path}" if moved else ""))
    sys.exit(1)


if __name__ == "__main__":
    main()
