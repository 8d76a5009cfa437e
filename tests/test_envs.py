"""uvfa.envs.world: one World over gridworlds and LavaWorld; observations in the MCAP log."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader

from uvfa.core.errors import ConfigError, InputError
from uvfa.data.experience import (
    IMAGE_TOPIC,
    TOPIC,
    observation_image,
    random_walk,
    read_mcap,
    with_observations,
    write_mcap,
)
from uvfa.envs.gridworld import grid_mdp, load_layout
from uvfa.envs.world import LAVA_NAMES, STATE_GOAL_NAMES, make_world, world_from_text

BUILTIN = [n for n in STATE_GOAL_NAMES if n not in ("file", "lava_file")]  # pixel worlds of layouts

# Two identical rooms: the observation cannot tell them apart (section 5: the learner sees only it).
TWINS = """\
E..
.L.
..D

E..
.L.
..D
"""


@pytest.mark.parametrize("name", BUILTIN)
def test_world_observations_are_one_hot_pixels(name):
    world = make_world(name, None, 0.9)
    obs = world.observations
    assert obs.shape == (world.n_states, world.height, world.width, len(world.channels))
    assert obs.dtype == np.uint8 and set(np.unique(obs)) <= {0, 1}
    assert obs.sum(axis=-1).max() == 1  # at most one channel per pixel
    agent = world.channels.index("agent")
    assert np.all(obs[..., agent].sum(axis=(1, 2)) == 1)  # exactly one agent pixel
    s = np.arange(world.n_states)
    np.testing.assert_array_equal(obs[s, world.cells[:, 1], world.cells[:, 2], agent], 1)


@pytest.mark.parametrize("name", BUILTIN)
def test_world_from_text_round_trip(name):
    world = make_world(name, None, 0.8)
    again = world_from_text(world.kind, world.text, 0.8)
    np.testing.assert_array_equal(again.cells, world.cells)
    np.testing.assert_array_equal(again.mdp.next_state, world.mdp.next_state)
    np.testing.assert_array_equal(again.mdp.gamma_ext, world.mdp.gamma_ext)
    np.testing.assert_array_equal(again.observations, world.observations)


def test_gridworld_features_are_the_cells():
    layout = load_layout("four_rooms")
    world = make_world("four_rooms", None, 0.9)
    s = np.arange(world.n_states)
    # one room: coords are (row / (H - 1), col / (W - 1)); onehot lights cell row * W + col of the H x W grid
    expected = (layout.cells / np.array([layout.height - 1, layout.width - 1])).astype(np.float32)
    np.testing.assert_array_equal(world.features("coords", s), expected)
    onehot = np.zeros((world.n_states, layout.height * layout.width), dtype=np.float32)
    onehot[s, layout.cells[:, 0] * layout.width + layout.cells[:, 1]] = 1.0
    np.testing.assert_array_equal(world.features("onehot", s), onehot)
    np.testing.assert_array_equal(world.mdp.next_state, grid_mdp(layout, 0.9).next_state)
    assert world.features("observation", s).shape == (68, layout.height * layout.width * 2)


def test_twin_rooms_alias_in_observations_only(tmp_path):
    path = tmp_path / "twins.txt"
    path.write_text(TWINS)
    world = make_world("lava_file", str(path), 0.9)
    assert world.n_rooms == 2 and world.n_states == 16  # 8 non-door cells per room
    a = np.flatnonzero((world.cells[:, 0] == 0) & (world.cells[:, 1] == 0) & (world.cells[:, 2] == 1))[0]
    b = np.flatnonzero((world.cells[:, 0] == 1) & (world.cells[:, 1] == 0) & (world.cells[:, 2] == 1))[0]
    obs = world.features("observation", [a, b])
    np.testing.assert_array_equal(obs[0], obs[1])
    onehot = world.features("onehot", [a, b])
    assert not np.array_equal(onehot[0], onehot[1])
    coords = world.features("coords", [a, b])
    np.testing.assert_allclose(coords, [[0.0, 0.0, 0.5], [1.0, 0.0, 0.5]])  # room, row, col


def test_map_view_puts_rooms_side_by_side():
    world = make_world("three_rooms_7x7", None, 0.9)
    view = world.map_view()
    assert view.walls.shape == (7, 3 * 8 - 1)
    assert len({tuple(c) for c in view.cells}) == world.n_states
    assert not view.walls[view.cells[:, 0], view.cells[:, 1]].any()
    np.testing.assert_array_equal(view.cells[:, 1] // 8, world.cells[:, 0])
    assert view.lava.sum() == world.lava.sum() > 0


def test_bad_names_refused():
    with pytest.raises(ConfigError, match="env.name"):
        make_world("five_rooms", None, 0.9)
    with pytest.raises(ConfigError, match="env.layout_file"):
        make_world("lava_file", None, 0.9)
    with pytest.raises(ConfigError, match="features"):
        make_world("one_room_7x7", None, 0.9).features("pixels", [0])
    with pytest.raises(InputError, match="unknown world kind"):
        world_from_text("mazeworld", "E.D\n", 0.9)


@pytest.mark.parametrize("name", ["four_rooms", "two_rooms_7x7"])
def test_mcap_observations_round_trip_and_images(tmp_path, name):
    world = make_world(name, None, 0.9)
    history = random_walk(world.mdp, world, 300, 25, np.random.default_rng(3))
    history = with_observations(history, world.observations, world.channels)
    path = tmp_path / "h.mcap"
    write_mcap(path, history, {"stage": "test"})
    back = read_mcap(path)
    np.testing.assert_array_equal(back.observation, world.observations[history.state])
    np.testing.assert_array_equal(back.next_observation, world.observations[history.next_state])
    np.testing.assert_array_equal(back.room, world.cells[history.state, 0])
    np.testing.assert_array_equal(back.next_room, world.cells[history.next_state, 0])
    assert back.channels == world.channels
    import base64
    import json

    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert schemas == {TOPIC: "uvfa.Transition", IMAGE_TOPIC: "foxglove.RawImage"}
        images = [(m.log_time, json.loads(m.data)) for _, c, m in reader.iter_messages(topics=[IMAGE_TOPIC])]
    assert len(images) == 300
    log_time, first = images[7]
    assert log_time == 7 * 100_000_000 and first["encoding"] == "rgb8" and first["step"] == 3 * world.width
    pixels = np.frombuffer(base64.b64decode(first["data"]), dtype=np.uint8).reshape(world.height, world.width, 3)
    np.testing.assert_array_equal(pixels, observation_image(world.observations[history.state[7]], world.channels))


def test_mcap_with_observations_is_deterministic(tmp_path):
    world = make_world("one_room_7x7", None, 0.9)
    paths = []
    for k in range(2):
        history = random_walk(world.mdp, world, 200, 20, np.random.default_rng(5))
        paths.append(tmp_path / f"{k}.mcap")
        write_mcap(paths[-1], with_observations(history, world.observations, world.channels), {"stage": "test"})
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_observation_image_colours():
    obs = np.zeros((1, 4, 4), dtype=np.uint8)
    obs[0, 0, 0] = obs[0, 1, 1] = obs[0, 2, 2] = 1  # agent, lava, empty; the last pixel a wall
    img = observation_image(obs, ("agent", "lava", "empty", "door"))
    np.testing.assert_array_equal(img[0], [[30, 90, 255], [230, 40, 20], [255, 255, 255], [40, 40, 40]])


@pytest.mark.parametrize("name", LAVA_NAMES[:-1])
def test_lava_worlds_have_lava_and_several_rooms_or_one(name):
    world = make_world(name, None, 0.9)
    assert world.kind == "lavaworld" and world.lava.any()
    assert np.all(world.mdp.gamma_ext[world.lava] == 0)
