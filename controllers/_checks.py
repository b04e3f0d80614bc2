"""Argument checks shared by the controllers modules: one-line ValueErrors naming the argument."""

from __future__ import annotations

import math

__all__ = ["finite", "non_negative", "positive", "real"]


def real(value: object, name: str) -> float:
    """``value`` as a float that is not NaN (infinities pass)."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a real number, got {value!r}") from None
    if math.isnan(x):
        raise ValueError(f"{name}: expected a number, got nan")
    return x


def finite(value: object, name: str, unit: str = "") -> float:
    """``value`` as a finite float."""
    x = real(value, name)
    if not math.isfinite(x):
        raise ValueError(f"{name}: expected a finite value {unit}, got {x!r}".replace("  ", " "))
    return x


def positive(value: object, name: str, unit: str = "") -> float:
    """``value`` as a finite float > 0."""
    x = real(value, name)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(
            f"{name}: expected a finite value > 0 {unit}, got {x!r}".replace("  ", " ")
        )
    return x


def non_negative(value: object, name: str, unit: str = "") -> float:
    """``value`` as a finite float >= 0."""
    x = finite(value, name, unit)
    if x < 0.0:
        raise ValueError(f"{name}: expected a value >= 0 {unit}, got {x!r}".replace("  ", " "))
    return x
