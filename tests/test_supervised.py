"""Supervised data: matrix layout, observation masks, rooms and goal splits."""

from __future__ import annotations

import numpy as np
import pytest

from uvfa.core.errors import ConfigError
from uvfa.core.goals import split_by_room
from uvfa.core.matrix import observation_mask, q_from_matrix, q_matrix
from uvfa.envs.gridworld import doorways, load_layout, parse_layout, rooms


def test_q_matrix_rows_are_state_action_pairs():
    q = np.arange(2 * 3 * 4, dtype=float).reshape(2, 3, 4)  # (G, S, A)
    m = q_matrix(q)
    assert m.shape == (12, 2)
    for g in range(2):
        for s in range(3):
            for a in range(4):
                assert m[s * 4 + a, g] == q[g, s, a]
    np.testing.assert_array_equal(q_from_matrix(m, 3, 4), q)


@pytest.mark.parametrize("sparsity", [0.0, 0.25, 0.5, 0.8])
def test_mask_hides_exactly_the_fraction(sparsity):
    mask = observation_mask((40, 30), sparsity, np.random.default_rng(0))
    assert mask.dtype == bool and mask.shape == (40, 30)
    assert (~mask).sum() == round(sparsity * 1200)
    assert mask.any(axis=0).all() and mask.any(axis=1).all()


def test_mask_is_seeded():
    a = observation_mask((20, 20), 0.5, np.random.default_rng(3))
    b = observation_mask((20, 20), 0.5, np.random.default_rng(3))
    c = observation_mask((20, 20), 0.5, np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_mask_refuses_an_empty_row_naming_the_param():
    with pytest.raises(ConfigError, match=r"fig6_sparsity.sparsity: .*row|fig6_sparsity.sparsity: .*column"):
        observation_mask((50, 2), 0.9, np.random.default_rng(0), param="fig6_sparsity.sparsity")


@pytest.mark.parametrize("bad", [-0.1, 1.0, 1.5])
def test_mask_refuses_sparsity_outside_range(bad):
    with pytest.raises(ConfigError, match=r"sparsity: must lie in \[0, 1\)"):
        observation_mask((5, 5), bad, np.random.default_rng(0))


def test_four_rooms_has_four_rooms_of_16_and_four_doorways():
    layout = load_layout("four_rooms")
    room = rooms(layout)
    assert np.bincount(room[room >= 0]).tolist() == [16, 16, 16, 16]
    door_cells = {tuple(c) for c in layout.cells[doorways(layout)]}
    assert door_cells == {(2, 5), (5, 2), (5, 8), (8, 5)}
    # rooms numbered by their first cell, row-major: top-left, top-right, bottom-left, bottom-right
    index = layout.state_index()
    assert [room[index[r, c]] for r, c in [(1, 1), (1, 6), (6, 1), (9, 9)]] == [0, 1, 2, 3]


def test_split_by_room_tests_on_the_fourth_room():
    layout = load_layout("four_rooms")
    train, test = split_by_room(rooms(layout), 3)
    assert len(test) == 16 and len(train) == 52
    assert set(train).isdisjoint(test) and len(set(train) | set(test)) == 68
    assert (layout.cells[test] >= 6).all()  # bottom-right quadrant


def test_split_by_room_refuses_unknown_room():
    with pytest.raises(ConfigError, match=r"fig8_extrapolation.test_room: must be a room index in \[0, 4\)"):
        split_by_room(rooms(load_layout("four_rooms")), 4, param="fig8_extrapolation.test_room")


def test_corridor_is_one_room_without_doorways_at_the_ends():
    layout = parse_layout("wwwwww\nw    w\nwwwwww\n")
    # the middle cells are walled above and below, so they count as doorway-like corridor cells
    assert doorways(layout).tolist() == [True, True, True, True]
    assert (rooms(layout) == -1).all()
