"""Real logs that are not bags: a robot's commands and its measured motion, converted to a log that
``read_log`` reads (a ROS 1 or ROS 2 bag, or the two-stream CSV of twin/io/streamcsv.py).

Inputs, one file of commands and one of measured motion (or one file with both), in either order, each file's
kind found from its content (gzip by its magic bytes, then the header row or the columns; never the name):

- ``mrclam-commands``: whitespace columns t [s], v [m/s], omega [rad/s] (the UTIAS MRCLAM data set's
  ``RobotN_Odometry.dat``, which holds the commands sent);
- ``mrclam-groundtruth``: whitespace columns t, x [m], y [m], heading [rad] (``RobotN_Groundtruth.dat``);
- ``tum``: whitespace columns t x y z qx qy qz qw (the TUM trajectory format);
- ``commands-csv``: a CSV with t (or t_cmd), v_cmd, omega_cmd;
- ``velocities-csv``: a CSV with t, v, omega (measured velocities, odometry say);
- ``poses-csv``: a CSV with t, x, y and yaw (or theta), or the quaternion qx, qy, qz, qw (motion capture);
- ``streams-csv``: the two-stream CSV (stream, t, v, omega), commands and measurements each on its own clock;
- ``grid-csv``: the one-grid CSV (t, v_cmd, omega_cmd, v, omega), both streams on one clock.

CSV columns may carry their unit (t_s, v_m_s, omega_rad_s, x_m, yaw_rad, ...). A pose is the robot's base in a
z-up world (x forward); its velocities are the centred difference of :func:`twin.io.mrclam.centred_difference`,
what the MRCLAM logs have been read with, so the two routes give the same log. Such a velocity is a sample at
its instant (the mean over a window centred on it), so the converted log records the ``instant`` measurement
model; odometry velocities (a CSV's) record ``mean``, the interval since the previous one.

Each stream keeps its own timestamps, as the inputs stamp them: nothing is resampled onto one grid.
"""

from __future__ import annotations

import csv
import gzip
import io
import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

import numpy as np

from twin.errors import ConfigError, ParameterError
from twin.io.bags import CLOCK_GAP_S, FORMATS, write_log_bag
from twin.io.mrclam import HALF_WINDOW_S, centred_difference
from twin.io.streamcsv import parse_stream_csv, write_stream_csv
from twin.reduced.events import RobotLog, Stream
from twin.reduced.firstorder import MEASUREMENTS, Measurement

InputKind = Literal["mrclam-commands", "mrclam-groundtruth", "tum", "commands-csv", "velocities-csv", "poses-csv",
                    "streams-csv", "grid-csv"]
INPUT_KINDS: tuple[InputKind, ...] = get_args(InputKind)
#: What each kind is, as the error for an unknown file lists them.
KIND_TEXT: dict[InputKind, str] = {
    "mrclam-commands": "MRCLAM commands (t v omega, whitespace)",
    "mrclam-groundtruth": "MRCLAM ground truth (t x y heading, whitespace)",
    "tum": "TUM poses (t x y z qx qy qz qw, whitespace)",
    "commands-csv": "a CSV of commands (t,v_cmd,omega_cmd)",
    "velocities-csv": "a CSV of measured velocities (t,v,omega)",
    "poses-csv": "a CSV of poses (t,x,y,yaw or t,x,y,qx,qy,qz,qw)",
    "streams-csv": "the two-stream CSV (stream,t,v,omega)",
    "grid-csv": "the one-grid CSV (t,v_cmd,omega_cmd,v,omega)",
}
OUTPUT_SUFFIXES = (*FORMATS, ".csv")
#: The widest centred-difference window accepted [s]: beyond it the "velocity" is a mean over seconds.
MAX_HALF_WINDOW_S = 1.0
#: A pose whose body z axis tilts more than this from the world's is not a planar robot's base in a z-up world.
MAX_TILT_DEG = 30.0
#: The odometry's child frame in a converted bag: how ``read_log`` tells the measurement model (bags.py).
CHILD_FRAMES: dict[Measurement, str] = {"mean": "base_footprint", "instant": "base_link"}
#: CSV column names and the names they may also go by (a unit suffix, another usual name).
ALIASES = {
    "t": ("t", "t_s", "time", "time_s"), "t_cmd": ("t_cmd", "t_cmd_s"),
    "v_cmd": ("v_cmd", "v_cmd_m_s"), "omega_cmd": ("omega_cmd", "omega_cmd_rad_s"),
    "v": ("v", "v_m_s"), "omega": ("omega", "omega_rad_s"),
    "x": ("x", "x_m"), "y": ("y", "y_m"), "yaw": ("yaw", "yaw_rad", "theta", "theta_rad"),
    "qx": ("qx",), "qy": ("qy",), "qz": ("qz",), "qw": ("qw",),
}


@dataclass(frozen=True)
class PoseTrack:
    """Planar poses of the robot's base in a z-up world, at increasing instants."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray

    @property
    def n(self) -> int:
        return int(self.t_s.size)


@dataclass(frozen=True)
class LogInput:
    """One input file, read: its kind and what it holds, at the file's own times."""

    path: Path
    kind: InputKind
    rows: int
    """Data rows read."""
    repeats: int = 0
    """Rows dropped because their stamp repeats the one before (the first is kept; MRCLAM's files have some)."""
    commands: Stream | None = None
    velocities: Stream | None = None
    poses: PoseTrack | None = None
    measurement: Measurement | None = None
    """What the file says its velocities are (a two-stream CSV's header); None where it says nothing."""

    @property
    def holds(self) -> tuple[str, ...]:
        return tuple(name for name, part in (("commands", self.commands), ("measurements", self.velocities),
                                             ("measurements", self.poses)) if part is not None)

    def as_dict(self) -> dict:
        return {"path": str(self.path), "kind": self.kind, "rows": self.rows, "repeated_stamps_dropped": self.repeats,
                "holds": list(self.holds)}


@dataclass(frozen=True)
class Differentiation:
    """How poses became velocities: the centred difference over +/- ``half_window_s``."""

    half_window_s: float
    poses: int
    velocities: int
    """Poses with a full window inside the record, each giving one (v, omega); the first and last
    ``half_window_s`` give none."""

    @property
    def method(self) -> str:
        return (f"centred difference over +/-{1e3 * self.half_window_s:g} ms: displacement rotated into the body "
                f"frame at the centre pose, unwrapped heading (twin.io.mrclam.centred_difference)")

    def as_dict(self) -> dict:
        return {"method": self.method, "half_window_s": self.half_window_s, "poses": self.poses,
                "velocities": self.velocities}


@dataclass(frozen=True)
class ConvertedLog:
    """Commands and measured velocities from the inputs, each stream at its own instants (the inputs' times,
    not shifted), with the measurement model that fits them."""

    log: RobotLog
    measurement: Measurement
    measurement_reason: str
    inputs: tuple[LogInput, ...]
    differentiation: Differentiation | None = None
    pose: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    """x, y, heading at each measurement instant, for poses' logs (a bag's odometry carries them)."""

    def as_dict(self) -> dict:
        c, m = self.log.commands, self.log.measurements
        return {"inputs": [i.as_dict() for i in self.inputs], "commands": c.n, "measurements": m.n,
                "span_s": float(max(c.t_s[-1], m.t_s[-1]) - min(c.t_s[0], m.t_s[0])),
                "measurement": self.measurement, "measurement_reason": self.measurement_reason,
                "differentiation": self.differentiation.as_dict() if self.differentiation else None,
                "window_s": self.log.meta.get("window_s")}


# ------------------------------------------------------------------ reading one file
def _known() -> str:
    return "; ".join(f"{k}: {t}" for k, t in KIND_TEXT.items())


def _unknown(path: Path, why: str) -> ConfigError:
    return ConfigError(f"{path}: unknown log kind ({why}); twin convert knows {_known()}")


def _text(path: Path) -> str:
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError, zlib.error) as exc:
            raise ConfigError(f"{path}: not a readable gzip file ({exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise _unknown(path, "not a text file") from None
    if "\x00" in text:
        raise _unknown(path, "not a text file")
    return text


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _column(names: list[str], key: str) -> int | None:
    for alias in ALIASES[key]:
        if alias in names:
            return names.index(alias)
    return None


def _csv_kind(path: Path, names: list[str]) -> InputKind:
    if all(_is_number(n) for n in names):
        raise _unknown(path, "a CSV without a header row")
    has = {key for key in ALIASES if _column(names, key) is not None}
    if "stream" in names:
        return "streams-csv"
    time = "t" in has or "t_cmd" in has
    if time and {"v_cmd", "omega_cmd", "v", "omega"} <= has:
        return "grid-csv"
    if time and {"v_cmd", "omega_cmd"} <= has:
        return "commands-csv"
    if "t" in has and {"v", "omega"} <= has:
        return "velocities-csv"
    if "t" in has and {"x", "y"} <= has and ("yaw" in has or {"qx", "qy", "qz", "qw"} <= has):
        return "poses-csv"
    raise _unknown(path, f"a CSV with columns {', '.join(names)}")


def _columns_kind(path: Path, tokens: list[str], comments: str) -> InputKind:
    if not all(_is_number(t) for t in tokens):
        raise _unknown(path, f"a first row {' '.join(tokens)!r} that is neither numbers nor a CSV header")
    n = len(tokens)
    mrclam = "data fomat" in comments or "data format" in comments
    said = next((word for word in ("odometry", "groundtruth", "measurement", "barcode") if word in comments), None)
    if mrclam and said in ("measurement", "barcode"):
        raise _unknown(path, f"MRCLAM's {said} file: range and bearing to landmarks, not a robot's motion")
    by_columns: dict[int, InputKind] = {3: "mrclam-commands", 4: "mrclam-groundtruth", 8: "tum"}
    if n not in by_columns:
        raise _unknown(path, f"{n} whitespace columns")
    kind = by_columns[n]
    if mrclam and said is not None and (said == "odometry") != (kind == "mrclam-commands"):
        raise _unknown(path, f"{n} columns where its header says it is MRCLAM's {said} file")
    return kind


def detect_kind(path: str | Path, text: str | None = None) -> InputKind:
    """The kind of an input file, from its content (module docstring); a ConfigError naming the file and the
    kinds known otherwise."""
    path = Path(path)
    text = _text(path) if text is None else text
    comments = " ".join(line for line in text.splitlines() if line.lstrip().startswith("#")).lower()
    first = next((line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")), None)
    if first is None:
        raise _unknown(path, "no data rows")
    if "," in first:
        return _csv_kind(path, [name.strip() for name in next(csv.reader([first]))])
    return _columns_kind(path, first.split(), comments)


def _whitespace_table(path: Path, text: str, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows of a whitespace table and each row's line number."""
    lines = [k for k, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    try:
        data = np.loadtxt(io.StringIO(text), comments="#", ndmin=2)
    except ValueError as exc:
        raise ConfigError(f"{path}: {str(exc).splitlines()[0]}") from None
    if data.shape[1] != columns:
        raise ConfigError(f"{path}: expected {columns} columns, got {data.shape[1]}")
    return data, np.array(lines)


def _csv_table(path: Path, text: str, keys: Sequence[str | tuple[str, ...]]) -> tuple[np.ndarray, np.ndarray]:
    """The named columns of a CSV (a tuple: the first of those present) as floats, and each row's line number."""
    body = [(k, line) for k, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.lstrip().startswith("#")]
    names = [n.strip() for n in next(csv.reader([body[0][1]]))]
    index, shown = [], []
    for key in keys:
        options = key if isinstance(key, tuple) else (key,)
        found = next(((i, o) for o in options if (i := _column(names, o)) is not None), None)
        if found is None:
            raise ConfigError(f"{path}: column {options[0]} is missing (header has: {', '.join(names)})")
        index.append(found[0])
        shown.append(names[found[0]])
    values, lines = [], []
    for (number, _), row in zip(body[1:], csv.reader([line for _, line in body[1:]]), strict=True):
        out = []
        for i, name in zip(index, shown, strict=True):
            cell = row[i].strip() if i < len(row) else ""
            try:
                out.append(float(cell))
            except ValueError:
                raise ConfigError(f"{path}: line {number}, column {name}: not a number ({cell!r})") from None
        values.append(out)
        lines.append(number)
    if not values:
        raise ConfigError(f"{path}: a header row and no data rows")
    return np.array(values, dtype=float), np.array(lines)


def _clean(path: Path, data: np.ndarray, lines: np.ndarray, names: Sequence[str], *, what: str
           ) -> tuple[np.ndarray, np.ndarray, int]:
    """The rows with finite values and increasing times: a repeated stamp keeps its first row, a stamp that
    goes backwards is an error naming its line."""
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        k, j = map(int, bad[0])
        raise ConfigError(f"{path}: line {lines[k]}, column {names[j]}: {data[k, j]} (a log must hold finite values)")
    t = data[:, 0]
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise ConfigError(f"{path}: line {lines[k]}: the {what} time {t[k]:.9g} s goes backwards after "
                          f"{t[k - 1]:.9g} s")
    keep = np.r_[True, np.diff(t) > 0]
    return data[keep], lines[keep], int(np.count_nonzero(~keep))


def _quaternion_yaw(path: Path, q: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """Yaw of unit quaternions (qx, qy, qz, qw) of a base in a z-up world; an error for a pose that tilts
    further than MAX_TILT_DEG (a camera's optical frame, z forward, say)."""
    norm = np.linalg.norm(q, axis=1)
    if np.any(norm < 1e-9):
        k = int(np.flatnonzero(norm < 1e-9)[0])
        raise ConfigError(f"{path}: line {lines[k]}: the quaternion is zero")
    qx, qy, qz, qw = (q / norm[:, None]).T
    tilt = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (qx**2 + qy**2), -1.0, 1.0)))
    if np.any(tilt > MAX_TILT_DEG):
        k = int(np.argmax(tilt))
        raise ConfigError(f"{path}: line {lines[k]}: the body tilts {tilt[k]:.0f} deg from the world's z axis (more "
                          f"than {MAX_TILT_DEG:g}): twin convert reads planar poses of the robot's base in a z-up "
                          f"world (x forward); transform a camera's or another frame's poses first")
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy**2 + qz**2))


def read_input(path: str | Path) -> LogInput:
    """One input file: its kind (:func:`detect_kind`) and what it holds, checked (finite values, increasing
    times)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: input file not found")
    text = _text(path)
    kind = detect_kind(path, text)
    if kind == "streams-csv":
        table = parse_stream_csv(text, str(path))
        return LogInput(path, kind, table.commands.n + table.measurements.n, 0, table.commands, table.measurements,
                        measurement=table.measurement)
    if kind == "mrclam-commands":
        names = ("t", "v", "omega")
        data, lines = _whitespace_table(path, text, 3)
    elif kind == "mrclam-groundtruth":
        names = ("t", "x", "y", "heading")
        data, lines = _whitespace_table(path, text, 4)
    elif kind == "tum":
        names = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")
        data, lines = _whitespace_table(path, text, 8)
    elif kind == "commands-csv":
        names = (("t_cmd", "t"), "v_cmd", "omega_cmd")
        data, lines = _csv_table(path, text, names)
    elif kind == "velocities-csv":
        names = ("t", "v", "omega")
        data, lines = _csv_table(path, text, names)
    elif kind == "grid-csv":
        names = (("t", "t_cmd"), "v_cmd", "omega_cmd", "v", "omega")
        data, lines = _csv_table(path, text, names)
    else:  # poses-csv
        quaternion = _column([n.strip() for n in next(csv.reader([_first_row(text)]))], "yaw") is None
        names = ("t", "x", "y", "qx", "qy", "qz", "qw") if quaternion else ("t", "x", "y", "yaw")
        data, lines = _csv_table(path, text, names)
    rows = int(data.shape[0])
    shown = [n if isinstance(n, str) else n[0] for n in names]
    what = "command" if kind in ("mrclam-commands", "commands-csv") else "pose" if kind in (
        "mrclam-groundtruth", "tum", "poses-csv") else "sample"
    data, lines, repeats = _clean(path, data, lines, shown, what=what)
    t = data[:, 0]
    if kind in ("mrclam-commands", "commands-csv"):
        return LogInput(path, kind, rows, repeats, commands=Stream(t, data[:, 1], data[:, 2]))
    if kind == "velocities-csv":
        return LogInput(path, kind, rows, repeats, velocities=Stream(t, data[:, 1], data[:, 2]))
    if kind == "grid-csv":
        return LogInput(path, kind, rows, repeats, commands=Stream(t, data[:, 1], data[:, 2]),
                        velocities=Stream(t, data[:, 3], data[:, 4]))
    if kind == "tum":
        yaw = _quaternion_yaw(path, data[:, 4:8], lines)
    elif data.shape[1] == 7:
        yaw = _quaternion_yaw(path, data[:, 3:7], lines)
    else:
        yaw = data[:, 3]
    return LogInput(path, kind, rows, repeats, poses=PoseTrack(t, data[:, 1], data[:, 2], yaw))


def _first_row(text: str) -> str:
    return next(line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#"))


# ------------------------------------------------------------------ combining
def _one(inputs: Sequence[LogInput], what: str, attrs: tuple[str, ...]) -> LogInput:
    having = [i for i in inputs if any(getattr(i, a) is not None for a in attrs)]
    if len(having) > 1:
        a, b = having[:2]
        raise ConfigError(f"{a.path} ({a.kind}) and {b.path} ({b.kind}) both hold {what}: give one file of commands "
                          f"and one of measured motion (or one file with both)")
    if not having:
        given = ", ".join(f"{i.path} ({i.kind})" for i in inputs)
        need = ("the commands sent (MRCLAM's RobotN_Odometry.dat, a CSV with t,v_cmd,omega_cmd)" if what == "commands"
                else "the measured motion (poses: MRCLAM's RobotN_Groundtruth.dat, TUM, a CSV with t,x,y,yaw; or "
                     "velocities: a CSV with t,v,omega)")
        raise ConfigError(f"no {what} among the inputs ({given}): add {need}")
    return having[0]


def convert(paths: Sequence[str | Path], *, measurement: Measurement | None = None,
            half_window_s: float | None = None, start_s: float | None = None, end_s: float | None = None
            ) -> ConvertedLog:
    """A robot's log from its files (module docstring), in either order.

    ``measurement``: how the velocities were measured, instead of what the inputs imply (poses: instant; a
    two-stream CSV: its header's; other velocities: mean). ``half_window_s``: the centred difference's half
    window for poses (default HALF_WINDOW_S); only with poses. ``start_s``, ``end_s``: a window in seconds from
    the first command or measurement, as ``twin identify --start/--end`` count them (the velocities are
    differentiated before it is cut, and the command in force at its start is kept)."""
    if not paths:
        raise ParameterError("paths", "names no input file")
    if measurement is not None and measurement not in MEASUREMENTS:
        raise ParameterError("measurement", f"must be one of {', '.join(MEASUREMENTS)}, got {measurement!r}")
    if half_window_s is not None and not (math.isfinite(half_window_s) and 0.0 < half_window_s <= MAX_HALF_WINDOW_S):
        raise ParameterError("half_window_s", f"must be above 0 and at most {MAX_HALF_WINDOW_S:g} s, got "
                                              f"{half_window_s!r}")
    for name, value in (("start_s", start_s), ("end_s", end_s)):
        if value is not None and not (math.isfinite(value) and value >= 0.0):
            raise ParameterError(name, f"must be a finite number of seconds, at least 0, got {value!r}")
    if end_s is not None and not end_s > (start_s or 0.0):
        raise ParameterError("end_s", f"{end_s:g} s is not after the window's start ({start_s or 0.0:g} s)")
    resolved = [Path(p).resolve() for p in paths]
    if len(set(resolved)) < len(resolved):
        raise ConfigError(f"{paths[0]}: an input named twice")
    inputs = tuple(read_input(p) for p in paths)
    cmd = _one(inputs, "commands", ("commands",))
    meas = _one(inputs, "measurements", ("velocities", "poses"))
    differentiation, pose = None, None
    if meas.poses is not None:
        h = HALF_WINDOW_S if half_window_s is None else half_window_s
        p = meas.poses
        # on times from the first pose: differences of Unix stamps (1e9 s) would lose 1e-7 s to rounding
        centre, v, w = centred_difference(p.t_s - p.t_s[0], p.x_m, p.y_m, p.yaw_rad, h)
        if centre.size < 2:
            raise ConfigError(f"{meas.path}: {p.n} poses give {centre.size} velocities over +/-{1e3 * h:g} ms "
                              f"(a pose needs others on both sides within the window, and the record must be "
                              f"longer than it): widen the half window")
        velocities = Stream(p.t_s[centre], v, w)
        differentiation = Differentiation(h, p.n, int(centre.size))
        pose = (p.x_m[centre], p.y_m[centre], np.unwrap(p.yaw_rad)[centre])
        chosen, reason = "instant", "velocities from poses by a centred difference: a sample at its instant"
    else:
        if half_window_s is not None:
            raise ParameterError("half_window_s", f"differentiates poses, and {meas.path} ({meas.kind}) holds "
                                                  f"velocities, taken as they are")
        velocities = meas.velocities
        if meas.measurement is not None:
            chosen, reason = meas.measurement, "the file's header"
        else:
            chosen, reason = "mean", "velocities as odometry reports them (means since the previous one)"
    if measurement is not None:
        chosen, reason = measurement, "given"
    commands = cmd.commands
    gap = max(commands.t_s[0] - velocities.t_s[-1], velocities.t_s[0] - commands.t_s[-1])
    if gap > CLOCK_GAP_S:
        raise ConfigError(f"{cmd.path}'s commands ({commands.t_s[0]:.3f}..{commands.t_s[-1]:.3f} s) and "
                          f"{meas.path}'s measurements ({velocities.t_s[0]:.3f}..{velocities.t_s[-1]:.3f} s) do not "
                          f"overlap ({gap:.4g} s apart): the files are on different clocks")
    meta = {"format": "converted", "inputs": [str(i.path) for i in inputs], "measurement": chosen}
    log = RobotLog(commands, velocities, " + ".join(str(i.path) for i in inputs), timeout_s=None, meta=meta)
    if start_s is not None or end_s is not None:
        t0 = float(min(commands.t_s[0], velocities.t_s[0]))
        lo = 0.0 if start_s is None else start_s
        hi = math.inf if end_s is None else end_s
        windowed = log.window(t0 + lo, t0 + hi)
        span = float(max(commands.t_s[-1], velocities.t_s[-1])) - t0
        if windowed.measurements.n < 2 or windowed.commands.n < 1:
            raise ConfigError(f"the window {lo:g}..{hi:g} s holds {windowed.measurements.n} measurements and "
                              f"{windowed.commands.n} commands (the inputs span 0..{span:g} s)")
        if pose is not None:
            keep = (velocities.t_s >= t0 + lo) & (velocities.t_s <= t0 + hi)
            pose = tuple(a[keep] for a in pose)
        windowed.meta.update(window_s=[lo, None if hi == math.inf else hi])
        log = windowed
    return ConvertedLog(log, chosen, reason, inputs, differentiation, pose)


# ------------------------------------------------------------------ writing
def write_converted(converted: ConvertedLog, out: str | Path) -> Path:
    """The converted log as a bag (.bag, .mcap, .db3: commands on /cmd_vel, the velocities on /odom with the
    child frame that names the measurement model, CHILD_FRAMES) or the two-stream CSV (.csv, the model in its
    header). Written atomically; every check is made before anything is."""
    out = Path(out)
    if out.suffix not in OUTPUT_SUFFIXES:
        raise ParameterError("out", f"{out}: unknown log extension (expected {', '.join(OUTPUT_SUFFIXES)})")
    if out.is_dir():
        raise ParameterError("out", f"{out}: is a folder, expected a file name")
    if any(out.resolve() == i.path.resolve() for i in converted.inputs):
        raise ParameterError("out", f"{out}: is one of the inputs")
    log = converted.log
    if out.suffix == ".csv":
        notes = {"inputs": ", ".join(f"{i.path.name} ({i.kind})" for i in converted.inputs),
                 "measurement_reason": converted.measurement_reason}
        if converted.differentiation is not None:
            notes["differentiation"] = converted.differentiation.method
        return write_stream_csv(out, log.commands, log.measurements, converted.measurement, notes)
    first = min(log.commands.t_s[0], log.measurements.t_s[0])
    if first < 0:
        raise ConfigError(f"{out}: the inputs' times start at {first:.6g} s, before a bag's clock can (0, 1970): "
                          f"shift them, or write a .csv")
    return write_log_bag(log, out, child_frame=CHILD_FRAMES[converted.measurement], pose=converted.pose)


def convert_files(paths: Sequence[str | Path], out: str | Path, **options) -> tuple[ConvertedLog, Path]:
    """:func:`convert` the inputs and :func:`write_converted` them to ``out``."""
    out = Path(out)
    if out.suffix not in OUTPUT_SUFFIXES:  # before reading anything
        raise ParameterError("out", f"{out}: unknown log extension (expected {', '.join(OUTPUT_SUFFIXES)})")
    if any(out.resolve() == Path(p).resolve() for p in paths):
        raise ParameterError("out", f"{out}: is one of the inputs")
    converted = convert(paths, **options)
    return converted, write_converted(converted, out)
