"""Table 2 under the paper's two equations, and the regimes in which an identification could give it.

    python bench/bench_table2_readings.py [--part table2|regimes|all]

``table2``: the paper's four identified rows and their mean, read as eq. (21) (delta2 dw/dt = -delta4 w + w_d,
the project's form) and as eq. (5) as printed, sign fixed (dw/dt = -delta4 w + w_d/delta2): each channel's time
constant and steady gain.

``regimes``: the paper's protocol (4 random starts, mu = 1, sigma = 1 as the paper draws them) on the twin's
odometry, on the paper profile and on kobuki-profile variants, in four regimes: the default record (60 s
multisine), a short record (5 s), a poorly exciting input (steps of 0.02 m/s and 0.1 rad/s over 60 s) and LM
stopped after 4 evaluations per channel. For each: the consensus delta in eq. (5)'s form, the spread across the
starts (the standard deviation of each start's delta4 in eq. (5)'s form, and of delta1, delta2), the time
constants and gains, and how many starts converged. Table 2's own spread: sigma 0.39, 0.55, 0.06, 0.02.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

import twin.reduced.identify as identify_module
from twin.reduced.excitation import ExcitationSpec
from twin.reduced.identify import fit_channel, identify, paper_starts
from twin.reduced.model import PAPER_TABLE2_DELTA, PAPER_TABLE2_STARTS, Delta
from twin.robot.build import load_twin
from twin.robot.kobuki import KobukiProfile
from twin.robot.sim import build_twin
from twin.studies.excitation_run import run_excitation

PROFILES = {
    "paper profile": None,
    "kobuki defaults": KobukiProfile(),
    "kobuki, PID alone": dataclasses.replace(KobukiProfile(), command_encoding=False, heading="encoders",
                                             sensor_clock=False, command_latency_s=0.0),
}
REGIMES = {
    "60 s multisine": {"spec": ExcitationSpec(kind="multisine", duration_s=60.0, seed=0)},
    "5 s multisine": {"spec": ExcitationSpec(kind="multisine", duration_s=5.0, seed=0)},
    "60 s of small steps": {"spec": ExcitationSpec(kind="steps", duration_s=60.0, seed=0, v_amplitude_m_s=0.02,
                                                   omega_amplitude_rad_s=0.1)},
    "LM stopped at 4 evaluations": {"spec": ExcitationSpec(kind="multisine", duration_s=60.0, seed=0),
                                    "max_evaluations": 4},
}


def readings(d: Delta, form: str) -> str:
    e = Delta.from_form(d.as_array(), form)
    return (f"{e.time_constant_v_s:.2f} s, {e.gain_v:.3f} | {e.time_constant_omega_s:.2f} s, {e.gain_omega:.3f}")


def part_table2() -> None:
    print("| Table 2 row | printed δ1..δ4 | v: τ, gain (both readings) | ω as eq. (21): τ, gain "
          "| ω as eq. (5): τ, gain |")
    print("|---|---|---|---|---|")
    rows = [(f"start {i + 1}", d) for i, d in enumerate(PAPER_TABLE2_STARTS)] + [("mean", PAPER_TABLE2_DELTA)]
    for name, d in rows:
        a, b = Delta.from_form(d.as_array(), "eq21"), Delta.from_form(d.as_array(), "eq5")
        print(f"| {name} | {', '.join(f'{x:g}' for x in d.as_array())} | {a.time_constant_v_s:.2f} s, "
              f"{a.gain_v:.3f} | {a.time_constant_omega_s:.2f} s, {a.gain_omega:.3f} | "
              f"{b.time_constant_omega_s:.2f} s, {b.gain_omega:.3f} |")


def stopped_row(pname: str, rname: str, record) -> str:
    """LM stopped early: the protocol refuses every start (none converged), so each start's stopped estimate is
    read off the channel fits themselves, as a tool that reports them anyway would."""
    estimates = []
    for start in paper_starts(4, 0):
        v = fit_channel(record.t, record.v_cmd, record.v, (start.delta1, start.delta3))
        w = fit_channel(record.t, record.omega_cmd, record.omega, (start.delta2, start.delta4))
        estimates.append(Delta(v.estimate[0], w.estimate[0], v.estimate[1], w.estimate[1]))
    mean = Delta(*(statistics.fmean(getattr(e, k) for e in estimates) for k in ("delta1", "delta2", "delta3",
                                                                                 "delta4")))
    e5 = [e.in_form("eq5") for e in estimates]
    spread = [statistics.pstdev(getattr(x, k) for x in e5) for k in ("delta1", "delta2", "delta4")]
    return (f"| {pname} | {rname} (mean of the stopped starts) | "
            f"{', '.join(f'{x:.3g}' for x in mean.in_form('eq5').as_array())} | "
            f"{' / '.join(f'{x:.2g}' for x in spread)} | {mean.time_constant_v_s:.3f} s, {mean.gain_v:.3f} | "
            f"{mean.time_constant_omega_s:.3f} s, {mean.gain_omega:.3f} | 0 of 4 |")


def part_regimes() -> None:
    model = load_twin()
    print("| profile | regime | δ as eq. (5) prints it | std across starts δ1 / δ2 / δ4(eq5) | τ_v, gain_v "
          "| τ_ω, gain_ω | converged |")
    print("|---|---|---|---|---|---|---|")
    for pname, profile in PROFILES.items():
        for rname, regime in REGIMES.items():
            twin = build_twin(model) if profile is None else build_twin(model, profile)
            record = run_excitation(twin, regime["spec"]).record
            saved = identify_module.MAX_EVALUATIONS
            identify_module.MAX_EVALUATIONS = regime.get("max_evaluations", saved)
            try:
                if "max_evaluations" in regime:
                    print(stopped_row(pname, rname, record))
                    continue
                result = identify(record, starts=4, seed=0)
            finally:
                identify_module.MAX_EVALUATIONS = saved
            d = result.delta
            e5 = [s.identified.in_form("eq5") for s in result.starts]
            spread = [statistics.pstdev(getattr(x, k) for x in e5) for k in ("delta1", "delta2", "delta4")]
            shown = d.in_form("eq5")
            print(f"| {pname} | {rname} | {', '.join(f'{x:.3g}' for x in shown.as_array())} | "
                  f"{' / '.join(f'{x:.2g}' for x in spread)} | {d.time_constant_v_s:.3f} s, {d.gain_v:.3f} | "
                  f"{d.time_constant_omega_s:.3f} s, {d.gain_omega:.3f} | "
                  f"{result.status_counts.get('converged', 0)} of {len(result.starts)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("table2", "regimes", "all"), default="all")
    args = parser.parse_args()
    if args.part in ("table2", "all"):
        part_table2()
    if args.part in ("regimes", "all"):
        print()
        part_regimes()


if __name__ == "__main__":
    main()
