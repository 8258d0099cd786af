"""The per-tick arithmetic of a batch of twins, on arrays with one element per variant. Pure numerics.

Each function does the scalar code's operations in the scalar code's order (twin/robot/odometry.py,
twin/robot/physics.py, twin/reduced/adaptive.py), elementwise: float64 addition, multiplication, division and
square root are exact-rounded in numpy as in Python. numpy's sin, cos, arctan2 and remainder gave ``math``'s bits on
this machine, so each variant's numbers were the unbatched path's; on another CPU numpy may take other kernels, and
tests/test_batch.py holds the rows to the goldens' cross-CPU tolerance (docs/performance.md).
"""

from __future__ import annotations

import math

import numpy as np

from twin.reduced.adaptive import MartinsSettings, RLSSettings, _StateVariableFilter


def yaw_of_quaternions(w, x, y, z):
    """twin.state.yaw_of_quaternion on arrays."""
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def truth_velocities(yaw, qx, qy, qz, qw, vx, vy, wx, wy, wz):
    """Body-forward speed and world yaw rate of free joints (Physics.ground_truth on arrays)."""
    v = vx * np.cos(yaw) + vy * np.sin(yaw)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    return v, r20 * wx + r21 * wy + r22 * wz


def count_turns(yaw, last_yaw, turns):
    """Physics.track_turns on arrays: the turns after a chunk (a jump of more than pi is a wrap)."""
    jump = yaw - last_yaw
    return turns - (jump > math.pi) + (jump < -math.pi)


def arc_steps(x, y, theta, ds, dtheta):
    """twin.reduced.model.arc_step on arrays."""
    half = 0.5 * dtheta
    straight = np.abs(dtheta) < 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):
        chord = np.where(straight, ds, ds * np.sin(half) / np.where(straight, 1.0, half))
    mid = theta + half
    return x + chord * np.cos(mid), y + chord * np.sin(mid), theta + dtheta


class BatchOdometry:
    """twin.robot.odometry.WheelOdometry for every variant: encoder ticks into arcs at each packet."""

    def __init__(self, rad_per_tick, radius_left_m, radius_right_m, half_track_m, ticks_left, ticks_right,
                 x, y, theta, time_s: float = 0.0):
        self.rad_per_tick = np.asarray(rad_per_tick, float)
        self.radius_left_m, self.radius_right_m = np.asarray(radius_left_m, float), np.asarray(radius_right_m, float)
        self.half_track_m = np.asarray(half_track_m, float)
        self.ticks = (np.asarray(ticks_left, float), np.asarray(ticks_right, float))
        n = self.rad_per_tick.size
        self.x, self.y, self.theta = (np.array(np.broadcast_to(c, n), float) for c in (x, y, theta))
        self.v = np.zeros(n)
        self.omega = np.zeros(n)
        self.time_s = time_s

    def update(self, angle_left_rad, angle_right_rad, time_s: float) -> None:
        rad_per_tick = self.rad_per_tick
        left, right = np.floor(angle_left_rad / rad_per_tick), np.floor(angle_right_rad / rad_per_tick)
        last_left, last_right = self.ticks
        dl = (left - last_left) * rad_per_tick * self.radius_left_m
        dr = (right - last_right) * rad_per_tick * self.radius_right_m
        self.ticks = (left, right)
        ds = 0.5 * (dl + dr)
        dtheta = (dr - dl) / (2.0 * self.half_track_m)
        period = time_s - self.time_s
        self.x, self.y, self.theta = arc_steps(self.x, self.y, self.theta, ds, dtheta)
        if period > 0:
            self.v, self.omega = ds / period, dtheta / period
        self.time_s = time_s


class _BatchChannelRLS:
    """twin.reduced.adaptive._ChannelRLS on arrays: a variant below the excitation floor keeps its values."""

    def __init__(self, theta0, theta1, settings: RLSSettings, period_s: float):
        self.s = settings
        self.theta = (np.array(theta0, float), np.array(theta1, float))
        n = self.theta[0].size
        c = float(settings.initial_covariance)
        self._P = (np.full(n, c), np.zeros(n), np.zeros(n), np.full(n, c))
        # The scalar filter's own arithmetic steps arrays as they are (reset before its first step).
        self.fy = _StateVariableFilter(settings.filter_bandwidth_rad_s, period_s)
        self.fu = _StateVariableFilter(settings.filter_bandwidth_rad_s, period_s)
        self.started = False

    def update(self, u_prev, y) -> None:
        if not self.started:
            self.fy.reset(np.array(y, float))
            self.fu.reset(np.array(u_prev, float))
            self.started = True
        yf, dyf = self.fy.step(y)
        uf, _ = self.fu.step(u_prev)
        s = self.s
        on = ~(np.abs(dyf) + np.abs(yf) < s.excitation_floor)
        if not on.any():
            return
        lam = s.forgetting
        p00, p01, p10, p11 = self._P
        q0 = p00 * dyf + p01 * yf
        q1 = p10 * dyf + p11 * yf
        den = lam + (dyf * q0 + yf * q1)
        with np.errstate(all="ignore"):
            g0, g1 = q0 / den, q1 / den
        t0, t1 = self.theta
        err = uf - (dyf * t0 + yf * t1)
        n0, n1 = t0 + g0 * err, t1 + g1 * err
        n00, n01, n10, n11 = (p00 - g0 * q0) / lam, (p01 - g0 * q1) / lam, (p10 - g1 * q0) / lam, (p11 - g1 * q1) / lam
        trace = n00 + n11
        capped = trace > s.covariance_trace_max
        with np.errstate(all="ignore"):
            c = s.covariance_trace_max / trace
        n00, n01, n10, n11 = (np.where(capped, p * c, p) for p in (n00, n01, n10, n11))
        self._P = tuple(np.where(on, new, old) for new, old in zip((n00, n01, n10, n11), self._P, strict=False))
        lo, hi = s.lower, s.upper
        self.theta = (np.where(on, np.minimum(np.maximum(n0, lo), hi), t0),
                      np.where(on, np.minimum(np.maximum(n1, lo), hi), t1))


class BatchFixed:
    """A fixed delta per variant (FixedDelta on arrays). Each estimator's ``current()`` is (d1, d2, d3, d4)."""

    def __init__(self, delta1, delta2, delta3, delta4, period_s: float = 0.0):
        self._delta = tuple(np.array(d, float) for d in (delta1, delta2, delta3, delta4))

    def update(self, v, omega, previous_command, regressor, velocity_error) -> None:
        return None

    def current(self):
        return self._delta


class BatchRLS:
    """twin.reduced.adaptive.RecursiveLeastSquares on arrays."""

    def __init__(self, delta1, delta2, delta3, delta4, period_s: float, settings: RLSSettings | None = None):
        s = settings or RLSSettings()
        self.v = _BatchChannelRLS(delta1, delta3, s, period_s)
        self.w = _BatchChannelRLS(delta2, delta4, s, period_s)

    def update(self, v, omega, previous_command, regressor, velocity_error) -> None:
        self.v.update(previous_command[0], v)
        self.w.update(previous_command[1], omega)

    def current(self):
        return (self.v.theta[0], self.w.theta[0], self.v.theta[1], self.w.theta[1])


class BatchMartins:
    """twin.reduced.adaptive.MartinsAdaptive on arrays."""

    def __init__(self, delta1, delta2, delta3, delta4, period_s: float, settings: MartinsSettings | None = None):
        self.s = settings or MartinsSettings()
        self.h = period_s
        self.theta_v = (np.array(delta1, float), np.array(delta3, float))
        self.theta_w = (np.array(delta2, float), np.array(delta4, float))

    def update(self, v, omega, previous_command, regressor, velocity_error) -> None:
        g0, g1 = self.s.gamma
        sigma, h, lo, hi = self.s.sigma, self.h, self.s.lower, self.s.upper
        (sigma_v, sigma_w), (e_v, e_w) = regressor, velocity_error

        def step(theta, y0, y1, e):
            t0 = theta[0] + h * (g0 * y0 * e - sigma * theta[0])
            t1 = theta[1] + h * (g1 * y1 * e - sigma * theta[1])
            return np.minimum(np.maximum(t0, lo), hi), np.minimum(np.maximum(t1, lo), hi)

        self.theta_v = step(self.theta_v, sigma_v, v, e_v)
        self.theta_w = step(self.theta_w, sigma_w, omega, e_w)

    def current(self):
        return (self.theta_v[0], self.theta_w[0], self.theta_v[1], self.theta_w[1])


ESTIMATORS = {"fixed": BatchFixed, "rls": BatchRLS, "martins": BatchMartins}
"""The batch's estimators by the sweep's adaptation names (and ``fixed``)."""
