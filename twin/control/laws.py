"""The paper's tracking controllers: kinematic (eqs. 8-10) and inverse dynamics (eq. 11). Pure numerics.

Conventions (docs/control.md): the robot's pose is (x, y, theta), the
reference's (x_r, y_r, theta_r); angles in rad, positive counter-clockwise.

Both kinematic laws return their output u_k = (u_kv, u_kw) *and its time
derivative*, which the dynamic controller needs. The derivative is analytic:
the chain rule through the error dynamics, evaluated with the measured
velocities (v, w) and the reference's analytic rates,

    de1/dt =  w e2 - v + v_r cos e3
    de2/dt = -w e1 + v_r sin e3
    de3/dt =  w_r - w

(Klancar's robot-frame errors). Nothing is differenced numerically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.control.interfaces import KinematicOutput, TickResult
from twin.control.trajectory import Reference
from twin.limits import KOBUKI_OMEGA_MAX_RAD_S, KOBUKI_V_MAX_M_S
from twin.reduced.model import Delta
from twin.state import PlanarState


def wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def robot_frame_errors(ref: Reference, m: PlanarState) -> tuple[float, float, float]:
    """Klancar's e1, e2, e3: the reference relative to the robot, in the robot's frame."""
    dx, dy = ref.x - m.x, ref.y - m.y
    c, s = math.cos(m.theta), math.sin(m.theta)
    return c * dx + s * dy, -s * dx + c * dy, wrap(ref.theta - m.theta)


def _gains(ref: Reference, zeta: float, b: float):
    """Eq. (10): k1 = k3 = 2 zeta w_n, k2 = b |v_r|, w_n = sqrt(w_r^2 + b v_r^2); and their rates."""
    wn = math.sqrt(ref.omega**2 + b * ref.v**2)
    wn_dot = (ref.omega * ref.omega_dot + b * ref.v * ref.v_dot) / wn if wn > 0 else 0.0
    k1 = 2.0 * zeta * wn
    k2 = b * abs(ref.v)
    return k1, k2, k1, 2.0 * zeta * wn_dot, b * sign(ref.v) * ref.v_dot, 2.0 * zeta * wn_dot


def klancar_law(ref: Reference, x, y, theta, v, omega, zeta: float, b: float, cos=math.cos, sin=math.sin):
    """Klancar's law on a pose and velocity, as scalars (``math``'s cos and sin) or as numpy arrays of many robots
    (numpy's): one body of arithmetic, so that a batch of variants (twin/batch) computes what the scalar law does,
    operation for operation. Returns (u_v, u_w, u_v_dot, u_w_dot)."""
    dx, dy = ref.x - x, ref.y - y
    c, s = cos(theta), sin(theta)
    e1, e2, e3 = c * dx + s * dy, -s * dx + c * dy, wrap(ref.theta - theta)
    k1, k2, k3, k1d, k2d, k3d = _gains(ref, zeta, b)
    sv = sign(ref.v)
    e1d = omega * e2 - v + ref.v * cos(e3)
    e2d = -omega * e1 + ref.v * sin(e3)
    e3d = ref.omega - omega
    u_v = ref.v * cos(e3) + k1 * e1
    u_w = ref.omega + k2 * sv * e2 + k3 * e3
    u_v_dot = ref.v_dot * cos(e3) - ref.v * sin(e3) * e3d + k1d * e1 + k1 * e1d
    u_w_dot = ref.omega_dot + sv * (k2d * e2 + k2 * e2d) + k3d * e3 + k3 * e3d
    return u_v, u_w, u_v_dot, u_w_dot


def paper_law(ref: Reference, x, y, theta, v, omega, zeta: float, b: float, cos=math.cos, sin=math.sin):
    """Eqs. (8)-(9) as printed (:class:`PaperAsPrinted`) on scalars or arrays, as :func:`klancar_law`."""
    dx, dy = ref.x - x, ref.y - y
    c, s = math.cos(ref.theta), math.sin(ref.theta)
    ex, ey, eth = c * dx + s * dy, -s * dx + c * dy, wrap(ref.theta - theta)
    # rates: d/dt of R(theta_r) (p_r - p), with p' = (v cos theta, v sin theta)
    ddx = ref.v * math.cos(ref.theta) - v * cos(theta)
    ddy = ref.v * math.sin(ref.theta) - v * sin(theta)
    exd = ref.omega * ey + c * ddx + s * ddy
    eyd = -ref.omega * ex - s * ddx + c * ddy
    ethd = ref.omega - omega
    k1, k2, k3, k1d, k2d, k3d = _gains(ref, zeta, b)
    sv = sign(ref.v)
    return (-k1 * ex, -sv * k2 * ey - k3 * eth,
            -(k1d * ex + k1 * exd), -sv * (k2d * ey + k2 * eyd) - (k3d * eth + k3 * ethd))


@dataclass(frozen=True)
class Klancar:
    """Klancar et al. 2005: v = v_r cos e3 + k1 e1,  w = w_r + k2 sign(v_r) e2 + k3 e3."""

    zeta: float
    b: float
    arrays = staticmethod(klancar_law)
    """The same law on arrays of robots (twin/batch)."""

    def __call__(self, ref: Reference, m: PlanarState) -> KinematicOutput:
        return KinematicOutput(*klancar_law(ref, m.x, m.y, m.theta, m.v, m.omega, self.zeta, self.b))


@dataclass(frozen=True)
class PaperAsPrinted:
    """Eqs. (8)-(9) exactly as printed: feedback only, with the printed signs.

    e = R(theta_r) (p_r - p) with R the rotation of eq. (8) by the reference's
    heading (the paper names the reference x(t) and the robot x_r(t)), then
    u_kv = -k1 e_x, u_kw = -sign(v_r) k2 e_y - k3 e_theta. There is no
    feed-forward, and with these signs the feedback pushes away from the
    reference; docs/control.md reports what that does.
    """

    zeta: float
    b: float
    arrays = staticmethod(paper_law)
    """The same law on arrays of robots (twin/batch)."""

    def __call__(self, ref: Reference, m: PlanarState) -> KinematicOutput:
        return KinematicOutput(*paper_law(ref, m.x, m.y, m.theta, m.v, m.omega, self.zeta, self.b))


KINEMATIC_MODES = {"klancar": Klancar, "paper": PaperAsPrinted}
"""The built-in kinematic laws by scenario name; each is constructed as law(zeta, b)."""


def regressors(u: KinematicOutput, m: PlanarState, k_v: float, k_omega: float) -> tuple[float, float]:
    """The theta terms of eq. (11): sigma = du_k/dt + k (u_k - measured)."""
    return u.v_dot + k_v * (u.v - m.v), u.omega_dot + k_omega * (u.omega - m.omega)


def inverse_dynamics(delta: Delta, sigma_v: float, sigma_w: float, m: PlanarState) -> tuple[float, float]:
    """Eq. (11): u_v = delta1 sigma_v + delta3 v, u_w = delta2 sigma_w + delta4 w.

    With sigma from ``regressors`` and the plant exactly delta1 dv/dt = -delta3 v + u_v, this makes
    d(u_kv - v)/dt = -k_v (u_kv - v): the velocity follows the kinematic law's output with time constant 1/k_v.
    """
    return delta.delta1 * sigma_v + delta.delta3 * m.v, delta.delta2 * sigma_w + delta.delta4 * m.omega


@dataclass(frozen=True)
class HeldCommand:
    """An open-loop controller (``controller.law: "twin.control.laws:HeldCommand"``): the same (v, omega) at
    every tick, whatever the reference and the pose. For step responses run as scenarios, where the
    reference only serves to measure the errors against."""

    v_m_s: float = 0.0
    omega_rad_s: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.v_m_s) and abs(self.v_m_s) <= KOBUKI_V_MAX_M_S):
            raise ValueError(f"v_m_s must be within +-{KOBUKI_V_MAX_M_S} m/s, got {self.v_m_s}")
        if not (math.isfinite(self.omega_rad_s) and abs(self.omega_rad_s) <= KOBUKI_OMEGA_MAX_RAD_S):
            raise ValueError(f"omega_rad_s must be within +-{KOBUKI_OMEGA_MAX_RAD_S:.4f} rad/s, got {self.omega_rad_s}")

    def tick(self, t_s: float, ref: Reference, measured: PlanarState,
             previous_command: tuple[float, float]) -> TickResult:
        out = KinematicOutput(self.v_m_s, self.omega_rad_s, 0.0, 0.0)
        return TickResult(out, (self.v_m_s, self.omega_rad_s), None)
