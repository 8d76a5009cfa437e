"""One view of every tabular world the pipeline runs on: four-rooms style gridworlds and LavaWorld.

A :class:`World` holds what the stages need whatever the environment: the tabular model (for
ground truth and policy quality), each state's (room, row, col), the pixel observation of each
state (section 4.2; what a learner over observations sees), input features for phi and psi, and
a flat map for figures (rooms drawn side by side).

It is the one world type: the pipeline's stages and the experiments (uvfa.experiments) all build theirs
here, by name (:func:`make_world`), from layout text (:func:`world_from_text`) or from a parsed gridworld
layout and its model (:func:`grid_world`), and take their network inputs from :meth:`World.features`.

``env.name`` selects the world (see :func:`make_world`):

    four_rooms                    the paper's four-rooms gridworld (supplement, Fig. 4)
    file                          a gridworld layout file (``w`` wall, space free)
    one_room_7x7, two_rooms_7x7,  the built-in LavaWorld variants (uvfa.envs.lavaworld)
    three_rooms_7x7, two_rooms_10x10
    lava_file                     a LavaWorld layout file (``w . L D E``, rooms split by blank lines)

Observations: LavaWorld's are (H, W, 4) binary pixels of the current room, channels agent,
lava, empty, door (section 4.2). A gridworld's are (H, W, 2), channels agent, empty: the whole
grid with the agent's cell marked (a choice of ours; the paper uses gridworld states tabularly).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.mdp import TabularMDP
from uvfa.envs.gridworld import Layout, grid_mdp, load_layout, parse_layout
from uvfa.envs.lavaworld import (
    CHANNELS as LAVA_CHANNELS,
)
from uvfa.envs.lavaworld import (
    FREE,
    LAVA,
    LAVA_LAYOUTS,
    WALL,
    builtin_lava_layout,
    lava_mdp,
    load_lava_layout,
    parse_lava_layout,
)
from uvfa.envs.lavaworld import (
    observations as lava_observations,
)

GRID_NAMES = ("four_rooms", "file")
LAVA_NAMES = tuple(LAVA_LAYOUTS) + ("lava_file",)
ENV_NAMES = GRID_NAMES + LAVA_NAMES
KINDS = ("gridworld", "lavaworld")
GRID_CHANNELS = ("agent", "empty")

#: phi / psi input kinds: see :meth:`World.features`.
FEATURE_KINDS = ("onehot", "coords", "observation")


@dataclass(frozen=True)
class World:
    """A tabular world.

    kind: ``gridworld`` or ``lavaworld``; text: its layout as a file draws it.
    mdp: next_state (S, A), gamma_ext (S,).
    cells: (S, 3) int, (room, row, col) of each state (room 0 in a gridworld).
    terrain: (R, H, W) uint8, lavaworld codes WALL / FREE / LAVA / DOOR.
    observations: (S, H, W, C) uint8, one-hot pixels over ``channels``.
    """

    kind: str
    text: str
    mdp: TabularMDP
    cells: np.ndarray
    terrain: np.ndarray
    observations: np.ndarray
    channels: tuple[str, ...]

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

        ``onehot``: one-hot of the cell over R * H * W (tabular); ``coords``: (row / (H - 1),
        col / (W - 1)), and room / (R - 1) when R > 1 (reveals the true state);
        ``observation``: the flattened pixel observation (H * W * C), all the learner of
        section 4.2 sees: states that look alike get equal inputs.
        """
        states = np.arange(self.n_states) if states is None else np.asarray(states, dtype=np.int64)
        cells = self.cells[states]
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
            return self.observations[states].reshape(len(states), -1).astype(np.float32)
        raise ConfigError(f"features: must be one of {', '.join(FEATURE_KINDS)}, got {kind!r}")

    def map_view(self) -> SimpleNamespace:
        """The rooms side by side on one flat map (one wall column between rooms), for figures.

        Returns ``walls`` (H, R * (W + 1) - 1) bool (True off the state cells: walls, doors,
        gaps), ``cells`` (S, 2) (row, col) of each state on the map, ``n_states``, and ``lava``
        (S,) bool; it quacks like a gridworld Layout for uvfa.plots.pipeline.
        """
        r, h, w = self.terrain.shape
        walls = np.ones((h, r * (w + 1) - 1), dtype=bool)
        cells = np.stack([self.cells[:, 1], self.cells[:, 0] * (w + 1) + self.cells[:, 2]], axis=1)
        walls[cells[:, 0], cells[:, 1]] = False
        return SimpleNamespace(walls=walls, cells=cells, n_states=self.n_states, lava=self.lava)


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


def make_world(name: str, layout_file: str | None, gamma: float) -> World:
    """The world ``env.name`` selects (see the module doc); ``layout_file`` is read for ``file`` and ``lava_file``."""
    if name in GRID_NAMES:
        layout = load_layout(name, layout_file)
        return grid_world(layout, grid_mdp(layout, gamma))
    if name == "lava_file":
        if not layout_file:
            raise ConfigError("env.layout_file: required when env.name is lava_file")
        return _lava_world(load_lava_layout(layout_file), gamma)
    if name in LAVA_LAYOUTS:
        return _lava_world(builtin_lava_layout(name), gamma)
    raise ConfigError(f"env.name: unknown environment {name!r}; allowed are {', '.join(ENV_NAMES)}")


def world_from_text(kind: str, text: str, gamma: float, source: str = "layout") -> World:
    """Rebuild a World from the layout text and kind a stage stored in its metadata."""
    if kind == "gridworld":
        layout = parse_layout(text, source=source)
        return grid_world(layout, grid_mdp(layout, gamma))
    if kind == "lavaworld":
        return _lava_world(parse_lava_layout(text, source=source), gamma)
    raise InputError(f"{source}: unknown world kind {kind!r}; expected one of {', '.join(KINDS)}")
