"""Where a result came from, in the words every output uses: the model file, the scenario, the drive profile and
where delta came from. ``twin run``, ``twin sweep``, ``twin identify`` and ``twin calibrate`` print a line of it
and put the same record in their ``--json`` under ``provenance`` (docs/recording.md)."""

from __future__ import annotations

from pathlib import Path


def shown(path: str | Path | None) -> str | None:
    """A path as a reader types it: relative to the working directory when it lies below it."""
    if path is None:
        return None
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(p)


def provenance(*, model: str | Path | None, scenario: str | Path | None, drive_profile: str | None,
               delta_source: str, log: str | Path | None = None) -> dict:
    """The ``provenance`` record of ``--json``: every key always present (None where it does not apply)."""
    return {"model": shown(model), "scenario": shown(scenario), "drive_profile": drive_profile,
            "delta_source": delta_source, "log": shown(log)}


def provenance_line(record: dict) -> str:
    """The record as one line of text, naming what applies."""
    parts = []
    if record.get("log"):
        parts.append(f"log {record['log']}")
    if record.get("scenario"):
        parts.append(f"scenario {record['scenario']}")
    if record.get("model"):
        parts.append(f"model {record['model']}")
    if record.get("drive_profile"):
        parts.append(f"drive profile {record['drive_profile']}")
    parts.append(f"delta {record['delta_source']}")
    return "from: " + "; ".join(parts)
