"""Benchmark: how often a start diverges, and whether the consensus still recovers the physics.

    python bench/bench_identify_starts.py [--seeds60 100] [--seeds-short 20] [--starts 4]

For every seed, the twin is excited exactly as `twin identify --seed S
--duration D` does (multisine, seed S) and identified from `--starts` paper
starts drawn with seed S. Reported per duration: the fraction of starts per
status, the seeds whose consensus is not within 0.5 % of the analytic delta,
and the worst relative error. The same starts are also fitted the way the
project did before the first-step bound (LM from log(start), MINPACK's
Jacobian scaling) to show what the bound buys.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np
from scipy.optimize import least_squares

from twin.reduced.excitation import ExcitationSpec
from twin.reduced.identify import CHANNELS, DELTA_RANGE, STATUSES, _channel_residuals, identify, paper_starts
from twin.robot.sim import Twin
from twin.studies.excitation_run import run_excitation

TOLERANCE = 0.005


def unbounded_first_step(record, start) -> list[str]:
    """The previous fit: LM on log(delta) from log(start), no bound on the first step."""
    statuses = []
    s = start.as_dict()
    for _, cmd, meas, keys in CHANNELS:
        log_start = np.log([s[keys[0]], s[keys[1]]])
        fun, jac = _channel_residuals(record.t, getattr(record, cmd), getattr(record, meas), "mean", np.zeros(2))
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            fit = least_squares(fun, log_start, jac=jac, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                                max_nfev=2000)
            est = np.exp(fit.x)
        ok = np.all(np.isfinite(est)) and np.all((est > DELTA_RANGE[0]) & (est < DELTA_RANGE[1]))
        statuses.append("diverged" if not ok else ("max_iterations" if fit.status == 0 else "converged"))
    return statuses


def study(twin: Twin, duration_s: float, seeds: range, starts: int) -> dict:
    analytic = twin.model.delta.as_array()
    counts, before = Counter(), Counter()
    worst, misses, refused = 0.0, [], []
    for seed in seeds:
        run = run_excitation(twin, ExcitationSpec(kind="multisine", duration_s=duration_s, seed=seed))
        for start in paper_starts(starts, seed):
            before.update(unbounded_first_step(run.record, start))
        try:
            result = identify(run.record, starts=starts, seed=seed)
        except Exception as exc:  # the bench reports a refused fit instead of stopping
            refused.append((seed, str(exc)))
            continue
        for s in result.starts:
            counts.update(s.channel_status.values())
        error = float(np.max(np.abs(result.delta.as_array() / analytic - 1.0)))
        worst = max(worst, error)
        if error > TOLERANCE:
            misses.append((seed, error))
    fits = sum(counts.values())
    return {
        "duration_s": duration_s, "seeds": len(seeds), "channel_fits": fits,
        "status_fraction": {s: counts[s] / fits for s in STATUSES} if fits else {},
        "previous_fit_diverged_fraction": before["diverged"] / max(sum(before.values()), 1),
        "previous_fit_status_counts": dict(before),
        "seeds_refused": refused,
        "seeds_outside_0.5_percent": misses,
        "worst_relative_error": worst,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds60", type=int, default=100)
    parser.add_argument("--seeds-short", type=int, default=20)
    parser.add_argument("--starts", type=int, default=4)
    args = parser.parse_args()
    twin = Twin.load()
    out = [study(twin, 60.0, range(args.seeds60), args.starts)]
    for duration in (3.0, 5.0):
        out.append(study(twin, duration, range(args.seeds_short), args.starts))
    print(json.dumps(out, indent=2))
    if any(r["seeds_outside_0.5_percent"] or r["seeds_refused"] for r in out):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
