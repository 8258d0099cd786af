"""Exact zero-order-hold simulation of  tau dy/dt = -y + K u  and its parameter sensitivities.

Pure numerics (numpy, scipy.signal). The input u[k] is held over
[t[k], t[k+1]); sampling may be uneven. Two measurement models:

- ``"instant"``: y is sampled at t[k];
- ``"mean"``: y[k+1] is the mean of y over (t[k], t[k+1]] -- what odometry
  reports, a displacement divided by its period.

For even sampling the recursion is a constant-coefficient filter
(``scipy.signal.lfilter``); for uneven sampling it is evaluated in closed form
block by block (cumulative products of the per-interval decay), so neither
path loops in Python.
"""

from __future__ import annotations

import math
from typing import Literal, get_args

import numpy as np
from scipy.signal import lfilter

Measurement = Literal["mean", "instant"]
MEASUREMENTS: tuple[Measurement, ...] = get_args(Measurement)
_BLOCK_DECAY = 40.0  # e-folds per block in the uneven path: exp(40) keeps full double precision
_MAX_BLOCKS = 64  # beyond this many blocks the Python loop costs more than a prefix scan
#: Steps equal to this relative tolerance count as even sampling: np.arange and
#: recorded clocks jitter at 1e-15..1e-12, which would change y by as little.
_EVEN_TOLERANCE = 1e-9


def ltv_first_order(a: np.ndarray, f: np.ndarray, x0: float) -> np.ndarray:
    """x[k+1] = a[k] x[k] + f[k] for k = 0..n-1, with x[0] = x0. Returns x[0..n].

    Constant a goes through lfilter; varying a through the closed form
    x[k] = P[k] (x[s] + sum_{j<k} f[j] / P[j+1]), P the product of a over the block.
    """
    a = np.asarray(a, dtype=float)
    f = np.asarray(f, dtype=float)
    n = a.size
    out = np.empty(n + 1)
    out[0] = x0
    if n == 0:
        return out
    if a[0] == a[-1] and np.all(a == a[0]):
        y, _ = lfilter([1.0], [1.0, -a[0]], f, zi=[a[0] * x0])
        out[1:] = y
        return out
    with np.errstate(divide="ignore"):
        log_a = np.log(a)
    if -log_a.sum() > _MAX_BLOCKS * _BLOCK_DECAY:
        # Fast decay (a time constant far below the sampling): the blocks would be a few samples each and
        # the loop below would run in Python; a prefix scan over the affine maps is O(n log n) in numpy.
        out[1:] = _affine_scan(a, f, float(x0))
        return out
    # One cumulative sum of log a; each block's log P is a difference of it. The sum stays below
    # _MAX_BLOCKS * _BLOCK_DECAY e-folds here (the scan takes the rest), so the differences keep
    # better than 1e-12 relative precision.
    total = np.cumsum(log_a)
    start, x = 0, float(x0)
    while start < n:
        base = total[start - 1] if start else 0.0
        stop = int(np.searchsorted(-(total[start:] - base), _BLOCK_DECAY, side="right")) + 1
        stop = min(max(stop, 1), n - start)
        L = total[start:start + stop] - base  # log P[k+1] for k = start..start+stop-1
        weighted = np.cumsum(f[start:start + stop] * np.exp(-L))
        block = np.exp(L) * (x + weighted)
        out[start + 1:start + stop + 1] = block
        x = float(block[-1])
        start += stop
    return out


def _affine_scan(a: np.ndarray, f: np.ndarray, x0: float) -> np.ndarray:
    """x[1..n] of x[k+1] = a[k] x[k] + f[k], by a Hillis-Steele scan of the maps x -> a x + f (each pass
    composes every map with the one 2^p before it). Products of a only shrink, so nothing overflows."""
    A, F = a.copy(), f.copy()
    shift = 1
    while shift < A.size:
        F[shift:] = A[shift:] * F[:-shift] + F[shift:]
        A[shift:] = A[shift:] * A[:-shift]
        shift *= 2
    return A * x0 + F


def _steps(t: np.ndarray) -> np.ndarray:
    h = np.diff(t)
    mean = h.mean()
    if np.ptp(h) <= _EVEN_TOLERANCE * mean:
        return np.full(h.size, mean)
    return h


def simulate(t: np.ndarray, u: np.ndarray, tau: float, gain: float, y0: float,
             measurement: Measurement = "mean", sensitivities: bool = False):
    """Outputs at t[1:] (the first sample only sets the initial state).

    Returns y (n-1,) and, with ``sensitivities``, dy/dtau and dy/dgain.
    ``y0`` is the instantaneous value at t[0].
    """
    if measurement not in MEASUREMENTS:
        raise ValueError(f"measurement must be one of {MEASUREMENTS}, got {measurement!r}")
    h = _steps(np.asarray(t, dtype=float))
    u = np.asarray(u, dtype=float)[:-1]
    if h[0] == h[-1] and h[0] == h[h.size // 2] and np.all(h == h[0]):
        return _simulate_even(float(h[0]), u, tau, gain, y0, measurement, sensitivities)
    a = np.exp(-h / tau)
    forced = (1.0 - a) * gain * u
    x = ltv_first_order(a, forced, y0)          # instantaneous state at t[0..n-1]
    da_dtau = a * h / tau**2
    if measurement == "instant":
        y = x[1:]
        if not sensitivities:
            return y
        # dx/dtau: s[k+1] = a s[k] + da (x[k] - gain u[k])
        s_tau = ltv_first_order(a, da_dtau * (x[:-1] - gain * u), 0.0)[1:]
        s_gain = ltv_first_order(a, (1.0 - a) * u, 0.0)[1:]
        return y, s_tau, s_gain
    # Mean over the interval of  y(s) = y_ss + (x_k - y_ss) exp(-s/tau):
    c = tau / h * (1.0 - a)
    ss = gain * u
    xk = x[:-1]
    y = ss + (xk - ss) * c
    if not sensitivities:
        return y
    dc_dtau = c / tau - (tau / h) * da_dtau
    sx_tau = ltv_first_order(a, da_dtau * (xk - ss), 0.0)[:-1]
    sx_gain = ltv_first_order(a, (1.0 - a) * u, 0.0)[:-1]
    dy_dtau = sx_tau * c + (xk - ss) * dc_dtau
    dy_dgain = u * (1.0 - c) + sx_gain * c
    return y, dy_dtau, dy_dgain


def _states(a: float, forced: np.ndarray, x0: float) -> np.ndarray:
    """x[0..n] of x[k+1] = a x[k] + forced[k]."""
    out = np.empty(forced.size + 1)
    out[0] = x0
    out[1:], _ = lfilter(_ONE, [1.0, -a], forced, zi=[a * x0])
    return out


_ONE = np.ones(1)


def _simulate_even(h, u, tau, gain, y0, measurement, sensitivities):
    """The same as simulate() for constant steps, with scalar coefficients (the hot path of the fit)."""
    a = math.exp(-h / tau)
    da = a * h / tau**2
    ss = gain * u
    x = _states(a, (1.0 - a) * ss, y0)
    if measurement == "instant":
        if not sensitivities:
            return x[1:]
        s_tau = _states(a, da * (x[:-1] - ss), 0.0)[1:]
        s_gain = _states(a, (1.0 - a) * u, 0.0)[1:]
        return x[1:], s_tau, s_gain
    c = tau / h * (1.0 - a)
    xk = x[:-1]
    dev = xk - ss
    y = ss + dev * c
    if not sensitivities:
        return y
    dc = c / tau - (tau / h) * da
    sx_tau = _states(a, da * dev, 0.0)[:-1]
    sx_gain = _states(a, (1.0 - a) * u, 0.0)[:-1]
    return y, sx_tau * c + dev * dc, u * (1.0 - c) + sx_gain * c
