"""The routes table of docs/identification.md ("Your own logs"): one MRCLAM robot's dead times through each route.

    python bench/bench_convert.py [--robot 1] [--json]

The seven minutes from 60 s after the robot's first command (bench/bench_mrclam_identify.py's window), identified
as `twin identify --data` does at its defaults (the Kobuki's 0.6 s command timeout), by way of:

- the bag of ``read_mrclam`` (the bench's route);
- ``twin convert`` of the data set's two files to a .bag and to the two-stream .csv (the window by --start/--end,
  which count from the first command or measurement: the first velocity comes 6.141 s before the first command);
- the one-grid CSV (t,v_cmd,omega_cmd,v,omega): the command in force held onto each measurement instant, read
  with the CSV's default 'mean' model and with 'instant';
- the bag read with 'mean', to tell the grid's share from the model's.

The logs are found as the tests find them (TWIN_MRCLAM_DIR, shared/data/mrclam in or beside the checkout).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from mrclam_data import MRCLAM

from twin.io.bags import LogSource, write_log_bag
from twin.io.convert import convert, write_converted
from twin.io.mrclam import read_mrclam
from twin.studies.identification import identify_data


def _grid_csv(log, path: Path) -> Path:
    c, m = log.commands, log.measurements
    k = np.searchsorted(c.t_s, m.t_s, side="right") - 1
    ok = k >= 0
    rows = np.column_stack([m.t_s[ok], c.v[k[ok]], c.omega[k[ok]], m.v[ok], m.omega[ok]])
    np.savetxt(path, rows, delimiter=",", header="t,v_cmd,omega_cmd,v,omega", comments="", fmt="%.17g")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", type=int, default=1, choices=[1, 2, 3])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if MRCLAM is None:
        raise SystemExit("the MRCLAM logs are not found: set TWIN_MRCLAM_DIR to their folder")
    files = [MRCLAM / f"ds7_robot{args.robot}_{name}.dat.gz" for name in ("commands", "groundtruth")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        log = read_mrclam(MRCLAM, args.robot, start_s=60.0, duration_s=420.0)
        bag = write_log_bag(log, tmp / "mrclam.bag", child_frame="vicon")
        whole = convert(files)
        offset = float(whole.log.commands.t_s[0] - min(whole.log.commands.t_s[0], whole.log.measurements.t_s[0]))
        converted = convert(files, start_s=60.0 + offset, end_s=480.0 + offset)
        routes = [("bag of read_mrclam", bag, None),
                  ("twin convert to .bag", write_converted(converted, tmp / "converted.bag"), None),
                  ("twin convert to .csv", write_converted(converted, tmp / "converted.csv"), None),
                  ("one-grid CSV", _grid_csv(log, tmp / "grid.csv"), None),
                  ("one-grid CSV", tmp / "grid.csv", "instant"),
                  ("bag of read_mrclam", bag, "mean")]
        for name, path, measurement in routes:
            report = identify_data(LogSource(path), measurement=measurement)
            rows.append({"route": name, "measurement": report.source["measurement"],
                         "chosen": report.source["measurement_chosen"], "dead_time_s": report.found.dead_time_s,
                         "fit": report.validation.as_dict()})
            print(f"{name}, {report.source['measurement']}: done", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps({"robot": args.robot, "convert_offset_s": offset, "routes": rows}, indent=1))
        return
    print(f"robot {args.robot}; twin convert --start {60 + offset:.3f} --end {480 + offset:.3f}")
    print("| route | measurement model | T_v [ms] | T_ω [ms] | held-out fit v / ω |")
    print("|---|---|---|---|---|")
    for r in rows:
        d, f = r["dead_time_s"], r["fit"]
        print(f"| {r['route']} | {r['measurement']} ({r['chosen']}) | {1e3 * d['v']:.1f} | {1e3 * d['omega']:.1f} | "
              f"{f['fit_v_percent']:.2f} % / {f['fit_omega_percent']:.2f} % |")


if __name__ == "__main__":
    main()
