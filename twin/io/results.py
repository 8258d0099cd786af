"""A tracking run's time series as one .npz file (written atomically), and back.

This is the machine-readable record of a run that the recorder, the figures
and any user script consume: t, the reference, both plants' poses,
velocities, measured values, commands and errors, the twin's drive telemetry
and body poses, and the metrics and metadata as JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.control.loop import DRIVE, ERRORS, POSE, VELOCITY
from twin.control.trajectory import REFERENCE_SIGNALS
from twin.errors import ConfigError
from twin.io.atomic import atomic_path
from twin.state import Signals

TRACE_FIELDS = ("pose", "velocity", "measured_pose", "measured_velocity", "kinematic", "command", "errors")


def save_npz(result, path: str | Path, extra_meta: dict | None = None) -> Path:
    """Each named series as an (n, k) array; its column names go into ``meta["signals"]``."""
    series = {"reference": result.reference}
    for plant, trace in result.plants.items():
        for name in TRACE_FIELDS:
            series[f"{plant}/{name}"] = getattr(trace, name)
        if trace.drive is not None:
            series[f"{plant}/drive"] = trace.drive
    for body, poses in result.body_poses.items():
        series[f"body/{body}"] = poses
    arrays = {"t": result.t, **{key: s.array if isinstance(s, Signals) else np.asarray(s) for key, s in series.items()}}
    meta = {
        "scenario": result.scenario.name,
        "scenario_file": str(result.scenario.path) if result.scenario.path else None,
        "scenario_raw": result.scenario.raw,
        "delta_used": result.delta_used.as_dict(),
        "delta_source": result.delta_source,
        "delta_analytic": result.delta_analytic.as_dict(),
        "provenance": result.provenance(),
        "results": result.results_dict(),
        "wall_s": result.wall_s,
        "signals": {key: list(s.names) for key, s in series.items() if isinstance(s, Signals)},
        **(extra_meta or {}),
    }
    arrays["meta"] = np.array(json.dumps(meta))
    # Uncompressed: float traces deflate by under a third (3.5 MB to 2.5 MB for 120 s), and zlib took
    # 0.19 s of a 1.8 s `twin run` for it, against 4 ms to write them plain. np.load reads both.
    with atomic_path(path, suffix=".npz") as tmp, open(tmp, "wb") as handle:
        np.savez(handle, **arrays)
    return Path(path)


#: Files written before the names were saved hold the same columns in this order.
_COLUMNS_OF_OLD_FILES = {"reference": REFERENCE_SIGNALS, "pose": POSE, "measured_pose": POSE, "velocity": VELOCITY,
                         "measured_velocity": VELOCITY, "kinematic": VELOCITY, "command": VELOCITY, "errors": ERRORS,
                         "drive": DRIVE}


@dataclass
class LoadedRun:
    """A saved run: arrays by name and the metadata."""

    arrays: dict[str, np.ndarray]
    meta: dict

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    def signals(self, key: str) -> Signals:
        """An array with its columns named, as it was saved (``run.signals("twin/pose").theta``)."""
        names = self.meta.get("signals", {}).get(key) or _COLUMNS_OF_OLD_FILES.get(key.rsplit("/", 1)[-1])
        if names is None:
            raise KeyError(f"{key}: no named signals saved under that key")
        return Signals(tuple(names), self.arrays[key])


def load_npz(path: str | Path) -> LoadedRun:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: result file not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # zipfile.BadZipFile, ValueError, OSError
        raise ConfigError(f"{path}: not a twin result file (.npz): {type(exc).__name__}") from None
    if "meta" not in arrays or "t" not in arrays:
        raise ConfigError(f"{path}: not a twin result file (no t or meta)")
    return LoadedRun(arrays, json.loads(str(arrays.pop("meta"))))
