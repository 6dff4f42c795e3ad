"""Argument checks shared by the injury models."""

from __future__ import annotations

import math

from safe_brachistochrone.errors import InvalidInputError


def positive(name: str, value: float, allow_inf: bool = False) -> float:
    """``value`` as a float, refused unless positive and finite (or ``inf`` with ``allow_inf``)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a positive number, got {value!r}") from None
    if not (value > 0) or (math.isinf(value) and not allow_inf) or math.isnan(value):
        extra = " or inf" if allow_inf else ""
        raise InvalidInputError(f"{name} must be a positive finite number{extra}, got {value!r}")
    return value
