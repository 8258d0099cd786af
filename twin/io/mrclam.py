"""The UTIAS MRCLAM data set's logs of real differential-drive robots (iRobot Create) as robot logs and bags.

Leung, Halpern, Barfoot and Liu, "The UTIAS multi-robot cooperative localization and mapping dataset",
IJRR 30(8), 2011; data set 7, robots 1-3 (shared/data/mrclam/README.md). Each robot has the commands it was
sent (time, v, omega; the data set calls the file "odometry") and its Vicon pose (time, x, y, heading),
each on its own irregular ~65 Hz clock. The measured velocity is the Vicon pose's centred difference over
about +/- ``HALF_WINDOW_S`` (a mean over ~0.1 s around the instant: the "instant" measurement model).
"""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np

from twin.errors import ConfigError
from twin.reduced.events import RobotLog, Stream

HALF_WINDOW_S = 0.05


def _read_columns(path: Path, columns: int) -> np.ndarray:
    if not path.is_file():
        raise ConfigError(f"{path}: MRCLAM file not found")
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as handle:
        data = np.loadtxt(handle, comments="#")
    if data.ndim != 2 or data.shape[1] != columns:
        raise ConfigError(f"{path}: expected {columns} columns, got {data.shape}")
    return data


def centred_difference(t: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
                       half_window_s: float = HALF_WINDOW_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indices of the centre poses, v, omega) at the poses whose +/- window lies inside the record: for the pose
    at t_k, the first pose at or after t_k - h (lo) and the last at or before t_k + h (hi);
    v = ((x_hi - x_lo) cos theta_k + (y_hi - y_lo) sin theta_k) / (t_hi - t_lo), the displacement rotated into
    the body frame at the centre, and omega = (theta_hi - theta_lo) / (t_hi - t_lo) on the unwrapped heading.
    ``t`` increasing."""
    theta = np.unwrap(theta)
    lo = np.searchsorted(t, t - half_window_s)
    hi = np.searchsorted(t, t + half_window_s, side="right") - 1
    ok = (t - half_window_s >= t[0]) & (t + half_window_s <= t[-1]) & (hi > lo)
    lo, hi, centre = lo[ok], hi[ok], np.flatnonzero(ok)
    dt = t[hi] - t[lo]
    v = ((x[hi] - x[lo]) * np.cos(theta[centre]) + (y[hi] - y[lo]) * np.sin(theta[centre])) / dt
    omega = (theta[hi] - theta[lo]) / dt
    return centre, v, omega


def pose_velocities(t: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
                    half_window_s: float = HALF_WINDOW_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, v, omega) at the poses whose +/- window lies inside the record: the centred difference of the pose
    (:func:`centred_difference`), v along the heading at the centre."""
    centre, v, omega = centred_difference(t, x, y, theta, half_window_s)
    return t[centre], v, omega


def read_mrclam(folder: str | Path, robot: int, *, start_s: float = 0.0, duration_s: float | None = None) -> RobotLog:
    """Robot ``robot`` (1-3) of data set 7: commands and Vicon-derived velocities, seconds from the first command.

    The robot's own command timeout is unknown; commands are held to the next one (timeout None)."""
    folder = Path(folder)
    cmd = _read_columns(folder / f"ds7_robot{robot}_commands.dat.gz", 3)
    truth = _read_columns(folder / f"ds7_robot{robot}_groundtruth.dat.gz", 4)
    t0 = cmd[0, 0]
    t_cmd = cmd[:, 0] - t0
    t_g = truth[:, 0] - t0
    # the files repeat a few stamps; keep the first of each
    keep_c = np.r_[True, np.diff(t_cmd) > 0]
    keep_g = np.r_[True, np.diff(t_g) > 0]
    cmd, t_cmd = cmd[keep_c], t_cmd[keep_c]
    truth, t_g = truth[keep_g], t_g[keep_g]
    t_m, v, w = pose_velocities(t_g, truth[:, 1], truth[:, 2], truth[:, 3])
    end = np.inf if duration_s is None else start_s + duration_s
    log = RobotLog(Stream(t_cmd, cmd[:, 1], cmd[:, 2]), Stream(t_m, v, w), f"MRCLAM ds7 robot {robot}", timeout_s=None,
                   meta={"path": str(folder), "format": "mrclam", "cmd_topic": None, "odom_topic": None,
                         "time_source": "the data set's own stamps", "robot": robot, "kobuki_odometry": False,
                         "poses": (t_g, truth[:, 1], truth[:, 2], truth[:, 3])})
    return log.window(start_s, end) if (start_s or duration_s is not None) else log
