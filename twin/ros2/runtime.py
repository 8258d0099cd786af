"""Finding the cyclonedds binding, with a one-line error where it is missing."""

from __future__ import annotations

from twin.errors import ConfigError

INSTALL = "pip install 'twin[ros2]' (the cyclonedds binding, with its C library; docs/ros2.md)"


def require_cyclonedds():
    try:
        import cyclonedds  # noqa: F401 - the import is the check
    except ImportError:
        raise ConfigError(f"the cyclonedds binding cannot be imported by this Python: {INSTALL}") from None
    return cyclonedds

