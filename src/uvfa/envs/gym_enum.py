"""Exact enumeration of a deterministic, discrete-action Gymnasium world into a tabular model.

:func:`enumerate_world` runs a breadth-first search over deep copies of an env that has been reset: for
each state, each kept action is stepped on a fresh ``copy.deepcopy`` of the env standing in that state,
and the env it lands in is named by a state-key function. The result (:class:`Enumeration`) is the
successor table, the terminal flags, each state's achieved goal and its flattened observation.
:func:`make_env` builds and resets the env from a Gymnasium id, and :func:`resolve_function` turns a
goal or key spec (a built-in name or ``'module:function'``) into a callable.

Rules:

- States are numbered in BFS order from the reset state (state 0); actions are stepped in the order
  given. A state's key is ``key_fn(env.unwrapped)`` of the env standing in it and must be hashable;
  two envs with equal keys are the same state.
- Truncation is ignored (Minigrid truncates at ``max_steps``; a state's identity must not depend on
  the step count). A state entered with ``terminated`` True is terminal: it is not expanded and every
  action leads back to it (an absorbing row of ``next_state``).
- Determinism is checked: every (state, action) is stepped from two independent deep copies, which
  must reach equal keys with equal ``terminated`` flags, and a state must be entered with the same
  ``terminated`` flag on every path; otherwise :class:`~uvfa.core.errors.ConfigError` (``env.id``).
  Randomness that ``deepcopy`` restores (the env's own ``np_random``) counts as deterministic.
- A deep copy is ``copy.deepcopy``, or a pickle round trip where the env pickles and no layer of its
  wrapper chain defines ``__deepcopy__`` (the same ``__reduce_ex__`` protocol, run in C: about 3x faster
  on Minigrid). The env given is never stepped; a state's first copy stepped into it stands in it.
- The search stops with a ConfigError (``env.max_states``) as soon as more than ``max_states`` states
  have been found.
- Observations are the env's own, flattened to float32: a ``Box`` is ravelled; a ``Dict`` (or
  ``Tuple``) contributes its ``Box``, ``Discrete``, ``MultiBinary`` and ``MultiDiscrete`` leaves, in
  sorted key order, each flattened by :func:`gymnasium.spaces.flatten` (a ``Discrete`` becomes a one-hot)
  and concatenated; other leaves (``Text``, Minigrid's ``mission``) are left out. A state keeps the
  observation returned by the step into it (state 0: the reset observation).

Every error is a ConfigError with a one-line message that starts with the param at fault (``env.id``,
``env.kwargs``, ``env.seed``, ``env.actions``, ``env.max_states``, ``env.goal``, ``env.state_key``).

Minigrid: :func:`minigrid_key` is Minigrid's own state identity (``MiniGridEnv.hash``: grid encoding,
agent position and direction), :func:`agent_cell` its achieved goal (the agent's cell), and
:func:`grid_walls` its wall map. ``minigrid`` is imported lazily, only for ids that need it.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import importlib
import pickle
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uvfa.core.errors import ConfigError

__all__ = [
    "MINIGRID_GOALS",
    "GOAL_BUILTINS",
    "KEY_BUILTINS",
    "Enumeration",
    "agent_cell",
    "enumerate_world",
    "grid_walls",
    "make_env",
    "minigrid_key",
    "resolve_function",
]

#: Id prefixes registered by ``import minigrid``.
_MINIGRID_PREFIXES = ("MiniGrid-", "BabyAI-")
#: Observation leaves that are kept (flattened); any other leaf space is left out.
_NUMERIC_SPACES = (spaces.Box, spaces.Discrete, spaces.MultiBinary, spaces.MultiDiscrete)


def _one_line(text: object, limit: int | None = None) -> str:
    """``str(text)`` with every run of whitespace (newlines included) made one space, cut to ``limit``."""
    out = " ".join(str(text).split())
    if limit is not None and len(out) > limit:
        out = out[: limit - 3] + "..."
    return out


def _short(value: object) -> str:
    """A one-line repr of a key or value for an error message."""
    return _one_line(repr(value), 80)


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


# ----------------------------------------------------------------------------------------- functions


def agent_cell(env) -> tuple[int, int]:
    """Minigrid's achieved goal: the agent's cell as (row, col) = (agent_pos[1], agent_pos[0]) of the unwrapped env."""
    pos = env.unwrapped.agent_pos
    return int(pos[1]), int(pos[0])


def minigrid_key(env) -> str:
    """Minigrid's own state identity: env.hash() of the unwrapped MiniGridEnv (grid encoding, agent position and direction).

    Computed as ``MiniGridEnv.hash`` computes it (sha256 of the three, first 16 hex digits), with the
    position and direction as plain ints: ``hash`` itself hashes ``str(agent_pos)``, which under numpy 2
    reads ``(np.int64(1), np.int64(1))`` after a forward step but ``(1, 1)`` after a reset, so the same
    state would get two keys. Equal to ``env.hash()`` wherever ``agent_pos`` holds plain ints.
    """
    env = env.unwrapped
    digest = hashlib.sha256()
    pos = tuple(int(v) for v in env.agent_pos)
    for item in (env.grid.encode().tolist(), pos, int(env.agent_dir)):
        digest.update(str(item).encode("utf8"))
    return digest.hexdigest()[:16]


#: Built-in goal functions, by name (for :func:`resolve_function`).
MINIGRID_GOALS = ("agent_cell",)
GOAL_BUILTINS: dict[str, Callable] = {"agent_cell": agent_cell}
#: Built-in state-key functions, by name.
KEY_BUILTINS: dict[str, Callable] = {"minigrid": minigrid_key}


def resolve_function(spec: str, param: str, builtins: dict[str, Callable]) -> Callable:
    """A built-in by name, or 'module:function' imported (ConfigError naming `param` if it cannot be imported,
    is not 'module:function', or is not callable). ``function`` may be dotted (``module:Class.method``)."""
    names = ", ".join(sorted(builtins)) or "none"
    if not isinstance(spec, str) or not spec.strip():
        raise ConfigError(f"{param}: must be a built-in ({names}) or 'module:function', got {_short(spec)}")
    if spec in builtins:
        return builtins[spec]
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name.strip() or not attr.strip():
        raise ConfigError(f"{param}: {spec!r} is neither a built-in ({names}) nor 'module:function'")
    try:
        obj: Any = importlib.import_module(module_name.strip())
    except Exception as exc:  # any import failure: missing module, syntax error, error at import time
        raise ConfigError(f"{param}: cannot import {spec!r}: {type(exc).__name__}: {_one_line(exc, 200)}") from exc
    for part in attr.strip().split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError as exc:
            raise ConfigError(f"{param}: cannot import {spec!r}: {module_name!r} has no attribute {attr!r}") from exc
    if not callable(obj):
        raise ConfigError(f"{param}: {spec!r} is not callable (it is a {type(obj).__name__})")
    return obj


def grid_walls(env) -> np.ndarray | None:
    """(H, W) bool, True where a Minigrid cell is a wall, indexed [row=y, col=x]; None for an env without a grid."""
    grid = getattr(getattr(env, "unwrapped", env), "grid", None)
    if grid is None or not hasattr(grid, "get"):
        return None
    walls = np.zeros((grid.height, grid.width), dtype=bool)
    for y in range(grid.height):
        for x in range(grid.width):
            cell = grid.get(x, y)
            walls[y, x] = cell is not None and getattr(cell, "type", None) == "wall"
    return walls


def _copier(env) -> Callable[[Any], Any]:
    """A deep-copy function for ``env``: ``copy.deepcopy``, or a pickle round trip where that is the same thing.

    Both copy through the same ``__reduce_ex__`` / ``__getstate__`` protocol; the round trip runs in C
    (about 3x faster on a Minigrid env). It is used only when ``env`` pickles and no layer of its wrapper
    chain defines ``__deepcopy__``; a later copy that does not pickle falls back to ``copy.deepcopy``.
    """
    layer, layers = env, []
    while layer is not None and len(layers) < 64:
        layers.append(layer)
        layer = getattr(layer, "env", None)
    if any("__deepcopy__" in vars(cls) for obj in layers for cls in type(obj).__mro__[:-1]):
        return copy.deepcopy
    try:
        pickle.loads(pickle.dumps(env, protocol=pickle.HIGHEST_PROTOCOL))
    except Exception:
        return copy.deepcopy

    def clone(obj):
        try:
            return pickle.loads(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))
        except Exception:
            return copy.deepcopy(obj)

    return clone


# ----------------------------------------------------------------------------------------------- env


def _env_id(env) -> str:
    spec = getattr(env, "spec", None)
    if spec is not None and getattr(spec, "id", None):
        return spec.id
    return type(getattr(env, "unwrapped", env)).__name__


def make_env(env_id: str, kwargs: dict, seed: int):
    """gym.make(env_id, **kwargs), then reset(seed=seed); returns (env, first observation).

    ``env_id`` may be ``'module:Id'`` (the module is imported first, as gym.make does); ids starting with
    ``MiniGrid-`` or ``BabyAI-`` import ``minigrid``, which registers them. ConfigError for an unknown id
    (``env.id``, with close matches), kwargs the env does not take (``env.kwargs``), a bad seed
    (``env.seed``) and an action space that is not Discrete (``env.id``).
    """
    if not isinstance(env_id, str) or not env_id.strip():
        raise ConfigError(f"env.id: must be a Gymnasium id such as 'MiniGrid-FourRooms-v0', got {_short(env_id)}")
    if kwargs is None:
        kwargs = {}
    if not isinstance(kwargs, Mapping) or not all(isinstance(k, str) for k in kwargs):
        raise ConfigError(f"env.kwargs: must be a mapping of keyword arguments for gym.make, got {_short(kwargs)}")
    if not _is_int(seed):
        raise ConfigError(f"env.seed: must be an integer, got {_short(seed)}")
    module_name, _, name = env_id.strip().rpartition(":")
    if module_name:
        try:
            importlib.import_module(module_name)
        except Exception as exc:
            raise ConfigError(
                f"env.id: cannot import {module_name!r} (named in {env_id!r}): {type(exc).__name__}: {_one_line(exc, 200)}"
            ) from exc
    missing = ""
    if name.startswith(_MINIGRID_PREFIXES):
        try:
            import minigrid  # noqa: F401  (registers the MiniGrid-* and BabyAI-* ids)
        except ImportError:
            missing = "; minigrid, which registers it, is not installed"
    if name not in gym.registry:
        close = difflib.get_close_matches(name, list(gym.registry), n=3)
        hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
        raise ConfigError(
            f"env.id: unknown Gymnasium id {name!r}{hint}{missing}; an id that another package registers needs that "
            f"package imported first: write it as 'package:{name}' (this module imports minigrid itself for "
            f"'MiniGrid-' and 'BabyAI-' ids)"
        )
    try:
        env = gym.make(name, **kwargs)
    except gym.error.DependencyNotInstalled as exc:
        raise ConfigError(f"env.id: {name!r} needs a package that is not installed: {_one_line(exc, 300)}") from exc
    except TypeError as exc:
        raise ConfigError(f"env.kwargs: {name!r} does not take {_short(dict(kwargs))}: {_one_line(exc, 300)}") from exc
    except Exception as exc:  # the env's own checks of its arguments (Minigrid asserts sizes)
        param = "env.kwargs" if kwargs else "env.id"
        raise ConfigError(
            f"{param}: {name!r} refused {_short(dict(kwargs))}: {type(exc).__name__}: {_one_line(exc, 300)}"
        ) from exc
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        env.close()
        kind = "continuous" if isinstance(space, spaces.Box) else "non-Discrete"
        raise ConfigError(
            f"env.id: {name!r} has a {kind} action space {_one_line(space, 120)}; only a Discrete action space can be enumerated"
        )
    try:
        obs, _info = env.reset(seed=int(seed))
    except Exception as exc:  # a start the kwargs make impossible (Minigrid's agent_start_pos off the grid)
        env.close()
        param = "env.kwargs" if kwargs else "env.id"
        raise ConfigError(
            f"{param}: {name!r} with {_short(dict(kwargs))} could not reset at seed {seed}: "
            f"{type(exc).__name__}: {_one_line(exc, 300)}"
        ) from exc
    return env, obs


# ---------------------------------------------------------------------------------------- enumeration


@dataclass(frozen=True, eq=False)
class Enumeration:
    """The tabular model of an enumerated world: S states, A kept actions, G distinct goals.

    keys          (S,) state keys, in BFS order (state 0 = the reset state)
    next_state    (S, A) int64, successor of each state under each kept action (terminal rows: itself)
    terminal      (S,) bool, True where the step into the state terminated the episode (absorbing)
    achieved      (S,) int64, index into goal_values of the state's achieved goal
    goal_values   (G,) distinct goal values, in order of first appearance in BFS order
    observations  (S, D) float32, the env's own observation of each state, flattened
    actions       (A,) the kept action indices of the env (column a of next_state is action actions[a])
    copies        (S,) deep copies of the (wrapped) env standing in each state, or None (keep_copies off)
    cells         (S, 2) int64 (row, col) of the agent's cell, or None (no agent_pos / agent_dir)
    dirs          (S,) int64 agent_dir, or None
    """

    keys: tuple
    next_state: np.ndarray
    terminal: np.ndarray
    achieved: np.ndarray
    goal_values: tuple
    observations: np.ndarray
    actions: tuple[int, ...]
    copies: tuple | None = None
    cells: np.ndarray | None = None
    dirs: np.ndarray | None = None

    @property
    def n_states(self) -> int:
        """S."""
        return len(self.keys)

    @property
    def n_goals(self) -> int:
        """G."""
        return len(self.goal_values)


def _check_actions(actions, space: spaces.Discrete) -> tuple[int, ...]:
    """The kept actions as a tuple of ints, each one of the Discrete space's, distinct."""
    lo, n = int(space.start), int(space.n)
    allowed = f"distinct ints in [{lo}, {lo + n - 1}]"
    if actions is None:
        return tuple(range(lo, lo + n))
    if isinstance(actions, (str, bytes)) or not isinstance(actions, (Sequence, np.ndarray)):
        raise ConfigError(f"env.actions: must be null (all actions) or a list of {allowed}, got {_short(actions)}")
    kept = list(actions)
    if not kept:
        raise ConfigError(f"env.actions: must keep at least one action ({allowed}), got an empty list")
    for a in kept:
        if not _is_int(a) or not lo <= int(a) < lo + n:
            raise ConfigError(f"env.actions: {_short(a)} is not an action of {_one_line(space)}; use {allowed}")
    out = tuple(int(a) for a in kept)
    repeated = sorted({a for a in out if out.count(a) > 1})
    if repeated:
        raise ConfigError(f"env.actions: action {repeated[0]} is listed more than once; use {allowed}")
    return out


def _observation_flattener(space: spaces.Space) -> Callable[[Any], np.ndarray]:
    """obs -> (D,) float32, per the module's rules (numeric leaves in sorted key order)."""
    leaves: list[tuple[tuple, spaces.Space]] = []

    def walk(path: tuple, sub: spaces.Space) -> None:
        if isinstance(sub, spaces.Dict):
            for k in sorted(sub.spaces, key=str):
                walk(path + (k,), sub.spaces[k])
        elif isinstance(sub, spaces.Tuple):
            for i, s in enumerate(sub.spaces):
                walk(path + (i,), s)
        elif isinstance(sub, _NUMERIC_SPACES):
            leaves.append((path, sub))

    walk((), space)

    def flatten(obs) -> np.ndarray:
        parts = []
        for path, sub in leaves:
            value = obs
            for k in path:
                value = value[k]
            parts.append(np.asarray(spaces.flatten(sub, value), dtype=np.float32).ravel())
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.float32)

    return flatten


def enumerate_world(
    env,
    first_obs,
    actions,
    max_states: int,
    goal_fn: Callable,
    key_fn: Callable,
    keep_copies: bool = False,
    *,
    goal_name: str = "goal",
    key_name: str = "state_key",
) -> Enumeration:
    """Breadth-first enumeration of the states reachable from ``env`` (already reset; never stepped itself).

    ``first_obs`` is the reset observation; ``actions`` the kept actions (None: all); ``goal_fn`` and
    ``key_fn`` are called on each state's ``env.unwrapped`` (``goal_name`` and ``key_name`` are their
    specs, for error messages). With ``keep_copies`` the result holds one deep copy of the env per state.
    Rules and errors: see the module docstring.
    """
    env_id = _env_id(env)
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        raise ConfigError(
            f"env.id: {env_id!r} has a non-Discrete action space {_one_line(space, 120)}; it cannot be enumerated"
        )
    kept = _check_actions(actions, space)
    if not _is_int(max_states) or int(max_states) < 1:
        raise ConfigError(f"env.max_states: must be a positive integer, got {_short(max_states)}")
    max_states = int(max_states)
    try:
        flatten = _observation_flattener(env.observation_space)
    except Exception as exc:
        raise ConfigError(f"env.id: {env_id!r}: cannot read its observation space: {_one_line(exc, 200)}") from exc

    def call(fn: Callable, param: str, name: str, state_env) -> Any:
        try:
            value = fn(state_env.unwrapped)
        except Exception as exc:
            raise ConfigError(f"{param}: {name} raised {type(exc).__name__}: {_one_line(exc, 200)}") from exc
        try:
            hash(value)
        except TypeError as exc:
            raise ConfigError(f"{param}: {name} returned an unhashable {type(value).__name__}") from exc
        return value

    def key_of(state_env) -> Any:
        return call(key_fn, "env.state_key", key_name, state_env)

    def observe(obs, state: int) -> np.ndarray:
        try:
            flat = flatten(obs)
        except Exception as exc:
            raise ConfigError(
                f"env.id: {env_id!r}: the observation of state {state} does not fit its observation space: "
                f"{type(exc).__name__}: {_one_line(exc, 200)}"
            ) from exc
        if observations and flat.shape != observations[0].shape:
            raise ConfigError(
                f"env.id: {env_id!r}: the observation of state {state} flattens to {flat.shape[0]} numbers, "
                f"state 0's to {observations[0].shape[0]}"
            )
        return flat

    def step(state_env, a: int, state: int):
        try:
            obs, _reward, terminated, _truncated, _info = state_env.step(a)
        except Exception as exc:
            raise ConfigError(
                f"env.id: {env_id!r} raised {type(exc).__name__} stepping state {state} with action {a}: {_one_line(exc, 200)}"
            ) from exc
        return obs, bool(terminated)

    base = env.unwrapped
    track_agent = hasattr(base, "agent_pos") and hasattr(base, "agent_dir")

    keys: list = []
    index: dict = {}
    standing: list = []  # the env standing in each state; dropped once expanded unless keep_copies
    terminal: list[bool] = []
    achieved: list[int] = []
    goal_index: dict = {}
    observations: list[np.ndarray] = []
    cells: list[tuple[int, int]] = []
    dirs: list[int] = []

    def add(key, state_env, obs, term: bool) -> int:
        if len(keys) >= max_states:
            raise ConfigError(
                f"env.max_states: more than {max_states} states reachable from the reset state of {env_id!r}; "
                f"raise env.max_states or keep fewer actions"
            )
        s = len(keys)
        goal = call(goal_fn, "env.goal", goal_name, state_env)
        index[key] = s
        keys.append(key)
        standing.append(state_env)
        terminal.append(term)
        achieved.append(goal_index.setdefault(goal, len(goal_index)))
        observations.append(observe(obs, s))
        if track_agent:
            u = state_env.unwrapped
            cells.append((int(u.agent_pos[1]), int(u.agent_pos[0])))
            dirs.append(int(u.agent_dir))
        return s

    clone = _copier(env)
    add(key_of(env), clone(env) if keep_copies else env, first_obs, False)
    next_state: list[list[int]] = []
    s = 0
    while s < len(keys):
        if terminal[s]:
            next_state.append([s] * len(kept))
            s += 1
            continue
        src = standing[s]
        # the env standing in s is ours (not the caller's, not a kept copy): its last step needs no copy
        own = src is not env and not keep_copies
        row = []
        for i, a in enumerate(kept):
            first = clone(src)
            second = src if own and i == len(kept) - 1 else clone(src)
            obs, term = step(first, a, s)
            _, term2 = step(second, a, s)
            key, key2 = key_of(first), key_of(second)
            if key != key2 or term != term2:
                got = f"keys {_short(key)} and {_short(key2)}" if key != key2 else f"terminated={term} and {term2}"
                raise ConfigError(
                    f"env.id: {env_id!r} is not deterministic: state {s} (key {_short(keys[s])}) action {a} gave {got}"
                )
            t = index.get(key)
            if t is None:
                t = add(key, first, obs, term)
            elif terminal[t] != term:
                raise ConfigError(
                    f"env.id: {env_id!r} is not deterministic: state {s} (key {_short(keys[s])}) action {a} entered "
                    f"state {t} (key {_short(key)}) with terminated={term}, but it was first entered with "
                    f"terminated={terminal[t]}"
                )
            row.append(t)
        next_state.append(row)
        if not keep_copies:
            standing[s] = None
        s += 1

    def frozen(array: np.ndarray) -> np.ndarray:
        array.setflags(write=False)
        return array

    width = observations[0].shape[0]
    return Enumeration(
        keys=tuple(keys),
        next_state=frozen(np.asarray(next_state, dtype=np.int64).reshape(len(keys), len(kept))),
        terminal=frozen(np.asarray(terminal, dtype=bool)),
        achieved=frozen(np.asarray(achieved, dtype=np.int64)),
        goal_values=tuple(goal_index),
        observations=frozen(np.stack(observations).astype(np.float32, copy=False).reshape(len(keys), width)),
        actions=kept,
        copies=tuple(standing) if keep_copies else None,
        cells=frozen(np.asarray(cells, dtype=np.int64).reshape(len(keys), 2)) if track_agent else None,
        dirs=frozen(np.asarray(dirs, dtype=np.int64)) if track_agent else None,
    )
