"""A user's own kinematic law, plugged into a scenario by import path (``controller.law: "kanayama:Kanayama"``).

Kanayama et al. 1990 (shared/reference/literature.md):
    v = v_r cos e3 + Kx e1,    w = w_r + v_r (Ky e2 + Kth sin e3),
with Klancar's robot-frame errors e1, e2, e3. The inverse-dynamics law also needs the command's
time derivative, so the law returns it too, through the error dynamics (twin/control/laws.py's docstring).
Any class with ``__call__(ref, measured) -> KinematicOutput`` fits twin.control.interfaces.KinematicLaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.control.interfaces import KinematicOutput
from twin.control.laws import robot_frame_errors


@dataclass(frozen=True)
class Kanayama:
    Kx: float = 1.0
    """Gain on the along-track error [1/s]."""
    Ky: float = 20.0
    """Gain on the cross-track error [1/m^2]."""
    Kth: float = 4.0
    """Gain on the heading error [1/m]."""

    def __call__(self, ref, m) -> KinematicOutput:
        e1, e2, e3 = robot_frame_errors(ref, m)
        e1d = m.omega * e2 - m.v + ref.v * math.cos(e3)
        e2d = -m.omega * e1 + ref.v * math.sin(e3)
        e3d = ref.omega - m.omega
        v = ref.v * math.cos(e3) + self.Kx * e1
        w = ref.omega + ref.v * (self.Ky * e2 + self.Kth * math.sin(e3))
        v_dot = ref.v_dot * math.cos(e3) - ref.v * math.sin(e3) * e3d + self.Kx * e1d
        w_dot = (ref.omega_dot + ref.v_dot * (self.Ky * e2 + self.Kth * math.sin(e3))
                 + ref.v * (self.Ky * e2d + self.Kth * math.cos(e3) * e3d))
        return KinematicOutput(v, w, v_dot, w_dot)
