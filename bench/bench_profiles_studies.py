"""Do the payload and wear studies' conclusions hold off the paper profile's chosen D gain? Each on three
readings of the firmware's numbers (docs/perturbation.md, docs/model.md "One reading of the firmware's numbers").

    python bench/bench_profiles_studies.py [--study payload wear]

Profiles: the paper profile as built (k_DT = 20 V s^2/m, chosen), the paper profile at k_DT = 2 (the
protocol's Kd read in the same units as its Kp), and the kobuki profile's wheel PID alone (the firmware's gains
through one SI mapping, PidGains.si). Variants: no change, a 5 kg payload (the payload sweep's end), 4 mm of
wear on both tyres (the wear sweep's worst). For each: delta1, delta3 and the forward time constant (analytic
on the paper profiles; identified with the paper's protocol, 60 s multisine, on the PID, whose first-order
delta is its fast P part), and the max position error over the second half of 60 s of sweep_circle (pose from
ground truth) with the controller's delta that of the same profile unchanged (the sweeps' stale (a)).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from twin.io.scenario import load_scenario
from twin.robot.kobuki import KobukiProfile
from twin.robot.perturb import Perturbation, perturbed_twin_model
from twin.robot.sim import Twin, build_twin
from twin.studies.identification import identify_twin
from twin.studies.tracking import run_tracking

ROOT = Path(__file__).resolve().parent.parent
PID_ALONE = dataclasses.replace(KobukiProfile(), command_encoding=False, heading="encoders", sensor_clock=False,
                                command_latency_s=0.0)


VARIANTS = {"none": Perturbation(), "payload 5 kg": Perturbation(payload_kg=5.0),
            "wear 4 mm both": Perturbation(wheel_wear_left_mm=4.0, wheel_wear_right_mm=4.0)}
STUDIES = {"payload": ("none", "payload 5 kg"), "wear": ("none", "wear 4 mm both")}


def model_for(profile: str, perturbation: Perturbation):
    base = perturbed_twin_model(perturbation)
    if profile != "paper, k_DT = 2":
        return base
    from twin.robot.build import load_twin

    d = base.plant.half_track_m
    return load_twin(edit=perturbation.edit_spec, drive_overrides={"kDT": 2.0, "kDR": 2.0 * d})


def twin_for(profile: str, model) -> Twin:
    return build_twin(model, PID_ALONE) if profile == "kobuki, PID alone" else build_twin(model)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", nargs="+", choices=list(STUDIES), default=list(STUDIES))
    args = parser.parse_args()
    names = list(dict.fromkeys(v for study in args.study for v in STUDIES[study]))
    scenario = load_scenario(ROOT / "scenarios" / "sweep_circle.yaml")
    print("| profile | variant | δ1 [s] | δ3 | τ_v [s] | change of δ1 / δ3 | (a) stale δ: max e_xy, 2nd half [mm] |")
    print("|---|---|---|---|---|---|---|")
    for profile in ("paper, k_DT = 20 (as built)", "paper, k_DT = 2", "kobuki, PID alone"):
        nominal = None
        for name in names:
            model = model_for(profile, VARIANTS[name])
            if profile == "kobuki, PID alone":
                delta = identify_twin(twin=twin_for(profile, model), starts=2, duration_s=60.0).result.delta
            else:
                delta = model.delta
            nominal = nominal or delta
            result = run_tracking(scenario, duration_s=60.0, twin=twin_for(profile, model), controller_delta=nominal,
                                  plants=("twin",), telemetry=False, record_bodies=False)
            error = result.plants["twin"].metrics["settled"]["max_position_error_m"]
            change = (100.0 * (delta.delta1 / nominal.delta1 - 1.0), 100.0 * (delta.delta3 / nominal.delta3 - 1.0))
            print(f"| {profile} | {name} | {delta.delta1:.4f} | {delta.delta3:.4f} | {delta.time_constant_v_s:.4f} "
                  f"| {change[0]:+.1f} % / {change[1]:+.1f} % | {1000 * error:.3f} |")


if __name__ == "__main__":
    main()
