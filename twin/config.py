"""Reading YAML configuration at the edge: typed values, key paths in every error, no silent typos."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from twin.errors import ConfigError


def read_yaml(path: str | Path, what: str) -> Any:
    """The parsed YAML at ``path``; a missing file or a syntax error is a one-line ConfigError."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: {what} file not found")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None


class Section:
    """Reads one mapping, key by key, and refuses what is left over."""

    def __init__(self, data: Any, path: str):
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(f"{path or 'scenario'}: must be a mapping, got {type(data).__name__}")
        self.data = dict(data)
        self.path = path
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def get(self, name: str, default: Any = ..., kind: type | tuple = float) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is ...:
                raise ConfigError(f"{self.key(name)}: missing")
            return default
        value = self.data[name]
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{self.key(name)}: must be a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ConfigError(f"{self.key(name)}: must be finite, got {value}")
            return value
        if kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(f"{self.key(name)}: must be true or false, got {value!r}")
            return value
        if kind is str:
            if not isinstance(value, str):
                raise ConfigError(f"{self.key(name)}: must be a string, got {value!r}")
            return value
        if kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{self.key(name)}: must be an integer, got {value!r}")
            return value
        return value

    def positive(self, name: str, default: Any = ...) -> float:
        value = self.get(name, default)
        if not value > 0:
            raise ConfigError(f"{self.key(name)}: must be > 0, got {value:g}")
        return value

    def choice(self, name: str, choices, default: Any = ...) -> str:
        value = self.get(name, default, kind=str)
        if value not in choices:
            raise ConfigError(f"{self.key(name)}: must be one of {', '.join(choices)}, got {value!r}")
        return value

    def section(self, name: str) -> "Section":
        self.used.add(name)
        return Section(self.data.get(name), self.key(name))

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            expected = ", ".join(sorted(self.used))
            raise ConfigError(f"{self.key(unknown[0])}: unknown key (expected one of: {expected})")
