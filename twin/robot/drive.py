"""What turns the firmware's target into wheel torques, per drive profile: a strategy with one Protocol.

- :class:`twin.robot.paper_drive.PaperPD`: the paper's PD velocity loop of Appendix 1, native in MuJoCo
  (twin/robot/build.py), stepped in chunks between events;
- :class:`twin.robot.firmware_drive.FirmwarePid`: the Kobuki firmware's per-wheel PID, one step at a time.

Both share :func:`solve_saturation`: a wheel whose terminal voltage would pass the battery's is driven by
the battery voltage instead, decided exactly on each physics step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from twin.robot.channel import Target

#: The saturation set is grown at most this many times per step: a wheel newly saturated changes the other's
#: acceleration through the chassis, which may saturate it too; two wheels need at most two rounds, the
#: third confirms.
SATURATION_ROUNDS = 3


@dataclass(frozen=True)
class DriveState:
    """Per-wheel terminal voltage [V], motor torque at the wheel [N m] and wheel speed [rad/s]."""

    voltage_left_V: float
    voltage_right_V: float
    torque_left_N_m: float
    torque_right_N_m: float
    wheel_speed_left_rad_s: float
    wheel_speed_right_rad_s: float
    saturated: bool


class Drive(Protocol):
    """A drive profile's wheel controller acting on a twin's :class:`~twin.robot.physics.Physics`."""

    #: The longest chunk of physics steps it can run between events (1: it acts on every step).
    max_chunk: int
    #: How many physics steps ran with a wheel saturated since reset.
    saturated_steps: int

    def reset(self) -> None:
        """Forget the controller's state and configure the model for a robot at rest (before mj_forward)."""

    def act_on(self, target: Target) -> None:
        """The firmware's new target, from now on."""

    def run(self, steps: int) -> None:
        """Advance the physics ``steps`` steps under the controller."""

    def state(self) -> DriveState:
        """The voltages, torques and wheel speeds now."""


def solve_saturation(volts_for: Callable[[np.ndarray], np.ndarray], saturated: np.ndarray,
                     limit_V: float) -> tuple[np.ndarray, np.ndarray]:
    """Which wheels saturate on this step, and their voltages: ``volts_for(saturated)`` configures the model
    for that set, runs mj_forward and returns the voltages the unsaturated wheels' controller then asks for;
    a wheel asking for more than ``limit_V`` joins the set, until none does (at most SATURATION_ROUNDS)."""
    for _ in range(SATURATION_ROUNDS):
        volts = volts_for(saturated)
        newly = (~saturated) & (np.abs(volts) > limit_V)
        if not newly.any():
            break
        saturated = saturated | newly
    return volts, saturated


def drive_state(voltage: tuple[float, float], wheel_speeds: tuple[float, float], limit_V: float,
                torque_per_volt: float, back_emf: float, saturated: bool) -> DriveState:
    """The record of the voltages (clipped to the battery), the torques they make and the wheel speeds."""
    # Scalar arithmetic (the same operations numpy did elementwise): this is read at every tick.
    ql, qr = wheel_speeds
    v0, v1 = voltage
    vl, vr = min(max(float(v0), -limit_V), limit_V), min(max(float(v1), -limit_V), limit_V)
    return DriveState(vl, vr, torque_per_volt * (vl - back_emf * ql), torque_per_volt * (vr - back_emf * qr), ql, qr,
                      saturated)
