"""Errors the CLI turns into one-line messages with exit code 2."""

from __future__ import annotations


class TwinError(Exception):
    """Bad input or a run that cannot go on. The message is one line, for the user."""


class ConfigError(TwinError):
    """A model, scenario, data file or parameter that is wrong before anything runs."""


class PhysicsError(TwinError):
    """MuJoCo warned or the state diverged during a run: the result would be garbage."""


class IdentificationError(TwinError):
    """No start of the fit converged: the message says what happened to the starts."""
