"""The behaviour policy's random walk and its MCAP log."""

from __future__ import annotations

import json
from dataclasses import fields

import numpy as np
import pytest
from mcap.reader import make_reader

from uvfa.core.errors import InputError
from uvfa.core.mdp import TabularMDP
from uvfa.data.experience import (
    LOG_PERIOD_NS,
    SCHEMA_NAME,
    TOPIC,
    TRANSITION_SCHEMA,
    History,
    random_walk,
    read_mcap,
    write_mcap,
)


@pytest.fixture(scope="module")
def history(four_rooms, four_rooms_mdp):
    return random_walk(four_rooms_mdp, four_rooms, 537, 40, np.random.default_rng(0))


@pytest.fixture(scope="module")
def mcap_file(tmp_path_factory, history):
    path = tmp_path_factory.mktemp("mcap") / "history.mcap"
    write_mcap(path, history, {"stage": "generate", "params": {"steps": 537, "seed": 0}})
    return path


# --------------------------------------------------------------------------- random walk


def test_random_walk_shapes_and_dtypes(history):
    assert len(history) == 537
    for f in fields(History):
        value = getattr(history, f.name)
        if f.name in ("observation", "next_observation", "channels", "next_goal"):
            assert not value, f.name  # only when the stage adds them (with_observations, with_goals)
            continue
        assert value.shape == (537,), f.name
    for name in ("t", "episode", "state", "row", "col", "action", "next_state", "next_row", "next_col"):
        assert np.issubdtype(getattr(history, name).dtype, np.integer), name
    assert history.reward.dtype == np.float64 and history.discount.dtype == np.float64
    np.testing.assert_array_equal(history.t, np.arange(537))
    assert history.action.min() >= 0 and history.action.max() <= 3
    assert history.state.min() >= 0 and history.state.max() < 68


def test_random_walk_episode_lengths(history):
    counts = np.bincount(history.episode)
    assert len(counts) == int(np.ceil(537 / 40))  # 13 full episodes of 40 and one of 17
    np.testing.assert_array_equal(counts[:-1], 40)
    assert counts[-1] == 537 - 40 * 13
    assert np.all(np.diff(history.episode) >= 0)


def test_random_walk_consistent_with_mdp(history, four_rooms, four_rooms_mdp):
    np.testing.assert_array_equal(history.next_state, four_rooms_mdp.next_state[history.state, history.action])
    np.testing.assert_array_equal(history.row, four_rooms.cells[history.state, 0])
    np.testing.assert_array_equal(history.col, four_rooms.cells[history.state, 1])
    np.testing.assert_array_equal(history.next_row, four_rooms.cells[history.next_state, 0])
    np.testing.assert_array_equal(history.next_col, four_rooms.cells[history.next_state, 1])
    np.testing.assert_array_equal(history.discount, four_rooms_mdp.gamma_ext[history.next_state])
    np.testing.assert_array_equal(history.reward, 0.0)
    # within an episode s_{t+1} is the next transition's s_t
    same = history.episode[1:] == history.episode[:-1]
    np.testing.assert_array_equal(history.state[1:][same], history.next_state[:-1][same])
    # and moves are single steps on the grid
    step = np.abs(history.next_row - history.row) + np.abs(history.next_col - history.col)
    assert set(np.unique(step)) <= {0, 1}


def test_random_walk_deterministic_per_seed(four_rooms, four_rooms_mdp):
    a = random_walk(four_rooms_mdp, four_rooms, 300, 25, np.random.default_rng(42))
    b = random_walk(four_rooms_mdp, four_rooms, 300, 25, np.random.default_rng(42))
    c = random_walk(four_rooms_mdp, four_rooms, 300, 25, np.random.default_rng(43))
    for f in fields(History):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name))
    assert not np.array_equal(a.action, c.action)


def test_random_walk_episode_length_one(four_rooms, four_rooms_mdp):
    h = random_walk(four_rooms_mdp, four_rooms, 50, 1, np.random.default_rng(0))
    np.testing.assert_array_equal(h.episode, np.arange(50))


class _CellsOnly:
    cells = np.zeros((4, 2), dtype=np.int64)


def _terminal_mdp():
    # a ring 0 -> 1 -> 2 -> 3 -> 0 (action 0) or stay (action 1); state 2 is externally terminal
    return TabularMDP(next_state=np.array([[1, 0], [2, 1], [3, 2], [0, 3]]), gamma_ext=np.array([0.9, 0.9, 0.0, 0.9]))


def test_random_walk_restarts_after_terminal_state():
    mdp = _terminal_mdp()
    h = random_walk(mdp, _CellsOnly, 2000, 10, np.random.default_rng(1))
    entered = np.flatnonzero(h.next_state == 2)[:-1]
    assert len(entered) > 10
    # the step after entering the terminal state is the first of a new episode
    assert np.all(h.episode[entered + 1] == h.episode[entered] + 1)
    # episodes never exceed the configured length
    assert np.bincount(h.episode).max() <= 10


def test_random_walk_restarts_are_never_terminal():
    """Episodes restart only in states where the agent can act (gamma_ext != 0)."""
    mdp = _terminal_mdp()
    h = random_walk(mdp, _CellsOnly, 2000, 3, np.random.default_rng(1))
    first = np.r_[True, h.episode[1:] != h.episode[:-1]]
    assert np.all(mdp.gamma_ext[h.state[first]] != 0)
    np.testing.assert_array_equal(h.state_discount, mdp.gamma_ext[h.state])


# --------------------------------------------------------------------------- MCAP


def _assert_history_equal(a: History, b: History):
    for f in fields(History):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if x is None or y is None or isinstance(x, tuple):
            assert x == y, f.name  # no observations logged in these histories
            continue
        assert x.dtype.kind == y.dtype.kind, f.name
        np.testing.assert_array_equal(x, y, err_msg=f.name)


def test_mcap_round_trip(history, mcap_file):
    _assert_history_equal(read_mcap(mcap_file), history)


def test_mcap_round_trip_non_trivial_floats(tmp_path, make_random_mdp):
    rng = np.random.default_rng(3)
    mdp = make_random_mdp(rng, n_states=5, n_actions=2, terminal=1)

    class _Layout:
        cells = np.arange(10, dtype=np.int64).reshape(5, 2)

    h = random_walk(mdp, _Layout, 200, 9, rng)
    path = tmp_path / "h.mcap"
    write_mcap(path, h, {})
    _assert_history_equal(read_mcap(path), h)


def test_mcap_bytes_deterministic(tmp_path, history, mcap_file):
    other = tmp_path / "again.mcap"
    write_mcap(other, history, {"stage": "generate", "params": {"steps": 537, "seed": 0}})
    assert other.read_bytes() == mcap_file.read_bytes()
    assert [p.name for p in tmp_path.iterdir()] == ["again.mcap"]  # no temporary file left


def test_mcap_readable_by_mcap_library(mcap_file, history):
    with open(mcap_file, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(history.state)
        (channel,) = summary.channels.values()
        assert channel.topic == TOPIC == "/transitions"
        assert channel.message_encoding == "json"
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == "jsonschema"
        assert schema.name == SCHEMA_NAME
        assert json.loads(schema.data) == TRANSITION_SCHEMA
        assert summary.chunk_indexes
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        assert summary.statistics.message_count == len(history)
        messages = list(reader.iter_messages(topics=[TOPIC]))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert len(messages) == len(history)
    for i, (_, _, message) in enumerate(messages):
        assert message.log_time == i * LOG_PERIOD_NS
        assert message.publish_time == i * LOG_PERIOD_NS
    record = json.loads(messages[5][2].data)
    assert set(record) == set(TRANSITION_SCHEMA["required"])
    assert record["t"] == 5 and record["state"] == history.state[5] and record["action"] == history.action[5]
    assert json.loads(metadata["uvfa"]["stage"]) == "generate"
    assert json.loads(metadata["uvfa"]["params"]) == {"seed": 0, "steps": 537}


def test_read_mcap_missing_file(tmp_path):
    path = tmp_path / "nope.mcap"
    with pytest.raises(InputError, match="missing input file") as info:
        read_mcap(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("keep", [0, 8, 100, 0.5, -1, -10])
def test_read_mcap_truncated(tmp_path, mcap_file, keep):
    data = mcap_file.read_bytes()
    n = int(len(data) * keep) if isinstance(keep, float) else (keep if keep >= 0 else len(data) + keep)
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:n])
    with pytest.raises(InputError) as info:
        read_mcap(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("garbage", [b"\x00" * 64, b"hello, not an mcap file\n" * 20, bytes(range(256)) * 4])
def test_read_mcap_garbage(tmp_path, garbage):
    path = tmp_path / "garbage.mcap"
    path.write_bytes(garbage)
    with pytest.raises(InputError) as info:
        read_mcap(path)
    assert str(path) in str(info.value)


def test_read_mcap_corrupted_chunk(tmp_path, mcap_file):
    data = bytearray(mcap_file.read_bytes())
    mid = len(data) // 3
    data[mid : mid + 32] = b"\xff" * 32
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(InputError) as info:
        read_mcap(path)
    assert str(path) in str(info.value)


def test_read_mcap_directory(tmp_path):
    with pytest.raises(InputError, match=str(tmp_path)):
        read_mcap(tmp_path)
