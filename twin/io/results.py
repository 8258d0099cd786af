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

from twin.errors import ConfigError
from twin.io.atomic import atomic_path

TRACE_FIELDS = ("pose", "velocity", "measured_pose", "measured_velocity", "kinematic", "command", "errors")


def save_npz(result, path: str | Path, extra_meta: dict | None = None) -> Path:
    arrays = {"t": result.t, "reference": result.reference}
    for plant, trace in result.plants.items():
        for name in TRACE_FIELDS:
            arrays[f"{plant}/{name}"] = getattr(trace, name)
        if trace.drive is not None:
            arrays[f"{plant}/drive"] = trace.drive
    for body, poses in result.body_poses.items():
        arrays[f"body/{body}"] = poses
    meta = {
        "scenario": result.scenario.name,
        "scenario_file": str(result.scenario.path) if result.scenario.path else None,
        "scenario_raw": result.scenario.raw,
        "delta_used": result.delta_used.as_dict(),
        "delta_source": result.delta_source,
        "delta_analytic": result.delta_analytic.as_dict(),
        "results": result.results_dict(),
        "wall_s": result.wall_s,
        **(extra_meta or {}),
    }
    arrays["meta"] = np.array(json.dumps(meta))
    with atomic_path(path, suffix=".npz") as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **arrays)
    return Path(path)


@dataclass
class LoadedRun:
    """A saved run: arrays by name and the metadata."""

    arrays: dict[str, np.ndarray]
    meta: dict

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]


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
