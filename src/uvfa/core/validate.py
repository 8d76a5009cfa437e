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

A field that several configs have is written once, as a :class:`SharedField` (its default, its check and its
meaning: :class:`Fields` here, uvfa.experiments.common.ExperimentFields and uvfa.experiments.bootstrapping.BootFields
for the experiments' own), and each config declares it by calling that in place, where the field stands in its
class (the field order is the order of ``dataclasses.asdict``, and so of a result row's columns)::

    hidden: int = Fields.hidden()
    rank: int = Fields.rank(15, suffix=" (the paper: 15)")

A call with nothing gives the shared field, ``param(default, check, *args, doc=..., **kwargs)``, its meaning kept in
the field's metadata (``metadata["doc"]``, which scripts/params_doc.py reads when the field has no attribute
docstring of its own). Where a config's field differs, the call says how, and only that: another default
(``Fields.rank(15)``); another check (``Fields.rank(7, check_int)``: the check given, with its own arguments,
replaces the shared one whole, so each config keeps the check and the error message it has always had; ``None``: no
check of its own); words (``suffix=" (the paper: 15)"`` goes in before the doc's closing full stop, ``doc=``
replaces the text). :meth:`SharedField.variant` makes another shared field from one, for a family of configs that
all make the same change.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from typing import Any, Callable, ClassVar

import numpy as np

from uvfa.core.errors import ConfigError

__all__ = [
    "DEVICES",
    "FEATURES",
    "MAX_SEED",
    "REQUIRED",
    "Config",
    "Fields",
    "SharedField",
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
    "with_suffix",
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


def param(
    default: Any, check: Callable[..., None] | None = None, /, *args: Any, doc: str | None = None, **kwargs: Any
) -> Any:
    """A config field with its default and the check its value must pass: ``check(name, value, *args, **kwargs)``
    with ``name`` = ``section.field`` (the bare ``field`` in a config of no section). ``check`` None: no check of its
    own (the field's type is still enforced when read from a params file). A mapping default (``{}``) is copied for
    each config; ``dataclasses.MISSING`` makes the field one every construction must give. ``doc``: the field's
    meaning, kept in its metadata (``metadata["doc"]``), for a field declared by a :class:`SharedField`
    rather than with an attribute docstring of its own; it is never passed to ``check``."""
    metadata: dict[str, Any] = {} if check is None else {"check": (check, args, kwargs)}
    if doc is not None:
        metadata["doc"] = doc
    if isinstance(default, dict):  # a mutable default: each config gets its own copy
        return dataclasses.field(default_factory=lambda: dict(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def check_fields(config: Any, section: str) -> None:
    """Run the check each field of the dataclass ``config`` declares (:func:`param`), in field order, each named
    ``section.field`` (``field`` when ``section`` is empty)."""
    for f in dataclasses.fields(config):
        if "check" in f.metadata:
            check, args, kwargs = f.metadata["check"]
            name = f"{section}.{f.name}" if section else f.name
            try:
                check(name, getattr(config, f.name), *args, **kwargs)
            except ConfigError as exc:
                if exc.param is None and str(exc).startswith(f"{name}: "):
                    # the check named the field as its message's head: keep it as the error's param, so that a
                    # caller holding the same setting under another name renames it (ConfigError.renamed)
                    raise ConfigError.of(name, str(exc)[len(name) + 2 :]) from None
                raise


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

    @classmethod
    def from_config(cls, config: Any, **overrides: Any) -> Any:
        """This config built from another object, by name: every field of this class that ``config`` has an attribute
        of the same name for, then ``overrides``; the other fields keep their defaults. The one way a learner's
        settings are taken from a section's config (uvfa.learn.bootstrap.BootstrapConfig from a bootstrap section,
        uvfa.learn.neural_horde.NeuralHordeConfig from Ms Pacman's ``horde``)."""
        shared = {f.name: getattr(config, f.name) for f in dataclasses.fields(cls) if hasattr(config, f.name)}
        return cls(**{**shared, **overrides})


# --- the fields several configs have, each declared once --------------------------------------------------------

#: the devices a torch learner runs on
DEVICES = ("cpu", "cuda")
#: the input kinds of phi and psi, in the root pipeline's order (the experiments name uvfa.envs.world.FEATURE_KINDS)
FEATURES = ("coords", "onehot", "observation")


class _Unset:
    """The spec's own value (an argument not given)."""

    def __repr__(self) -> str:
        return "<the shared one>"


_SPEC = _Unset()


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: a shared field's default that each config must give (``field(default)``): there is no common one
REQUIRED = _Required()


def with_suffix(doc: str, suffix: str) -> str:
    """``doc`` with ``suffix`` inserted before its closing full stop (appended when it has none)."""
    if not suffix:
        return doc
    return f"{doc[:-1]}{suffix}." if doc.endswith(".") else f"{doc}{suffix}"


class SharedField:
    """A field written once: its default, its check (with the check's arguments) and its meaning (``doc``, cleaned
    as a docstring is). Calling it gives the dataclass field (what a call may change: the module's docstring)."""

    def __init__(self, default: Any, check: Callable[..., None] | None = None, /, *args: Any, doc: str, **kwargs: Any):
        self.default = default
        self.check = check
        self.args = args
        self.kwargs = kwargs
        self.doc = inspect.cleandoc(doc)
        self.__doc__ = self.doc

    def __repr__(self) -> str:
        return f"SharedField({self.default!r}, {getattr(self.check, '__name__', None)}, doc={self.doc!r})"

    def _resolve(self, default: Any, check: Any, args: tuple, kwargs: dict, doc: str | None, suffix: str) -> tuple:
        if check is _SPEC:
            if args or kwargs:
                raise TypeError("check arguments given without a check: give the check too")
            check, args, kwargs = self.check, self.args, self.kwargs
        default = self.default if default is _SPEC else default
        text = self.doc if doc is None else inspect.cleandoc(doc)
        return default, check, args, kwargs, with_suffix(text, suffix)

    def __call__(
        self,
        default: Any = _SPEC,
        check: Any = _SPEC,
        /,
        *args: Any,
        doc: str | None = None,
        suffix: str = "",
        **kwargs,
    ) -> Any:
        """The field: ``param(default, check, *args, doc=..., **kwargs)``, each not given the shared one."""
        default, check, args, kwargs, text = self._resolve(default, check, args, kwargs, doc, suffix)
        if default is REQUIRED:
            raise TypeError(f"this shared field has no common default: give one ({self.doc[:40]!r}...)")
        return param(default, check, *args, doc=text, **kwargs)

    def variant(
        self,
        default: Any = _SPEC,
        check: Any = _SPEC,
        /,
        *args: Any,
        doc: str | None = None,
        suffix: str = "",
        **kwargs,
    ) -> SharedField:
        """Another shared field: this one with the changes a call would make, for the configs that all make them."""
        default, check, args, kwargs, text = self._resolve(default, check, args, kwargs, doc, suffix)
        return SharedField(default, check, *args, doc=text, **kwargs)


class Fields:
    """The fields that configs of more than one params file (or layer) have, each a :class:`SharedField` called in
    place (``hidden: int = Fields.hidden()``). The paper-figure experiments' own shared fields are
    uvfa.experiments.common.ExperimentFields, the bootstrapping sections' uvfa.experiments.bootstrapping.BootFields;
    those of one protocol sit in its module."""

    # the world

    gamma = SharedField(
        0.9,
        check_open_unit,
        doc="external discount gamma_ext, in (0, 1); the paper states it only for Ms Pacman (supplement C: 0.95).",
    )

    # the goals and the history

    train_goal_fraction = SharedField(
        0.5,
        check_open_unit,
        doc="fraction of the goals drawn (seeded) as training goals, in (0, 1); the rest are test goals.",
    )
    episode_length = SharedField(
        100,
        check_positive_int,
        doc="""steps per episode of the uniform random behaviour policy that logs the history (Algorithm 1, lines 2-5):
        each episode starts at a state drawn uniformly among the non-terminal ones, and ends early on entering a
        terminal one (lava).""",
    )

    # the UVFA and its two-stage training (supplement B)

    rank = SharedField(7, check_positive_int, what="an integer >= 1", doc="n, the embedding dimension.")
    hidden = SharedField(
        128,
        check_positive_int,
        doc="width of the two hidden ReLU layers of each MLP, phi and psi (supplement B: 128).",
    )
    lr = SharedField(0.005, check_positive, doc="Adam learning rate (supplement B: 0.005).")
    batch_size = SharedField(20, check_positive_int, doc="minibatch size (supplement B: 20).")
    state_features = SharedField(
        "onehot",
        check_choice,
        FEATURES,
        doc="""state input of phi: ``onehot`` (of the cell), ``coords`` (row, col scaled to [0, 1], and the room in
        multi-room worlds) or ``observation`` (the flattened pixel observation, section 4.2).""",
    )
    goal_features = SharedField(
        "coords",
        check_choice,
        FEATURES,
        doc="""goal input of psi, the same kinds: ``onehot``, ``coords`` or ``observation`` (the goal as a desired state
        grid).""",
    )

    # TD learning: direct bootstrapping (Equation 1) and the demons

    transition_batch_size = SharedField(20, check_positive_int, doc="transitions per update.")
    goal_batch = SharedField(
        0,
        check_int,
        0,
        doc="""goals per transition and update: 0 = one random goal per transition (Equation 1's sampling taken
        literally); k >= 1 = k distinct random goals shared by the batch's transitions, capped at the number of goals
        (uvfa.learn.bootstrap.BootstrapConfig).""",
    )
    target_update_every = SharedField(
        0,
        check_int,
        0,
        doc="0 = targets from the current model (no target network); k = from a frozen copy refreshed every k updates.",
    )

    # scoring and output

    tau = SharedField(
        0.05, check_positive, doc="soft-max temperature of the policy-quality criterion (supplement A: 0.05)."
    )
    figure_goals = SharedField(
        3, check_positive_int, what="an integer >= 1", doc="number of test goals drawn in the value-map figure."
    )
    log_every = SharedField(100, check_positive_int, doc="updates per point of the loss curve.")
    device = SharedField(
        "cpu", check_choice, DEVICES, doc="``cpu`` | ``cuda`` (an error if no CUDA device is present)."
    )
