"""The package's errors. Each is also a builtin type, so a caller may catch ``ValueError`` or ``RuntimeError``;
the CLI turns every ``TwinError`` into one line on stderr and exit code 2."""

from __future__ import annotations


class TwinError(Exception):
    """Bad input or a run that cannot go on. The message is one line, for the user."""


class ConfigError(TwinError, ValueError):
    """A model, scenario, data file or parameter that is wrong before anything runs."""


class ParameterError(ConfigError):
    """A Python argument out of its range; ``parameter`` names it (``duration_s``) so that the CLI can
    name its own flag (``--duration``) instead."""

    def __init__(self, parameter: str, message: str):
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter
        self.detail = message


class PhysicsError(TwinError, RuntimeError):
    """MuJoCo warned or the state diverged during a run: the result would be garbage."""


class IdentificationError(TwinError, RuntimeError):
    """No start of the fit converged: the message says what happened to the starts."""


def one_line(exc: BaseException) -> str:
    """An error as a result row carries it: a TwinError's own first line; anything else with its type's name."""
    text = str(exc).splitlines()[0] if str(exc) else ""
    return text if isinstance(exc, TwinError) else f"{type(exc).__name__}: {text}"
