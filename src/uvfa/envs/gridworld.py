"""Goal-conditioned gridworlds built from ASCII layouts, and their tabular model.

Layout format: one text row per grid row, ``w`` is a wall, a space is a free cell.
Rows end at ``\\n`` (``\\r\\n`` and ``\\r`` read as ``\\n``, as a text file opened by Python reads them); no other
character ends a row, so an error's line number is the line an editor shows (a form feed or a vertical tab is an
unknown character, not a line break). Every row must have the same length: a space is a cell, so trailing spaces
count (a row of spaces is a row of free cells), and only empty lines at the end of the text are
dropped (a trailing newline is fine). Cells outside the grid count as walls, so a
layout need not draw its outer wall. Every free cell must be reachable from every
other (one connected region of free cells). States are the free cells numbered
row-major (top-left first).

A layout is refused (:class:`uvfa.core.errors.ConfigError`, naming the source and the line
and column at fault, 1-based) when it has an unknown character, has rows of different
lengths (the column is the first cell where the row ends early or runs long), or has a
free cell that cannot be reached; and (naming the source, no line: the fault is the whole
text) when it is empty or has no free cell.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.mdp import TabularMDP
from uvfa.envs.tabular import TabularGoalEnv

#: The four-rooms layout of the paper's Figs. 4 and 8 (supplement, as drawn):
#: 11 x 11 with the outer wall, four rooms, four one-cell doorways, 68 free cells.
FOUR_ROOMS = """\
wwwwwwwwwww
w    w    w
w         w
w    w    w
w    w    w
ww wwwww ww
w    w    w
w    w    w
w         w
w    w    w
wwwwwwwwwww
"""

#: Supplement D's 8 x 8 four-rooms (the supplement does not draw it; ours): an 8 x 8 grid, outer
#: wall not drawn, a wall cross at row 4 and column 4 (rooms 4x4, 4x3, 3x4, 3x3), one doorway in
#: each of the four wall segments; 53 free cells.
FOUR_ROOMS_8X8 = "    w   \n    w   \n        \n    w   \nw wwww w\n    w   \n        \n    w   \n"

#: An open 8 x 8 grid (64 cells), for the 2-D projection of supplement D's learned embeddings.
OPEN_GRID_8X8 = "\n".join(["        "] * 8) + "\n"

#: The built-in layouts by name (:func:`load_layout`; each a uvfa.envs.world.WORLDS entry).
LAYOUTS: dict[str, str] = {"four_rooms": FOUR_ROOMS, "four_rooms_8x8": FOUR_ROOMS_8X8, "open_grid_8x8": OPEN_GRID_8X8}

#: Action a moves by ACTION_DELTAS[a] = (d_row, d_col): 0 up, 1 right, 2 down, 3 left.
ACTION_DELTAS = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=np.int64)
ACTION_NAMES = ("up", "right", "down", "left")


@dataclass(frozen=True)
class Layout:
    """A parsed layout. ``walls``: (H, W) bool; ``cells``: (S, 2) int (row, col) of each state."""

    walls: np.ndarray
    cells: np.ndarray

    @property
    def height(self) -> int:
        return int(self.walls.shape[0])

    @property
    def width(self) -> int:
        return int(self.walls.shape[1])

    @property
    def n_states(self) -> int:
        return int(self.cells.shape[0])

    def state_index(self) -> np.ndarray:
        """(H, W) int: the state of each cell, -1 on walls."""
        index = np.full(self.walls.shape, -1, dtype=np.int64)
        index[self.cells[:, 0], self.cells[:, 1]] = np.arange(self.n_states)
        return index

    def to_text(self) -> str:
        return "\n".join("".join("w" if w else " " for w in row) for row in self.walls) + "\n"


def parse_layout(text: str, source: str = "layout") -> Layout:
    """Parse an ASCII layout; ``source`` names it in errors."""
    rows = split_lines(text)
    while rows and rows[-1] == "":  # a row of spaces is a row of free cells: drop only empty lines
        rows.pop()
    if not rows:
        raise ConfigError(f"{source}: the layout is empty; draw rows of 'w' (wall) and ' ' (free)")
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            if ch not in "w ":
                raise ConfigError(
                    f"{source}: line {r + 1}, column {c + 1}: unknown character {ch!r}; "
                    "allowed are 'w' (wall) and ' ' (free)"
                )
    width = len(rows[0])
    for r, row in enumerate(rows):
        if len(row) != width:
            raise ConfigError(
                f"{source}: line {r + 1}, column {min(len(row), width) + 1}: line {r + 1} has {_columns(len(row))}, "
                f"line 1 has {width} (rows must all be the same length)"
            )
    walls = np.array([[ch == "w" for ch in row] for row in rows], dtype=bool).reshape(len(rows), width)
    if width == 0 or walls.all():
        raise ConfigError(f"{source}: the layout has no free cell; mark free cells with ' '")
    cells = np.argwhere(~walls).astype(np.int64)  # row-major, top-left first
    _check_connected(walls, cells, source)
    return Layout(walls=walls, cells=cells)


def split_lines(text: str) -> list[str]:
    """The lines of ``text`` as an editor numbers them: split at ``\\n`` only, after ``\\r\\n`` and a lone ``\\r`` are
    read as ``\\n`` (Python's universal newlines, what ``Path.read_text`` gives). ``str.splitlines`` would also break
    at form feeds, vertical tabs, ``\\x1c``-``\\x1e``, ``\\x85`` and the Unicode line separators, and number every
    line after one of them one too high. A final ``\\n`` ends the last line (no empty line after it)."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines[-1] == "":
        lines.pop()
    return lines


def _columns(n: int) -> str:
    return f"{n} column" if n == 1 else f"{n} columns"


def _check_connected(walls: np.ndarray, cells: np.ndarray, source: str) -> None:
    """A ConfigError naming the first free cell (row-major) that the first free cell cannot reach.

    Moves are reversible (a step back undoes a step), so one flood fill from the first free cell
    decides whether every free cell reaches every other.
    """
    height, width = walls.shape
    start = (int(cells[0, 0]), int(cells[0, 1]))
    reached = np.zeros(walls.shape, dtype=bool)
    reached[start] = True
    stack = [start]
    while stack:
        r, c = stack.pop()
        for dr, dc in ACTION_DELTAS:
            rr, cc = r + int(dr), c + int(dc)
            if 0 <= rr < height and 0 <= cc < width and not walls[rr, cc] and not reached[rr, cc]:
                reached[rr, cc] = True
                stack.append((rr, cc))
    unreached = np.argwhere(~walls & ~reached)
    if len(unreached):
        r, c = (int(v) for v in unreached[0])
        raise ConfigError(
            f"{source}: free cell at line {r + 1}, column {c + 1} cannot be reached from the free cell at "
            f"line {start[0] + 1}, column {start[1] + 1} (every free cell must reach every other)"
        )


def load_layout(name: str, layout_file: str | Path | None = None) -> Layout:
    """A built-in layout by ``name``, or the file ``layout_file`` when ``name == "file"``."""
    if name == "file":
        if not layout_file:
            raise ConfigError.of("env.layout_file", "must name a layout file when env.name is 'file'")
        path = Path(layout_file)
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise ConfigError.of("env.layout_file", f"no such layout file: {path}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: cannot read layout file ({exc})") from None
        return parse_layout(text, source=str(path))
    if name not in LAYOUTS:
        allowed = ", ".join([*LAYOUTS, "file"])
        raise ConfigError.of("env.name", f"unknown environment {name!r}; allowed are {allowed}")
    return parse_layout(LAYOUTS[name], source=name)


def grid_mdp(layout: Layout, gamma: float) -> TabularMDP:
    """The gridworld's model: moves by ACTION_DELTAS, a move into a wall stays put; gamma_ext = gamma everywhere."""
    target = layout.cells[:, None, :] + ACTION_DELTAS[None, :, :]  # (S, A, 2)
    inside = (
        (target[..., 0] >= 0)
        & (target[..., 0] < layout.height)
        & (target[..., 1] >= 0)
        & (target[..., 1] < layout.width)
    )
    r = np.clip(target[..., 0], 0, layout.height - 1)
    c = np.clip(target[..., 1], 0, layout.width - 1)
    free = inside & ~layout.walls[r, c]
    index = layout.state_index()
    here = np.broadcast_to(np.arange(layout.n_states)[:, None], free.shape)
    next_state = np.where(free, index[r, c], here).astype(np.int64)
    gamma_ext = np.full(layout.n_states, float(gamma))
    return TabularMDP(next_state=next_state, gamma_ext=gamma_ext)


class GridWorldEnv(TabularGoalEnv):
    """Goal-conditioned gridworld (section 4 of the paper).

    Layout: an ASCII grid (``w`` wall, space free); ``four_rooms`` is the paper's
    11 x 11 four-rooms maze with 68 free cells. States are the free cells numbered
    row-major from the top-left.

    Actions: ``Discrete(4)``: 0 up, 1 right, 2 down, 3 left. Deterministic; a move into
    a wall (or off the grid) leaves the agent in place.

    Observation: ``Dict(state=Discrete(S), goal=Discrete(S))``, the agent's state and the
    goal state. ``info`` carries ``row``, ``col`` and ``discount`` = gamma_ext(s).

    Goals: states. ``reset(options={"goal": g, "state": s})`` fixes them; otherwise the
    goal is drawn uniformly and the start uniformly among the other states.

    Reward: the pseudo-reward R_g(s, a, s') = 1 iff s' = g and gamma_ext(s) != 0.

    Termination: when the pseudo-discount gamma_g(s') = 0, i.e. on entering the goal.
    No truncation here: wrap in ``gymnasium.wrappers.TimeLimit`` for episodes of fixed length.
    """

    def __init__(self, layout: Layout | str = "four_rooms", gamma: float = 0.9, render_mode: str | None = None):
        self.layout = load_layout(layout) if isinstance(layout, str) else layout
        if not 0.0 < gamma < 1.0:
            raise ConfigError.of("env.gamma", f"must lie in (0, 1), got {gamma}")
        self.gamma = float(gamma)
        super().__init__(grid_mdp(self.layout, self.gamma), render_mode)
        n = self.layout.n_states
        self.observation_space = spaces.Dict({"state": spaces.Discrete(n), "goal": spaces.Discrete(n)})

    def _obs(self) -> dict:
        return {"state": int(self._state), "goal": int(self._goal)}

    def _info(self) -> dict:
        row, col = self.layout.cells[self._state]
        return {"row": int(row), "col": int(col), "discount": float(self.mdp.gamma_ext[self._state])}

    def _draw_start(self, goal: int) -> int:
        """Uniform among the states other than the goal (the goal itself in a one-state world)."""
        n = self.layout.n_states
        if n == 1:
            return goal
        s = int(self.np_random.integers(n - 1))
        return s + (s >= goal)

    def render(self):
        if self.render_mode != "ansi":
            return None
        chars = np.where(self.layout.walls, "w", " ").astype("<U1")
        gr, gc = self.layout.cells[self._goal]
        sr, sc = self.layout.cells[self._state]
        chars[gr, gc] = "G"
        chars[sr, sc] = "A"
        return "\n".join("".join(row) for row in chars) + "\n"


def _make_four_rooms(**kwargs) -> GridWorldEnv:
    return GridWorldEnv("four_rooms", **kwargs)


ENV_IDS = ("uvfa/FourRooms-v0",)


def register_envs() -> None:
    """Register the built-in gridworlds with gymnasium (idempotent)."""
    if "uvfa/FourRooms-v0" not in gym.registry:
        gym.register(id="uvfa/FourRooms-v0", entry_point=_make_four_rooms)


def doorways(layout: Layout) -> np.ndarray:
    """(S,) bool: free cells walled on both sides along one axis (left and right, or above and below)."""
    walls = np.pad(layout.walls, 1, constant_values=True)
    r, c = layout.cells[:, 0] + 1, layout.cells[:, 1] + 1
    return (walls[r, c - 1] & walls[r, c + 1]) | (walls[r - 1, c] & walls[r + 1, c])


def rooms(layout: Layout) -> np.ndarray:
    """(S,) int room of each state: connected components of the free cells once doorways are removed,
    numbered in row-major order of their first cell; -1 on doorways."""
    door = doorways(layout)
    index = layout.state_index()
    room = np.full(layout.n_states, -1, dtype=np.int64)
    next_room = 0
    for start in range(layout.n_states):
        if door[start] or room[start] >= 0:
            continue
        room[start] = next_room
        stack = [start]
        while stack:
            s = stack.pop()
            row, col = layout.cells[s]
            for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1)):
                rr, cc = row + dr, col + dc
                if 0 <= rr < layout.height and 0 <= cc < layout.width:
                    n = index[rr, cc]
                    if n >= 0 and not door[n] and room[n] < 0:
                        room[n] = next_room
                        stack.append(n)
        next_room += 1
    return room
