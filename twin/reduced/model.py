"""The reduced (four-parameter) dynamic model of the paper, eq. (5) in its consistent form

    delta1 dv/dt = -delta3 v + v_d
    delta2 dw/dt = -delta4 w + w_d

plus the unicycle kinematics of eq. (3). Pure numerics: numpy only.

The input is held constant between samples (zero-order hold), so the exact
discretisation over an interval h is  v+ = a v + (1 - a) u / delta3  with
a = exp(-delta3 h / delta1).  Nothing here uses Euler steps.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from twin.errors import ConfigError
from twin.state import PlanarState

DELTA_KEYS = ("delta1", "delta2", "delta3", "delta4")
Channel = Literal["v", "omega"]
"""The reduced model's two independent channels: forward speed and yaw rate."""

Form = Literal["eq21", "eq5"]
"""How the four numbers are read. eq21 (the project's everywhere): delta2 dw/dt = -delta4 w + w_d, so the yaw
channel's time constant is delta2/delta4 and its gain 1/delta4. eq5, the paper's eq. (5) as printed with its
sign fixed: dw/dt = -delta4 w + w_d/delta2, so the time constant is 1/delta4 and the gain 1/(delta2 delta4).
The forward channel reads the same in both. One model, two parametrisations: delta4(eq5) = delta4(eq21)/delta2."""


@dataclass(frozen=True)
class Delta:
    """delta1 [s], delta2 [s], delta3 [-], delta4 [-] of the reduced model."""

    delta1: float
    delta2: float
    delta3: float
    delta4: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    def as_array(self) -> np.ndarray:
        return np.array([self.delta1, self.delta2, self.delta3, self.delta4], dtype=float)

    @classmethod
    def from_array(cls, values) -> Delta:
        v = [float(x) for x in values]
        return cls(*v)

    @classmethod
    def from_mapping(cls, mapping, where: str = "delta") -> Delta:
        if not isinstance(mapping, dict):
            raise ConfigError(f"{where}: must be a mapping with keys {', '.join(DELTA_KEYS)}")
        unknown = sorted(set(mapping) - set(DELTA_KEYS))
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: unknown key (expected {', '.join(DELTA_KEYS)})")
        values = []
        for key in DELTA_KEYS:
            if key not in mapping:
                raise ConfigError(f"{where}.{key}: missing")
            value = mapping[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{where}.{key}: must be a number, got {value!r}")
            values.append(float(value))
        delta = cls(*values)
        delta.validate(where)
        return delta

    def validate(self, where: str = "delta") -> None:
        for key, value in self.as_dict().items():
            if not math.isfinite(value) or value <= 0.0:
                raise ConfigError(f"{where}.{key}: must be a finite number > 0, got {value}")

    def in_form(self, form: Form) -> Delta:
        """These (eq21) parameters as the four numbers of ``form`` would print them."""
        if form == "eq21":
            return self
        return Delta(self.delta1, self.delta2, self.delta3, self.delta4 / self.delta2)

    @classmethod
    def from_form(cls, values, form: Form) -> Delta:
        """The eq21 parameters of four numbers printed in ``form``."""
        d1, d2, d3, d4 = (float(x) for x in values)
        return cls(d1, d2, d3, d4) if form == "eq21" else cls(d1, d2, d3, d4 * d2)

    @property
    def gain_v(self) -> float:
        """Steady speed per unit command, 1/delta3."""
        return 1.0 / self.delta3

    @property
    def gain_omega(self) -> float:
        """Steady yaw rate per unit command, 1/delta4."""
        return 1.0 / self.delta4

    @property
    def time_constant_v_s(self) -> float:
        """delta1 / delta3: the forward channel's time constant [s]."""
        return self.delta1 / self.delta3

    @property
    def time_constant_omega_s(self) -> float:
        """delta2 / delta4: the yaw channel's time constant [s]."""
        return self.delta2 / self.delta4


#: The paper's Table 2 means (labelled sigma1..sigma4 there), as printed (read as eq21 unless said otherwise).
PAPER_TABLE2_DELTA = Delta(3.47, 4.58, 0.87, 0.25)
#: Table 2's four identified values, one per start, as printed.
PAPER_TABLE2_STARTS = (Delta(4.09, 5.46, 0.97, 0.29), Delta(3.14, 4.06, 0.81, 0.24), Delta(3.14, 4.17, 0.83, 0.24),
                       Delta(3.49, 4.63, 0.85, 0.24))


def zoh_response(t: np.ndarray, u: np.ndarray, y0: float, tau_s: float, gain: float) -> np.ndarray:
    """Exact response of  tau dy/dt = -y + gain * u  to a zero-order-held input.

    ``u[k]`` is held over [t[k], t[k+1]); the sampling may be uneven. Returns y at
    every t[k], with y[0] = y0. For the reduced model tau = delta1/delta3 and
    gain = 1/delta3.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    a = np.exp(-np.diff(t) / tau_s)
    y = np.empty_like(t)
    y[0] = y0
    # A first-order recursion has no closed vectorised form for uneven a;
    # scipy.signal.lfilter needs constant coefficients, so loop in numpy scalars.
    yk = y0
    forced = (1.0 - a) * gain * u[:-1]
    for k in range(a.size):
        yk = a[k] * yk + forced[k]
        y[k + 1] = yk
    return y


def velocity_step(v: float, w: float, v_d: float, w_d: float, h: float, delta: Delta) -> tuple[float, float]:
    """Advance (v, w) by h seconds with (v_d, w_d) held: exact ZOH solution."""
    av = math.exp(-delta.delta3 * h / delta.delta1)
    aw = math.exp(-delta.delta4 * h / delta.delta2)
    return (av * v + (1.0 - av) * v_d / delta.delta3,
            aw * w + (1.0 - aw) * w_d / delta.delta4)


class ReducedPlant:
    """Eqs. (3) + (5) as a plant: exact ZOH velocities, pose integrated on fine substeps.

    Within each substep the pose follows the arc of the substep's mean v and w,
    which is exact for constant velocities and second order otherwise.
    """

    def __init__(self, delta: Delta, state: PlanarState | None = None, substep_s: float = 0.002):
        delta.validate("reduced.delta")
        self.delta = delta
        start = state or PlanarState()
        self._x, self._y, self._theta, self._v, self._omega = start.x, start.y, start.theta, start.v, start.omega
        self.substep_s = float(substep_s)
        self.time_s = 0.0

    @property
    def state(self) -> PlanarState:
        """The plant's pose and velocity now (a snapshot)."""
        return PlanarState(self._x, self._y, self._theta, self._v, self._omega, self.time_s)

    def advance(self, v_d: float, w_d: float, duration_s: float) -> PlanarState:
        n = max(1, int(round(duration_s / self.substep_s)))
        h = duration_s / n
        x, y, theta, v, w = self._x, self._y, self._theta, self._v, self._omega
        # velocity_step and arc_step written out, with the decay factors and the forced parts computed once per
        # call: the same arithmetic in the same order (bit-identical), without two calls and two exp per substep.
        delta = self.delta
        av = math.exp(-delta.delta3 * h / delta.delta1)
        aw = math.exp(-delta.delta4 * h / delta.delta2)
        forced_v = (1.0 - av) * v_d / delta.delta3
        forced_w = (1.0 - aw) * w_d / delta.delta4
        sin, cos = math.sin, math.cos
        for _ in range(n):
            v1 = av * v + forced_v
            w1 = aw * w + forced_w
            ds = 0.5 * (v + v1) * h
            dth = 0.5 * (w + w1) * h
            chord = ds if abs(dth) < 1e-9 else ds * sin(0.5 * dth) / (0.5 * dth)
            mid = theta + 0.5 * dth
            x, y, theta = x + chord * cos(mid), y + chord * sin(mid), theta + dth
            v, w = v1, w1
        self._x, self._y, self._theta, self._v, self._omega = x, y, theta, v, w
        self.time_s += duration_s
        return self.state


def arc_step(x: float, y: float, theta: float, ds: float, dtheta: float) -> tuple[float, float, float]:
    """Move a unicycle along the circular arc of length ds that turns by dtheta."""
    if abs(dtheta) < 1e-9:
        # sin(dθ/2)/(dθ/2) -> 1: the chord along the mean heading.
        chord = ds
    else:
        chord = ds * math.sin(0.5 * dtheta) / (0.5 * dtheta)
    mid = theta + 0.5 * dtheta
    return x + chord * math.cos(mid), y + chord * math.sin(mid), theta + dtheta
