"""A reduced model with two time constants per channel, for plants the first-order model cannot follow.

The paper's reduced model is first order per channel, delta1 v' = -delta3 v + v_d. A wheel loop with
integral action (the real Kobuki's firmware PID, twin/robot/kobuki.py) answers a step fast to part of the
way and then creeps to the rest: two time constants. The model here is, per channel,

    G(s) = K (1 + T_z s) / ((1 + T_1 s)(1 + T_2 s)),

with the command held over each sample period and the measurement the mean over the period that ends at
each sample (as the odometry's velocity is), discretised exactly. With T_z = T_2 it is the first-order
model, so it can only fit at least as well. Fitted by output error from several starts. Pure numerics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import get_args

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares
from scipy.signal import lfilter, ss2tf, tf2ss

from twin.errors import ConfigError
from twin.reduced.identify import fit_percent
from twin.reduced.model import Channel
from twin.reduced.record import VelocityRecord

#: Starting points (T_1, T_2, T_z) [s]: a fast and a slow pole with a zero between them, two close poles,
#: and a nearly first-order start.
_STARTS = ((0.03, 2.0, 1.0), (0.2, 0.6, 0.3), (0.15, 5.0, 0.1))


@dataclass(frozen=True)
class SecondOrderFit:
    """One channel's two-time-constant model and how well it predicts."""

    channel: Channel
    gain: float
    """K, the steady-state gain [-]."""
    t1_s: float
    t2_s: float
    """The two time constants [s], T_1 <= T_2."""
    tz_s: float
    """The zero's time constant [s]."""
    fit_percent: float
    """NRMSE fit on the record it was asked to predict (held out when ``fit_on`` was given)."""
    fit_percent_on_fit: float

    def as_dict(self) -> dict:
        return {"gain": self.gain, "t1_s": self.t1_s, "t2_s": self.t2_s, "tz_s": self.tz_s,
                "fit_percent": self.fit_percent, "fit_percent_on_fit": self.fit_percent_on_fit}


def discrete_mean_response(gain: float, t1_s: float, t2_s: float, tz_s: float, period_s: float
                           ) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the filter from the held command u_k to the mean output over (t_k, t_k+1]."""
    num = [gain * tz_s, gain]
    den = [t1_s * t2_s, t1_s + t2_s, 1.0]
    a_c, b_c, c_c, d_c = tf2ss(num, den)
    n = a_c.shape[0]
    # Augment with q' = y, so that the mean over a period is the increment of q over it.
    big = np.zeros((n + 2, n + 2))
    big[:n, :n] = a_c
    big[n, :n] = c_c[0]
    big[:n, n + 1] = b_c[:, 0]
    big[n, n + 1] = d_c[0, 0]
    phi = expm(big * period_s)
    a_d, b_d = phi[:n, :n], phi[:n, n + 1:n + 2]
    c_m, d_m = phi[n:n + 1, :n] / period_s, phi[n:n + 1, n + 1:n + 2] / period_s
    b, a = ss2tf(a_d, b_d, c_m, d_m)
    return np.asarray(b[0]), np.asarray(a)


def simulate_second_order(record: VelocityRecord, channel: Channel, gain: float, t1_s: float, t2_s: float,
                          tz_s: float) -> np.ndarray:
    """The model's mean output at t[1:] for the record's commands, from rest."""
    u = record.v_cmd if channel == "v" else record.omega_cmd
    period = float(np.median(np.diff(record.t)))
    b, a = discrete_mean_response(gain, t1_s, t2_s, tz_s, period)
    return lfilter(b, a, u[:-1])


def fit_second_order(record: VelocityRecord, channel: Channel, *, fit_on: VelocityRecord | None = None
                     ) -> SecondOrderFit:
    """Fit the model to ``fit_on`` (default: ``record``) by output error; report its fit on ``record``."""
    if channel not in get_args(Channel):
        raise ConfigError(f"channel: must be v or omega, got {channel!r}")
    train = fit_on if fit_on is not None else record
    measured = (train.v if channel == "v" else train.omega)[1:]

    def residual(x):
        gain, t1, t2, tz = np.exp(x)
        return simulate_second_order(train, channel, gain, t1, t2, tz) - measured

    # Bounded, in log space: gains and time constants from 1e-3 to 1e3 (s), far outside any wheel loop's.
    low, high = np.full(4, np.log(1e-3)), np.full(4, np.log(1e3))
    best = None
    for t1, t2, tz in _STARTS:
        sol = least_squares(residual, np.log([1.0, t1, t2, tz]), method="trf", bounds=(low, high))
        if best is None or sol.cost < best.cost:
            best = sol
    gain, t1, t2, tz = (float(v) for v in np.exp(best.x))
    t1, t2 = min(t1, t2), max(t1, t2)
    held = (record.v if channel == "v" else record.omega)[1:]
    return SecondOrderFit(channel, gain, t1, t2, tz,
                          fit_percent(held, simulate_second_order(record, channel, gain, t1, t2, tz)),
                          fit_percent(measured, simulate_second_order(train, channel, gain, t1, t2, tz)))
