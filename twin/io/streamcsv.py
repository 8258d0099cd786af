"""The two-stream CSV: a robot's commands and its measured velocities in one text file, each on its own clock.

What ``twin convert --out LOG.csv`` writes, and what ``read_log`` (twin/io/bags.py) reads beside the bags and
the one-grid CSV (t,v_cmd,omega_cmd,v,omega: one clock for both, which shifts a command to the measurement
instant after it)::

    # twin two-stream log (twin convert)
    # measurement: instant
    stream,t,v,omega
    command,1248446188.323000000,0.086,-0.398
    measurement,1248446188.335000000,0.0851,-0.3902

- ``#`` lines are comments; those before the header row of the form ``# key: value`` are the file's header.
  ``measurement: mean|instant`` says how the velocities were measured (twin/reduced/firstorder.py): ``mean``
  since the previous measurement, as odometry reports them, or ``instant``, a sample at its instant (a centred
  difference of poses). Without it: ``mean``, as the one-grid CSV.
- One header row naming at least ``stream``, ``t``, ``v``, ``omega``, in any order (other columns are ignored).
- ``stream`` is ``command`` (a velocity command, held from its t until the next one or the robot's timeout) or
  ``measurement`` (the velocity measured at its t). t in s, v in m/s, omega in rad/s. The rows may interleave;
  each stream's t must increase (a command's may repeat: the later one wins, as on a robot; a measurement's
  may not).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.errors import ConfigError
from twin.io.atomic import write_text
from twin.reduced.events import Stream
from twin.reduced.firstorder import MEASUREMENTS, Measurement

STREAM_COLUMNS = ("stream", "t", "v", "omega")
COMMAND, MEASUREMENT = "command", "measurement"
STREAMS = (COMMAND, MEASUREMENT)
#: A file's commands and measurements further apart than this are on two clocks (as twin/io/bags.py's).
CLOCK_GAP_S = 10.0


@dataclass(frozen=True)
class StreamTable:
    """A two-stream CSV, read: both streams at the file's own times, and its ``# key: value`` header."""

    commands: Stream
    measurements: Stream
    measurement: Measurement | None
    """What the header says the velocities are; None where it says nothing."""
    header: dict[str, str] = field(default_factory=dict)


def header_names(text: str) -> list[str] | None:
    """The header row's names (the first line that is neither blank nor a comment), None for an empty text."""
    for line in text.splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            return [name.strip() for name in next(csv.reader([line]))]
    return None


def is_stream_text(text: str) -> bool:
    names = header_names(text)
    return names is not None and "stream" in names


def read_text(path: Path) -> str:
    """A CSV's text; a ConfigError naming the file for one that is not text."""
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text CSV file") from None
    if "\x00" in text:
        raise ConfigError(f"{path}: not a text CSV file")
    return text


def parse_stream_csv(text: str, where: str) -> StreamTable:
    """The two streams of a two-stream CSV's text; every error names ``where``, the line and the column."""
    header: dict[str, str] = {}
    rows: list[tuple[int, list[str]]] = []
    names = None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            key, sep, value = stripped[1:].partition(":")
            if names is None and sep and key.strip() and " " not in key.strip():
                header[key.strip()] = value.strip()
            continue
        if names is None:
            names = [n.strip() for n in next(csv.reader([line]))]
            missing = [c for c in STREAM_COLUMNS if c not in names]
            if missing:
                raise ConfigError(f"{where}: column {missing[0]} is missing (header has: {', '.join(names)})")
            continue
        rows.append((number, next(csv.reader([line]))))
    if names is None:
        raise ConfigError(f"{where}: empty file (expected a header row with {', '.join(STREAM_COLUMNS)})")
    measurement = header.get("measurement")
    if measurement is not None and measurement not in MEASUREMENTS:
        raise ConfigError(f"{where}: header 'measurement: {measurement}' must be one of {', '.join(MEASUREMENTS)}")
    index = [names.index(c) for c in STREAM_COLUMNS]
    columns = {s: ([], [], [], []) for s in STREAMS}  # t, v, omega, line
    for number, row in rows:
        cells = [row[i].strip() if i < len(row) else "" for i in index]
        stream = cells[0]
        if stream not in STREAMS:
            raise ConfigError(f"{where}: line {number}, column stream: {stream!r} is neither {COMMAND} nor "
                              f"{MEASUREMENT}")
        out = columns[stream]
        for j, name in enumerate(STREAM_COLUMNS[1:]):
            try:
                value = float(cells[j + 1])
            except ValueError:
                raise ConfigError(f"{where}: line {number}, column {name}: not a number ({cells[j + 1]!r})") from None
            if not math.isfinite(value):
                raise ConfigError(f"{where}: line {number}, column {name}: {value} (a log must hold finite values)")
            out[j].append(value)
        out[3].append(number)
    streams = {}
    for stream, (t, v, w, lines) in columns.items():
        if len(t) < (1 if stream == COMMAND else 2):
            raise ConfigError(f"{where}: {len(t)} {stream} rows (at least {1 if stream == COMMAND else 2} needed)")
        t = np.array(t)
        back = np.flatnonzero(np.diff(t) < 0 if stream == COMMAND else np.diff(t) <= 0)
        if back.size:
            k = int(back[0]) + 1
            what = "goes backwards" if t[k] < t[k - 1] else "repeats (each measurement needs its own instant)"
            raise ConfigError(f"{where}: line {lines[k]}: the {stream} time {t[k]:.9g} s {what} after "
                              f"{t[k - 1]:.9g} s")
        streams[stream] = Stream(t, v, w)
    c, m = streams[COMMAND], streams[MEASUREMENT]
    gap = max(c.t_s[0] - m.t_s[-1], m.t_s[0] - c.t_s[-1])
    if gap > CLOCK_GAP_S:
        raise ConfigError(f"{where}: the commands ({c.t_s[0]:.3f}..{c.t_s[-1]:.3f} s) and the measurements "
                          f"({m.t_s[0]:.3f}..{m.t_s[-1]:.3f} s) do not overlap ({gap:.4g} s apart): the two streams "
                          f"are on different clocks; fix the times")
    return StreamTable(c, m, measurement, header)


def read_stream_csv(path: str | Path) -> StreamTable:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: data file not found")
    return parse_stream_csv(read_text(path), str(path))


def stream_csv_text(commands: Stream, measurements: Stream, measurement: Measurement,
                    notes: dict[str, str] | None = None) -> str:
    """The file's text: the header lines, then both streams' rows in time order (a command before a measurement
    at the same instant), every number to its last bit (Python's shortest round-trip form)."""
    if measurement not in MEASUREMENTS:
        raise ConfigError(f"measurement: must be one of {', '.join(MEASUREMENTS)}, got {measurement!r}")
    lines = ["# twin two-stream log (twin convert; docs/identification.md, \"Your own logs\")",
             f"# measurement: {measurement}"]
    for key, value in (notes or {}).items():
        lines.append(f"# {key}: {' '.join(str(value).split())}")
    lines.append(",".join(STREAM_COLUMNS))
    t = np.concatenate([commands.t_s, measurements.t_s])
    which = np.r_[np.zeros(commands.n, int), np.ones(measurements.n, int)]
    v = np.concatenate([commands.v, measurements.v])
    w = np.concatenate([commands.omega, measurements.omega])
    order = np.lexsort((which, t))
    rows = zip(which[order].tolist(), t[order].tolist(), v[order].tolist(), w[order].tolist(), strict=True)
    lines += [f"{STREAMS[s]},{tk!r},{vk!r},{wk!r}" for s, tk, vk, wk in rows]
    return "\n".join(lines) + "\n"


def write_stream_csv(path: str | Path, commands: Stream, measurements: Stream, measurement: Measurement,
                     notes: dict[str, str] | None = None) -> Path:
    """Write the two-stream CSV atomically (a temporary file, renamed)."""
    text = stream_csv_text(commands, measurements, measurement, notes)
    return write_text(path, text)
