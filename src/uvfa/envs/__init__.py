"""The worlds: one tabular goal-env base for the gridworld (four-rooms, section 4) and LavaWorld (section 5), the
`World` view every stage uses, and Gymnasium registration of the `uvfa/*` ids. Ms Pacman (section 6) lives in
:mod:`uvfa.envs.ms_pacman`, imported on demand because it loads the Arcade Learning Environment.
"""

from __future__ import annotations

import gymnasium as gym

from uvfa.envs.goal_env import GOAL_VIEW_ID, GoalEnvView, goal_env, make_goal_view, register_goal_view
from uvfa.envs.gridworld import (
    ACTION_DELTAS,
    ACTION_NAMES,
    ENV_IDS,
    FOUR_ROOMS,
    FOUR_ROOMS_8X8,
    OPEN_GRID_8X8,
    GridWorldEnv,
    Layout,
    doorways,
    grid_mdp,
    load_layout,
    parse_layout,
    register_envs,
    rooms,
)
from uvfa.envs.lavaworld import (
    CHANNELS,
    CHARS,
    LAVA_2X10_PORTAL_ENTRIES,
    LAVA_ENV_IDS,
    LAYOUT_DIR,
    MOVED_ENTRY_LAYOUTS,
    LavaLayout,
    LavaWorldEnv,
    builtin_lava_layout,
    entries_moved,
    lava_mdp,
    load_lava_layout,
    moved_entry_layout,
    observations,
    parse_lava_layout,
    register_lavaworlds,
    room_pixels,
)
from uvfa.envs.tabular import TabularGoalEnv, goal_step
from uvfa.envs.world import (
    ENV_NAMES,
    FEATURE_KINDS,
    GRID_CHANNELS,
    GRID_NAMES,
    KINDS,
    LAVA_NAMES,
    World,
    grid_world,
    make_world,
    world_from_text,
    world_metadata,
)

#: Ms Pacman's id (uvfa.envs.ms_pacman.ENV_ID), registered here by its entry point's name so that importing this
#: package does not load the Arcade Learning Environment; gym.make imports it.
MS_PACMAN_ID = "uvfa/MsPacman-v0"


def register_all_envs() -> tuple[str, ...]:
    """Register every ``uvfa/*`` world with gymnasium (idempotent); returns their ids, sorted.

    Importing :mod:`uvfa.envs` calls it, as importing ``minigrid`` registers Minigrid's worlds: after
    ``import uvfa.envs`` (or any ``uvfa`` stage or module that imports it), ``gym.make("uvfa/FourRooms-v0")``
    works; without importing it, ``gym.make("uvfa.envs:uvfa/FourRooms-v0")`` imports it first. Ms Pacman is
    registered by the name of its entry point, so the Arcade Learning Environment loads only in ``gym.make``.
    """
    register_envs()
    register_lavaworlds()
    if MS_PACMAN_ID not in gym.registry:
        gym.register(id=MS_PACMAN_ID, entry_point="uvfa.envs.ms_pacman:MsPacmanEnv")
    return tuple(sorted(env_id for env_id in gym.registry if env_id.startswith("uvfa/")))


register_all_envs()

__all__ = [
    "doorways",
    "rooms",
    "TabularGoalEnv",
    "ACTION_DELTAS",
    "ACTION_NAMES",
    "CHANNELS",
    "CHARS",
    "ENV_IDS",
    "ENV_NAMES",
    "FEATURE_KINDS",
    "FOUR_ROOMS",
    "FOUR_ROOMS_8X8",
    "GOAL_VIEW_ID",
    "GRID_CHANNELS",
    "GRID_NAMES",
    "GoalEnvView",
    "GridWorldEnv",
    "KINDS",
    "LAVA_2X10_PORTAL_ENTRIES",
    "LAVA_ENV_IDS",
    "LAVA_NAMES",
    "MS_PACMAN_ID",
    "LAYOUT_DIR",
    "MOVED_ENTRY_LAYOUTS",
    "OPEN_GRID_8X8",
    "LavaLayout",
    "LavaWorldEnv",
    "Layout",
    "World",
    "builtin_lava_layout",
    "entries_moved",
    "goal_env",
    "goal_step",
    "grid_mdp",
    "grid_world",
    "lava_mdp",
    "load_lava_layout",
    "load_layout",
    "moved_entry_layout",
    "make_goal_view",
    "make_world",
    "observations",
    "parse_lava_layout",
    "parse_layout",
    "register_all_envs",
    "register_envs",
    "register_goal_view",
    "register_lavaworlds",
    "room_pixels",
    "world_from_text",
    "world_metadata",
]
