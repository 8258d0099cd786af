"""Benchmark: wall time per LM start on 60 s of 50 Hz data, and of the whole `twin identify`.

    python bench/bench_identify.py [--starts 20]

Per start = both channels' Levenberg-Marquardt fits from one random start
(the paper: 6.25 s per identification in MATLAB). The command time runs
`twin identify` in a subprocess: imports, model compile, two 60 s excitation
runs on the twin, the fit, the validation and the YAML file.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from twin.reduced.excitation import ExcitationSpec
from twin.reduced.identify import identify
from twin.robot.sim import Twin
from twin.studies.excitation_run import run_excitation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=20)
    args = parser.parse_args()
    twin = Twin.load()
    run = run_excitation(twin, ExcitationSpec(kind="multisine", duration_s=60.0, seed=1))
    identify(run.record, starts=2, seed=99)  # warm-up
    result = identify(run.record, starts=args.starts, seed=0)
    per_start = [s.seconds * 1e3 for s in result.starts]
    with tempfile.TemporaryDirectory() as tmp:
        tic = time.perf_counter()
        subprocess.run([sys.executable, "-m", "twin.cli", "identify", "--save", str(Path(tmp) / "d.yaml")],
                       check=True, capture_output=True)
        command_s = time.perf_counter() - tic
    print(json.dumps({
        "samples": run.record.n,
        "starts": args.starts,
        "per_start_ms_median": round(statistics.median(per_start), 2),
        "per_start_ms_mean": round(statistics.mean(per_start), 2),
        "per_start_ms_max": round(max(per_start), 2),
        "lm_iterations_median": statistics.median(s.iterations for s in result.starts),
        "twin_identify_command_s": round(command_s, 2),
    }, indent=2))


if __name__ == "__main__":
    main()
