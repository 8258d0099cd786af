"""Reading a user's velocity CSV, and reading and writing delta files (YAML)."""

from __future__ import annotations

import csv
import datetime as _dt
import math
from pathlib import Path

import yaml

from twin.errors import ConfigError
from twin.io.atomic import write_text
from twin.io.config import read_yaml
from twin.reduced.model import Delta
from twin.reduced.record import COLUMNS, VelocityRecord

DELTA_FILE_KIND = "twin-delta"


def read_velocity_csv(path: str | Path) -> VelocityRecord:
    """A CSV with a header row holding t, v_cmd, omega_cmd, v, omega (other columns are ignored)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: data file not found")
    try:
        with open(path, newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                raise ConfigError(f"{path}: empty file (expected a header row with {', '.join(COLUMNS)})")
            names = [h.strip() for h in header]
            missing = [c for c in COLUMNS if c not in names]
            if missing:
                raise ConfigError(f"{path}: column {missing[0]} is missing (header has: {', '.join(names)})")
            index = [names.index(c) for c in COLUMNS]
            columns: list[list[float]] = [[] for _ in COLUMNS]
            for line, row in enumerate(reader, start=2):
                if not row or all(not cell.strip() for cell in row):
                    continue
                for j, i in enumerate(index):
                    try:
                        columns[j].append(float(row[i]))
                    except (ValueError, IndexError):
                        cell = row[i] if i < len(row) else ""
                        raise ConfigError(
                            f"{path}: line {line}, column {COLUMNS[j]}: not a number ({cell!r})"
                        ) from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text CSV file") from None
    record = VelocityRecord(*columns, source=str(path), meta={"data": str(path)})
    record.validate()
    return record


def save_delta(path: str | Path, delta: Delta, *, source: dict, ci95: dict | None = None,
               validation: dict | None = None, dead_time_s: dict | None = None) -> Path:
    """A small YAML file that scenarios can name as their delta source."""
    doc = {
        "kind": DELTA_FILE_KIND,
        "delta": delta.as_dict(),
        "ci95": {k: [float(lo), float(hi)] for k, (lo, hi) in (ci95 or {}).items()} or None,
        "validation": validation,
        "dead_time_s": {k: float(v) for k, v in (dead_time_s or {"v": 0.0, "omega": 0.0}).items()},
        "source": {**source, "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")},
    }
    text = "# delta1..delta4 of the reduced model, written by `twin identify`\n" + yaml.safe_dump(doc, sort_keys=False)
    return write_text(path, text)


#: `twin identify` writes each run's delta to recordings/identified_delta-<UTC>.yaml and copies it here, the
#: latest, which scenarios may name (scenarios/README.md).
LATEST_DELTA_FILE = Path("recordings") / "identified_delta.yaml"


def unused_path(path: str | Path) -> Path:
    """``path``, or ``<stem>-2<suffix>``, ``-3`` ... when it exists: two runs in one second keep both files."""
    path = Path(path)
    candidate, n = path, 1
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}-{n}{path.suffix}")
    return candidate


def load_delta(path: str | Path, where: str = "delta file") -> Delta:
    return load_delta_file(path, where)[0]


def load_delta_file(path: str | Path, where: str = "delta file") -> tuple[Delta, dict[str, float]]:
    """A delta file's delta and the input delays {v, omega} [s] it holds (0 for files written before they were),
    from one read of the file."""
    path = Path(path)
    try:
        doc = read_yaml(path, "delta")
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if not isinstance(doc, dict) or "delta" not in doc:
        raise ConfigError(f"{where}: {path}: expected a mapping with a 'delta' key (a `twin identify --save` file)")
    delta = Delta.from_mapping(doc["delta"], where=f"{path}: delta")
    if not all(math.isfinite(x) for x in delta.as_array()):
        raise ConfigError(f"{where}: {path}: delta values must be finite")
    raw = doc.get("dead_time_s")
    if raw is None:
        return delta, {"v": 0.0, "omega": 0.0}
    dead = {}
    for key in ("v", "omega"):
        value = raw.get(key) if isinstance(raw, dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
            raise ConfigError(f"{where}: {path}: dead_time_s.{key} must be a number in [0, 1] s, got {value!r}")
        dead[key] = float(value)
    return delta, dead
