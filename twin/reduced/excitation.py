"""Excitation signals for (v_d, omega_d), sampled at the command rate. Pure numerics.

Kinds: ``steps`` (random levels held for random times), ``prbs`` (a maximum-
length binary sequence, scipy.signal.max_len_seq), ``multisine`` (Schroeder-
phased sines over a band) and ``chirp`` (scipy.signal.chirp). Every kind is
deterministic for a seed, and stays within the amplitudes given, which must lie
inside the Kobuki's limits (0.7 m/s, pi rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from scipy.signal import chirp, max_len_seq

from twin.errors import ConfigError
from twin.limits import KOBUKI_OMEGA_MAX_RAD_S, KOBUKI_V_MAX_M_S

ExcitationKind = Literal["steps", "prbs", "multisine", "chirp"]
KINDS: tuple[ExcitationKind, ...] = get_args(ExcitationKind)
V_LIMIT_M_S, OMEGA_LIMIT_RAD_S = KOBUKI_V_MAX_M_S, KOBUKI_OMEGA_MAX_RAD_S


@dataclass(frozen=True)
class ExcitationSpec:
    kind: ExcitationKind = "multisine"
    duration_s: float = 60.0
    seed: int = 0
    rate_Hz: float = 50.0
    v_amplitude_m_s: float = 0.3
    omega_amplitude_rad_s: float = 1.5
    v_offset_m_s: float = 0.0
    band_Hz: tuple[float, float] = (0.05, 3.0)
    """Frequency band of multisine and chirp; the inverse of its upper end sets the
    shortest hold of steps and the clock of prbs."""

    def validate(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"excitation.kind: must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if not self.duration_s > 0:
            raise ConfigError(f"excitation.duration_s: must be > 0, got {self.duration_s}")
        if not self.rate_Hz > 0:
            raise ConfigError(f"excitation.rate_Hz: must be > 0, got {self.rate_Hz}")
        if abs(self.v_offset_m_s) + self.v_amplitude_m_s > V_LIMIT_M_S or self.v_amplitude_m_s <= 0:
            raise ConfigError(f"excitation.v_amplitude_m_s: offset + amplitude must be in (0, {V_LIMIT_M_S}] m/s, "
                              f"got {self.v_offset_m_s} + {self.v_amplitude_m_s}")
        if not 0 < self.omega_amplitude_rad_s <= OMEGA_LIMIT_RAD_S:
            raise ConfigError(f"excitation.omega_amplitude_rad_s: must be in (0, pi], got {self.omega_amplitude_rad_s}")
        lo, hi = self.band_Hz
        if not 0 < lo < hi <= self.rate_Hz / 2:
            raise ConfigError(f"excitation.band_Hz: must satisfy 0 < low < high <= rate/2, got {self.band_Hz}")


def _unit(kind: ExcitationKind, t: np.ndarray, rng: np.random.Generator, band: tuple[float, float],
          rate: float) -> np.ndarray:
    """A signal in [-1, 1]."""
    lo, hi = band
    if kind == "steps":
        shortest = 1.0 / hi
        holds = rng.uniform(shortest, 10 * shortest, size=int(t[-1] / shortest) + 2)
        edges = np.cumsum(holds)
        levels = rng.uniform(-1.0, 1.0, size=edges.size + 1)
        return levels[np.searchsorted(edges, t, side="right")]
    if kind == "prbs":
        clock = 1.0 / hi
        nbits = max(4, int(math.ceil(math.log2(t[-1] / clock + 2))))
        seq = max_len_seq(nbits, state=rng.integers(0, 2, size=nbits) | (np.arange(nbits) == 0))[0]
        return 2.0 * seq[(t / clock).astype(int) % seq.size] - 1.0
    if kind == "multisine":
        n = 24
        freqs = np.geomspace(lo, hi, n)
        phases = -np.pi * np.arange(1, n + 1) * np.arange(n) / n + rng.uniform(0, 2 * np.pi)  # Schroeder
        x = np.sin(2 * np.pi * freqs[None, :] * t[:, None] + phases[None, :]).sum(axis=1)
        return x / np.max(np.abs(x))
    if kind == "chirp":
        return chirp(t, f0=lo, t1=t[-1], f1=hi, method="logarithmic", phi=rng.uniform(0, 360))
    raise ConfigError(f"excitation.kind: unknown {kind!r}")


def generate(spec: ExcitationSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, v_cmd, omega_cmd) at the command rate, from t = 0 to duration (inclusive)."""
    spec.validate()
    n = int(round(spec.duration_s * spec.rate_Hz)) + 1
    t = np.arange(n) / spec.rate_Hz
    rng = np.random.default_rng(spec.seed)
    v = spec.v_offset_m_s + spec.v_amplitude_m_s * _unit(spec.kind, t, rng, spec.band_Hz, spec.rate_Hz)
    w = spec.omega_amplitude_rad_s * _unit(spec.kind, t, rng, spec.band_Hz, spec.rate_Hz)
    return t, v, w
