"""Shared fixtures: tiny hand-checkable layouts and the paper's four-rooms MDP."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "stages"))
# The kernel pins of every stage (one thread per process, one instruction set), before numpy and torch load: the
# tests then compute as the stages do, and two pytest-xdist workers on two cores do not oversubscribe them.
import _common  # noqa: E402, F401

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

# The property tests (tests/test_properties.py) set their own example counts, derandomized and without hypothesis'
# example database, so every run (CI's too) checks the same examples. ``--hypothesis-profile=thorough`` runs each
# property with THOROUGH_SCALE (20) times its examples (the test module reads the profile's name); registered here,
# before hypothesis' pytest plugin loads the profile named on the command line.
settings.register_profile("thorough", max_examples=2000, deadline=None, derandomize=True, database=None)

from uvfa.core.mdp import TabularMDP  # noqa: E402
from uvfa.envs.gridworld import Layout, grid_mdp, load_layout, parse_layout  # noqa: E402


def corridor_layout(n: int) -> Layout:
    """A 1 x n corridor of free cells drawn with explicit end walls: 'w' + n spaces + 'w'.

    States 0 .. n-1 are the free cells left to right (columns 1 .. n).
    """
    return parse_layout("w" + " " * n + "w", source="corridor")


@pytest.fixture
def corridor4() -> Layout:
    return corridor_layout(4)


@pytest.fixture
def corridor4_mdp(corridor4) -> TabularMDP:
    return grid_mdp(corridor4, 0.9)


@pytest.fixture(scope="session")
def four_rooms() -> Layout:
    return load_layout("four_rooms")


@pytest.fixture(scope="session")
def four_rooms_mdp(four_rooms) -> TabularMDP:
    return grid_mdp(four_rooms, 0.9)


def random_mdp(rng: np.random.Generator, n_states: int = 7, n_actions: int = 3, terminal: int = 2) -> TabularMDP:
    """A random deterministic MDP whose first ``terminal`` states are externally terminal (gamma_ext = 0)."""
    next_state = rng.integers(n_states, size=(n_states, n_actions)).astype(np.int64)
    gamma_ext = rng.uniform(0.5, 0.95, size=n_states)
    gamma_ext[:terminal] = 0.0
    return TabularMDP(next_state=next_state, gamma_ext=gamma_ext)


@pytest.fixture
def make_random_mdp():
    """The :func:`random_mdp` factory, as a fixture."""
    return random_mdp


@pytest.fixture
def make_corridor():
    """The :func:`corridor_layout` factory, as a fixture."""
    return corridor_layout


#: A user's layout file's text: three free cells in a row, states 0, 1, 2.
CORRIDOR_TEXT = "wwwww\nw   w\nwwwww\n"


@pytest.fixture()
def corridor(tmp_path, monkeypatch):
    """A user's layout file, named relative to the working directory as the cells (in experiments/) name theirs."""
    (tmp_path / "layouts").mkdir()
    (tmp_path / "layouts" / "corridor.txt").write_text(CORRIDOR_TEXT)
    monkeypatch.chdir(tmp_path)
    return "layouts/corridor.txt"
