"""Reference trajectories with analytic derivatives. Pure numerics.

Each reference is a planar curve p(t) with p', p'', p''' in closed form. From
them, without numerical differencing:

    theta_r = atan2(y', x') + k pi            (k = 1: driving backwards)
    v_r     = +/- |p'|                        (negative backwards)
    w_r     = (x' y'' - y' x'') / |p'|^2
    dv_r/dt = +/- (x' x'' + y' y'') / |p'|
    dw_r/dt = ((x' y''' - y' x''') |p'|^2 - 2 (x' y'' - y' x'')(x' x'' + y' y'')) / |p'|^4
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.schema import param
from twin.state import Signals


@dataclass(frozen=True)
class Reference:
    """The reference at one instant: pose [m, m, rad], velocities [m/s, rad/s], their rates."""

    x: float
    y: float
    theta: float
    v: float
    omega: float
    v_dot: float
    omega_dot: float


class Curve:
    """A planar curve with analytic derivatives; subclasses give p and its first three derivatives."""

    reverse: bool = False

    def derivatives(self, t: float) -> tuple[tuple[float, float], ...]:
        raise NotImplementedError

    def sample(self, t: float) -> Reference:
        (x, y), (dx, dy), (ddx, ddy), (d3x, d3y) = self.derivatives(t)
        speed2 = dx * dx + dy * dy
        if speed2 < 1e-18:
            raise ValueError(f"the reference stops at t = {t} s: heading undefined")
        speed = math.sqrt(speed2)
        cross = dx * ddy - dy * ddx
        dot = dx * ddx + dy * ddy
        sign = -1.0 if self.reverse else 1.0
        theta = math.atan2(dy, dx) + (math.pi if self.reverse else 0.0)
        omega = cross / speed2
        omega_dot = ((dx * d3y - dy * d3x) * speed2 - 2.0 * cross * dot) / (speed2 * speed2)
        return Reference(x, y, theta, sign * speed, omega, sign * dot / speed, omega_dot)

    def sample_many(self, t: np.ndarray) -> Signals:
        """x, y, theta (unwrapped), v, omega, v_dot, omega_dot at each t."""
        return stack([self.sample(float(tk)) for tk in t])


REFERENCE_SIGNALS = ("x", "y", "theta", "v", "omega", "v_dot", "omega_dot")


def stack(samples: list[Reference]) -> Signals:
    """References as named columns (REFERENCE_SIGNALS; SI units as in :class:`Reference`), heading unwrapped."""
    out = np.array([[s.x, s.y, s.theta, s.v, s.omega, s.v_dot, s.omega_dot] for s in samples])
    out[:, 2] = np.unwrap(out[:, 2])
    return Signals(REFERENCE_SIGNALS, out)


#: How far from the world origin a path may start [m]: well inside a lab, and far below where
#: float64 positions lose the tracking errors' 1e-6 m resolution.
ORIGIN_LIMIT_M = 1000.0


def _origin(axis: str):
    return param(0.0, low=-ORIGIN_LIMIT_M, high=ORIGIN_LIMIT_M, unit="m", doc=f"{axis} of the path's start")


def _reverse():
    return param(False, doc="drive the path backwards (k = 1 in eq. 12)")


@dataclass(frozen=True)
class _Periodic(Curve):
    """The fields the paper's curves share: a size, an angular rate and an origin."""

    radius_m: float = param(
        1.0, low=0.0, high=100.0, low_open=True, unit="m", doc="radius R (eq12, circle) or r (figure8)"
    )
    omega_rad_s: float = param(0.1, low=0.0, high=math.pi, low_open=True, unit="rad/s",
                               doc="angular rate of the parameter: the speed is R omega")
    x0_m: float = _origin("x")
    y0_m: float = _origin("y")
    reverse: bool = _reverse()


@dataclass(frozen=True)
class Eq12(_Periodic):
    """The paper's eq. (12) exactly as printed: x = x0 + R sin(w t), y = y0 + 2 w t. Not a circle."""

    def derivatives(self, t):
        R, w = self.radius_m, self.omega_rad_s
        s, c = math.sin(w * t), math.cos(w * t)
        return ((self.x0_m + R * s, self.y0_m + 2 * w * t), (R * w * c, 2 * w), (-R * w * w * s, 0.0),
                (-R * w**3 * c, 0.0))


@dataclass(frozen=True)
class Circle(_Periodic):
    """The circle the text describes: x = x0 + R sin(w t), y = y0 + R (1 - cos(w t)).

    Starts at (x0, y0) heading +x and turns left (w > 0) at speed R w.
    """

    def derivatives(self, t):
        R, w = self.radius_m, self.omega_rad_s
        s, c = math.sin(w * t), math.cos(w * t)
        return ((self.x0_m + R * s, self.y0_m + R * (1 - c)), (R * w * c, R * w * s), (-R * w * w * s, R * w * w * c),
                (-R * w**3 * c, -R * w**3 * s))


@dataclass(frozen=True)
class FigureEight(_Periodic):
    """x = x0 + r sin(2 w t), y = y0 + r (cos(w t) - 1) (the Martins toolbox's benchmark)."""

    def derivatives(self, t):
        r, w = self.radius_m, self.omega_rad_s
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        s1, c1 = math.sin(w * t), math.cos(w * t)
        return ((self.x0_m + r * s2, self.y0_m + r * (c1 - 1)), (2 * r * w * c2, -r * w * s1),
                (-4 * r * w * w * s2, -r * w * w * c1), (-8 * r * w**3 * c2, r * w**3 * s1))


@dataclass(frozen=True)
class Line(Curve):
    """A straight line from (x0, y0) along heading_rad at speed_m_s."""

    speed_m_s: float = param(0.2, low=0.0, high=2.0, low_open=True, unit="m/s", doc="speed along the line")
    heading_rad: float = param(0.0, low=-2 * math.pi, high=2 * math.pi, unit="rad", doc="direction of the line")
    x0_m: float = _origin("x")
    y0_m: float = _origin("y")
    reverse: bool = _reverse()

    def derivatives(self, t):
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        v = self.speed_m_s
        return ((self.x0_m + v * t * c, self.y0_m + v * t * s), (v * c, v * s), (0.0, 0.0), (0.0, 0.0))


TRAJECTORIES = {"eq12": Eq12, "circle": Circle, "figure8": FigureEight, "line": Line}


class Waypoints(Curve):
    """A smooth path through given points: a cubic spline in time (scipy's CubicSpline), with p', p'', p'''
    from the spline's own polynomial pieces, so the reference's rates are exact for the path it describes.

    Times: given per point, or the cumulative chord length over ``speed_m_s`` (the speed along the spline
    then varies a little around it). ``closed``: a periodic spline through the points and back to the
    first, so a lap joins smoothly. Beyond the last time the path is not defined: a scenario's duration
    must end within it.
    """

    def __init__(self, points, times_s=None, speed_m_s: float = 0.2, closed: bool = False, reverse: bool = False):
        from scipy.interpolate import CubicSpline

        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
            raise ValueError("waypoints: need at least three (x, y) points")
        if closed and not np.allclose(pts[0], pts[-1]):
            pts = np.vstack([pts, pts[:1]])
        if times_s is None:
            chord = np.hypot(*np.diff(pts, axis=0).T)
            if np.any(chord <= 0):
                raise ValueError("waypoints: two consecutive points coincide")
            times = np.concatenate([[0.0], np.cumsum(chord) / speed_m_s])
        else:
            times = np.asarray(times_s, dtype=float)
            if closed and times.size == pts.shape[0] - 1:
                raise ValueError("waypoints: a closed path with times needs a time for the return to the start")
            if times.shape != (pts.shape[0],) or np.any(np.diff(times) <= 0):
                raise ValueError("waypoints: times must increase, one per point")
        self.points, self.times_s, self.closed, self.reverse = pts, times, closed, reverse
        self.speed_m_s = speed_m_s
        self._spline = CubicSpline(times, pts, bc_type="periodic" if closed else "not-a-knot")
        self._d = [self._spline.derivative(k) for k in (1, 2, 3)]

    @property
    def duration_s(self) -> float:
        """How long the path lasts [s] (a closed path repeats after it)."""
        return float(self.times_s[-1] - self.times_s[0])

    def derivatives(self, t):
        if self.closed:
            t = self.times_s[0] + (t - self.times_s[0]) % self.duration_s
        p, d1, d2, d3 = self._spline(t), self._d[0](t), self._d[1](t), self._d[2](t)
        return tuple((float(a[0]), float(a[1])) for a in (p, d1, d2, d3))

    def __repr__(self) -> str:
        return f"Waypoints({len(self.points)} points, {self.duration_s:g} s, closed={self.closed})"
