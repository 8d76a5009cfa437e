"""The one set of config validators, and the one way a config declares them.

Each ``check_*`` raises a ConfigError that names the param (``section.key``). A config is a frozen dataclass
deriving from :class:`Config`; each field names its check where it is declared::

    @dataclass(frozen=True)
    class GenerateConfig(Config):
        section: ClassVar[str] = "generate"
        steps: int = param(20000, check_positive_int)
        '''b1: transitions logged by the behaviour policy.'''

and construction runs every field's check, then :meth:`Config.check_together` for the rules that tie several
fields together. So a config that exists is valid, and a bad value gets the same message wherever it is read.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, ClassVar

import numpy as np

from uvfa.core.errors import ConfigError

__all__ = [
    "MAX_SEED",
    "Config",
    "check_at_least",
    "check_each",
    "check_finite",
    "check_fraction",
    "check_fields",
    "check_flag",
    "check_choice",
    "check_half_open_unit",
    "check_int",
    "check_int_list",
    "check_nonempty",
    "check_number",
    "check_open_unit",
    "check_positive",
    "check_positive_int",
    "check_seed",
    "is_int",
    "param",
]

MAX_SEED = 2**63 - 1  # torch.Generator.manual_seed and numpy both take this range


def is_int(value: Any) -> bool:
    """An integer that is not a bool (YAML reads ``true`` as a bool, which Python counts as an int)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _finite(value: Any) -> bool:
    """``math.isfinite`` of a number, true for every integer: YAML reads integers of any size, and ``math.isfinite``
    raises OverflowError on one beyond the float range."""
    return is_int(value) or math.isfinite(value)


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
        or not (_finite(value) and value > 0)
    ):
        raise ConfigError(f"{param}: must be a number > 0, got {value!r}")


def check_number(
    param: str, value: Any, low: float, high: float, low_open: bool = True, high_open: bool = True
) -> None:
    """A finite number between ``low`` and ``high``, each end open or closed."""
    ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool) and _finite(value)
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


def check_fraction(param: str, value: float) -> None:
    """A fraction in [0, 1) (a share hidden or held out: 0 is none, 1 would be all)."""
    if not 0.0 <= value < 1.0:
        raise ConfigError(f"{param}: must lie in [0, 1), got {value}")


def check_flag(param: str, value: Any) -> None:
    """A boolean (YAML ``true`` / ``false``)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{param}: must be true or false, got {value!r}")


def check_seed(param: str, value: Any) -> None:
    if not is_int(value) or not 0 <= value <= MAX_SEED:
        raise ConfigError(f"{param}: must be an integer in [0, 2**63 - 1], got {value!r}")


def check_choice(param: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{param}: must be one of {', '.join(allowed)}, got {value!r}")


def check_each(
    param: str, values: Any, check: Callable[..., None], *args: Any, convert: Callable | None = None, **kwargs: Any
) -> None:
    """``check`` on every element of a sweep list (after ``convert``, if given), each named ``param``."""
    for value in values:
        check(param, value if convert is None else convert(value), *args, **kwargs)


def check_nonempty(
    param: str,
    values: Any,
    noun: str,
    check: Callable[..., None] | None = None,
    *args: Any,
    convert: Callable | None = None,
    **kwargs: Any,
) -> None:
    """A sweep list with at least one element (``must list at least one <noun>``), then :func:`check_each` with
    ``check`` (if given)."""
    if not values:
        raise ConfigError(f"{param}: must list at least one {noun}")
    if check is not None:
        check_each(param, values, check, *args, convert=convert, **kwargs)


def check_int_list(param: str, values: Any, low: int = 1) -> None:
    """Every element of a sweep list a whole number >= ``low`` (``3.0`` counts); the message shows the whole list."""
    for v in values:
        number = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
        if not (number and _finite(v)) or int(v) != v or v < low:
            raise ConfigError(f"{param}: must be a list of integers >= {low}, got {list(values)}")


def check_at_least(param: str, value: Any, low: float = 0, why: str = "") -> None:
    """A value >= ``low`` (``why``, if given, is said in parentheses after the bound)."""
    if value < low:
        note = f" ({why})" if why else ""
        raise ConfigError(f"{param}: must be >= {low}{note}, got {value}")


def check_finite(param: str, value: Any, low: float = 0, inclusive: bool = False, why: str = "") -> None:
    """A finite number (int, float or numpy number, not a bool) > ``low`` (>= when ``inclusive``); ``why``, if
    given, is said in parentheses after the bound."""
    number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not number or not (_finite(value) and (value >= low if inclusive else value > low)):
        note = f" ({why})" if why else ""
        raise ConfigError(f"{param}: must be a finite number {'>=' if inclusive else '>'} {low}{note}, got {value!r}")


def param(default: Any, check: Callable[..., None] | None = None, /, *args: Any, **kwargs: Any) -> Any:
    """A config field with its default and the check its value must pass: ``check(name, value, *args, **kwargs)``
    with ``name`` = ``section.field`` (the bare ``field`` in a config of no section). ``check`` None: no check of its
    own (the field's type is still enforced when read from a params file). A mapping default (``{}``) is copied for
    each config; ``dataclasses.MISSING`` makes the field one every construction must give."""
    metadata = {} if check is None else {"check": (check, args, kwargs)}
    if isinstance(default, dict):  # a mutable default: each config gets its own copy
        return dataclasses.field(default_factory=lambda: dict(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def check_fields(config: Any, section: str) -> None:
    """Run the check each field of the dataclass ``config`` declares (:func:`param`), in field order, each named
    ``section.field`` (``field`` when ``section`` is empty)."""
    for f in dataclasses.fields(config):
        if "check" in f.metadata:
            check, args, kwargs = f.metadata["check"]
            check(f"{section}.{f.name}" if section else f.name, getattr(config, f.name), *args, **kwargs)


class Config:
    """Base of every typed config (a frozen dataclass, one per params section ``section``; a learner's settings, such
    as uvfa.learn.bootstrap.BootstrapConfig, have no section, and their checks name the bare field).

    Construction validates: each field's declared check (:func:`param`), then :meth:`check_together`.
    """

    section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ConfigError (naming ``section.key``) unless every field holds an allowed value."""
        check_fields(self, self.section)
        self.check_together()

    def check_together(self) -> None:
        """Rules that involve several fields (none unless a config says so)."""
