"""Property-based tests (hypothesis) of what users write and what the stages read: never a traceback.

1. Layout text (uvfa.envs.gridworld, uvfa.envs.lavaworld): any text is refused with a ConfigError that names the
   line and column at fault (the whole-text faults, "empty" and "no free cell", name only the source), or it gives a
   world whose dynamics and ground truth Q* (uvfa.core.truth.value_iteration) equal a breadth-first search done here
   from the text alone.
2. Params (the root's, experiments/' and Ms Pacman's schemas): a value of any YAML type in any key of any section is
   refused with a ConfigError naming ``section.key``, or accepted, and then the config is valid (each field of its
   declared type, floats finite, and built again from its own values it is the same config).
3. MCAP and Parquet readers (uvfa.data.experience, uvfa.data.io, uvfa.data.pacman_log) on truncated and bit-flipped
   copies of small valid files: an InputError naming the file, or (where the corruption is undetectable) data of the
   right schema; and a stage fed a corrupt input exits 2 with one ``error:`` line and writes nothing (slow tier).

Every property runs a fixed number of examples, derandomized (the same examples every run, in CI too), without
hypothesis' example database. ``--hypothesis-profile=thorough`` (tests/conftest.py) runs THOROUGH_SCALE times as
many.
"""

from __future__ import annotations

import dataclasses
import math
import os
import random
import re
import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from uvfa.core.config import SECTIONS as ROOT_SECTIONS
from uvfa.core.config import from_mapping
from uvfa.core.errors import ConfigError, InputError
from uvfa.core.truth import value_iteration
from uvfa.envs.gridworld import grid_mdp, parse_layout
from uvfa.envs.lavaworld import CHANNELS, DOOR, FREE, LAVA, WALL, lava_mdp, observations, parse_lava_layout
from uvfa.experiments.registry import SECTIONS as EXPERIMENT_SECTIONS
from uvfa.learn.pacman_config import SECTIONS as PACMAN_SECTIONS

#: ``--hypothesis-profile=thorough`` multiplies every property's example count by this.
THOROUGH_SCALE = 20
SCALE = THOROUGH_SCALE if settings.get_current_profile_name().startswith("thorough") else 1


def examples(n: int) -> settings:
    """``n`` examples (THOROUGH_SCALE x n under the thorough profile), the same ones every run, no database."""
    return settings(
        max_examples=n * SCALE,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


# =============================================================================================== 1. layout text

#: Action a moves by MOVES[a] = (d_row, d_col): 0 up, 1 right, 2 down, 3 left (both modules' documented order).
MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))
SOURCE = "layouts/fuzz.txt"
#: Characters a user might slip in: look-alikes, tabs, line breaks of other kinds, lava-world letters in a gridworld.
STRAY = ("x", ".", "\t", "\x0c", "\x0b", "\x85", "\u2028", "\u00a0", "W", "L", "E", "D", "#", "\x00")


def editor_lines(text: str) -> list[str]:
    """The lines an editor shows: split at ``\\n``; ``\\r\\n`` and a lone ``\\r`` read as ``\\n`` (Python's universal
    newlines, what reading the file gives). A final line break ends the last line."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    return lines[:-1] if lines[-1] == "" else lines


def _position(message: str) -> tuple[int, int]:
    found = re.search(r"line (\d+), column (\d+)", message)
    assert found, f"no line and column in {message!r}"
    return int(found.group(1)), int(found.group(2))


def _flood(start, free, successors) -> set:
    reached, todo = {start}, [start]
    while todo:
        for nxt in successors(todo.pop()):
            if nxt not in reached and free(nxt):
                reached.add(nxt)
                todo.append(nxt)
    return reached


def _steps_to_goal(successor: np.ndarray, goal: int, dead: np.ndarray) -> np.ndarray:
    """h(s): the fewest steps from s that enter ``goal`` (h(goal) = 0), moving only through states that are not
    ``dead`` (lava ends the episode); inf where none does. Breadth-first from the goal over the reversed moves."""
    n_states = successor.shape[0]
    before = [[] for _ in range(n_states)]
    for s in range(n_states):
        if not dead[s]:
            for nxt in successor[s]:
                before[nxt].append(s)
    h = np.full(n_states, np.inf)
    h[goal] = 0
    queue = deque([goal])
    while queue:
        y = queue.popleft()
        for x in before[y]:
            if x != goal and np.isinf(h[x]):
                h[x] = h[y] + 1
                queue.append(x)
    return h


def bfs_q_star(successor: np.ndarray, dead: np.ndarray, gamma: float) -> np.ndarray:
    """Q*_g(s, a) for every goal g, from breadth-first search.

    The project's convention (uvfa.core.goals, uvfa.core.truth; the paper's section 2 and 4): R_g(s, a, s') = 1 iff
    s' = g and gamma_ext(s) != 0, gamma_g(s') = 0 at s' = g, else gamma_ext(s'). With gamma_ext = gamma off lava and 0
    on it, Q*_g(s, a) = R + gamma_g(s') V*_g(s') unrolls to gamma ** h(s') for s' = T(s, a), where h counts the steps
    that enter g (h(g) = 0: the step entering g pays 1 = gamma ** 0), so V*_g(s) = gamma ** (d(s, g) - 1); it is 0
    where no lava-free path enters g, and at every lava state s (gamma_ext(s) = 0: nothing is paid from it).
    """
    n_states = successor.shape[0]
    q = np.zeros((n_states, *successor.shape))
    for g in range(n_states):
        h = _steps_to_goal(successor, g, dead & (np.arange(n_states) != g))
        q[g] = np.where(dead[:, None], 0.0, gamma ** h[successor])  # gamma ** inf = 0
    return q


#: value_iteration's stopping rule: it stops once no entry changes by more than this in a sweep.
VI_TOL = 1e-12


def check_q_star(mdp, successor: np.ndarray, dead: np.ndarray, gamma: float) -> None:
    """The model moves as ``successor`` says, and value iteration's Q* is the breadth-first one, to the accuracy its
    stopping rule promises: within gamma / (1 - gamma) x VI_TOL (at a small gamma the entries below VI_TOL, e.g.
    0.0625 ** 11, are left at 0)."""
    np.testing.assert_array_equal(mdp.next_state, successor)
    goals = np.arange(successor.shape[0])
    bound = VI_TOL * max(1.0, gamma / (1.0 - gamma))
    np.testing.assert_allclose(
        value_iteration(mdp, goals, tol=VI_TOL), bfs_q_star(successor, dead, gamma), rtol=1e-12, atol=bound
    )


# ---- gridworld ------------------------------------------------------------------------------------------------


def grid_outcome(text: str):
    """What parse_layout must do with ``text``, by its documented rules: ("ok", rows) or (fault, line, column)."""
    rows = editor_lines(text)
    while rows and rows[-1] == "":
        rows.pop()
    if not rows:
        return ("empty",)
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            if ch not in "w ":
                return ("unknown character", r + 1, c + 1, ch)
    width = len(rows[0])
    for r, row in enumerate(rows):
        if len(row) != width:
            return ("ragged", r + 1, min(len(row), width) + 1)
    free = [(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch == " "]
    if not free:
        return ("no free cell",)
    is_free = set(free).__contains__
    reached = _flood(free[0], is_free, lambda rc: [(rc[0] + dr, rc[1] + dc) for dr, dc in MOVES])
    for cell in free:  # row-major: the first unreached one is named
        if cell not in reached:
            return ("unreachable", cell[0] + 1, cell[1] + 1, free[0][0] + 1, free[0][1] + 1)
    return ("ok", rows)


@st.composite
def grid_texts(draw):
    """Near-valid gridworld layouts: rectangles of walls and free cells, some with one slip of the kind users make."""
    height, width = draw(st.integers(1, 6)), draw(st.integers(1, 7))
    alphabet = draw(st.sampled_from([" ", "   w", " w", " ww", "w"]))
    rows = [draw(st.text(alphabet=alphabet, min_size=width, max_size=width)) for _ in range(height)]
    slip = draw(st.sampled_from(["none", "none", "stray", "short", "long", "blank", "crlf", "cr", "no newline"]))
    r = draw(st.integers(0, height - 1))
    if slip == "stray":
        c = draw(st.integers(0, width))
        rows[r] = rows[r][:c] + draw(st.sampled_from(STRAY)) + rows[r][c:]
    elif slip == "short":
        rows[r] = rows[r][: draw(st.integers(0, width - 1))]
    elif slip == "long":
        rows[r] += draw(st.text(alphabet=" w", min_size=1, max_size=3))
    elif slip == "blank":
        rows.insert(r, draw(st.sampled_from(["", " " * width, "\t"])))
    text = "\n".join(rows) + draw(st.sampled_from(["\n", "\n\n", ""]))
    if slip == "crlf":
        text = text.replace("\n", "\r\n")
    elif slip == "cr":
        text = text.replace("\n", "\r")
    elif slip == "no newline":
        text = text.rstrip("\n")
    return text


def check_grid_refusal(text: str, message: str, expected) -> None:
    assert message.startswith(f"{SOURCE}: "), message
    kind = expected[0]
    if kind == "empty":
        assert "the layout is empty" in message
    elif kind == "no free cell":
        assert "the layout has no free cell" in message
    elif kind == "unknown character":
        assert _position(message) == expected[1:3] and f"unknown character {expected[3]!r}" in message, message
    elif kind == "ragged":
        assert _position(message) == expected[1:3] and "(rows must all be the same length)" in message, message
    elif kind == "unreachable":
        line, col, line0, col0 = expected[1:]
        assert message == (
            f"{SOURCE}: free cell at line {line}, column {col} cannot be reached from the free cell at "
            f"line {line0}, column {col0} (every free cell must reach every other)"
        )
    else:
        pytest.fail(f"refused {text!r}, which the rules accept: {message}")


def check_grid_world(text: str, rows: list[str], gamma: float) -> None:
    layout = parse_layout(text, source=SOURCE)
    walls = np.array([[ch == "w" for ch in row] for row in rows], dtype=bool)
    np.testing.assert_array_equal(layout.walls, walls)
    cells = [(r, c) for r in range(walls.shape[0]) for c in range(walls.shape[1]) if not walls[r, c]]
    np.testing.assert_array_equal(layout.cells, np.array(cells).reshape(-1, 2))
    index = {cell: s for s, cell in enumerate(cells)}
    successor = np.array(
        [[index.get((r + dr, c + dc), s) for dr, dc in MOVES] for s, (r, c) in enumerate(cells)], dtype=np.int64
    )
    check_q_star(grid_mdp(layout, gamma), successor, np.zeros(len(cells), dtype=bool), gamma)


GAMMAS = st.floats(0.05, 0.99)
#: Half near-valid layouts, half any text (any Unicode; the layout alphabet with line breaks, tabs and a stray x).
GRID_TEXTS = st.one_of(grid_texts(), grid_texts(), st.text(max_size=40), st.text(alphabet="w \n\r\tx", max_size=40))


@examples(500)
@given(text=GRID_TEXTS, gamma=GAMMAS)
@example(text="w\x0cx", gamma=0.9)  # a form feed is a character of line 1, not a line break
@example(text="w w\nw\n", gamma=0.9)  # a ragged row: line 2, column 2
def test_gridworld_layout_refused_at_its_line_and_column_or_q_star_is_bfs(text, gamma):
    expected = grid_outcome(text)
    event(f"gridworld: {expected[0]}")
    try:
        parse_layout(text, source=SOURCE)
    except ConfigError as exc:
        check_grid_refusal(text, str(exc), expected)
        return
    assert expected[0] == "ok", f"accepted {text!r}, which the rules refuse: {expected}"
    check_grid_world(text, expected[1], gamma)


# ---- LavaWorld ------------------------------------------------------------------------------------------------

LAVA_TERRAIN = {"w": WALL, ".": FREE, " ": FREE, "E": FREE, "L": LAVA, "D": DOOR}


def lava_rooms(text: str) -> list[list[tuple[int, str]]]:
    """The rooms of a LavaWorld layout: runs of lines that are not blank (empty or only whitespace), each line with
    its 1-based number."""
    rooms, current = [], []
    for number, line in enumerate(editor_lines(text), start=1):
        if line.strip() == "":
            if current:
                rooms.append(current)
            current = []
        else:
            current.append((number, line))
    return rooms + [current] if current else rooms


def lava_grid(rooms) -> list[list[str]]:
    """Each room as rows of characters, padded with walls to the widest row and the tallest room."""
    height = max(len(room) for room in rooms)
    width = max(len(line) for room in rooms for _, line in room)
    return [[(room[r][1] if r < len(room) else "").ljust(width, "w") for r in range(height)] for room in rooms]


def lava_reached(room: list[str], entry: tuple[int, int]) -> set:
    """The cells an agent reaches from ``entry`` without crossing lava (a lava cell or the door it touches counts as
    reached; neither is gone through)."""
    height, width = len(room), len(room[0])

    def successors(rc):
        r, c = rc
        if room[r][c] in "LD":
            return []
        return [(r + dr, c + dc) for dr, dc in MOVES if 0 <= r + dr < height and 0 <= c + dc < width]

    return _flood(entry, lambda rc: room[rc[0]][rc[1]] != "w", successors)


def check_lava_refusal(text: str, message: str) -> None:
    """The refusal names a line and column that hold the fault it describes (or the text is empty)."""
    assert message.startswith(f"{SOURCE}: "), message
    rooms = lava_rooms(text)
    if not rooms:
        assert "the layout is empty" in message, message
        return
    lines = editor_lines(text)
    line, col = _position(message)
    assert 1 <= line <= len(lines) and 1 <= col <= max(1, len(lines[line - 1])), message
    at = lines[line - 1][col - 1] if col <= len(lines[line - 1]) else None
    if "unknown character" in message:
        assert at not in LAVA_TERRAIN and f"unknown character {at!r}" in message, message
        rows = [(n, row) for room in rooms for n, row in room]  # a blank line separates rooms: it holds no cell
        first = next((n, c) for n, row in rows for c, ch in enumerate(row, 1) if ch not in LAVA_TERRAIN)
        assert first == (line, col), message
        return
    assert all(ch in LAVA_TERRAIN for room in rooms for _, row in room for ch in row), message
    k = int(re.search(r"room (\d+)", message).group(1))
    room_lines = [n for n, _ in rooms[k]]
    assert line in room_lines, message
    grid = lava_grid(rooms)[k]
    count = {ch: sum(row.count(ch) for row in grid) for ch in "DE"}
    if "has no door" in message or "has no entry" in message:
        assert (line, col) == (room_lines[0], 1) and count["D" if "door" in message else "E"] == 0, message
    elif "has a second" in message:
        ch = "D" if "door" in message else "E"
        assert at == ch and count[ch] >= 2, message
    else:
        assert count == {"D": 1, "E": 1}, message
        entry = next((r, c) for r, row in enumerate(grid) for c, ch in enumerate(row) if ch == "E")
        cell = (room_lines.index(line), col - 1)
        assert cell not in lava_reached(grid, entry), message
        if "door cannot be reached" in message:
            assert at == "D", message
        else:
            assert "unreachable cell" in message and at in ". LE", message


def check_lava_world(text: str, gamma: float) -> None:
    """The parsed world is the text's, and its Q* is the breadth-first one (lava absorbing, doors to the next room)."""
    layout = parse_lava_layout(text, source=SOURCE)
    grid = lava_grid(lava_rooms(text))
    n_rooms = len(grid)
    terrain = np.array([[[LAVA_TERRAIN[ch] for ch in row] for row in room] for room in grid], dtype=np.uint8)
    np.testing.assert_array_equal(layout.terrain, terrain)
    for k, room in enumerate(grid):
        where = {ch: [(r, c) for r, row in enumerate(room) for c, x in enumerate(row) if x == ch] for ch in "DE"}
        assert len(where["D"]) == len(where["E"]) == 1  # a room without exactly one of each was accepted
        assert tuple(layout.doors[k]) == where["D"][0] and tuple(layout.entries[k]) == where["E"][0]
        entry = where["E"][0]
        reached = lava_reached(room, entry)
        assert all(room[r][c] == "w" or (r, c) in reached for r in range(len(room)) for c in range(len(room[0])))
    cells = [
        (k, r, c) for k in range(n_rooms) for r, row in enumerate(grid[k]) for c, ch in enumerate(row) if ch not in "wD"
    ]
    np.testing.assert_array_equal(layout.cells, np.array(cells).reshape(-1, 3))
    index = {cell: s for s, cell in enumerate(cells)}
    entry_state = [index[(k, *map(int, layout.entries[k]))] for k in range(n_rooms)]
    dead = np.array([grid[k][r][c] == "L" for k, r, c in cells])
    height, width = len(grid[0]), len(grid[0][0])

    def move(s: int, dr: int, dc: int) -> int:
        k, r, c = cells[s]
        rr, cc = r + dr, c + dc
        if dead[s] or not (0 <= rr < height and 0 <= cc < width) or grid[k][rr][cc] == "w":
            return s  # lava is absorbing; a wall or the grid's edge stops the move
        if grid[k][rr][cc] == "D":
            return entry_state[(k + 1) % n_rooms]  # the door leads to the next room's entry (the last: to room 0)
        return index[(k, rr, cc)]

    successor = np.array([[move(s, dr, dc) for dr, dc in MOVES] for s in range(len(cells))], dtype=np.int64)
    mdp = lava_mdp(layout, gamma)
    np.testing.assert_array_equal(mdp.gamma_ext, np.where(dead, 0.0, gamma))
    check_q_star(mdp, successor, dead, gamma)


@st.composite
def lava_texts(draw):
    """Near-valid LavaWorld layouts: 1 to 3 rooms of free cells, walls and lava with one door and one entry each,
    some with one slip (a stray character, a missing or second door or entry, a ragged row, odd line breaks)."""
    n_rooms, height, width = draw(st.integers(1, 3)), draw(st.integers(1, 5)), draw(st.integers(2, 6))
    alphabet = draw(st.sampled_from([".", "........w", ".......L", "......wL", ". .....w", "...wL"]))
    rooms = []
    for _ in range(n_rooms):
        cells = [list(draw(st.text(alphabet=alphabet, min_size=width, max_size=width))) for _ in range(height)]
        door = draw(st.integers(0, height * width - 1))
        entry = (door + draw(st.integers(1, height * width - 1))) % (height * width)
        for spot, ch in ((door, "D"), (entry, "E")):
            cells[spot // width][spot % width] = ch
        rooms.append(["".join(row) for row in cells])
    slip = draw(st.sampled_from(["none", "none", "none", "stray", "extra", "missing", "short", "crlf", "blank"]))
    k, r = draw(st.integers(0, n_rooms - 1)), draw(st.integers(0, height - 1))
    row = rooms[k][r]
    if slip == "stray":
        c = draw(st.integers(0, width))
        rooms[k][r] = row[:c] + draw(st.sampled_from(STRAY)) + row[c:]
    elif slip == "extra":
        c = draw(st.integers(0, width - 1))
        rooms[k][r] = row[:c] + draw(st.sampled_from("DE")) + row[c + 1 :]
    elif slip == "missing":
        rooms[k] = [line.replace(draw(st.sampled_from("DE")), ".") for line in rooms[k]]
    elif slip == "short":
        rooms[k][r] = row[: draw(st.integers(1, width))]  # padded with walls
    separator = draw(st.sampled_from(["\n\n", "\n\n\n", "\n \n", "\n\t\n"]))
    text = separator.join("\n".join(room) for room in rooms) + draw(st.sampled_from(["\n", "", "\n\n"]))
    if slip == "crlf":
        text = text.replace("\n", "\r\n")
    elif slip == "blank":
        text = "\n" + text
    return text


LAVA_TEXTS = st.one_of(lava_texts(), lava_texts(), st.text(max_size=40), st.text(alphabet="w. LDE\n\r\t", max_size=40))


@examples(500)
@given(text=LAVA_TEXTS, gamma=GAMMAS)
@example(text="\x0c0", gamma=0.9)  # one line (an editor's), whose first character is unknown
def test_lavaworld_layout_refused_at_its_line_and_column_or_q_star_is_bfs(text, gamma):
    try:
        parse_lava_layout(text, source=SOURCE)
    except ConfigError as exc:
        kinds = ("empty", "unknown character", "has no", "second", "door cannot", "unreachable")
        event("lavaworld: " + next((k for k in kinds if k in str(exc)), "refused"))
        check_lava_refusal(text, str(exc))
        return
    event("lavaworld: ok")
    check_lava_world(text, gamma)


@pytest.mark.parametrize("name", ["one_room_7x7", "two_rooms_7x7", "three_rooms_7x7", "two_rooms_10x10"])
def test_builtin_lava_layouts_q_star_is_bfs(name):
    from uvfa.envs.lavaworld import LAVA_LAYOUTS, LAYOUT_DIR

    check_lava_world((LAYOUT_DIR / LAVA_LAYOUTS[name][0]).read_text(), 0.9)


def test_four_rooms_q_star_is_bfs():
    from uvfa.envs.gridworld import FOUR_ROOMS

    check_grid_world(FOUR_ROOMS, grid_outcome(FOUR_ROOMS)[1], 0.9)


# ========================================================================================== 2. params values

SCHEMAS = {"root": ROOT_SECTIONS, "experiments": EXPERIMENT_SECTIONS, "pacman": PACMAN_SECTIONS}
SECTION_CASES = [(schema, section) for schema, sections in SCHEMAS.items() for section in sections]

#: What YAML can hand over: None, bools, ints of any size (beyond the float range too), floats with nan and
#: infinities, strings, and lists and mappings of them, nested.
YAML_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.integers(),
    st.integers(-(10**400), 10**400),
    st.floats(),
    st.floats(-2, 2),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, 0.5, 1e308, 5e-324, 2.0**63]),
    st.text(max_size=6),
    st.sampled_from(["", "1", "0.5", "nan", "true", "null", "[1]"]),
)
YAML_VALUES = st.recursive(
    YAML_SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=3),
    max_leaves=6,
)


def _names(cls) -> list[str]:
    """Every string a field's default or check names (its choices), so that values are often valid."""
    out = set()
    for f in dataclasses.fields(cls):
        default = getattr(cls(), f.name)
        pool = [default, *f.metadata.get("check", ((), (), {}))[1]]
        for item in pool:
            items = item if isinstance(item, tuple) else (item,)
            out.update(x for x in items if isinstance(x, str))
    return sorted(out)


def field_values(cls, name: str):
    """Values for field ``name`` of ``cls``: any YAML value, or one near the default (its type, its neighbours, its
    choices, lists of them), so that accepted values are drawn as well as refused ones."""
    default = getattr(cls(), name)
    names = _names(cls)
    near: list = [st.just(default)]
    if isinstance(default, bool):
        near.append(st.booleans())
    elif isinstance(default, int):
        near += [st.integers(default - 3, default + 3), st.integers(-1, 2**64)]
    elif isinstance(default, float):
        near += [st.floats(-1.0, 2.0), st.floats(0.0, 1.0), st.just(default * 2)]
    elif isinstance(default, str):
        near.append(st.sampled_from(names or [default]))
    elif isinstance(default, tuple):
        elements = st.sampled_from(default) if default else YAML_SCALARS
        near += [
            st.lists(elements, max_size=4),
            st.lists(elements | YAML_SCALARS, max_size=3),
            st.lists(st.sampled_from(names), max_size=3),
            st.lists(st.integers(-1, 30), max_size=3),
            st.lists(st.floats(-0.5, 1.5), max_size=3),
        ]
    return st.one_of(*near, YAML_VALUES)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def check_valid(cls, section: str, cfg) -> None:
    """An accepted config is valid: every field of its default's type (floats finite; a sweep list non-empty, all
    names or all finite numbers, whole numbers where the default's are ints: check_int_list's "3.0 counts"), its
    checks pass again, and it is rebuilt from its own values unchanged."""
    for f in dataclasses.fields(cls):
        value, default = getattr(cfg, f.name), getattr(cls(), f.name)
        where = f"{section}.{f.name} = {value!r}"
        if isinstance(default, bool):
            assert isinstance(value, bool), where
        elif isinstance(default, int):
            assert isinstance(value, int) and not isinstance(value, bool), where
        elif isinstance(default, float):
            assert isinstance(value, float) and math.isfinite(value), where
        elif isinstance(default, str):
            assert isinstance(value, str), where
        elif isinstance(default, dict):  # env.kwargs: a mapping of names
            assert isinstance(value, dict) and all(isinstance(k, str) for k in value), where
        elif isinstance(default, tuple) and default == ():  # env.actions: empty keeps every action
            assert isinstance(value, tuple) and all(isinstance(x, int) and x >= 0 for x in value), where
        elif isinstance(default, tuple):
            assert isinstance(value, tuple) and value, where
            if all(isinstance(x, str) for x in default):
                assert all(isinstance(x, str) for x in value), where
            else:
                assert all(_is_number(x) and (isinstance(x, int) or math.isfinite(x)) for x in value), where
                if all(isinstance(x, int) for x in default):
                    assert all(int(x) == x for x in value), where
        else:
            pytest.fail(f"{where}: a field of a type this test does not know")
    cfg.validate()
    assert from_mapping(cls, section, dataclasses.asdict(cfg)) == cfg


def check_names_key(cls, section: str, message: str, keys) -> None:
    """A refusal names ``section.key`` for one of ``keys``; a rule tying fields together (check_together) may name
    another field of the section, and then it mentions one of ``keys`` too."""
    named = [k for k in keys if f"{section}.{k}" in message]
    if named:
        return
    fields = [f.name for f in dataclasses.fields(cls)]
    other = [k for k in fields if message.startswith(f"{section}.{k}:")]
    assert other and any(re.search(rf"\b{re.escape(str(k))}\b", message) for k in keys), (section, keys, message)


@pytest.mark.parametrize("schema, section", SECTION_CASES, ids=[f"{a}-{b}" for a, b in SECTION_CASES])
@examples(40)
@given(data=st.data())
def test_every_key_takes_any_yaml_value_or_names_itself(schema, section, data):
    cls = SCHEMAS[schema][section]
    name = data.draw(st.sampled_from([f.name for f in dataclasses.fields(cls)]), label="key")
    value = data.draw(field_values(cls, name), label="value")
    try:
        cfg = from_mapping(cls, section, {name: value})
    except ConfigError as exc:
        event("refused")
        check_names_key(cls, section, str(exc), [name])
        return
    event("accepted")
    check_valid(cls, section, cfg)
    got, default = getattr(cfg, name), getattr(cls(), name)
    assert got == (
        float(value) if isinstance(default, float) else tuple(value) if isinstance(default, tuple) else value
    )


@pytest.mark.parametrize(
    "schema, section, values, key",
    [
        ("root", "env", {"gamma": 10**400}, "gamma"),  # was OverflowError (float() of the int)
        ("root", "env", {0: 1, "zz": 2}, "0"),  # was TypeError (sorting unknown keys of two types)
        ("experiments", "fig5_rank", {"ranks": [""]}, "ranks"),  # was ValueError (int(""))
        ("experiments", "fig5_rank", {"ranks": [2.5]}, "ranks"),  # was accepted (int(2.5) = 2 >= 1)
        ("experiments", "fig5_rank", {"ranks": ["3"]}, "ranks"),  # was accepted (int("3"))
        ("experiments", "fig6_sparsity", {"sparsities": ["two_stream"]}, "sparsities"),  # was ValueError
        ("experiments", "fig6_sparsity", {"sparsities": ["0.5"]}, "sparsities"),  # was accepted (float("0.5"))
        ("experiments", "fig8_extrapolation", {"seeds": [-(10**400)]}, "seeds"),  # was OverflowError
        ("experiments", "fig11_bootstrap", {"held_out_fractions": [10**400]}, "held_out_fractions"),  # OverflowError
    ],
)
def test_params_values_that_crashed_or_passed_are_refused(schema, section, values, key):
    with pytest.raises(ConfigError, match=re.escape(f"{section}.{key}:")):
        from_mapping(SCHEMAS[schema][section], section, values)


#: Keys YAML may write that no section has: other names, and keys that are not strings at all.
ODD_KEYS = st.one_of(st.text(max_size=8), st.integers(), st.booleans(), st.none(), st.floats(allow_nan=False))


@pytest.mark.parametrize("schema", list(SCHEMAS))
@examples(150)
@given(data=st.data())
def test_a_whole_section_of_any_yaml_refused_naming_a_key_or_valid(schema, data):
    section = data.draw(st.sampled_from(list(SCHEMAS[schema])), label="section")
    cls = SCHEMAS[schema][section]
    fields = [f.name for f in dataclasses.fields(cls)]
    keys = st.sampled_from(fields) | ODD_KEYS
    mapping = data.draw(st.one_of(st.dictionaries(keys, YAML_VALUES, max_size=4), YAML_VALUES), label="section")
    values = {}
    if isinstance(mapping, dict):  # a value near each key's default for some of the keys, to reach acceptance
        for key in mapping:
            values[key] = data.draw(field_values(cls, key), label=str(key)) if key in fields else mapping[key]
    else:
        values = mapping
    try:
        cfg = from_mapping(cls, section, values)
    except ConfigError as exc:
        event("refused")
        message = str(exc)
        if isinstance(values, dict) and values:
            check_names_key(cls, section, message, list(values))
        else:
            assert message.startswith(f"{section}: expected a mapping"), message
        return
    event("accepted")
    check_valid(cls, section, cfg)


# ==================================================================================== 3. corrupt input files


def _mutations(size: int):
    """A truncation at a drawn offset, 1 to 4 flipped bits (drawn offset and bit), or both."""
    cut = st.integers(0, size - 1)
    flips = st.lists(st.tuples(st.integers(0, size - 1), st.integers(0, 7)), min_size=1, max_size=4)
    return st.one_of(st.tuples(cut, st.just([])), st.tuples(st.none(), flips), st.tuples(cut, flips))


def corrupted(data: bytes, mutation) -> bytes:
    cut, flips = mutation
    out = bytearray(data if cut is None else data[:cut])
    for offset, bit in flips:
        if offset < len(out):
            out[offset] ^= 1 << bit
    return bytes(out)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Small valid files written by the project's writers, and a folder for the corrupt copies."""
    from uvfa.data.experience import random_walk, read_mcap, with_observations, write_mcap
    from uvfa.data.io import write_parquet

    base = tmp_path_factory.mktemp("valid")
    layout = parse_lava_layout("E.L\n..D\n\nD.E\nL..\n", source="tiny")
    history = random_walk(lava_mdp(layout, 0.9), layout, 12, 5, np.random.default_rng(0))
    history = with_observations(history, observations(layout), CHANNELS)
    write_mcap(base / "transitions.mcap", history, {"stage": "test", "params": {"seed": 0}})
    columns = {
        "state": np.arange(6),
        "value": np.linspace(0.0, 1.0, 6),
        "split": np.array(["train", "test"] * 3),
        "lava": np.array([True, False] * 3),
    }
    write_parquet(base / "table.parquet", columns, {k: f"column {k}" for k in columns}, {"stage": "test"})
    return {
        "dir": tmp_path_factory.mktemp("corrupt"),
        "mcap": base / "transitions.mcap",
        "history": read_mcap(base / "transitions.mcap"),
        "parquet": base / "table.parquet",
    }


def _histories_equal(a, b) -> bool:
    return all(
        np.array_equal(np.asarray(getattr(a, f.name)), np.asarray(getattr(b, f.name)))
        if f.name != "channels"
        else tuple(a.channels) == tuple(b.channels)
        for f in dataclasses.fields(a)
    )


MCAP_SIZE_BOUND = 1 << 16  # offsets are drawn below this and wrapped to the file's size


def _wrap(mutation, size: int):
    cut, flips = mutation
    return (None if cut is None else cut % size, [(offset % size, bit) for offset, bit in flips])


@examples(300)
@given(mutation=_mutations(MCAP_SIZE_BOUND))
@example(mutation=(None, [(536, 2)]))  # inside the chunk's zstd data: decompressed, a transition's action changed
def test_read_mcap_of_a_corrupt_file_is_an_input_error_or_the_same_history(files, mutation):
    from uvfa.data.experience import read_mcap

    data = files["mcap"].read_bytes()
    path = files["dir"] / "transitions.mcap"
    path.write_bytes(corrupted(data, _wrap(mutation, len(data))))
    try:
        history = read_mcap(path)
    except InputError as exc:
        event("InputError")
        assert str(path) in str(exc)
        return
    event("read back")
    # the chunks' and the summary's CRCs are checked: what is read back is what was written, or an error
    assert _histories_equal(history, files["history"])


@examples(300)
@given(mutation=_mutations(MCAP_SIZE_BOUND), columns=st.sampled_from([None, ["state", "value"], ["split", "lava"]]))
@example(mutation=(None, [(445, 7)]), columns=["split", "lava"])  # a string column's bytes: invalid UTF-8
def test_read_parquet_of_a_corrupt_file_is_an_input_error_or_a_table_of_its_columns(files, mutation, columns):
    """Parquet pages and footers carry no checksum here (write_parquet writes none: turning them on would change
    every committed table's bytes), so a flipped bit in a value, a column's name or type, or a row count can go
    unseen: then the frame still has the columns asked for, each one column of the same length."""
    import pandas as pd

    from uvfa.data.io import read_parquet, read_parquet_metadata

    data = files["parquet"].read_bytes()
    path = files["dir"] / "table.parquet"
    path.write_bytes(corrupted(data, _wrap(mutation, len(data))))
    try:
        frame = read_parquet(path, columns)
    except InputError as exc:
        event("InputError")
        assert str(path) in str(exc)
    else:
        event("read back")
        assert isinstance(frame, pd.DataFrame)
        if columns is not None:
            assert list(frame.columns) == columns and all(frame[c].ndim == 1 for c in columns)
    try:
        meta = read_parquet_metadata(path)
    except InputError as exc:
        assert str(path) in str(exc)
    else:
        assert isinstance(meta, dict)


@pytest.fixture(scope="module")
def pacman_log(tmp_path_factory):
    """A 12-step Ms Pacman log (uvfa.data.pacman_log.generate) and what its readers give back."""
    from uvfa.data import pacman_log as pl
    from uvfa.envs import ms_pacman as mp

    path = tmp_path_factory.mktemp("pacman") / "experience.mcap"
    env = mp.MsPacmanEnv(episode_length=5)
    try:
        pl.generate(env, 12, np.random.default_rng(0), path, {"seed": 0, "stage": "test"})
    finally:
        env.close()
    return {"path": path, "index": pl.read_index(path), "chunks": list(pl.iter_chunks(path, 5))}


def _steps_equal(a, b) -> bool:
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))


@examples(120)
@given(mutation=_mutations(MCAP_SIZE_BOUND))
def test_pacman_log_readers_of_a_corrupt_file_give_an_input_error_or_the_same_steps(pacman_log, files, mutation):
    from uvfa.data import pacman_log as pl

    data = pacman_log["path"].read_bytes()
    path = files["dir"] / "experience.mcap"
    path.write_bytes(corrupted(data, _wrap(mutation, len(data))))
    try:
        index = pl.read_index(path)
    except InputError as exc:
        event("InputError")
        assert str(path) in str(exc)
    else:
        event("read back")
        assert _steps_equal(index, pacman_log["index"])  # CRCs are checked (StreamReader(validate_crcs=True))
    try:
        chunks = list(pl.iter_chunks(path, 5))
    except InputError as exc:
        assert str(path) in str(exc)
    else:
        assert len(chunks) == len(pacman_log["chunks"])
        assert all(_steps_equal(x, y) for x, y in zip(chunks, pacman_log["chunks"]))
    try:
        meta = pl.read_metadata(path)  # the metadata record lies outside the chunks: a flip there can go unseen
    except InputError as exc:
        assert str(path) in str(exc)
    else:
        assert isinstance(meta, dict)


# ---- a stage fed a corrupt input: exit 2, one error line, nothing written (slow: stage processes) -------------

ROOT = Path(__file__).resolve().parents[1]
STAGES = ROOT / "stages"
STAGE_ENV = {
    **os.environ,
    "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
    "MPLBACKEND": "Agg",
}
STAGE_ENV.pop("DVC_STAGE", None)
STAGE_TIMEOUT_S = 120
STAGE_PARAMS = {
    "env": {"name": "four_rooms", "gamma": 0.9},
    "generate": {"steps": 300, "episode_length": 50, "seed": 0},
    "horde": {"train_goal_fraction": 0.5, "updates": 2000, "lr": 0.5, "seed": 1},
    "factorise": {"rank": 2},
}


def _stage(name: str, args: dict, cwd: Path):
    from stage_runner import run_stage

    argv = ["--params", str(cwd / "params.yaml"), *[x for kv in args.items() for x in kv]]
    return run_stage(STAGES / f"{name}.py", argv, cwd=cwd, env=STAGE_ENV, timeout=STAGE_TIMEOUT_S)


def _all_files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


def _three_corruptions(data: bytes, flip_at: int, seed: str) -> dict[str, bytes]:
    """Cut to half; one bit flipped at ``flip_at``; seeded random bytes of the same size."""
    flipped = bytearray(data)
    flipped[flip_at] ^= 0x10
    return {
        "truncated": data[: len(data) // 2],
        "flipped": bytes(flipped),
        "random": random.Random(seed).randbytes(len(data)),
    }


@pytest.fixture(scope="module")
def stage_inputs(tmp_path_factory):
    """Valid inputs made by the env and generate stages (four rooms, 300 transitions), and a matrix table."""
    from uvfa.data.io import write_parquet

    base = tmp_path_factory.mktemp("stage_inputs")
    (base / "params.yaml").write_text(yaml.safe_dump(STAGE_PARAMS, sort_keys=False))
    env_out = {"--states": "states.parquet", "--dynamics": "dynamics.parquet", "--observations": "obs.parquet"}
    for name, args in (("env", env_out), ("generate", {"--out": "transitions.mcap"})):
        proc = _stage(name, {k: str(base / v) for k, v in args.items()}, base)
        assert proc.returncode == 0, proc.stderr
    rng = np.random.default_rng(0)
    t, goal = np.meshgrid(np.arange(8), np.arange(5), indexing="ij")
    matrix = {
        "t": t.ravel(),
        "state": t.ravel() % 3,
        "action": t.ravel() % 4,
        "goal": goal.ravel(),
        "value": rng.uniform(size=t.size),
    }
    write_parquet(base / "values.parquet", matrix, {k: k for k in matrix}, {"stage": "test"})
    return base


def _check_ran(proc, folder: Path, outputs) -> None:
    """The stage succeeds on the valid input (so each refusal below is the corruption's)."""
    assert proc.returncode == 0, proc.stderr
    assert _all_files(folder) >= set(outputs)


def _check_refused(proc, folder: Path, bad: Path) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(bad) in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert _all_files(folder) == {bad.name}, _all_files(folder)  # nothing written, no temporary file left


@pytest.mark.slow
def test_horde_stage_on_a_corrupt_mcap_log_writes_nothing(stage_inputs, tmp_path):
    from mcap.reader import make_reader

    path = stage_inputs / "transitions.mcap"
    with open(path, "rb") as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[0]
    # the flip lands in the middle of the first chunk's zstd data: only the chunk's CRC tells
    corruptions = _three_corruptions(path.read_bytes(), chunk.chunk_start_offset + chunk.chunk_length // 2, "horde")
    for kind, content in {"valid": path.read_bytes(), **corruptions}.items():
        folder = tmp_path / kind
        folder.mkdir()
        bad = folder / "transitions.mcap"
        bad.write_bytes(content)
        args = {
            "--transitions": str(bad),
            "--states": str(stage_inputs / "states.parquet"),
            "--dynamics": str(stage_inputs / "dynamics.parquet"),
            "--goals": str(folder / "goals.parquet"),
            "--demons": str(folder / "demons.parquet"),
        }
        proc = _stage("horde", args, stage_inputs)
        if kind == "valid":
            _check_ran(proc, folder, ["goals.parquet", "demons.parquet"])
        else:
            _check_refused(proc, folder, bad)


@pytest.mark.slow
def test_factorise_stage_on_a_corrupt_parquet_matrix_writes_nothing(stage_inputs, tmp_path):
    data = (stage_inputs / "values.parquet").read_bytes()
    # the flip lands in the closing magic "PAR1" (a flip in the row data can go unseen: no page checksums)
    outs = ("state_embeddings.parquet", "goal_embeddings.parquet", "factorise.json", "singular_values.csv")
    opts = ("--state-embeddings", "--goal-embeddings", "--metrics", "--singular-values")
    for kind, content in {"valid": data, **_three_corruptions(data, len(data) - 1, "factorise")}.items():
        folder = tmp_path / kind
        folder.mkdir()
        bad = folder / "values.parquet"
        bad.write_bytes(content)
        args = {"--matrix": str(bad), **{o: str(folder / f) for o, f in zip(opts, outs)}}
        proc = _stage("factorise", args, stage_inputs)
        if kind == "valid":
            _check_ran(proc, folder, outs)
        else:
            _check_refused(proc, folder, bad)
