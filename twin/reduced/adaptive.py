"""On-line identification and adaptive dynamic control (the paper's stated future work). Pure numerics.

Each estimator follows delta during tracking, at the control rate, from what
the controller sees (measured v, w and the commands it sent), and hands the
inverse-dynamics law its current estimate:

- :class:`RecursiveLeastSquares`: RLS with a forgetting factor on the
  continuous-time regression  u_f = delta1 dy_f/dt + delta3 y_f  (and likewise
  for w), with y_f, dy_f/dt, u_f from the state-variable filter
  F(s) = a^2 / (s + a)^2 (two cascaded first-order stages, each discretised
  exactly for a held input; dy_f/dt = a (z1 - y_f) is read off the filter's
  state, so nothing is differenced). Odometry's velocity is a mean over the
  last period, i.e. the velocity half a period ago, while the command sent a
  period ago acted over that same period: so the filters see (u[k-1], y[k]).
  Safeguards: no update while the regressor is below an excitation floor (the
  robot at rest teaches nothing, and forgetting would wind the covariance
  up); the covariance's trace is capped; estimates are projected into
  [lower, upper] bounds.
- :class:`MartinsAdaptive`: the adaptive dynamic controller of Martins et al.
  2008: theta_dot = Gamma Y^T e - sigma theta with Y = (sigma_v, v) the
  regressor of the inverse-dynamics law, e = u_k - v the velocity error and
  sigma-modification (leakage). With V = delta1 e^2/2 + theta~^T Gamma^-1 theta~/2,
  V_dot = -delta1 k e^2 without leakage.
- :class:`FixedDelta` and :class:`ScheduledDelta` (a switch at given times, e.g.
  to re-identified values) for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from twin.reduced.model import Delta
from twin.state import PlanarState


class EstimatorTick(NamedTuple):
    """What a delta estimator sees at one control tick (a NamedTuple, like the loop's other per-tick records:
    twin/control/interfaces.py)."""

    t_s: float
    measured: PlanarState
    previous_command: tuple[float, float]
    """(v_d [m/s], w_d [rad/s]) in force over the last period."""
    regressor: tuple[float, float]
    """sigma = du_k/dt + k (u_k - measured) of eq. (11), for v [m/s^2] and omega [rad/s^2]."""
    velocity_error: tuple[float, float]
    """u_k - measured, for v [m/s] and omega [rad/s]."""


class FixedDelta:
    def __init__(self, delta: Delta):
        self._delta = delta

    def current(self) -> Delta:
        return self._delta

    def update(self, tick: EstimatorTick) -> None:
        return None


class ScheduledDelta(FixedDelta):
    """delta switches to ``after`` at ``t_switch`` (as if re-identified at that moment)."""

    def __init__(self, before: Delta, after: Delta, t_switch: float):
        super().__init__(before)
        self.after, self.t_switch = after, t_switch

    def update(self, tick: EstimatorTick) -> None:
        if tick.t_s >= self.t_switch:
            self._delta = self.after


class _StateVariableFilter:
    """F(s) = a^2/(s + a)^2 in state space, z1' = a (x - z1), z2' = a (z1 - z2), discretised
    exactly for a held input (scipy's ZOH); returns (y_f, dy_f/dt) = (z2, a (z1 - z2)).

    The 2 x 2 update runs in scalars: it runs at every control tick, where numpy's per-call cost on
    two-element arrays was most of the estimator's time."""

    def __init__(self, bandwidth_rad_s: float, period_s: float):
        from scipy.signal import cont2discrete

        a = bandwidth_rad_s
        A = np.array([[-a, 0.0], [a, -a]])
        B = np.array([[a], [0.0]])
        Ad, Bd, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), period_s, method="zoh")
        self.a = a
        self._Ad = tuple(float(c) for c in Ad.ravel())
        self._Bd = (float(Bd[0, 0]), float(Bd[1, 0]))
        self.z1 = self.z2 = 0.0

    def reset(self, value) -> None:
        """Both states at ``value``: a float, or an array of many filters' (twin/batch, which steps them together)."""
        self.z1 = self.z2 = value

    def step(self, x: float) -> tuple[float, float]:
        z1, z2 = self.z1, self.z2
        a00, a01, a10, a11 = self._Ad
        b0, b1 = self._Bd
        self.z1 = a00 * z1 + a01 * z2 + b0 * x
        self.z2 = a10 * z1 + a11 * z2 + b1 * x
        return z2, self.a * (z1 - z2)


@dataclass(frozen=True)
class RLSSettings:
    forgetting: float = 0.995
    """lambda: data older than 1/(1-lambda) ticks (4 s at 50 Hz) fade out."""
    filter_bandwidth_rad_s: float = 15.0
    """a of F(s) = a^2/(s+a)^2: above the loop's 5.7 rad/s, well below the 157 rad/s Nyquist rate."""
    initial_covariance: float = 1.0
    covariance_trace_max: float = 10.0
    excitation_floor: float = 1e-3
    """No update while |dy_f/dt| + |y_f| is below this (SI units of the channel)."""
    lower: float = 1e-3
    upper: float = 100.0


class _ChannelRLS:
    """RLS on u_f = theta0 dy_f/dt + theta1 y_f, in scalars (see _StateVariableFilter for why)."""

    def __init__(self, theta0: tuple[float, float], settings: RLSSettings, period_s: float):
        self.s = settings
        self.theta = (float(theta0[0]), float(theta0[1]))
        c = float(settings.initial_covariance)
        self._P = (c, 0.0, 0.0, c)
        self.fy = _StateVariableFilter(settings.filter_bandwidth_rad_s, period_s)
        self.fu = _StateVariableFilter(settings.filter_bandwidth_rad_s, period_s)
        self.updates = 0
        self.started = False

    @property
    def P(self) -> np.ndarray:
        """The covariance, 2 x 2."""
        return np.array(self._P).reshape(2, 2)

    def update(self, u_prev: float, y: float) -> None:
        if not self.started:
            self.fy.reset(y)
            self.fu.reset(u_prev)
            self.started = True
        yf, dyf = self.fy.step(y)
        uf, _ = self.fu.step(u_prev)
        s = self.s
        if abs(dyf) + abs(yf) < s.excitation_floor:
            return
        lam = s.forgetting
        p00, p01, p10, p11 = self._P
        q0 = p00 * dyf + p01 * yf  # P phi, phi = (dy_f/dt, y_f)
        q1 = p10 * dyf + p11 * yf
        den = lam + (dyf * q0 + yf * q1)
        g0, g1 = q0 / den, q1 / den
        t0, t1 = self.theta
        err = uf - (dyf * t0 + yf * t1)
        t0, t1 = t0 + g0 * err, t1 + g1 * err
        p00, p01, p10, p11 = (p00 - g0 * q0) / lam, (p01 - g0 * q1) / lam, (p10 - g1 * q0) / lam, (p11 - g1 * q1) / lam
        trace = p00 + p11
        if trace > s.covariance_trace_max:
            c = s.covariance_trace_max / trace
            p00, p01, p10, p11 = p00 * c, p01 * c, p10 * c, p11 * c
        self._P = (p00, p01, p10, p11)
        lo, hi = s.lower, s.upper
        self.theta = (min(max(t0, lo), hi), min(max(t1, lo), hi))
        self.updates += 1


class RecursiveLeastSquares:
    """On-line delta by RLS with forgetting on filtered signals (see the module docstring)."""

    def __init__(self, initial: Delta, period_s: float, settings: RLSSettings | None = None):
        self.settings = settings or RLSSettings()
        self.v = _ChannelRLS((initial.delta1, initial.delta3), self.settings, period_s)
        self.w = _ChannelRLS((initial.delta2, initial.delta4), self.settings, period_s)

    def current(self) -> Delta:
        return Delta(self.v.theta[0], self.w.theta[0], self.v.theta[1], self.w.theta[1])

    def observe(self, v: float, w: float, u_v_prev: float, u_w_prev: float) -> None:
        """One tick: the velocities measured now and the command sent one tick ago."""
        self.v.update(u_v_prev, v)
        self.w.update(u_w_prev, w)

    def update(self, tick: EstimatorTick) -> None:
        self.observe(tick.measured.v, tick.measured.omega, *tick.previous_command)


@dataclass(frozen=True)
class MartinsSettings:
    gamma: tuple[float, float] = (20.0, 20.0)
    """Adaptation gains for (delta1 or delta2, delta3 or delta4)."""
    sigma: float = 1e-3
    """Leakage [1/s]."""
    lower: float = 1e-3
    upper: float = 100.0


class MartinsAdaptive:
    """Gradient adaptation of the inverse-dynamics parameters with sigma-modification (Martins et al. 2008)."""

    def __init__(self, initial: Delta, period_s: float, settings: MartinsSettings | None = None):
        self.s = settings or MartinsSettings()
        self.h = period_s
        self.theta_v = (initial.delta1, initial.delta3)
        self.theta_w = (initial.delta2, initial.delta4)

    def current(self) -> Delta:
        return Delta(self.theta_v[0], self.theta_w[0], self.theta_v[1], self.theta_w[1])

    def update(self, tick: EstimatorTick) -> None:
        # Scalars, in numpy's elementwise order: this runs at every control tick.
        g0, g1 = self.s.gamma
        sigma, h, lo, hi = self.s.sigma, self.h, self.s.lower, self.s.upper
        (sigma_v, sigma_w), (e_v, e_w) = tick.regressor, tick.velocity_error
        v, w = tick.measured.v, tick.measured.omega

        def step(theta, y0, y1, e):
            t0 = theta[0] + h * (g0 * y0 * e - sigma * theta[0])
            t1 = theta[1] + h * (g1 * y1 * e - sigma * theta[1])
            return min(max(t0, lo), hi), min(max(t1, lo), hi)

        self.theta_v = step(self.theta_v, sigma_v, v, e_v)
        self.theta_w = step(self.theta_w, sigma_w, w, e_w)
