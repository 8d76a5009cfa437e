"""One view of every tabular world the pipeline runs on: four-rooms style gridworlds, LavaWorld, and any
deterministic discrete-action Gymnasium world (``gym``, enumerated by uvfa.envs.gym_world).

A :class:`World` holds what the stages need whatever the environment: the tabular model (for
ground truth and policy quality) with each state's achieved goal (goals as sets of states, uvfa.core.goals),
each state's (room, row, col), the observation of each state (section 4.2; what a learner over observations
sees), input features for phi and psi, and a flat map for figures (rooms drawn side by side).

It is the one world type: the pipeline's stages and the experiments (uvfa.experiments) all build theirs
here, by name through one registry (:data:`WORLDS`, :func:`load_world`, :func:`make_world`), from layout text
(:func:`world_from_text`) or from a parsed gridworld layout and its model (:func:`grid_world`), and take their
network inputs from :meth:`World.features` and :meth:`World.goal_features`. A new world is one :data:`WORLDS`
entry: a loader taking the ``env`` config (uvfa.core.config.EnvConfig) and returning a World.

``env.name`` selects the world:

    four_rooms                    the paper's four-rooms gridworld (supplement, Fig. 4)
    four_rooms_8x8, open_grid_8x8 supplement D's 8 x 8 gridworlds (uvfa.envs.gridworld.LAYOUTS)
    file                          a gridworld layout file (``w`` wall, space free)
    one_room_7x7, two_rooms_7x7,  the built-in LavaWorld variants (uvfa.envs.lavaworld)
    three_rooms_7x7, two_rooms_10x10
    two_rooms_10x10_portal        two_rooms_10x10 with each room's entry cell beside its own door (supplement D;
                                  uvfa.envs.lavaworld.MOVED_ENTRY_LAYOUTS)
    lava_file                     a LavaWorld layout file (``w . L D E``, rooms split by blank lines)
    gym                           a Gymnasium world (``env.id``, ``env.goal``, ...; uvfa.envs.gym_world)
    minigrid_fourrooms,           named gym worlds (:data:`GYM_WORLDS`): Minigrid's FourRooms, DoorKey-8x8 and
    minigrid_doorkey_8x8,         Empty-5x5 at seed 0, a goal the agent's cell
    minigrid_empty_5x5

Observations: LavaWorld's are (H, W, 4) binary pixels of the current room, channels agent,
lava, empty, door (section 4.2). A gridworld's are (H, W, 2), channels agent, empty: the whole
grid with the agent's cell marked (a choice of ours; the paper uses gridworld states tabularly).
A gym world's are the env's own observation, flattened (D,).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.mdp import TabularMDP
from uvfa.envs.gridworld import Layout, grid_mdp, load_layout, parse_layout, rooms
from uvfa.envs.lavaworld import (
    CHANNELS as LAVA_CHANNELS,
)
from uvfa.envs.lavaworld import (
    FREE,
    LAVA,
    LAVA_LAYOUTS,
    MOVED_ENTRY_LAYOUTS,
    WALL,
    builtin_lava_layout,
    lava_mdp,
    load_lava_layout,
    moved_entry_layout,
    parse_lava_layout,
)
from uvfa.envs.lavaworld import (
    observations as lava_observations,
)

GRID_NAMES = ("four_rooms", "file")
LAVA_NAMES = tuple(LAVA_LAYOUTS) + ("lava_file",)
KINDS = ("gridworld", "lavaworld", "gym")
GRID_CHANNELS = ("agent", "empty")

#: phi / psi input kinds: see :meth:`World.features`.
FEATURE_KINDS = ("onehot", "coords", "observation")


@dataclass(frozen=True)
class World:
    """A tabular world.

    kind: ``gridworld``, ``lavaworld`` or ``gym``; text: its layout as a file draws it (gym: the walls, ``w``).
    mdp: next_state (S, A), gamma_ext (S,), achieved (S,) or None (every state its own goal).
    cells: (S, 3) int, (room, row, col) of each state (room 0 in a gridworld; gym: the agent's cell).
    terrain: (R, H, W) uint8, lavaworld codes WALL / FREE / LAVA / DOOR.
    observations: (S, H, W, C) uint8, one-hot pixels over ``channels``; gym: (S, D) float32, the env's own.
    dirs: (S,) int, the agent's heading (Minigrid), or None.
    goal_cells: (G, 3) int, (room, row, col) of each goal (the cell of its first state), or None where goals are
      states (then a goal's cell is its state's).
    goal_values: (G,) the goal function's value of each goal, as text (gym), or ().
    """

    kind: str
    text: str
    mdp: TabularMDP
    cells: np.ndarray
    terrain: np.ndarray
    observations: np.ndarray | None
    channels: tuple[str, ...]
    dirs: np.ndarray | None = None
    goal_cells: np.ndarray | None = None
    goal_values: tuple[str, ...] = ()

    @property
    def n_goals(self) -> int:
        """G: the number of goals (S where goals are states)."""
        return self.mdp.n_goals

    @property
    def goals_are_states(self) -> bool:
        return self.mdp.achieved is None

    @cached_property
    def q_star(self) -> np.ndarray:
        """(G, S, A): Q*_g(s, a) of every goal (supplement A; uvfa.core.truth.value_iteration), computed once per
        World, for the experiments that score against every goal (G = S where goals are states)."""
        from uvfa.core.truth import value_iteration  # numba loads only where Q* is computed

        return value_iteration(self.mdp, np.arange(self.n_goals))

    def goal_candidates(self, lava_goals: bool = False) -> np.ndarray:
        """The goals a split may draw (section 4: goals are states, G subset of S): every state, or, unless
        ``lava_goals``, every state but the lava cells (a gridworld has none); where goals are sets of states (a gym
        world), every goal. (K,) int."""
        if not self.goals_are_states:
            return np.arange(self.n_goals)
        return np.arange(self.n_states) if lava_goals else np.flatnonzero(~self.lava)

    def goal_cell(self, goals: np.ndarray) -> np.ndarray:
        """(K, 3) (room, row, col) of ``goals`` (K,)."""
        goals = np.asarray(goals, dtype=np.int64)
        return self.cells[goals] if self.goal_cells is None else self.goal_cells[goals]

    def goal_rooms(self) -> np.ndarray:
        """(G,) int: the room of each goal, for section 4.3's held-out room (Fig. 8). A gridworld's rooms are the
        connected components of its free cells once doorways are removed (uvfa.envs.gridworld.rooms: numbered in
        row-major order of their first cell, -1 on a doorway); a gym world's are those of its wall map (``text``),
        a goal's room that of its cell; a LavaWorld's are its own rooms (``cells[:, 0]``; doors inside their room)."""
        if self.kind == "lavaworld":
            return self.cells[:, 0].copy()
        layout = parse_layout(self.text, source=f"the {self.kind}'s map")
        room = rooms(layout)
        if self.goals_are_states:
            return room
        cells = self.goal_cell(np.arange(self.n_goals))
        return room[layout.state_index()[cells[:, 1], cells[:, 2]]]

    @property
    def n_states(self) -> int:
        return int(self.cells.shape[0])

    @property
    def n_actions(self) -> int:
        return self.mdp.n_actions

    @property
    def n_rooms(self) -> int:
        return int(self.terrain.shape[0])

    @property
    def height(self) -> int:
        return int(self.terrain.shape[1])

    @property
    def width(self) -> int:
        return int(self.terrain.shape[2])

    @property
    def lava(self) -> np.ndarray:
        """(S,) bool: lava states."""
        return self.terrain[self.cells[:, 0], self.cells[:, 1], self.cells[:, 2]] == LAVA

    def features(self, kind: str, states: np.ndarray | None = None) -> np.ndarray:
        """Inputs of phi (state part) or psi for ``states`` (K,; None: every state, in order). Returns float32 (K, F).

        ``onehot``: one-hot of the cell over R * H * W (tabular); in a gym world, where a cell holds several
        states (headings, a carried key), one-hot of the state over S; ``coords``: (row / (H - 1),
        col / (W - 1)), and room / (R - 1) when R > 1 (reveals the true state), and heading / 3 where the world
        has headings; ``observation``: the flattened observation (H * W * C pixels; gym: the env's own), all the
        learner of section 4.2 sees: states that look alike get equal inputs.
        """
        states = np.arange(self.n_states) if states is None else np.asarray(states, dtype=np.int64)
        if self.kind == "gym" and kind in ("onehot", "coords"):
            return self._gym_features(kind, states)
        return self._cell_features(kind, self.cells[states], states)

    def goal_features(self, kind: str, goals: np.ndarray | None = None) -> np.ndarray:
        """Inputs of psi for ``goals`` (K,; None: every goal). Returns float32 (K, F).

        Where goals are states, the features of those states (:meth:`features`). Otherwise the goal's cell
        (:meth:`goal_cell`): ``onehot`` over R * H * W, ``coords`` (row / (H - 1), col / (W - 1)); ``observation``
        is refused (a goal that is a set of states has no one observation).
        """
        goals = np.arange(self.n_goals) if goals is None else np.asarray(goals, dtype=np.int64)
        if self.goals_are_states:
            return self.features(kind, goals)
        if kind == "observation":
            raise ConfigError(
                "goal_features: observation needs goals that are states; this world's goals are sets of states "
                "(use onehot or coords)"
            )
        return self._cell_features(kind, self.goal_cell(goals), goals)

    def _gym_features(self, kind: str, states: np.ndarray) -> np.ndarray:
        if kind == "onehot":
            out = np.zeros((len(states), self.n_states), dtype=np.float32)
            out[np.arange(len(states)), states] = 1.0
            return out
        coords = self._cell_features("coords", self.cells[states], states)
        if self.dirs is None:
            return coords
        return np.concatenate([coords, (self.dirs[states] / 3.0).astype(np.float32)[:, None]], axis=1)

    def _cell_features(self, kind: str, cells: np.ndarray, states: np.ndarray) -> np.ndarray:
        if kind == "onehot":
            out = np.zeros((len(states), self.n_rooms * self.height * self.width), dtype=np.float32)
            flat = (cells[:, 0] * self.height + cells[:, 1]) * self.width + cells[:, 2]
            out[np.arange(len(states)), flat] = 1.0
            return out
        if kind == "coords":
            scale = np.array(
                [max(self.n_rooms - 1, 1), max(self.height - 1, 1), max(self.width - 1, 1)], dtype=np.float64
            )
            coords = cells / scale
            return (coords if self.n_rooms > 1 else coords[:, 1:]).astype(np.float32)
        if kind == "observation":
            if self.observations is None:
                raise ConfigError("features: observation needs the world's observations, which this view lacks")
            return self.observations[states].reshape(len(states), -1).astype(np.float32)
        raise ConfigError(f"features: must be one of {', '.join(FEATURE_KINDS)}, got {kind!r}")

    def map_view(self) -> MapView:
        """The rooms side by side on one flat map (one wall column between rooms), for figures (:class:`MapView`).

        One map point per distinct cell: a state where each state is a cell; in a gym world the states of a cell
        (its headings, a carried key) share its point, and :meth:`MapView.project` averages over them.
        """
        r, h, w = self.terrain.shape
        walls = np.ones((h, r * (w + 1) - 1), dtype=bool)
        flat = np.stack([self.cells[:, 1], self.cells[:, 0] * (w + 1) + self.cells[:, 2]], axis=1)
        if self.kind == "gym":
            points, point_of_state = np.unique(flat, axis=0, return_inverse=True)
            point_of_state = point_of_state.reshape(-1)
            lava = np.zeros(len(points), dtype=bool)
        else:
            points, point_of_state, lava = flat, np.arange(self.n_states), self.lava
        goal_flat = self.goal_cell(np.arange(self.n_goals))
        goal_flat = np.stack([goal_flat[:, 1], goal_flat[:, 0] * (w + 1) + goal_flat[:, 2]], axis=1)
        index = {tuple(p): i for i, p in enumerate(points.tolist())}
        point_of_goal = np.array([index.get(tuple(p), -1) for p in goal_flat.tolist()], dtype=np.int64)
        walls[points[:, 0], points[:, 1]] = False
        return MapView(walls, points, len(points), lava, point_of_state, point_of_goal, self.kind != "gym")


@dataclass(frozen=True)
class MapView:
    """A world drawn flat for figures (uvfa.plots.pipeline draws anything with ``walls``, ``cells``, ``n_states``).

    walls: (H, W') bool, True off the map points (walls, doors, gaps); cells: (P, 2) (row, col) of each map point;
    n_states: P (the name the figures read); lava: (P,) bool; point_of_state: (S,) each state's point;
    point_of_goal: (G,) each goal's point (-1 off the map); moves: the actions are the map's four moves (up, right,
    down, left), so greedy arrows mean something.
    """

    walls: np.ndarray
    cells: np.ndarray
    n_states: int
    lava: np.ndarray
    point_of_state: np.ndarray
    point_of_goal: np.ndarray
    moves: bool

    def project(self, values: np.ndarray) -> np.ndarray:
        """(..., S) per-state values -> (..., P): the mean over the states at each map point."""
        values = np.asarray(values, dtype=np.float64)
        counts = np.bincount(self.point_of_state, minlength=self.n_states)
        flat = values.reshape(-1, values.shape[-1])
        out = np.stack([np.bincount(self.point_of_state, weights=row, minlength=self.n_states) for row in flat])
        return (out / np.maximum(counts, 1)).reshape(*values.shape[:-1], self.n_states)


def grid_world(layout: Layout, mdp: TabularMDP) -> World:
    """The World of a parsed gridworld ``layout`` with its model ``mdp`` (e.g. grid_mdp's, or the truth stage's tables)."""
    terrain = np.where(layout.walls, WALL, FREE).astype(np.uint8)[None]
    cells = np.concatenate([np.zeros((layout.n_states, 1), dtype=np.int64), layout.cells], axis=1)
    obs = np.zeros((layout.n_states, layout.height, layout.width, 2), dtype=np.uint8)
    obs[..., 1] = ~layout.walls
    s = np.arange(layout.n_states)
    obs[s, layout.cells[:, 0], layout.cells[:, 1], 1] = 0
    obs[s, layout.cells[:, 0], layout.cells[:, 1], 0] = 1
    return World("gridworld", layout.to_text(), mdp, cells, terrain, obs, GRID_CHANNELS)


def _lava_world(layout, gamma: float) -> World:
    mdp = lava_mdp(layout, gamma)
    return World(
        "lavaworld",
        layout.to_text(),
        mdp,
        layout.cells.astype(np.int64),
        layout.terrain,
        lava_observations(layout),
        LAVA_CHANNELS,
    )


def _grid_loader(cfg) -> World:
    layout = load_layout(cfg.name, cfg.layout_file)
    return grid_world(layout, grid_mdp(layout, cfg.gamma))


def _lava_file_loader(cfg) -> World:
    if not cfg.layout_file:
        raise ConfigError.of("env.layout_file", "required when env.name is lava_file")
    return _lava_world(load_lava_layout(cfg.layout_file), cfg.gamma)


def _lava_loader(cfg) -> World:
    return _lava_world(builtin_lava_layout(cfg.name), cfg.gamma)


def _moved_entry_loader(cfg) -> World:
    return _lava_world(moved_entry_layout(cfg.name), cfg.gamma)


def _gym_loader(cfg) -> World:
    from uvfa.envs.gym_world import gym_world  # gymnasium ids and minigrid load only for a gym world

    return gym_world(gym_config(cfg))


#: Named gym worlds: a registry name for a fixed Gymnasium world and its ``env`` keys, so that a config that takes a
#: world by name only (the paper-figure experiments) can take one. ``env.gamma`` is still the config's.
GYM_WORLDS: dict[str, dict] = {
    "minigrid_fourrooms": {"id": "MiniGrid-FourRooms-v0", "seed": 0, "actions": (0, 1, 2)},  # left, right, forward
    "minigrid_doorkey_8x8": {"id": "MiniGrid-DoorKey-8x8-v0", "seed": 0, "actions": (0, 1, 2, 3, 5)},  # no drop
    "minigrid_empty_5x5": {"id": "MiniGrid-Empty-5x5-v0", "seed": 0, "actions": (0, 1, 2)},  # 34 states, 9 goals
}


def gym_config(cfg):
    """The ``env`` config of a gym world with its keys filled in (a named gym world's from :data:`GYM_WORLDS`, name
    ``gym``), or None for a world that is not a Gymnasium env."""
    import dataclasses

    if cfg.name == "gym":
        return cfg
    if cfg.name in GYM_WORLDS:
        keys = {"goal": "agent_cell", "state_key": "minigrid", "kwargs": {}, **GYM_WORLDS[cfg.name]}
        return dataclasses.replace(cfg, name="gym", **keys)
    return None


#: The one registry of worlds: ``env.name`` -> loader (the ``env`` config -> World). A new world is one entry.
WORLDS: dict[str, Callable[..., World]] = {
    "four_rooms": _grid_loader,
    "four_rooms_8x8": _grid_loader,
    "open_grid_8x8": _grid_loader,
    "file": _grid_loader,
    **{name: _lava_loader for name in LAVA_LAYOUTS},
    **{name: _moved_entry_loader for name in MOVED_ENTRY_LAYOUTS},
    "lava_file": _lava_file_loader,
    "gym": _gym_loader,
    **{name: _gym_loader for name in GYM_WORLDS},
}
ENV_NAMES = tuple(WORLDS)
#: names whose world reads ``env.layout_file``
LAYOUT_FILE_NAMES = ("file", "lava_file")
#: the worlds whose goals are states (the paper's gridworlds and LavaWorld)
STATE_GOAL_NAMES = tuple(name for name in WORLDS if name != "gym" and name not in GYM_WORLDS)
#: the worlds a config that takes a world by name alone can take (a bare ``gym`` needs its ``env`` keys)
NAMED_WORLDS = tuple(name for name in WORLDS if name != "gym")
#: the worlds that a name alone builds, with no layout file (a built-in gridworld or LavaWorld, a named gym world)
NAME_BUILT_WORLDS = tuple(name for name in NAMED_WORLDS if name not in LAYOUT_FILE_NAMES)


def check_world_name(name: str, param: str = "env.name") -> None:
    """A ConfigError naming ``param`` unless ``name`` is a registered world (with the closest names)."""
    if name not in WORLDS:
        close = difflib.get_close_matches(str(name), ENV_NAMES, n=1, cutoff=0.6)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError.of(param, f"unknown environment {name!r}{hint}; allowed are {', '.join(ENV_NAMES)}")


def load_world(cfg) -> World:
    """The world the ``env`` config (uvfa.core.config.EnvConfig) selects, by :data:`WORLDS`."""
    check_world_name(cfg.name)
    return WORLDS[cfg.name](cfg)


def make_world(name: str, layout_file: str | None, gamma: float) -> World:
    """The world ``name`` selects with default settings otherwise (see the module doc); ``layout_file`` is read for
    ``file`` and ``lava_file``."""
    from uvfa.core.config import EnvConfig

    check_world_name(name)
    return load_world(EnvConfig(name=name, layout_file=layout_file or "", gamma=gamma))


def world_from_text(kind: str, text: str, gamma: float, source: str = "layout") -> World:
    """Rebuild a World from the layout text and kind a stage stored in its metadata (gridworld, lavaworld; a gym
    world is rebuilt from its tables, uvfa.envs.gym_world.world_from_tables)."""
    if kind == "gridworld":
        layout = parse_layout(text, source=source)
        return grid_world(layout, grid_mdp(layout, gamma))
    if kind == "lavaworld":
        return _lava_world(parse_lava_layout(text, source=source), gamma)
    raise InputError(f"{source}: unknown world kind {kind!r}; expected one of {', '.join(KINDS[:2])}")


def world_metadata(world: World, gamma: float) -> dict:
    """What rebuilds ``world`` from the env stage's tables (:func:`world_from_text`; a gym world's
    uvfa.envs.gym_world.world_from_tables): the states table's metadata beside its provenance."""
    extra = {}
    if world.kind == "gym":
        from uvfa.envs.gym_world import gym_metadata

        extra = gym_metadata(world)
    return {
        **extra,
        "kind": world.kind,
        "layout": world.text,
        "gamma": gamma,
        "height": world.height,
        "width": world.width,
        "n_rooms": world.n_rooms,
        "n_actions": world.n_actions,
        "channels": ",".join(world.channels),
    }
