"""A record of commanded and measured velocities: what a ROS user logs from /cmd_vel and /odom.

Pure data plus the checks that make it identifiable. Columns, SI:
t [s], v_cmd [m/s], omega_cmd [rad/s], v [m/s], omega [rad/s].

Conventions (docs/identification.md):
- the command in row k is in force from t[k] until t[k+1] (zero-order hold);
- the measured velocity in row k is the odometry twist reported at t[k], i.e.
  the mean velocity over (t[k-1], t[k]] (measurement "mean"), or the
  instantaneous velocity at t[k] (measurement "instant").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from twin.errors import ConfigError

COLUMNS = ("t", "v_cmd", "omega_cmd", "v", "omega")
#: Each channel fits 2 parameters; the first sample only sets the initial state,
#: and a residual variance needs more residuals than parameters. 10 is a floor
#: below which no confidence interval means anything.
MIN_SAMPLES = 10


@dataclass(frozen=True)
class VelocityRecord:
    t: np.ndarray
    v_cmd: np.ndarray
    omega_cmd: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    source: str = "record"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        for name in COLUMNS:
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    def validate(self) -> None:
        """Raise ConfigError naming the column and the reason when the record cannot be identified."""
        where = self.source
        sizes = {name: getattr(self, name).size for name in COLUMNS}
        if len(set(sizes.values())) != 1:
            raise ConfigError(f"{where}: columns differ in length: {sizes}")
        for name in COLUMNS:
            values = getattr(self, name)
            if values.ndim != 1:
                raise ConfigError(f"{where}: column {name} must be one-dimensional")
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise ConfigError(f"{where}: column {name} has a non-finite value ({values[bad[0]]}) "
                                  f"at row {bad[0] + 1}")
        if self.n < MIN_SAMPLES:
            raise ConfigError(f"{where}: {self.n} samples are too few to identify four parameters "
                              f"(need at least {MIN_SAMPLES})")
        steps = np.diff(self.t)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            k = int(bad[0])
            raise ConfigError(f"{where}: column t must increase strictly; row {k + 2} has t = {self.t[k + 1]} "
                              f"after {self.t[k]}")
        for cmd, unit in (("v_cmd", "m/s"), ("omega_cmd", "rad/s")):
            values = getattr(self, cmd)[:-1]  # the last command acts on no sample
            if np.ptp(values) == 0.0:
                raise ConfigError(
                    f"{where}: column {cmd} is constant ({values[0]:g} {unit}) over the whole record: "
                    f"with no change in the command there is no transient, so delta1/delta2 (inertia) "
                    f"cannot be told from delta3/delta4 (gain)")

    def slice(self, start: int, stop: int) -> VelocityRecord:
        return VelocityRecord(*(getattr(self, c)[start:stop] for c in COLUMNS), source=self.source,
                              meta=dict(self.meta))
