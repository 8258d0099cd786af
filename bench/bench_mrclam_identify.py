"""The MRCLAM table of docs/identification.md ("Real robots: the MRCLAM logs"), from the data.

    python bench/bench_mrclam_identify.py [--robots 1 2 3] [--json]

Seven minutes of each robot (from 60 s), written as a ROS 1 bag and identified as `twin identify --data`
does at its defaults, once with the Kobuki's 0.6 s command timeout (the default) and once with
``--command-timeout none`` (a Create holds its last command): the dead times, and the held-out fits with
the dead time and without it. The logs are found as the tests find them (TWIN_MRCLAM_DIR, shared/data/mrclam
in or beside the checkout).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from mrclam_data import MRCLAM

from twin.io.bags import LogSource, write_log_bag
from twin.io.mrclam import read_mrclam
from twin.studies.identification import identify_data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", type=int, default=[1, 2, 3])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if MRCLAM is None:
        raise SystemExit("the MRCLAM logs are not found: set TWIN_MRCLAM_DIR to their folder")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for robot in args.robots:
            log = read_mrclam(MRCLAM, robot, start_s=60.0, duration_s=420.0)
            bag = write_log_bag(log, Path(tmp) / f"robot{robot}.bag", child_frame="vicon")
            for timeout in (0.6, None):
                doc = identify_data(LogSource(bag, command_timeout_s=timeout)).as_dict()
                rows.append({"robot": robot, "command_timeout_s": timeout, "dead_time_s": doc["dead_time_s"],
                             "fit": doc["validation"], "fit_without_dead_time": doc["validation_without_dead_time"]})
                print(f"robot {robot}, timeout {timeout}: done", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print("| robot | command timeout | T_v [ms] | T_ω [ms] | held-out fit v / ω, with dead time | without |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        f, g = r["fit"], r["fit_without_dead_time"]
        print(f"| {r['robot']} | {'0.6 s' if r['command_timeout_s'] else 'none'} | "
              f"{1000 * r['dead_time_s']['v']:.0f} | {1000 * r['dead_time_s']['omega']:.0f} | "
              f"{f['fit_v_percent']:.2f} % / {f['fit_omega_percent']:.2f} % | "
              f"{g['fit_v_percent']:.2f} % / {g['fit_omega_percent']:.2f} % |")


if __name__ == "__main__":
    main()
