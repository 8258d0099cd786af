"""What a first-order model leaves out on the MRCLAM robots: a noise ceiling and candidate models, held out.

    python bench/bench_mrclam_models.py [--robots 1 2 3]

Seven minutes of each robot (from 60 s; commands held until the next, as a Create holds them), the last 30 %
held out, each channel on its own, the dead time found by `twin identify --data`'s search and held:

- **noise ceiling**: the best held-out fit any model could reach if the only error were the motion capture's
  differentiation noise, 100 (1 - sigma sqrt(N) / ||y - mean y||), with sigma the measured velocity's standard
  deviation where the robot is at rest (both commands zero for the last second, after the dead time; taken
  anywhere in the log). Noise that is larger in motion, if it is, would make the true ceiling lower.
- **candidates**, each fitted by output error on the first 70 % and simulated over the whole log (exact
  zero-order hold on the log's own instants): the paper's first order K / (1 + tau s); a second order
  K (1 + Tz s) / ((1 + T1 s)(1 + T2 s)); a deadband (commands below b do nothing, the rest shifted by b) before
  the first order, as a Coulomb friction the wheel loop does not beat; a rate limit r before the first order,
  as a speed controller that ramps (the Create's own is not documented; the ramp stands in for it).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from mrclam_data import MRCLAM
from scipy.optimize import least_squares

from twin.io.mrclam import read_mrclam
from twin.reduced.identify import fit_percent
from twin.reduced.logfit import identify_log
from twin.reduced.model import zoh_response

HOLDOUT = 0.3


def held(t_cmd: np.ndarray, u_cmd: np.ndarray, t: np.ndarray, delay_s: float) -> np.ndarray:
    """The command in force at each t - delay (zero before the first)."""
    k = np.searchsorted(t_cmd, t - delay_s, side="right") - 1
    return np.where(k >= 0, u_cmd[np.clip(k, 0, None)], 0.0)


def first_order(t, u, y0, tau, gain):
    return zoh_response(t, u, y0, tau, gain)


def second_order(t, u, y0, gain, t1, t2, tz):
    if abs(t1 - t2) < 1e-6 * max(t1, t2):
        t2 = t1 * (1 + 1e-6)
    # partial fractions: K (1 + Tz s) / ((1 + T1 s)(1 + T2 s)) = K (A / (1 + T1 s) + B / (1 + T2 s)), A + B = 1;
    # the two states start in the split a steady state has
    a, b = (t1 - tz) / (t1 - t2), (tz - t2) / (t1 - t2)
    return zoh_response(t, u, y0 * a, t1, gain * a) + zoh_response(t, u, y0 * b, t2, gain * b)


def deadband(u, width):
    return np.sign(u) * np.maximum(np.abs(u) - width, 0.0)


def rate_limited(t, u, rate):
    out = np.empty_like(u)
    out[0] = u[0]
    dt = np.diff(t)
    for k in range(1, u.size):
        step = rate * dt[k - 1]
        out[k] = out[k - 1] + min(max(u[k] - out[k - 1], -step), step)
    return out


CANDIDATES = {
    "first order": (("tau_s", "gain"), lambda t, u, y0, p: first_order(t, u, y0, p[0], p[1])),
    "second order": (("gain", "t1_s", "t2_s", "tz_s"), lambda t, u, y0, p: second_order(t, u, y0, *p)),
    "deadband + first order": (("tau_s", "gain", "band"),
                               lambda t, u, y0, p: first_order(t, deadband(u, p[2]), y0, p[0], p[1])),
    "rate limit + first order": (("tau_s", "gain", "rate"),
                                 lambda t, u, y0, p: first_order(t, rate_limited(t, u, p[2]), y0, p[0], p[1])),
}


def fit_candidate(name, t, u, y, fit, start):
    names, sim = CANDIDATES[name]

    def residual(x):
        return (sim(t, u, y[0], np.exp(x)) - y)[fit]

    x0 = np.log(np.asarray(start, dtype=float))
    sol = least_squares(residual, x0, method="trf", bounds=(np.full(x0.size, -12.0), np.full(x0.size, 8.0)),
                        max_nfev=400)
    return dict(zip(names, np.exp(sol.x), strict=True)), sim(t, u, y[0], np.exp(sol.x))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", type=int, default=[1, 2, 3])
    args = parser.parse_args()
    if MRCLAM is None:
        raise SystemExit("the MRCLAM logs are not found: set TWIN_MRCLAM_DIR to their folder")
    print("| robot | channel | dead time [ms] | noise ceiling (σ at rest, samples) | first order | second order "
          "| deadband + first order | rate limit + first order |")
    print("|---|---|---|---|---|---|---|---|")
    notes = []
    for robot in args.robots:
        log = read_mrclam(MRCLAM, robot, start_s=60.0, duration_s=420.0)
        found = identify_log(log, starts=2, measurement="instant")
        m, c = log.measurements, log.commands
        t = m.t_s
        fit = t <= t[0] + (1 - HOLDOUT) * (t[-1] - t[0])
        hold = ~fit
        for channel, u_cmd, y in (("v", c.v, m.v), ("omega", c.omega, m.omega)):
            delay = found.dead_time_s[channel]
            u = held(c.t_s, u_cmd, t, delay)
            # at rest: both commands zero over the last second (after the dead time)
            quiet = np.ones(t.size, dtype=bool)
            for other in (c.v, c.omega):
                for lag in np.arange(0.0, 1.0 + 1e-9, 0.05):
                    quiet &= held(c.t_s, other, t - lag, delay) == 0.0
            sigma = float(np.std(y[quiet])) if quiet.sum() > 20 else math.nan
            spread = float(np.linalg.norm(y[hold] - y[hold].mean()))
            ceiling = 100.0 * (1.0 - sigma * math.sqrt(hold.sum()) / spread) if math.isfinite(sigma) else math.nan
            d = found.result.delta
            tau0, gain0 = ((d.delta1 / d.delta3, 1 / d.delta3) if channel == "v" else
                           (d.delta2 / d.delta4, 1 / d.delta4))
            scale = float(np.max(np.abs(u_cmd)))
            starts = {"first order": (tau0, gain0), "second order": (gain0, tau0, 0.5 * tau0, 0.25 * tau0),
                      "deadband + first order": (tau0, gain0, 0.05 * scale),
                      "rate limit + first order": (tau0, gain0, 5.0 * scale)}
            cells = []
            for name in CANDIDATES:
                params, predicted = fit_candidate(name, t, u, y, fit, starts[name])
                cells.append(f"{fit_percent(y[hold], predicted[hold]):.1f} %")
                fitted = ", ".join(f"{k} {v:.3g}" for k, v in params.items())
                notes.append(f"robot {robot} {channel} {name}: {fitted}")
            rest = f"{ceiling:.1f} % (σ {sigma:.4f}, {int(quiet.sum())} samples)"
            print(f"| {robot} | {channel} | {1000 * delay:.0f} | {rest} | " + " | ".join(cells) + " |")
    print()
    for line in notes:
        print(f"- {line}")


if __name__ == "__main__":
    main()
