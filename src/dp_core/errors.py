"""Project exceptions.

Each subclasses the builtin a caller would naturally catch, so that
``except ValueError`` keeps working for code that does not know this package.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration file or value is invalid.

    The message names the file, the key and the reason, so that a user can go
    straight to the offending line.
    """

    def __init__(self, reason: str, *, file: str | None = None, key: str | None = None):
        self.file = file
        self.key = key
        self.reason = reason
        where = []
        if file:
            where.append(str(file))
        if key:
            where.append(f"key '{key}'")
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {reason}" if prefix else reason)


class InputError(ValueError):
    """An argument has the wrong shape or a non-finite value."""


class UnderactuatedError(ValueError):
    """A thruster subset no longer spans surge, sway and yaw (§3.5)."""

    def __init__(self, message: str, *, rank: int, condition_number: float):
        self.rank = rank
        self.condition_number = condition_number
        super().__init__(message)


class TuningError(ValueError):
    """Controller parameters violate a stability condition: (20), (21), (29), or positive realness of (27)/(28)."""

    def __init__(self, condition: str, message: str):
        self.condition = condition
        super().__init__(f"condition {condition} violated: {message}")


class IdentificationError(ValueError):
    """Data cannot identify the model (22): too short, no excitation, or no stable first-order fit."""
