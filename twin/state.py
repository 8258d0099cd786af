"""Named data every layer shares: the planar state of a robot, and time series with named columns. Pure."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from typing import NamedTuple

import numpy as np


class PlanarState(NamedTuple):
    """A planar robot's pose and body velocity at ``time_s`` [s]: x [m], y [m], theta [rad] (positive
    counter-clockwise), v [m/s] forward, omega [rad/s]. Ground truth, odometry, the reduced plant and
    what the controller reads are all this record.

    A NamedTuple, immutable like the frozen dataclass it was: several are made at every control tick, and
    a tuple is made in a third of a frozen dataclass's time (which sets each field through object.__setattr__)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    v: float = 0.0
    omega: float = 0.0
    time_s: float = 0.0

    @property
    def pose(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.theta)

    @property
    def velocity(self) -> tuple[float, float]:
        return (self.v, self.omega)


def float_rows(rows: Sequence[Sequence[float]], width: int) -> np.ndarray:
    """Rows of ``width`` numbers each (tuples, NamedTuples) as an (n, width) float array: what
    ``np.array(rows, dtype=float)`` gives, element for element (each converted by float(), None to NaN), in a
    third of its time on a run's 6,000 NamedTuple rows (numpy's shape discovery walks every row as a sequence;
    measured 13 ms against 4 ms). Numbers that do not make n rows of ``width`` are refused."""
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=float)
    if flat.size != len(rows) * width:
        raise ValueError(f"float_rows: {len(rows)} rows of {width} expected, got {flat.size} numbers")
    return flat.reshape(len(rows), width)


class Signals:
    """Time series whose columns have names: ``s["x"]`` or ``s.x`` is a column, ``s.array`` the (n, k) block.

    Only names index a Signals; rows and numpy go through ``s.array`` (``s.array[-1]`` is the last row).
    """

    __slots__ = ("names", "array")

    def __init__(self, names: tuple[str, ...], array: np.ndarray):
        array = np.asarray(array)
        if array.ndim != 2 or array.shape[1] != len(names):
            raise ValueError(f"Signals: {len(names)} names for an array of shape {array.shape}")
        object.__setattr__(self, "names", tuple(names))
        object.__setattr__(self, "array", array)

    @classmethod
    def zeros(cls, names: tuple[str, ...], n: int) -> Signals:
        return cls(names, np.zeros((n, len(names))))

    def _column(self, key) -> int:
        if not isinstance(key, str):
            # without this, numpy and iteration would read a Signals as a sequence through __getitem__
            raise TypeError(f"Signals are indexed by column name ({', '.join(self.names)}), got {key!r}: "
                            f"use .array for rows")
        try:
            return self.names.index(key)
        except ValueError:
            raise KeyError(f"no signal {key!r} (have: {', '.join(self.names)})") from None

    def __getitem__(self, key: str) -> np.ndarray:
        return self.array[:, self._column(key)]

    def __setitem__(self, key: str, value) -> None:
        self.array[:, self._column(key)] = value

    def __getattr__(self, name: str):
        if name in Signals.__slots__:
            raise AttributeError(name)
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def __len__(self) -> int:
        return self.array.shape[0]

    def items(self) -> Iterator[tuple[str, np.ndarray]]:
        return ((name, self[name]) for name in self.names)

    def __repr__(self) -> str:
        return f"Signals({', '.join(self.names)}; {self.array.shape[0]} samples)"


def yaw_of_quaternion(w: float, x: float, y: float, z: float) -> float:
    """The heading [rad] in (-pi, pi] of a unit quaternion (w, x, y, z): the rotation about the world's z axis
    of the body's x axis projected on the ground."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class Frame(NamedTuple):
    """A fixed transform of the robot (what /tf_static publishes): ``child``'s pose in ``parent``, position
    [m] and quaternion (w, x, y, z)."""

    parent: str
    child: str
    xyz_m: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]


class SensorTrace(NamedTuple):
    """What one sensor reported at each tick of a run: where it is published (its ROS topic, or None), the
    record type of its reading, and the readings as columns named by that record's fields."""

    topic: str | None
    reading: type
    signals: Signals
    """The reading's float fields, one column each."""
    arrays: dict[str, np.ndarray] = {}
    """The reading's array fields (a scan's ranges), each (ticks, length); never mutated, so the shared
    default is safe."""
    info: object = None
    """What a consumer needs besides the readings: a scan's :class:`~twin.robot.sensors.base.ScanGeometry`."""
