"""How much of the twin rests on the chosen D gain k_DT: delta1, the time constant and tracking over a range.

    python bench/bench_kdt_sensitivity.py [--duration 60]

The firmware's D gains are not published in the twin's units (models/README.md
P24; the protocol documents Kd = 2 for the wheel PID, units unstated). For each
k_DT (with k_DR = d k_DT, one PD loop per wheel, as the nominal model), the
table gives the analytic delta1 and tau_v = delta1/delta3, and paper_circle's
settled tracking error on the twin (a) with the controller given that twin's
own analytic delta and (b) with the nominal twin's delta (k_DT = 20), as a user
would have it before identifying their robot. Printed as a markdown table for
docs/model.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.io.scenario import load_scenario
from twin.robot.build import load_twin
from twin.robot.sim import build_twin
from twin.studies.tracking import run_tracking

ROOT = Path(__file__).resolve().parent.parent
K_DT = (2.0, 5.0, 10.0, 20.0, 40.0, 80.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "scenarios" / "paper_circle.yaml")
    nominal = load_twin()
    d = nominal.plant.half_track_m
    print("| k_DT [V s²/m] | δ1 [s] | τ_v = δ1/δ3 [s] | D share of δ1 | (a) own δ: max e_xy, 2nd half [mm] "
          "| (b) nominal δ: max e_xy [mm] |")
    print("|---|---|---|---|---|---|")
    for k in K_DT:
        model = load_twin(drive_overrides={"kDT": k, "kDR": d * k})
        delta = model.delta
        share = (k / model.drive.kPT) / delta.delta1
        errors = []
        for controller_delta in (delta, nominal.delta):
            twin = build_twin(model, odometry_radii_m=scenario.odometry_radii)
            result = run_tracking(scenario, duration_s=args.duration, twin=twin, record_bodies=False,
                                  controller_delta=controller_delta)
            errors.append(1e3 * result.plants["twin"].metrics["settled"]["max_position_error_m"])
        print(f"| {k:g} | {delta.delta1:.4f} | {delta.time_constant_v_s:.4f} | {100 * share:.1f} % "
              f"| {errors[0]:.3f} | {errors[1]:.3f} |")


if __name__ == "__main__":
    main()
