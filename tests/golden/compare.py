"""How far one golden fingerprint is from another: used by tests/test_golden.py and bench/golden_spread.py.

Numbers are compared relative to the stored value; trace columns relative to the stored column's largest
magnitude (a trace's small values near a zero crossing carry no relative precision of their own). Both
scales are floored at ``FLOOR_SI``: every golden number is in SI units (m, rad, m/s, rad/s, V, A, s, %),
and below a micrometre or a microradian a value is rounding noise (the reduced plant's settled error is
5.7e-15 m, a straight path's reference acceleration 1e-18 m/s^2), whose relative change means nothing.
Booleans, strings and None must be equal: a flipped `regulated` is a different result, not a rounding.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np

#: The scale below which a golden number is taken as zero, in its SI unit (see the module docstring).
FLOOR_SI = 1e-6


class Difference(NamedTuple):
    path: str
    relative: float  # 0.0 equal, math.inf for a change of kind (a flag, a missing key, a zero that moved)
    now: object
    stored: object


def _leaves(tree: object, path: str = "") -> Iterator[tuple[str, object]]:
    if isinstance(tree, dict):
        for key in sorted(tree):
            yield from _leaves(tree[key], f"{path}/{key}" if path else str(key))
    elif isinstance(tree, list | tuple):
        for i, item in enumerate(tree):
            yield from _leaves(item, f"{path}[{i}]")
    else:
        yield path, tree


def _number(a: object, b: object) -> float:
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, int | float) or not isinstance(b, int | float):
        return 0.0 if a == b else math.inf
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(b), FLOOR_SI)


def number_differences(now: dict, stored: dict) -> list[Difference]:
    mine, theirs = dict(_leaves(now)), dict(_leaves(stored))
    out = []
    for path in sorted(set(mine) | set(theirs)):
        if path not in mine or path not in theirs:
            out.append(Difference(path, math.inf, mine.get(path), theirs.get(path)))
        else:
            out.append(Difference(path, _number(mine[path], theirs[path]), mine[path], theirs[path]))
    return out


def trace_differences(now: dict[str, np.ndarray], stored: dict[str, np.ndarray]) -> list[Difference]:
    out = []
    for key in sorted(set(now) | set(stored)):
        a, b = now.get(key), stored.get(key)
        if a is None or b is None or np.shape(a) != np.shape(b):
            out.append(Difference(key, math.inf, np.shape(a), np.shape(b)))
            continue
        a2, b2 = np.atleast_2d(np.asarray(a, float).T).T, np.atleast_2d(np.asarray(b, float).T).T
        for col in range(a2.shape[1]):
            x, y = a2[:, col], b2[:, col]
            if np.array_equal(x, y, equal_nan=True):
                rel = 0.0
            elif not np.array_equal(np.isnan(x), np.isnan(y)):
                rel = math.inf  # a NaN that appeared or went: nanmax would not see it
            else:
                scale = max(float(np.nanmax(np.abs(y))), FLOOR_SI) if np.isfinite(y).any() else FLOOR_SI
                gap = float(np.nanmax(np.abs(x - y)))
                rel = gap / scale if np.isfinite(gap) else math.inf
            out.append(Difference(f"{key}[:, {col}]", rel, None, None))
    return out


def worst(differences: list[Difference]) -> Difference:
    return max(differences, key=lambda d: d.relative, default=Difference("", 0.0, None, None))
