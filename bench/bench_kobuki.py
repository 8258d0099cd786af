"""What the real Kobuki's command path does to the paper's controller and to the paper's identification.

    python bench/bench_kobuki.py [--part spin|deadtime|tracking|verdict|identify|all]
                                 [--figure docs/figures/kobuki_spin.png]

Every figure of docs/kobuki.md comes from here:

- spin: the 1 rad/s spin command on the PID (kobuki issues 395/397: "fast to about 0.7, then a slow creep
  to 1.0"), with the paper's PD beside it; ``--figure`` writes the plot;
- deadtime: command step to the first change in the reported odometry (kobuki issue 389: about 200 ms);
- tracking: paper_circle and figure8 with the paper's controller and the twin's analytic delta, on the
  paper profile, on the kobuki profile with each part alone, and with all of them;
- identify: the paper's protocol (twin identify: 60 s multisine, LM from random starts) on each profile
  variant: delta, time constants, steady gains and held-out fits, plus the two-time-constant model.

Markdown tables on stdout.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
from pathlib import Path

import numpy as np

from twin.errors import PhysicsError
from twin.io.config import read_yaml
from twin.io.scenario import parse_scenario
from twin.reduced.second_order import fit_second_order
from twin.robot.build import load_twin
from twin.robot.kobuki import AccelerationLimits, KobukiProfile, PidGains
from twin.robot.sim import Twin, build_twin
from twin.studies.identification import identify_twin
from twin.studies.tracking import run_tracking

ROOT = Path(__file__).resolve().parent.parent
#: Everything off: the kobuki profile reduced to the paper's loop (the base of "each part alone").
NONE = {"command_encoding": False, "wheel_controller": "paper_pd", "heading": "encoders",
        "acceleration_limiter": False, "sensor_clock": False, "command_latency_s": 0.0}
ALONE = {
    "encoding": {"command_encoding": True},
    "PID": {"wheel_controller": "pid"},
    "gyro heading": {"heading": "gyro"},
    "latency 170 ms": {"command_latency_s": 0.17},
    "limiter": {"acceleration_limiter": True},
    "velocity smoother": {"velocity_smoother": True},
    "sensor clock": {"sensor_clock": True},
}
ALL = {"command_encoding": True, "wheel_controller": "pid", "heading": "gyro", "acceleration_limiter": False,
       "sensor_clock": True}


def variants() -> list[tuple[str, dict | None]]:
    out: list[tuple[str, dict | None]] = [("paper profile", None), ("kobuki, all parts off", dict(NONE))]
    out += [(f"+ {name} alone", {**NONE, **change}) for name, change in ALONE.items()]
    out += [("kobuki defaults (all but the limiter)", dict(ALL)),
            ("kobuki defaults + limiter", {**ALL, "acceleration_limiter": True})]
    return out


def profile_of(drive: dict) -> KobukiProfile:
    latency = drive.get("command_latency_s", 0.17)
    fields = {k: v for k, v in drive.items() if k not in ("command_latency_s", "acceleration_limits")}
    limits = AccelerationLimits(**drive.get("acceleration_limits", {}))
    return dataclasses.replace(KobukiProfile(**fields), command_latency_s=latency, limits=limits)


# ------------------------------------------------------------------ spin
def spin_response(profile: KobukiProfile | None, duration_s: float = 12.0):
    model = load_twin()
    twin = build_twin(model) if profile is None else build_twin(model, profile)
    twin.reset()
    t, w = [], []
    for _ in range(int(round(duration_s / 0.02))):
        twin.command(0.0, 1.0)
        twin.advance(0.02)
        t.append(twin.time_s)
        w.append(twin.ground_truth().omega)
    return np.array(t), np.array(w)


def part_spin(figure: str | None) -> None:
    pid = dataclasses.replace(KobukiProfile(), command_latency_s=0.0)
    paper_pd = dataclasses.replace(pid, wheel_controller="paper_pd")
    smoothed = dataclasses.replace(pid, velocity_smoother=True)
    curves = {"hypothesis 1, the PID's integral: kobuki PID (factory gains)": spin_response(pid),
              "hypothesis 2, the smoother's ramp: smoother + paper's PD": spin_response(
                  dataclasses.replace(paper_pd, velocity_smoother=True)),
              "both: smoother + kobuki PID": spin_response(smoothed),
              "kobuki, paper's PD": spin_response(paper_pd),
              "paper profile": spin_response(None)}
    t = curves["paper profile"][0]
    # Yujin's 2014 plot (kobuki_core doxygen angular_acceleration.png): a ramp of about 2 rad/s^2, qualitative.
    curves["Yujin's 2014 plot: a ramp of about 2 rad/s² (shape only)"] = (t, np.minimum(2.0 * t, 1.0))
    print("| 1 rad/s spin | ω at 0.1 s | at 0.3 s | at 1 s | at 3 s | at 6 s | at 12 s | time to 0.7 / 0.95 rad/s |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (t, w) in curves.items():
        at = [float(np.interp(x, t, w)) for x in (0.1, 0.3, 1.0, 3.0, 6.0, 12.0)]
        reach = [f"{t[np.argmax(w >= level)]:.2f} s" if (w >= level).any() else "never" for level in (0.7, 0.95)]
        print(f"| {name} | " + " | ".join(f"{a:.3f}" for a in at) + f" | {' / '.join(reach)} |")
    if figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        # The first second (where the hypotheses differ in shape) and the whole run (where they differ in level).
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True, gridspec_kw={"width_ratios": [1, 1.6]})
        styles = ["-", "-", "--", ":", "-.", (0, (1, 3))]
        for ax, end in zip(axes, (1.5, 12.0), strict=True):
            for (name, (t, w)), style in zip(curves.items(), styles, strict=True):
                ax.plot(t, w, label=name, ls=style, lw=2.0 if style == "-" else 1.4)
            ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
            ax.set_xlim(0.0, end)
            ax.set_xlabel("t [s]")
        axes[0].set_ylabel("yaw rate [rad/s] (MuJoCo)")
        axes[0].set_title("the first 1.5 s")
        axes[1].set_title("the whole 12 s")
        fig.suptitle("1 rad/s spin command from rest: two hypotheses for the slow angular rise", y=1.03)
        axes[1].legend(loc="lower right", fontsize=7)
        Path(figure).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(figure, dpi=130, bbox_inches="tight")
        print(f"\nwrote {figure}")


# ------------------------------------------------------------------ dead time
def part_deadtime() -> None:
    print("| latency [s] | command step to the first odometry change [ms] |")
    print("|---|---|")
    model = load_twin()
    for latency in (0.0, 0.17):
        twin = build_twin(model, dataclasses.replace(KobukiProfile(), command_latency_s=latency))
        twin.reset()
        for _ in range(50):
            twin.command(0.0, 0.0)
            twin.advance(0.02)
        start, first = twin.time_s, None
        for _ in range(50):
            twin.command(0.2, 0.0)
            twin.advance(0.02)
            if first is None and twin.odometry().v != 0.0:
                first = twin.time_s - start
        print(f"| {latency:g} | {1000 * first:.0f} |")


# ------------------------------------------------------------------ tracking
def variant_twin(model, drive: dict | None, ki_zero: bool = False) -> Twin:
    if drive is None:
        return build_twin(model)
    profile = profile_of(drive)
    if ki_zero:
        profile = dataclasses.replace(profile, pid=PidGains(ki=0.0))
    return build_twin(model, profile)


def track(scenario_file: str, drive: dict | None, delta_source: str, identified=None):
    data = copy.deepcopy(read_yaml(ROOT / "scenarios" / scenario_file, "scenario"))
    data.pop("expect", None)
    if drive is not None:
        data["drive"] = {"profile": "kobuki", **drive}
    data["controller"]["dynamic"]["delta"] = {"source": "paper_table2" if delta_source == "paper_table2"
                                              else "analytic"}
    result = run_tracking(parse_scenario(data, name=scenario_file), record_bodies=False,
                          controller_delta=identified if delta_source == "identified" else None)
    return result.plants["twin"].metrics.as_dict()


def cell(m: dict) -> str:
    """max |e_x| / |e_y| [mm] / |e_theta| [mrad] after regulation (over the whole run if it never regulates)."""
    s = m["settled"]["max_abs"] if m.get("settled") else m["max_abs"]
    reg = m["regulation_time_s"]
    tail = "" if reg is not None else " (never regulated)"
    return f"{1000 * s['e_x_m']:.0f} / {1000 * s['e_y_m']:.0f} / {1000 * s['e_theta_rad']:.0f}{tail}"


def part_tracking() -> None:
    model = load_twin()
    identified = {}
    for name, drive in variants():
        identified[name] = identify_twin(twin=variant_twin(model, drive), starts=2, duration_s=60.0).result.delta
    for scenario in ("paper_circle.yaml", "figure8.yaml"):
        print(f"\n{scenario}: the twin's max |e_x| / |e_y| [mm] / |e_θ| [mrad] after regulation, with the "
              f"controller's δ from: the paper profile's physics (analytic), the paper's Table 2, or identified "
              f"on the same variant (60 s multisine)")
        print("| variant | analytic δ | Table 2 δ | δ identified on the variant |")
        print("|---|---|---|---|")
        for name, drive in variants():
            cells = [cell(track(scenario, drive, source, identified[name]))
                     for source in ("analytic", "paper_table2", "identified")]
            print(f"| {name} | " + " | ".join(cells) + " |")


# ------------------------------------------------------------------ the kobuki_circle verdict
#: The gyro as the specification's 110 deg/s taken as a hard limit: the profile's default before #22.
GYRO_110 = {"full_scale_rad_s": math.radians(110.0), "over_range_gain": 0.0}
PID_ALONE = {**NONE, "wheel_controller": "pid"}
VERDICT = [
    ("kobuki defaults (gyro to 250 °/s)", {}),
    ("gyro saturating at 110 °/s", {"drive": {"gyro": GYRO_110}}),
    ("gyro at 110 °/s, half the excess measured", {"drive": {"gyro": {**GYRO_110, "over_range_gain": 0.5}}}),
    ("gyro at 110 °/s, starting on the path", {"drive": {"gyro": GYRO_110},
                                               "initial_pose": {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0}}),
    ("PID alone (encoder heading), analytic δ", {"drive": PID_ALONE}),
    ("PID alone, ki = 0", {"drive": {**PID_ALONE, "pid": {"kp": 100, "ki": 0.0, "kd": 2, "rate_Hz": 500}}}),
    ("PID alone, δ = (0.011, 0.012, 1, 1)", {"drive": PID_ALONE, "delta": {
        "source": "inline", "delta1": 0.011, "delta2": 0.012, "delta3": 1.0, "delta4": 1.0}}),
    ("PID alone, gains × 0.1 (PWM scale × 0.1)", {"drive": {**PID_ALONE, "pid": {
        "kp": 10, "ki": 0.01, "kd": 0.2, "rate_Hz": 500}}}),
    ("PID alone, gains × 10 (PWM scale × 10)", {"drive": {**PID_ALONE, "pid": {
        "kp": 1000, "ki": 1.0, "kd": 20, "rate_Hz": 500}}}),
]


def verdict_of(m: dict) -> str:
    """The three kinds of failure (docs/kobuki.md): the odometry's, the true frame's, divergence."""
    true_ok, seen_ok = m["regulated"], m["controller_frame"]["regulated"]
    if true_ok:
        return "tracks"
    if seen_ok:
        return "odometry failure (tracks its odometry)"
    return "diverges" if m["controller_frame"]["settled"]["max_position_error_m"] > 1.0 else "fails in both frames"


def part_verdict() -> None:
    print("kobuki_circle.yaml, 120 s: the twin in the true frame and in the controller's (odometry) frame; "
          "max position error over the second half [mm], regulation time [s], peak true yaw rate [rad/s]")
    print("| variant | true frame | odometry frame | peak ω [rad/s] | odometry heading − true, at 1 s / at the end "
          "[mrad] | rim (nominal radius) − ground speed, first 0.1 s [mm/s] | verdict |")
    print("|---|---|---|---|---|---|---|")
    for name, change in VERDICT:
        data = copy.deepcopy(read_yaml(ROOT / "scenarios" / "kobuki_circle.yaml", "scenario"))
        data.pop("expect", None)
        data["drive"] = {**data["drive"], **change.get("drive", {})}
        if "initial_pose" in change:
            data["initial_pose"] = change["initial_pose"]
        if "delta" in change:
            data["controller"]["dynamic"]["delta"] = change["delta"]
        try:
            result = run_tracking(parse_scenario(data, name=name), record_bodies=False)
        except PhysicsError as exc:
            print(f"| {name} | | | | diverges ({str(exc).splitlines()[0][:60]}) |")
            continue
        m = result.plants["twin"].metrics.as_dict()
        f = m["controller_frame"]

        def frame(x):
            reg = "never" if x["regulation_time_s"] is None else f"{x['regulation_time_s']:.2f} s"
            return f"{1000 * x['settled']['max_position_error_m']:.1f} ({reg})"

        trace = result.plants["twin"]
        peak = float(np.max(np.abs(trace.velocity["omega"])))
        drift = np.unwrap(trace.measured_pose["theta"]) - trace.pose["theta"]
        at_1s = int(np.searchsorted(result.t, 1.0))
        # Slip: a wheel's rim speed (its spin times the rolling radius) against the speed of the ground under it.
        plant = load_twin().plant  # the nominal radius: the tyre's own rolling radius differs by about 1 %
        first = result.t <= 0.1
        ground = {"left": trace.velocity["v"] - plant.half_track_m * trace.velocity["omega"],
                  "right": trace.velocity["v"] + plant.half_track_m * trace.velocity["omega"]}
        slip = max(float(np.max(np.abs(trace.drive[f"wheel_speed_{side}_rad_s"] * plant.wheel_radius_m
                                       - ground[side])[first])) for side in ("left", "right"))
        print(f"| {name} | {frame(m)} | {frame(f)} | {peak:.2f} | {1000 * drift[at_1s]:.0f} / {1000 * drift[-1]:.0f} "
              f"| {1000 * slip:.0f} | {verdict_of(m)} |")


# ------------------------------------------------------------------ identification
def part_identify() -> None:
    model = load_twin()
    rows = [(name, drive) for name, drive in variants()]
    rows.insert(4, ("+ PID alone, no integral (ki = 0)", {**NONE, "wheel_controller": "pid"}))
    print("| variant | δ1 | δ2 | δ3 | δ4 | τ_v [s] | τ_ω [s] | gain v | gain ω | held-out fit v / ω [%] "
          "| two-τ model fit v / ω [%] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, drive in rows:
        twin = variant_twin(model, drive, ki_zero="ki = 0" in name)
        report = identify_twin(twin=twin, starts=4, duration_s=60.0)
        d = report.result.delta
        two = [fit_second_order(report.validation_record, channel, fit_on=report.fit_record)
               for channel in ("v", "omega")]
        print(f"| {name} | {d.delta1:.3f} | {d.delta2:.3f} | {d.delta3:.3f} | {d.delta4:.3f} "
              f"| {d.delta1 / d.delta3:.3f} | {d.delta2 / d.delta4:.3f} | {1 / d.delta3:.3f} | {1 / d.delta4:.3f} "
              f"| {report.validation.fit_v_percent:.1f} / {report.validation.fit_omega_percent:.1f} "
              f"| {two[0].fit_percent:.1f} / {two[1].fit_percent:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("spin", "deadtime", "tracking", "verdict", "identify", "all"),
                        default="all")
    parser.add_argument("--figure", default=None, help="write the spin figure here (PNG)")
    args = parser.parse_args()
    if args.part in ("spin", "all"):
        part_spin(args.figure)
    if args.part in ("deadtime", "all"):
        part_deadtime()
    if args.part in ("tracking", "all"):
        part_tracking()
    if args.part in ("verdict", "all"):
        part_verdict()
    if args.part in ("identify", "all"):
        part_identify()


if __name__ == "__main__":
    main()
