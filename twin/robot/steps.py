"""Periods as whole numbers of physics steps: the one check every rate and delay of the twin goes through.

Every event of the twin (a sensor sample, a command's arrival, a controller tick, the firmware's loop) falls
on a physics step, so that chunks of native stepping end exactly on events and a run is the same however it
is cut into calls. A period that is not a whole number of steps is refused, naming the setting.
"""

from __future__ import annotations

from twin.errors import ConfigError

#: Slack of "whole", in steps: periods written in decimal (0.17 s at 2 ms) are not exact in binary.
WHOLE_TOLERANCE = 1e-6


def whole_steps(period_s: float, timestep_s: float, key: str, *, allow_zero: bool = False) -> int:
    """``period_s`` as a count of ``timestep_s`` physics steps; a ConfigError naming ``key`` unless whole and
    at least one step (or zero, with ``allow_zero``: a delay may be none)."""
    steps = period_s / timestep_s
    n = int(round(steps))
    if abs(steps - n) > WHOLE_TOLERANCE or n < (0 if allow_zero else 1):
        least = "zero or more" if allow_zero else "one or more"
        raise ConfigError(f"{key}: {period_s:g} s is not a whole number ({least}) of {timestep_s:g} s physics steps")
    return n


def rate_steps(rate_Hz: float, timestep_s: float, key: str) -> int:
    """The period of ``rate_Hz`` as whole physics steps (see :func:`whole_steps`)."""
    if not rate_Hz > 0:
        raise ConfigError(f"{key}: {rate_Hz:g} Hz is not a rate above zero")
    return whole_steps(1.0 / rate_Hz, timestep_s, key)
