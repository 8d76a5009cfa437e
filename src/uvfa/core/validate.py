"""The one set of config validators: each raises a ConfigError that names the param (``section.key``).

Every config in uvfa checks its fields with these, so a bad value gets the same message wherever it is read.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uvfa.core.errors import ConfigError

__all__ = [
    "MAX_SEED",
    "check_choice",
    "check_half_open_unit",
    "check_int",
    "check_number",
    "check_open_unit",
    "check_positive",
    "check_positive_int",
    "check_seed",
    "is_int",
]

MAX_SEED = 2**63 - 1  # torch.Generator.manual_seed and numpy both take this range


def is_int(value: Any) -> bool:
    """An integer that is not a bool (YAML reads ``true`` as a bool, which Python counts as an int)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def check_positive_int(param: str, value: int, what: str = "a positive integer") -> None:
    if value < 1:
        raise ConfigError(f"{param}: must be {what}, got {value}")


def check_int(param: str, value: Any, low: int = 1, high: int | None = None) -> None:
    """An integer in [low, high] (no upper bound when ``high`` is None)."""
    if not is_int(value) or value < low or (high is not None and value > high):
        span = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ConfigError(f"{param}: must be an integer {span}, got {value!r}")


def check_positive(param: str, value: Any) -> None:
    """A finite number > 0."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.floating))
        or not (math.isfinite(value) and value > 0)
    ):
        raise ConfigError(f"{param}: must be a number > 0, got {value!r}")


def check_number(
    param: str, value: Any, low: float, high: float, low_open: bool = True, high_open: bool = True
) -> None:
    """A finite number between ``low`` and ``high``, each end open or closed."""
    ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        lo, hi = "(" if low_open else "[", ")" if high_open else "]"
        raise ConfigError(f"{param}: must be a number in {lo}{low}, {high}{hi}, got {value!r}")


def check_open_unit(param: str, value: float) -> None:
    if not (0.0 < value < 1.0):
        raise ConfigError(f"{param}: must lie in (0, 1), got {value}")


def check_half_open_unit(param: str, value: float) -> None:
    if not (0.0 < value <= 1.0):
        raise ConfigError(f"{param}: must lie in (0, 1], got {value}")


def check_seed(param: str, value: Any) -> None:
    if not is_int(value) or not 0 <= value <= MAX_SEED:
        raise ConfigError(f"{param}: must be an integer in [0, 2**63 - 1], got {value!r}")


def check_choice(param: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{param}: must be one of {', '.join(allowed)}, got {value!r}")
