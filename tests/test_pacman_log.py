"""Ms Pacman experience log (Algorithm 1, lines 2-5; supplement C): determinism, round trip, faults."""

import base64
import json

import gymnasium as gym
import numpy as np
import pytest

from uvfa.core.errors import InputError
from uvfa.data import pacman_log as pl
from uvfa.envs import ms_pacman as mp

STEPS = 240


class Recorder(gym.Wrapper):
    """Keeps what the env returned, to compare with what the log gives back."""

    def __init__(self, env):
        super().__init__(env)
        self.resets, self.steps = [], []

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.resets.append((obs, info))
        self.before = (obs, info)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps.append((self.before, action, reward, terminated, truncated, (obs, info)))
        self.before = (obs, info)
        return obs, reward, terminated, truncated, info


@pytest.fixture(scope="module")
def env():
    e = mp.MsPacmanEnv(episode_length=50)
    yield e
    e.close()


@pytest.fixture(scope="module")
def logged(env, tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "pacman.mcap"
    rec = Recorder(env)
    summary = pl.generate(rec, STEPS, np.random.default_rng(8), path, {"seed": 8, "stage": "test"})
    return path, rec, summary


def test_equal_seeds_give_byte_identical_files(env, logged, tmp_path):
    path, _, _ = logged
    again = tmp_path / "again.mcap"
    pl.generate(env, STEPS, np.random.default_rng(8), again, {"seed": 8, "stage": "test"})
    assert again.read_bytes() == path.read_bytes()
    other = tmp_path / "other.mcap"
    pl.generate(env, 30, np.random.default_rng(6), other, {"seed": 6})
    assert other.read_bytes() != path.read_bytes()[: other.stat().st_size]


def test_round_trip_equals_what_the_env_returned(logged):
    path, rec, summary = logged
    assert summary["steps"] == STEPS and summary["frames"] == STEPS + summary["episodes"]
    assert summary["episodes"] == len(rec.resets) >= STEPS // 50
    chunks = list(pl.iter_chunks(path, chunk_size=17))
    assert [len(c) for c in chunks] == [17] * (STEPS // 17) + [STEPS % 17]
    t = 0
    for c in chunks:
        obs, next_obs, new = c.observations(), c.next_observations(), c.new_frames
        assert obs.shape == (len(c), 4, 84, 84) and obs.dtype == np.uint8 and new.shape == (len(c), 84, 84)
        assert len(c.frames) <= len(c) + 4 + int((c.step == 0).sum())  # 3 before, n + 1, restarts
        for i in range(len(c)):
            (obs0, info0), action, reward, terminated, truncated, (obs1, info1) = rec.steps[t]
            assert c.t[i] == t and c.action[i] == action and c.reward[i] == reward
            assert (c.terminated[i], c.truncated[i]) == (terminated, truncated)
            assert (c.x[i], c.y[i], c.cell[i], c.lives[i], c.step[i]) == (
                info0["x"],
                info0["y"],
                info0["cell"],
                info0["lives"],
                info0["step"],
            )
            assert (c.next_x[i], c.next_y[i], c.next_cell[i], c.next_lives[i]) == (
                info1["x"],
                info1["y"],
                info1["cell"],
                info1["lives"],
            )
            assert np.array_equal(c.pellets_before[i], info0["pellets"]) and np.array_equal(
                c.pellets_after[i], info1["pellets"]
            )
            assert (
                np.array_equal(obs[i], obs0) and np.array_equal(next_obs[i], obs1) and np.array_equal(new[i], obs1[-1])
            )
            t += 1
    assert t == STEPS
    episode = np.concatenate([c.episode for c in chunks])
    frame = np.concatenate([c.frame for c in chunks])
    assert np.array_equal(frame, np.arange(STEPS) + episode)
    assert any(c.pellets_before.sum() > c.pellets_after.sum() for c in chunks)  # some pellets eaten
    assert any(c.terminated.any() for c in chunks) and any(c.truncated.any() for c in chunks)


def test_chunk_sizes_agree_and_index_matches(logged):
    path, _, _ = logged
    index = pl.read_index(path)
    assert len(index) == STEPS and index.pellets_before.shape == (STEPS, 150) and index.pellets_before.dtype == bool
    for size in (1, 50, 10_000):
        chunks = list(pl.iter_chunks(path, size))
        for name in ("t", "episode", "action", "reward", "x", "next_cell", "terminated", "pellets_after"):
            assert np.array_equal(np.concatenate([getattr(c, name) for c in chunks]), getattr(index, name))
        obs = np.concatenate([c.next_observations() for c in chunks])
        assert obs.shape == (STEPS, 4, 84, 84)
        if size == 1:
            ref = obs
        else:
            assert np.array_equal(obs, ref)
    r, gamma = mp.pseudo_rewards(index.pellets_before, index.pellets_after, terminated=index.terminated)
    eaten = r.sum(axis=1)
    assert eaten.max() == 1 and np.all(index.reward[eaten == 1] >= 10)
    assert np.all(eaten[index.reward == 10] == 1)  # 10 points: a plain pellet and nothing else
    assert np.all(gamma[index.terminated] == 0) and np.all(gamma[~index.pellets_after] == 0)
    assert pl.read_metadata(path) == {"seed": 8, "stage": "test"}
    with pytest.raises(ValueError):
        pl.iter_chunks(path, 0)


def test_frames_are_foxglove_raw_images(logged):
    from mcap.reader import make_reader

    path, rec, _ = logged
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        names = {
            summary.channels[c].topic: summary.schemas[summary.channels[c].schema_id].name for c in summary.channels
        }
        assert names == {pl.STEP_TOPIC: pl.STEP_SCHEMA_NAME, pl.FRAME_TOPIC: "foxglove.RawImage"}
        _, channel, message = next(reader.iter_messages(topics=[pl.FRAME_TOPIC]))
    assert channel.message_encoding == "json"
    msg = json.loads(message.data)
    assert (msg["encoding"], msg["width"], msg["height"], msg["step"]) == ("mono8", 84, 84, 84)
    assert msg["timestamp"] == {"sec": 0, "nsec": 0} and message.log_time == 0
    frame = np.frombuffer(base64.b64decode(msg["data"]), np.uint8).reshape(84, 84)
    assert np.array_equal(frame, rec.resets[0][0][-1])


def test_missing_truncated_and_corrupt_files(logged, tmp_path):
    path, _, _ = logged
    data = path.read_bytes()

    def fails(p, match):
        with pytest.raises(InputError, match=match):
            for _ in pl.iter_chunks(p, 64):
                pass
        with pytest.raises(InputError, match=match):
            pl.read_index(p)

    fails(tmp_path / "absent.mcap", "absent.mcap: missing")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    fails(cut, "cut.mcap")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    fails(empty, "empty.mcap")
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file at all" * 10)
    fails(garbage, "garbage.mcap")
    for offset in (len(data) // 3, len(data) // 2, 2 * len(data) // 3):
        bad = bytearray(data)
        for k in range(8):
            bad[offset + k] ^= 0xFF
        flipped = tmp_path / f"flipped{offset}.mcap"
        flipped.write_bytes(bytes(bad))
        fails(flipped, f"flipped{offset}.mcap")


def test_other_schema_is_refused(tmp_path):
    from uvfa.data.experience import History, write_mcap

    n = 3
    z = np.zeros(n, np.int64)
    history = History(t=np.arange(n), episode=z, state=z, row=z, col=z, action=z, next_state=z, next_row=z,
                      next_col=z, reward=z.astype(float), discount=z.astype(float), state_discount=z.astype(float))  # fmt: skip
    path = tmp_path / "grid.mcap"
    write_mcap(path, history, {})
    with pytest.raises(InputError, match="grid.mcap: not a Ms Pacman experience log"):
        pl.read_index(path)


def test_stack_observations_fill_rule():
    frames = np.arange(6, dtype=np.uint8)[:, None, None] * np.ones((1, 84, 84), np.uint8)
    first = np.array([0, 0, 0, 3, 3, 3])  # two episodes of 3 frames
    stacks = pl.stack_observations(frames, first, np.array([0, 2, 3, 5]))
    assert stacks[:, :, 0, 0].tolist() == [[0, 0, 0, 0], [0, 0, 1, 2], [3, 3, 3, 3], [3, 3, 4, 5]]
