"""Validation of scalar arguments, shared by every layer (it imports nothing from tipcue).

Each check returns the value as a plain ``float`` / ``int`` or raises a ``ValueError`` that names
the argument, says what is allowed and shows what was given. ``bool`` is never a number here.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

__all__ = ["Limits", "check_int", "check_real"]


def check_real(value, name: str, low: float = -math.inf, high: float = math.inf, *,
               low_open: bool = False, unit: str = "") -> float:
    """A finite real in ``[low, high]`` (``(low, high]`` with ``low_open``); ``unit`` for the message."""
    bounded = low > -math.inf or high < math.inf
    interval = f"{'(' if low_open else '['}{low}, {high}{']' if high < math.inf else ')'} {unit}".rstrip()
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        where = f" in {interval}" if bounded else ""
        raise ValueError(f"{name} must be a finite number{where}, got {value!r}")
    if (value <= low if low_open else value < low) or value > high:
        raise ValueError(f"{name} must be in {interval}, got {value!r}")
    return float(value)


def check_int(value, name: str, low: int, high: int | None = None) -> int:
    """An integer (Python or numpy, not bool) in ``[low, high]`` (no upper bound without ``high``)."""
    allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an int {allowed}, got {value!r} ({type(value).__name__})")
    if value < low or (high is not None and value > high):
        raise ValueError(f"{name} must be an int {allowed}, got {value}")
    return int(value)


@dataclasses.dataclass(frozen=True)
class Limits:
    """The allowed range of a number, stated once: :meth:`check` validates a value (:func:`check_int`
    or :func:`check_real`, their messages), ``str()`` says the range for a ``--help`` (``1-100``,
    ``>= 0``, ``(0, 100] orbits``, ``> 0``)."""

    low: float = -math.inf
    high: float = math.inf
    integer: bool = False
    low_open: bool = False
    unit: str = ""

    def __post_init__(self):
        if self.integer and (self.low_open or not math.isfinite(self.low)):
            raise ValueError(f"integer Limits need a finite, closed low end, got {self}")

    def check(self, value, name: str):
        """``value`` as an ``int`` / ``float`` in range, or a ``ValueError`` naming ``name``."""
        if self.integer:
            return check_int(value, name, int(self.low), None if self.high == math.inf else int(self.high))
        return check_real(value, name, self.low, self.high, low_open=self.low_open, unit=self.unit)

    def __str__(self) -> str:
        low, high = f"{self.low:g}", f"{self.high:g}"
        if self.integer:
            text = f"{low}-{high}" if self.high < math.inf else f">= {low}"
        elif self.high == math.inf:
            text = f"{'>' if self.low_open else '>='} {low}"
        elif self.low == -math.inf:
            text = f"<= {high}"
        else:
            text = f"{'(' if self.low_open else '['}{low}, {high}]"
        return f"{text} {self.unit}".rstrip()
