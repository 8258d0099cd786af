"""Does "payload matters least" hold off the paper profile's chosen D gain? A payload on three readings of
the firmware's numbers (docs/perturbation.md, docs/model.md "One reading of the firmware's numbers").

    python bench/bench_profiles_payload.py [--payloads 0 5]

Profiles: the paper profile as built (k_DT = 20 V s^2/m, chosen), the paper profile at k_DT = 2 (the
protocol's Kd read in the same units as its Kp), and the kobuki profile's wheel PID alone (the firmware's gains
through one SI mapping, PidGains.si). For each payload: delta1 and the forward time constant (analytic on the
paper profiles; identified with the paper's protocol, 60 s multisine, on the PID, whose first-order delta is
its fast P part), and the max position error over the second half of 60 s of sweep_circle (pose from ground
truth) with the controller's delta that of the same profile without payload (the sweep's stale (a)).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from twin.io.scenario import load_scenario
from twin.robot.kobuki import KobukiProfile
from twin.robot.kobuki_twin import KobukiTwin
from twin.robot.perturb import Perturbation, perturbed_twin_model
from twin.robot.sim import Twin
from twin.studies.identification import identify_twin
from twin.studies.tracking import run_tracking

ROOT = Path(__file__).resolve().parent.parent
PID_ALONE = dataclasses.replace(KobukiProfile(), command_encoding=False, heading="encoders", sensor_clock=False,
                                command_latency_s=0.0)


def model_for(profile: str, payload_kg: float):
    base = perturbed_twin_model(Perturbation(payload_kg=payload_kg))
    if profile != "paper, k_DT = 2":
        return base
    from twin.robot.build import load_twin

    d = base.plant.half_track_m
    return load_twin(edit=Perturbation(payload_kg=payload_kg).edit_spec, drive_overrides={"kDT": 2.0, "kDR": 2.0 * d})


def twin_for(profile: str, model) -> Twin:
    return KobukiTwin(model, PID_ALONE) if profile == "kobuki, PID alone" else Twin(model)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--payloads", nargs="+", type=float, default=[0.0, 5.0])
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "scenarios" / "sweep_circle.yaml")
    print("| profile | payload [kg] | δ1 [s] | τ_v [s] | change of δ1 | (a) stale δ: max e_xy, 2nd half [mm] |")
    print("|---|---|---|---|---|---|")
    for profile in ("paper, k_DT = 20 (as built)", "paper, k_DT = 2", "kobuki, PID alone"):
        nominal = None
        for payload in args.payloads:
            model = model_for(profile, payload)
            if profile == "kobuki, PID alone":
                delta = identify_twin(twin=twin_for(profile, model), starts=2, duration_s=60.0).result.delta
            else:
                delta = model.delta
            nominal = nominal or delta
            result = run_tracking(scenario, duration_s=60.0, twin=twin_for(profile, model), controller_delta=nominal,
                                  plants=("twin",), telemetry=False, record_bodies=False)
            error = result.plants["twin"].metrics["settled"]["max_position_error_m"]
            change = 100.0 * (delta.delta1 / nominal.delta1 - 1.0)
            print(f"| {profile} | {payload:g} | {delta.delta1:.4f} | {delta.time_constant_v_s:.4f} | {change:+.1f} % "
                  f"| {1000 * error:.3f} |")


if __name__ == "__main__":
    main()
