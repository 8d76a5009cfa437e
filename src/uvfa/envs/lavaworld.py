"""LavaWorld: the paper's main test bed (section 4 and 4.2), as layouts, a tabular model and a gymnasium env.

Layout files are ASCII, one text line per grid row, rooms separated by one or more
blank lines (a line that is empty or holds only whitespace). Lines end at ``\\n`` only
(``\\r\\n`` and ``\\r`` read as ``\\n``; uvfa.envs.gridworld.split_lines), so the line an error
names is the line an editor shows. Characters:

    ``w``        wall
    ``.`` or ' ' free cell (draw '.': editors strip trailing spaces, and a row of spaces
                 would read as a blank line)
    ``L``        lava: deadly, touching it ends the episode
    ``D``        the room's door: exactly one per room
    ``E``        the room's entry cell: exactly one per room, a free cell where an agent
                 coming through the previous room's door arrives

Rooms are numbered from 0 in file order. Short rows and short rooms are padded with
walls to the widest row and the tallest room, and cells outside the grid count as
walls, so a room need not draw its outer wall. A layout is refused
(:class:`uvfa.core.errors.ConfigError`, naming the line and column at fault) when it has an
unknown character, a room without exactly one door and one entry, a door that cannot be
reached from its room's entry cell, or any cell that cannot be reached from its room's
entry cell (lava counts as reached when a non-lava cell touches it; lava behind lava is
refused: draw it as a wall).

Dynamics (:func:`lava_mdp`): four actions, 0 up, 1 right, 2 down, 3 left; deterministic;
a move into a wall (or off the grid) stays put. Moving onto the door cell puts the
agent directly on the entry cell of the next room (room k's door leads to room k + 1,
the last room's back to room 0): the door is never a state. Lava cells are states, and
absorbing: gamma_ext(lava) = 0 and every action there stays there.

States: the non-wall, non-door cells (free, entry, lava), as (room, row, col), numbered
room-major, then row-major within a room.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.mdp import TabularMDP
from uvfa.envs.gridworld import ACTION_DELTAS, split_lines
from uvfa.envs.tabular import TabularGoalEnv

#: Cell codes of :attr:`LavaLayout.terrain`.
WALL, FREE, LAVA, DOOR = 0, 1, 2, 3

#: The characters of a layout file and the terrain they draw ('E' is a free cell).
CHARS = {"w": WALL, ".": FREE, " ": FREE, "E": FREE, "L": LAVA, "D": DOOR}

#: Observation channels, in the order of section 4.2: agent, lava, empty space, door.
CHANNELS = ("agent", "lava", "empty", "door")
AGENT, LAVA_CHANNEL, EMPTY_CHANNEL, DOOR_CHANNEL = 0, 1, 2, 3

LAYOUT_DIR = Path(__file__).resolve().parent / "lava_layouts"

#: Built-in layouts: name -> (file in ``lava_layouts/``, registered gymnasium id).
LAVA_LAYOUTS: dict[str, tuple[str, str]] = {
    "one_room_7x7": ("one_room_7x7.txt", "uvfa/LavaWorld-1x7-v0"),  # Figs. 2 and 7
    "two_rooms_7x7": ("two_rooms_7x7.txt", "uvfa/LavaWorld-2x7-v0"),  # Fig. 3
    "three_rooms_7x7": ("three_rooms_7x7.txt", "uvfa/LavaWorld-3x7-v0"),  # Figs. 9 and 12
    "two_rooms_10x10": ("two_rooms_10x10.txt", "uvfa/LavaWorld-2x10-v0"),  # Fig. 11, supplement D
}

#: The registered ids, in the order of :data:`LAVA_LAYOUTS`.
LAVA_ENV_IDS = tuple(env_id for _, env_id in LAVA_LAYOUTS.values())


@dataclass(frozen=True)
class LavaLayout:
    """A parsed LavaWorld layout.

    terrain: (R, H, W) uint8, WALL / FREE / LAVA / DOOR of every cell of every room.
    entries: (R, 2) int, (row, col) of each room's entry cell.
    doors: (R, 2) int, (row, col) of each room's door.
    cells: (S, 3) int, (room, row, col) of each state, room-major then row-major.
    """

    terrain: np.ndarray
    entries: np.ndarray
    doors: np.ndarray
    cells: np.ndarray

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
    def n_states(self) -> int:
        return int(self.cells.shape[0])

    @property
    def lava(self) -> np.ndarray:
        """(S,) bool: which states are lava."""
        return self.terrain[self.cells[:, 0], self.cells[:, 1], self.cells[:, 2]] == LAVA

    def state_index(self) -> np.ndarray:
        """(R, H, W) int: the state of each cell, -1 on walls and doors."""
        index = np.full(self.terrain.shape, -1, dtype=np.int64)
        index[self.cells[:, 0], self.cells[:, 1], self.cells[:, 2]] = np.arange(self.n_states)
        return index

    def entry_states(self) -> np.ndarray:
        """(R,) int: the state of each room's entry cell."""
        index = self.state_index()
        return index[np.arange(self.n_rooms), self.entries[:, 0], self.entries[:, 1]]

    def to_text(self) -> str:
        """The layout as a file would draw it ('.' for free cells, padding drawn as walls)."""
        rooms = []
        for k in range(self.n_rooms):
            chars = np.array(["w", ".", "L", "D"])[self.terrain[k]]
            chars[tuple(self.entries[k])] = "E"
            rooms.append("\n".join("".join(row) for row in chars))
        return "\n\n".join(rooms) + "\n"


def _error(source: str, line: int, col: int, message: str) -> ConfigError:
    return ConfigError(f"{source}: line {line}, column {col}: {message}")


def parse_lava_layout(text: str, source: str = "layout") -> LavaLayout:
    """Parse a LavaWorld layout (format in the module docstring); ``source`` names it in errors."""
    # ---- split into rooms, remembering each row's file line (1-based)
    rooms: list[list[tuple[int, str]]] = []
    current: list[tuple[int, str]] = []
    for number, line in enumerate(split_lines(text), start=1):
        if line.strip() == "":
            if current:
                rooms.append(current)
                current = []
            continue
        current.append((number, line))
    if current:
        rooms.append(current)
    if not rooms:
        raise ConfigError(
            f"{source}: the layout is empty; draw rooms of 'w' (wall), '.' (free), 'L' (lava), "
            "'D' (door) and 'E' (entry), separated by blank lines"
        )
    for room in rooms:
        for number, row in room:
            for c, ch in enumerate(row):
                if ch not in CHARS:
                    raise _error(
                        source,
                        number,
                        c + 1,
                        f"unknown character {ch!r}; allowed are 'w' (wall), '.' or ' ' (free), "
                        "'L' (lava), 'D' (door), 'E' (entry)",
                    )
    # ---- doors and entries: exactly one of each per room
    n_rooms = len(rooms)
    height = max(len(room) for room in rooms)
    width = max(len(row) for room in rooms for _, row in room)
    terrain = np.full((n_rooms, height, width), WALL, dtype=np.uint8)
    entries = np.zeros((n_rooms, 2), dtype=np.int64)
    doors = np.zeros((n_rooms, 2), dtype=np.int64)
    line_of = np.zeros((n_rooms, height), dtype=np.int64)  # file line of each drawn row
    for k, room in enumerate(rooms):
        first, last = room[0][0], room[-1][0]
        found = {"D": [], "E": []}
        for r, (number, row) in enumerate(room):
            line_of[k, r] = number
            for c, ch in enumerate(row):
                terrain[k, r, c] = CHARS[ch]
                if ch in found:
                    found[ch].append((r, c))
        for ch, what, arr in (("D", "door", doors), ("E", "entry cell", entries)):
            if not found[ch]:
                raise _error(
                    source, first, 1, f"room {k} (lines {first}-{last}) has no {what} {ch!r}; draw exactly one"
                )
            if len(found[ch]) > 1:
                r, c = found[ch][1]
                raise _error(source, line_of[k, r], c + 1, f"room {k} has a second {what} {ch!r}; draw exactly one")
            arr[k] = found[ch][0]
    # ---- reachability, room by room: flood from the entry cell through non-lava cells
    for k in range(n_rooms):
        reached = np.zeros((height, width), dtype=bool)
        reached[tuple(entries[k])] = True
        stack = [tuple(entries[k])]
        while stack:
            r, c = stack.pop()
            if terrain[k, r, c] in (LAVA, DOOR):  # lava ends the episode, the door teleports
                continue
            for dr, dc in ACTION_DELTAS:
                rr, cc = r + int(dr), c + int(dc)
                if 0 <= rr < height and 0 <= cc < width and terrain[k, rr, cc] != WALL and not reached[rr, cc]:
                    reached[rr, cc] = True
                    stack.append((rr, cc))
        dr_, dc_ = doors[k]
        if not reached[dr_, dc_]:
            raise _error(
                source,
                line_of[k, dr_],
                dc_ + 1,
                f"room {k}'s door cannot be reached from its entry cell without crossing lava",
            )
        unreached = np.argwhere((terrain[k] != WALL) & ~reached)
        if len(unreached):
            r, c = (int(v) for v in unreached[0])
            what = (
                "this lava cell touches no cell that can be reached"
                if terrain[k, r, c] == LAVA
                else "this cell cannot be reached"
            )
            raise _error(
                source,
                line_of[k, r],
                c + 1,
                f"unreachable cell in room {k}: {what} from the room's entry cell without "
                "crossing lava; make it a wall 'w' or open a way to it",
            )
    # ---- states: non-wall, non-door cells, room-major then row-major
    cells = np.argwhere((terrain != WALL) & (terrain != DOOR)).astype(np.int64)
    return LavaLayout(terrain=terrain, entries=entries, doors=doors, cells=cells)


def load_lava_layout(path: str | os.PathLike) -> LavaLayout:
    """Parse the layout file at ``path``; errors name the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError.of("env.layout_file", f"no such layout file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read layout file ({exc})") from None
    return parse_lava_layout(text, source=str(path))


def builtin_lava_layout(name: str) -> LavaLayout:
    """A built-in layout by name (a key of :data:`LAVA_LAYOUTS`)."""
    if name not in LAVA_LAYOUTS:
        allowed = ", ".join(LAVA_LAYOUTS)
        raise ConfigError.of("env.name", f"unknown LavaWorld layout {name!r}; allowed are {allowed}")
    return load_lava_layout(LAYOUT_DIR / LAVA_LAYOUTS[name][0])


def entries_moved(text: str, entries: tuple[tuple[int, int], ...]) -> str:
    """LavaWorld layout ``text`` (this module's format: rooms separated by blank lines) with room k's entry
    cell 'E' moved to (row, col) ``entries[k]``, which must be a free cell '.'; ValueError otherwise."""
    rooms = [block.splitlines() for block in re.split(r"\n[ \t]*\n", text.strip("\n"))]
    if len(rooms) != len(entries):
        raise ValueError(f"{len(entries)} entry cells for a layout of {len(rooms)} rooms")
    for k, (room, (r, c)) in enumerate(zip(rooms, entries)):
        if not (0 <= r < len(room) and 0 <= c < len(room[r]) and room[r][c] == "."):
            raise ValueError(f"room {k}: ({r}, {c}) is not a free cell '.'")
        room[:] = [row.replace("E", ".") for row in room]
        room[r] = room[r][:c] + "E" + room[r][c + 1 :]
    return "\n\n".join("\n".join(room) for room in rooms) + "\n"


#: Supplement D's 2-room 10x10 LavaWorld with doors that lead both ways alike (ours; the paper gives neither its
#: doors nor its entry cells): ``two_rooms_10x10`` with each room's entry cell moved beside its own door, room 0's
#: from (0, 0) to (8, 9) and room 1's from (0, 9) to (9, 1) (:func:`entries_moved`). Going through a door and
#: straight back costs two steps, so the steps from s to g equal those from g to s, where ``two_rooms_10x10``'s doors
#: lead to the far corner of the next room (steps 4.35 apart on average over goal pairs: scripts/figd_ceiling.py).
LAVA_2X10_PORTAL_ENTRIES = ((8, 9), (9, 1))

#: Built-in layouts with each room's entry cell moved (:func:`entries_moved`): name -> (the :data:`LAVA_LAYOUTS`
#: layout it moves, the entry cell of each room). Each is a uvfa.envs.world.WORLDS entry (no gymnasium id).
MOVED_ENTRY_LAYOUTS: dict[str, tuple[str, tuple[tuple[int, int], ...]]] = {
    "two_rooms_10x10_portal": ("two_rooms_10x10", LAVA_2X10_PORTAL_ENTRIES),  # supplement D's lava_2x10_portal
}


def moved_entry_layout(name: str) -> LavaLayout:
    """A built-in layout with its entry cells moved, by name (a key of :data:`MOVED_ENTRY_LAYOUTS`)."""
    if name not in MOVED_ENTRY_LAYOUTS:
        allowed = ", ".join(MOVED_ENTRY_LAYOUTS)
        raise ConfigError.of("env.name", f"unknown LavaWorld layout {name!r}; allowed are {allowed}")
    base, entries = MOVED_ENTRY_LAYOUTS[name]
    text = entries_moved((LAYOUT_DIR / LAVA_LAYOUTS[base][0]).read_text(), entries)
    return parse_lava_layout(text, source=name)


def lava_mdp(layout: LavaLayout, gamma: float) -> TabularMDP:
    """LavaWorld's model: next_state (S, A) and gamma_ext (S,) = gamma, 0 on lava.

    A move into a wall or off the grid stays put; a move onto the door lands on the next
    room's entry state; lava is absorbing (every action stays). With the section 4
    pseudo-reward, uvfa.core.truth.value_iteration then gives Q*_g(s, a) = 0 wherever the move
    enters lava (gamma_g(lava) = 0 and no reward), unless that lava cell is the goal:
    entering a lava goal from a non-lava cell pays 1 (R_g = 1 iff s' = g and
    gamma_ext(s) != 0). From a lava state nothing is ever paid (gamma_ext(s) = 0 there),
    so Q*_g(lava, a) = 0 for every goal, the lava goal itself included.
    """
    _check_gamma(gamma)
    rooms, rows, cols = layout.cells[:, 0], layout.cells[:, 1], layout.cells[:, 2]
    tr = rows[:, None] + ACTION_DELTAS[None, :, 0]  # (S, A)
    tc = cols[:, None] + ACTION_DELTAS[None, :, 1]
    inside = (tr >= 0) & (tr < layout.height) & (tc >= 0) & (tc < layout.width)
    kr = np.broadcast_to(rooms[:, None], tr.shape)
    cr = np.clip(tr, 0, layout.height - 1)
    cc = np.clip(tc, 0, layout.width - 1)
    kind = np.where(inside, layout.terrain[kr, cr, cc], WALL)
    here = np.broadcast_to(np.arange(layout.n_states)[:, None], tr.shape)
    next_entry = layout.entry_states()[(kr + 1) % layout.n_rooms]
    next_state = np.where(kind == DOOR, next_entry, np.where(kind == WALL, here, layout.state_index()[kr, cr, cc]))
    lava = layout.lava
    next_state = np.where(lava[:, None], here, next_state).astype(np.int64)
    gamma_ext = np.where(lava, 0.0, float(gamma))
    return TabularMDP(next_state=next_state, gamma_ext=gamma_ext)


def _check_gamma(gamma: float) -> None:
    if not 0.0 < gamma < 1.0:
        raise ConfigError.of("env.gamma", f"must lie in (0, 1), got {gamma}")


def room_pixels(layout: LavaLayout) -> np.ndarray:
    """(R, H, W, 4) uint8: each room without the agent (lava, empty, door channels; walls all 0)."""
    pixels = np.zeros((*layout.terrain.shape, len(CHANNELS)), dtype=np.uint8)
    pixels[..., LAVA_CHANNEL] = layout.terrain == LAVA
    pixels[..., EMPTY_CHANNEL] = layout.terrain == FREE
    pixels[..., DOOR_CHANNEL] = layout.terrain == DOOR
    return pixels


def observations(layout: LavaLayout) -> np.ndarray:
    """(S, H, W, 4) uint8: the pixel observation of every state (section 4.2).

    The current room only; each pixel one-hot over (agent, lava, empty, door), the agent's
    cell showing the agent alone; walls and padding are all 0. The room index is not in
    it: states in rooms that look alike have equal observations.
    """
    rooms, rows, cols = layout.cells[:, 0], layout.cells[:, 1], layout.cells[:, 2]
    obs = room_pixels(layout)[rooms].copy()
    s = np.arange(layout.n_states)
    obs[s, rows, cols, :] = 0
    obs[s, rows, cols, AGENT] = 1
    return obs


class LavaWorldEnv(TabularGoalEnv):
    """Goal-conditioned LavaWorld (section 4 of the paper; pixels of section 4.2).

    Layout: several square rooms drawn in ASCII (format in :mod:`uvfa.envs.lavaworld`); each
    has lava cells, one door and one entry cell. Built-ins (:data:`LAVA_LAYOUTS`), each
    room H x W cells, outer wall not drawn: ``one_room_7x7`` (uvfa/LavaWorld-1x7-v0),
    ``two_rooms_7x7`` (-2x7-), ``three_rooms_7x7`` (-3x7-), ``two_rooms_10x10`` (-2x10-).
    States: the non-wall, non-door cells (lava included), room-major then row-major.

    Actions: ``Discrete(4)``: 0 up, 1 right, 2 down, 3 left. Deterministic; a move into a
    wall (or off the grid) stays put; a move onto the door cell lands on the entry cell of
    the next room (the last room's door leads to room 0); the door is never a state.

    Observation: ``Dict(observation=Box(0, 1, (H, W, 4), uint8), desired_goal=Box(same))``:
    the current room as pixels, each one-hot over (agent, lava, empty, door) with walls
    all 0 (:func:`observations`), and the goal state drawn the same way
    (:meth:`goal_observation`). The room index is not observed: rooms that look alike
    alias. ``info`` carries the true state: ``state``, ``room``, ``row``, ``col``,
    ``goal`` (its state index), ``lava`` and ``discount`` = gamma_ext(s).

    Goals: states (lava included). ``reset(options={"goal": g, "state": s})`` fixes them
    (state indices; a start on lava is allowed and already terminal); otherwise the goal
    is drawn uniformly among all states and the start uniformly among the non-lava states
    other than the goal.

    Reward: the pseudo-reward R_g(s, a, s') = 1 iff s' = g and gamma_ext(s) != 0, so
    touching lava never pays, unless that lava cell is the goal, which pays 1 on entering.

    Termination: when gamma_g(s') = 0: on entering the goal or any lava cell
    (gamma_ext(lava) = 0). Lava is absorbing: stepping from it stays, pays 0 and
    terminates again. No truncation: wrap in ``gymnasium.wrappers.TimeLimit``.
    """

    def __init__(
        self,
        layout: LavaLayout | str | os.PathLike = "one_room_7x7",
        gamma: float = 0.9,
        render_mode: str | None = None,
    ):
        if isinstance(layout, LavaLayout):
            self.layout = layout
        elif isinstance(layout, str) and layout in LAVA_LAYOUTS:
            self.layout = builtin_lava_layout(layout)
        else:
            self.layout = load_lava_layout(layout)
        _check_gamma(gamma)
        self.gamma = float(gamma)
        super().__init__(lava_mdp(self.layout, self.gamma), render_mode)
        self._observations = observations(self.layout)
        self._lava = self.layout.lava
        box = spaces.Box(0, 1, shape=self._observations.shape[1:], dtype=np.uint8)
        self.observation_space = spaces.Dict({"observation": box, "desired_goal": box})
        self._state = int(self.layout.entry_states()[0])
        self._goal = self._state

    def goal_observation(self, state: int) -> np.ndarray:
        """(H, W, 4) uint8: the goal ``state`` as a desired pixel grid (a copy)."""
        return self._observations[self._check_state("goal", state)].copy()

    def _obs(self) -> dict:
        return {
            "observation": self._observations[self._state].copy(),
            "desired_goal": self._observations[self._goal].copy(),
        }

    def _info(self) -> dict:
        room, row, col = (int(v) for v in self.layout.cells[self._state])
        return {
            "state": int(self._state),
            "room": room,
            "row": row,
            "col": col,
            "goal": int(self._goal),
            "lava": bool(self._lava[self._state]),
            "discount": float(self.mdp.gamma_ext[self._state]),
        }

    def _draw_start(self, goal: int) -> int:
        """Uniform among the non-lava states other than the goal (the goal itself when there is none)."""
        starts = np.flatnonzero(~self._lava & (np.arange(self.layout.n_states) != goal))
        return goal if len(starts) == 0 else int(starts[self.np_random.integers(len(starts))])

    def render(self):
        """ansi: the current room ('A' agent, 'G' goal when in this room), then the room index."""
        if self.render_mode != "ansi":
            return None
        room, row, col = self.layout.cells[self._state]
        chars = np.array(["w", ".", "L", "D"])[self.layout.terrain[room]]
        chars[tuple(self.layout.entries[room])] = "E"
        g_room, g_row, g_col = self.layout.cells[self._goal]
        if g_room == room:
            chars[g_row, g_col] = "G"
        chars[row, col] = "A"
        return "\n".join("".join(r) for r in chars) + f"\nroom {int(room)}\n"


def register_lavaworlds() -> None:
    """Register the built-in LavaWorlds (:data:`LAVA_ENV_IDS`) with gymnasium (idempotent).

    ``gym.make(env_id, gamma=..., layout=...)`` overrides the defaults; ``layout`` may
    also be a :class:`LavaLayout` or a layout file's path.
    """
    for name, (_, env_id) in LAVA_LAYOUTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="uvfa.envs.lavaworld:LavaWorldEnv", kwargs={"layout": name})
