"""Upper and lower bounds on user inputs that no physical quantity sets, in one place.

Every duration and count a user gives is bounded, so that a typo (1e9 s) is an
error at the edge instead of a run that never ends or an allocation of
hundreds of GiB. The bounds are generous for the twin's use: an hour of
simulated time is 180 000 control ticks and about 1 GB of traces at 50 Hz.
"""

from __future__ import annotations

import math

KOBUKI_V_MAX_M_S = 0.7
"""The Kobuki's top linear speed [m/s] (turtlebot2-parameters.md, the base's specifications): the bound on
excitations, the ROS controller's commands and the viewer's sliders."""
KOBUKI_OMEGA_MAX_RAD_S = math.pi
"""The Kobuki's top yaw rate [rad/s] (180 deg/s, same source)."""

MAX_DURATION_S = 3600.0
"""Longest run, excitation or window [s]."""
KOBUKI_COMMAND_TIMEOUT_S = 0.6
"""How long a log's robot holds a command by default [s]: the Kobuki driver's cmd_vel timeout (the twin's own
is the MJCF's cmd_vel_timeout_s; kobuki-command-path.md). A log of another robot may say otherwise."""
MAX_COMMAND_TIMEOUT_S = MAX_DURATION_S
"""Longest command timeout a log may be read with [s]; longer is "for ever" (None)."""
MIN_IDENTIFICATION_DURATION_S = 2.0
"""Shortest twin excitation that identify accepts [s]: 10 time constants of the twin (0.18 s) and 100
odometry samples (measured: 3 s already recovers delta within 0.5 %)."""
MAX_SEED = 2**31 - 1
MAX_STARTS = 1000
MAX_WORKERS = 256
MAX_SWEEP_VARIANTS = 100_000
