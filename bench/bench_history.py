"""What each change of issue #15 bought: bench/bench_performance.py run on each commit, in one sitting.

    python bench/bench_history.py COMMIT [COMMIT ...] [--repeats 5] [--part variant run twin process model]

Each commit is checked out into a temporary git worktree and measured there with this checkout's
bench/bench_performance.py and bench/bench_twin.py (copied in, so that every commit is measured the same
way), with PYTHONPATH on the worktree so that it imports its own `twin`. Every figure is a ratio against
bare mj_step measured in the same run. Prints one JSON object: commit -> bench_performance's report.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from worktree import checked_out, label

ROOT = Path(__file__).resolve().parent.parent
BENCHES = ("bench_performance.py", "bench_twin.py")


def measure(commit: str, parts: list[str], repeats: int) -> dict:
    with checked_out(commit) as tree:
        for name in BENCHES:
            shutil.copy(ROOT / "bench" / name, tree / "bench" / name)
        out = subprocess.run([sys.executable, str(tree / "bench" / "bench_performance.py"), "--repeats",
                              str(repeats), "--part", *parts], check=True, capture_output=True, text=True,
                             cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)})
        return json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("commits", nargs="+")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--part", nargs="+", default=["variant", "run", "twin", "process"])
    args = parser.parse_args()
    report = {}
    for commit in args.commits:
        name = label(commit)
        report[name[:100]] = measure(commit, args.part, args.repeats)
        print(f"measured {name[:60]}", file=sys.stderr)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
