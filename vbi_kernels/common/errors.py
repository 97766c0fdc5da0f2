"""The one error type of the project: a bad parameter, named with its value, and the value
checks that raise it; the CLI, the scenario files, the FMU slaves and the master all report
a bad input this way."""
from __future__ import annotations

import math
import operator

__all__ = ["ParameterError", "check_positive", "check_nonnegative", "check_finite", "check_whole"]


class ParameterError(ValueError):
    """A parameter out of its domain.  ``field`` names it, ``value`` is what was given."""

    def __init__(self, field: str, value, reason: str):
        self.field, self.value, self.reason = field, value, reason
        super().__init__(f"{field} = {value!r}: {reason}")


def _number(field, value):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(field, value, "must be a number") from None
    except OverflowError:   # a whole number beyond floating-point range
        raise ParameterError(field, value, "must be a finite number") from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ParameterError(field, value, "must be a finite number")
    return number


def check_finite(field: str, value) -> float:
    """``value`` as a finite float, else ParameterError."""
    return _number(field, value)


def check_positive(field: str, value) -> float:
    """``value`` as a finite float > 0, else ParameterError."""
    number = _number(field, value)
    if number <= 0:
        raise ParameterError(field, value, "must be > 0")
    return number


def check_nonnegative(field: str, value) -> float:
    """``value`` as a finite float >= 0, else ParameterError."""
    number = _number(field, value)
    if number < 0:
        raise ParameterError(field, value, "must be >= 0")
    return number


def check_whole(field: str, value, low: int = 1, high: int | None = None) -> int:
    """``value`` as an int, low <= value (<= high), else ParameterError; a bool, a float
    (even 3.0) or a string is refused: a count is never rounded silently."""
    try:
        if isinstance(value, bool):
            raise TypeError
        number = operator.index(value)
    except TypeError:
        raise ParameterError(field, value, f"must be a whole number >= {low}") from None
    if number < low:
        raise ParameterError(field, value, f"must be a whole number >= {low}")
    if high is not None and number > high:
        raise ParameterError(field, value, f"must be at most {high}")
    return int(number)
