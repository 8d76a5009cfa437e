"""LavaWorld: layouts, the tabular model, pixel observations and the gymnasium env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.policy import policy_quality
from uvfa.core.truth import value_iteration
from uvfa.envs.lavaworld import (
    LAVA_ENV_IDS,
    LAVA_LAYOUTS,
    LavaWorldEnv,
    builtin_lava_layout,
    lava_mdp,
    load_lava_layout,
    observations,
    parse_lava_layout,
    register_lavaworlds,
)

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3

# A hand-checkable 2-room layout. Room 0 is one row (padded with walls to 3 x 3):
#   E.D      states 0 = (0, 0, 0) entry, 1 = (0, 0, 1); its door (0, 0, 2) leads to state 2
# Room 1:
#   EL.      states 2 = (1, 0, 0) entry, 3 = (1, 0, 1) lava, 4 = (1, 0, 2)
#   ...      states 5 = (1, 1, 0), 6 = (1, 1, 1), 7 = (1, 1, 2)
#   Dww      its door (1, 2, 0) leads back to state 0
TINY = "E.D\n\nEL.\n...\nDww\n"

# Two rooms that look alike: observations alias, info["room"] tells them apart.
TWINS = "E..\n.L.\n..D\n\nE..\n.L.\n..D\n"


@pytest.fixture(scope="module")
def tiny():
    return parse_lava_layout(TINY, source="tiny")


@pytest.fixture(scope="module")
def registered():
    register_lavaworlds()
    register_lavaworlds()  # idempotent
    return LAVA_ENV_IDS


# --------------------------------------------------------------------------- layouts


def test_tiny_layout_states(tiny):
    assert (tiny.n_rooms, tiny.height, tiny.width, tiny.n_states) == (2, 3, 3, 8)
    np.testing.assert_array_equal(
        tiny.cells, [[0, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 1], [1, 0, 2], [1, 1, 0], [1, 1, 1], [1, 1, 2]]
    )
    np.testing.assert_array_equal(tiny.lava, [0, 0, 0, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(tiny.entry_states(), [0, 2])
    np.testing.assert_array_equal(tiny.doors, [[0, 2], [2, 0]])
    index = tiny.state_index()
    assert index[0, 0, 2] == -1 and index[1, 2, 0] == -1  # doors are not states
    assert index[0, 1, 0] == -1  # padding is wall
    assert tiny.to_text() == "E.D\nwww\nwww\n\nEL.\n...\nDww\n"
    assert parse_lava_layout(tiny.to_text()).to_text() == tiny.to_text()


def test_spaces_are_free_cells_too():
    a = parse_lava_layout("E D\n  L\n")
    b = parse_lava_layout("E.D\n..L\n")
    np.testing.assert_array_equal(a.terrain, b.terrain)


BUILTIN_SHAPES = {  # name: (rooms, height, width)
    "one_room_7x7": (1, 7, 7),
    "two_rooms_7x7": (2, 7, 7),
    "three_rooms_7x7": (3, 7, 7),
    "two_rooms_10x10": (2, 10, 10),
}


@pytest.mark.parametrize("name", list(LAVA_LAYOUTS))
def test_builtin_layouts(name):
    layout = builtin_lava_layout(name)
    assert (layout.n_rooms, layout.height, layout.width) == BUILTIN_SHAPES[name]
    assert layout.lava.any() and not layout.lava.all()
    obs = observations(layout)
    # rooms differ, so no two states of a built-in alias
    assert len(np.unique(obs.reshape(layout.n_states, -1), axis=0)) == layout.n_states


def test_builtin_ids():
    assert LAVA_ENV_IDS == (
        "uvfa/LavaWorld-1x7-v0",
        "uvfa/LavaWorld-2x7-v0",
        "uvfa/LavaWorld-3x7-v0",
        "uvfa/LavaWorld-2x10-v0",
    )
    with pytest.raises(ConfigError, match="unknown LavaWorld layout 'nope'"):
        builtin_lava_layout("nope")


def test_one_room_has_cycle_and_dead_ends():
    """The 1-room layout (Fig. 2): a loop around the central lava block, and dead ends."""
    layout = builtin_lava_layout("one_room_7x7")
    mdp = lava_mdp(layout, 0.9)
    safe = ~layout.lava
    # neighbours by walking, not through the door (which teleports)
    step = np.abs(layout.cells[mdp.next_state] - layout.cells[:, None, :]).sum(axis=2) == 1  # (S, A)
    nbrs = [{int(t) for t, ok in zip(mdp.next_state[s], step[s]) if ok and safe[t]} for s in range(layout.n_states)]
    degree = np.array([len(n) if safe[s] else -1 for s, n in enumerate(nbrs)])
    assert (degree == 1).sum() >= 2  # dead ends
    index = layout.state_index()[0]
    ring = [(0, c) for c in range(5)] + [(r, 4) for r in range(1, 4)] + [(3, c) for c in range(3, -1, -1)]
    ring += [(r, 0) for r in range(2, 0, -1)]
    ring_states = [int(index[r, c]) for r, c in ring]
    for a, b in zip(ring_states, ring_states[1:] + ring_states[:1]):
        assert b in nbrs[a]  # a closed loop
    assert layout.lava[index[1:3, 1:4].ravel()].all()  # around a lava block


# --------------------------------------------------------------------------- bad layouts


@pytest.mark.parametrize(
    "text, where, what",
    [
        ("E..\n.L.\n...\n", "line 1, column 1", "room 0 .*has no door 'D'"),
        ("E.D\n\n\nE..\n", "line 4, column 1", "room 1 .*has no door 'D'"),
        ("...\n.LD\n", "line 1, column 1", "no entry cell 'E'"),
        ("E.D\n..D\n", "line 2, column 3", "second door"),
        ("E.D\n.E.\n", "line 2, column 2", "second entry cell"),
        ("E.D\nwww\n..w\n", "line 3, column 1", "unreachable cell in room 0"),
        ("E.D\n\nE.D\nw.w\nwww.\n", "line 5, column 4", "unreachable cell in room 1"),
        ("E.LL\n...D\n", "line 1, column 4", "unreachable cell .*lava"),
        ("E.w\nwwD\n", "line 2, column 3", "door cannot be reached"),
        ("ELD\n", "line 1, column 3", "door cannot be reached"),
        ("E.D\n.x.\n", "line 2, column 2", "unknown character 'x'"),
        ("E.D\n\nE.\tD\n", "line 3, column 3", "unknown character '\\\\t'"),
        ("E.D\n#..\n", "line 2, column 1", "unknown character '#'"),
    ],
)
def test_bad_layouts_refused_with_line_and_column(text, where, what):
    with pytest.raises(ConfigError, match=rf"^bad: {where}: .*{what}"):
        parse_lava_layout(text, source="bad")


@pytest.mark.parametrize("text", ["", "\n", "  \n\n"])
def test_empty_layout_refused(text):
    with pytest.raises(ConfigError, match="empty"):
        parse_lava_layout(text)


def test_load_lava_layout_file(tmp_path):
    path = tmp_path / "mine.txt"
    path.write_text(TINY)
    layout = load_lava_layout(path)
    assert layout.n_states == 8
    env = LavaWorldEnv(str(path))  # a path works as the env's layout too
    assert env.layout.n_states == 8
    path.write_text("E.D\nwww\n..w\n")
    with pytest.raises(ConfigError, match=rf"^{path}: line 3, column 1: unreachable"):
        load_lava_layout(path)
    with pytest.raises(ConfigError, match="no such layout file"):
        load_lava_layout(tmp_path / "absent.txt")
    bad = tmp_path / "binary.txt"
    bad.write_bytes(b"\xff\xfe\x00w")
    with pytest.raises(InputError, match=str(bad)):
        load_lava_layout(bad)


# --------------------------------------------------------------------------- the model


def test_tiny_mdp_by_hand(tiny):
    mdp = lava_mdp(tiny, 0.9)
    #             up right down left
    expected = [
        [0, 1, 0, 0],  # 0: walls and padding around, right to 1
        [1, 2, 1, 0],  # 1: right is the door -> room 1's entry (state 2)
        [2, 3, 5, 2],  # 2: right is lava
        [3, 3, 3, 3],  # 3: lava is absorbing
        [4, 4, 7, 3],  # 4: left is lava
        [2, 6, 0, 5],  # 5: down is room 1's door -> back to room 0's entry (state 0)
        [3, 7, 6, 5],  # 6: up is lava
        [4, 7, 7, 6],  # 7
    ]
    np.testing.assert_array_equal(mdp.next_state, expected)
    np.testing.assert_allclose(mdp.gamma_ext, [0.9, 0.9, 0.9, 0.0, 0.9, 0.9, 0.9, 0.9])
    with pytest.raises(ConfigError, match="env.gamma"):
        lava_mdp(tiny, 1.0)


def test_value_iteration_tiny_by_hand(tiny):
    """V*_g(s) = 0.9 ** (d - 1), d the number of moves that enter g without touching lava."""
    mdp = lava_mdp(tiny, 0.9)
    q = value_iteration(mdp, np.array([4, 0, 3]))
    v = q.max(axis=2)
    # goal 4 = (1, 0, 2), behind the lava at 3: from the entry 2 the straight way (2 moves)
    # dies; around it is 2 -> 5 -> 6 -> 7 -> 4, 4 moves; room 0 adds one move through the door.
    # state:               0        1       2      3  4  5     6    7
    np.testing.assert_allclose(v[0], [0.59049, 0.6561, 0.729, 0, 1, 0.81, 0.9, 1])
    np.testing.assert_allclose(q[0, 2], [0.9 * 0.729, 0.0, 0.729, 0.9 * 0.729])  # right: lava, 0
    np.testing.assert_allclose(q[0, 4], [1.0, 1.0, 0.9, 0.0])  # bumping at the goal re-enters it
    np.testing.assert_allclose(q[0, 6], [0.0, 0.9, 0.9 * 0.9, 0.9 * 0.81])
    # goal 0 = room 0's entry, through room 1's door: 5 is 1 move away (down), 4 is 4 moves
    np.testing.assert_allclose(v[1], [1, 1, 0.9, 0, 0.729, 1, 0.9, 0.81])
    np.testing.assert_allclose(q[1, 1], [0.9 * 1, 0.9 * 0.9, 0.9 * 1, 1.0])  # right: door to 2
    # goal 3 = the lava cell: entering it from a non-lava cell pays 1 (paper's R_g), from
    # lava nothing is paid
    np.testing.assert_allclose(v[2], [0.81, 0.9, 1, 0, 1, 0.9, 1, 0.9])
    np.testing.assert_allclose(q[2, 3], 0.0)


def _distances(mdp, lava, goal):
    """Moves needed to enter ``goal`` from each state without touching other lava (inf: never)."""
    dist = np.full(mdp.n_states, np.inf)
    for _ in range(mdp.n_states + 1):
        nxt = mdp.next_state
        after = np.where(nxt == goal, 0.0, np.where(lava[nxt], np.inf, dist[nxt]))
        dist = 1.0 + after.min(axis=1)
        dist[lava] = np.inf  # nothing is paid from lava
    return dist


@pytest.mark.parametrize("name", list(LAVA_LAYOUTS))
def test_value_iteration_matches_distances(name):
    layout = builtin_lava_layout(name)
    mdp = lava_mdp(layout, 0.9)
    goals = np.arange(layout.n_states)
    q = value_iteration(mdp, goals)
    v = q.max(axis=2)
    for g in goals:
        d = _distances(mdp, layout.lava, g)
        expected = np.where(np.isinf(d), 0.0, 0.9 ** (d - 1))
        np.testing.assert_allclose(v[g], expected, atol=1e-10, err_msg=f"goal {g}")
        assert np.isfinite(d[~layout.lava]).all()  # every goal reachable from every non-lava state
    assert np.all(q[:, layout.lava, :] == 0)  # lava states are worth nothing
    # entering lava that is not the goal is worth nothing
    enters_lava = layout.lava[mdp.next_state]  # (S, A)
    for g in goals:
        assert np.all(q[g][enters_lava & (mdp.next_state != g)] == 0)


@pytest.mark.parametrize("name", list(LAVA_LAYOUTS))
def test_policy_quality_of_q_star_is_one(name):
    layout = builtin_lava_layout(name)
    mdp = lava_mdp(layout, 0.9)
    goals = np.arange(layout.n_states)
    q = value_iteration(mdp, goals)
    quality = policy_quality(q, q, mdp, goals, tau=0.1)
    assert not np.isnan(quality).any()
    np.testing.assert_allclose(quality, 1.0)
    # a value function that likes lava scores below 1 (the metric sees the lava)
    few = goals[::4]  # a subset keeps the test fast
    bad = q[few].copy()
    bad[:, layout.lava[mdp.next_state]] = 2.0
    assert policy_quality(bad, q[few], mdp, few, tau=0.1).mean() < 0.5  # about 0 on every variant


# --------------------------------------------------------------------------- observations


def test_observation_pixels(tiny):
    obs = observations(tiny)
    assert obs.shape == (8, 3, 3, 4) and obs.dtype == np.uint8
    # state 6 = (1, 1, 1): room 1 with the agent in the middle; channels agent, lava, empty, door
    np.testing.assert_array_equal(obs[6, :, :, 0], [[0, 0, 0], [0, 1, 0], [0, 0, 0]])
    np.testing.assert_array_equal(obs[6, :, :, 1], [[0, 1, 0], [0, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(obs[6, :, :, 2], [[1, 0, 1], [1, 0, 1], [0, 0, 0]])
    np.testing.assert_array_equal(obs[6, :, :, 3], [[0, 0, 0], [0, 0, 0], [1, 0, 0]])
    # walls (and padding) all 0; every other pixel one-hot; exactly one agent
    np.testing.assert_array_equal(obs[0].sum(axis=2), [[1, 1, 1], [0, 0, 0], [0, 0, 0]])
    assert np.all(obs.sum(axis=(1, 2))[:, 0] == 1)
    # the agent on lava: the agent shows, the lava under it does not
    np.testing.assert_array_equal(obs[3, 0, 1], [1, 0, 0, 0])


def test_observation_hides_the_room_when_rooms_look_alike():
    layout = parse_lava_layout(TWINS)
    assert layout.n_states == 16
    obs = observations(layout)
    np.testing.assert_array_equal(obs[:8], obs[8:])  # corresponding cells look the same
    env = LavaWorldEnv(layout)
    o0, i0 = env.reset(options={"state": 0, "goal": 5})
    o1, i1 = env.reset(options={"state": 8, "goal": 5})
    np.testing.assert_array_equal(o0["observation"], o1["observation"])
    assert (i0["room"], i1["room"]) == (0, 1)
    assert (i0["row"], i0["col"]) == (i1["row"], i1["col"]) == (0, 0)
    # walking through room 0's door: same picture, other room
    env.reset(options={"state": 7, "goal": 5})  # (0, 2, 1), left of the door
    o, r, term, trunc, info = env.step(RIGHT)
    np.testing.assert_array_equal(o["observation"], o0["observation"])
    assert info["room"] == 1 and info["state"] == 8
    assert env.goal_observation(5).tobytes() == env.goal_observation(13).tobytes()


def test_goal_observation(tiny):
    env = LavaWorldEnv(tiny)
    obs, _ = env.reset(options={"goal": 4, "state": 0})
    np.testing.assert_array_equal(obs["desired_goal"], observations(tiny)[4])
    np.testing.assert_array_equal(env.goal_observation(4), obs["desired_goal"])
    assert env.observation_space.contains(obs)
    with pytest.raises(ValueError):
        env.goal_observation(8)


# --------------------------------------------------------------------------- the environment


def test_lava_ends_the_episode_and_never_pays(tiny):
    env = LavaWorldEnv(tiny)
    env.reset(options={"goal": 4, "state": 2})
    obs, reward, terminated, truncated, info = env.step(RIGHT)  # into the lava at 3
    assert (reward, terminated, truncated) == (0.0, True, False)
    assert info["state"] == 3 and info["lava"] and info["discount"] == 0.0
    assert env.mdp.gamma_ext[3] == 0.0
    obs, reward, terminated, _, info = env.step(LEFT)  # lava is absorbing
    assert (reward, terminated, info["state"]) == (0.0, True, 3)
    # the goal next to lava, reached around it, pays once
    env.reset(options={"goal": 4, "state": 2})
    steps = [env.step(a)[1:3] for a in (DOWN, RIGHT, RIGHT, UP)]
    assert steps == [(0.0, False)] * 3 + [(1.0, True)]


def test_lava_goal_pays_on_entering(tiny):
    env = LavaWorldEnv(tiny)
    env.reset(options={"goal": 3, "state": 6})
    _, reward, terminated, _, info = env.step(UP)
    assert (reward, terminated, info["state"]) == (1.0, True, 3)
    env.reset(options={"goal": 3, "state": 3})  # starting on it pays nothing
    _, reward, terminated, _, _ = env.step(UP)
    assert (reward, terminated) == (0.0, True)


def test_lava_ends_episode_on_builtin(registered):
    env = gym.make("uvfa/LavaWorld-1x7-v0").unwrapped
    index = env.layout.state_index()[0]
    env.reset(options={"state": int(index[0, 1]), "goal": int(index[4, 6])})
    _, reward, terminated, _, info = env.step(DOWN)  # (1, 1) is lava
    assert (reward, terminated, info["lava"], info["row"], info["col"]) == (0.0, True, True, 1, 1)


def test_door_teleports_to_next_room_entry(tiny):
    env = LavaWorldEnv(tiny)
    env.reset(options={"goal": 7, "state": 1})
    _, reward, terminated, _, info = env.step(RIGHT)  # room 0's door
    assert (info["state"], info["room"], info["row"], info["col"]) == (2, 1, 0, 0)
    assert (reward, terminated) == (0.0, False)
    env.reset(options={"goal": 7, "state": 5})
    _, _, _, _, info = env.step(DOWN)  # the last room's door leads to room 0
    assert (info["state"], info["room"], info["row"], info["col"]) == (0, 0, 0, 0)
    env.reset(options={"goal": 2, "state": 1})  # arriving on a goal entry cell pays
    _, reward, terminated, _, _ = env.step(RIGHT)
    assert (reward, terminated) == (1.0, True)


def test_doors_cycle_through_three_rooms(registered):
    env = gym.make("uvfa/LavaWorld-3x7-v0").unwrapped
    layout = env.layout
    index = layout.state_index()
    goal = int(np.flatnonzero(layout.lava)[0])
    for k in range(3):
        dr, dc = layout.doors[k]
        for a, (mr, mc) in enumerate([(-1, 0), (0, 1), (1, 0), (0, -1)]):
            r, c = dr - mr, dc - mc  # the cell from which action a enters the door
            if 0 <= r < 7 and 0 <= c < 7 and index[k, r, c] >= 0 and not layout.lava[index[k, r, c]]:
                env.reset(options={"state": int(index[k, r, c]), "goal": goal})
                _, _, _, _, info = env.step(a)
                nxt = (k + 1) % 3
                assert info["room"] == nxt
                assert (info["row"], info["col"]) == tuple(layout.entries[nxt])
                break
        else:
            pytest.fail(f"room {k}'s door has no non-lava neighbour")


@pytest.mark.parametrize("env_id", LAVA_ENV_IDS)
def test_check_env_registered(registered, env_id):
    env = gym.make(env_id)
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


@pytest.mark.parametrize("text", [TINY, TWINS])
def test_check_env_custom_layout(text):
    check_env(LavaWorldEnv(parse_lava_layout(text), gamma=0.8), skip_render_check=True)


def _rollout(env_id, seed, actions):
    env = gym.make(env_id)
    obs, info = env.reset(seed=seed)
    out = [(obs["observation"].tobytes(), obs["desired_goal"].tobytes(), info["state"], info["goal"])]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        out.append((obs["observation"].tobytes(), info["state"], reward, terminated, truncated))
        if terminated:
            obs, info = env.reset()
            out.append(("reset", info["state"], info["goal"]))
    env.close()
    return out


@pytest.mark.parametrize("env_id", LAVA_ENV_IDS)
def test_equal_seeds_equal_rollouts(registered, env_id):
    actions = np.random.default_rng(5).integers(4, size=300)
    first = _rollout(env_id, 3, actions)
    assert first == _rollout(env_id, 3, actions)
    assert sum(1 for step in first if step[0] == "reset") > 2  # several episodes ran
    starts = {_rollout(env_id, seed, [])[0][2:] for seed in range(20)}
    assert len(starts) > 1


def test_random_reset_starts_off_lava_and_off_goal(registered):
    env = gym.make("uvfa/LavaWorld-2x7-v0").unwrapped
    goals = set()
    for seed in range(300):
        _, info = env.reset(seed=seed)
        assert not info["lava"] and info["state"] != info["goal"]
        goals.add(info["goal"])
    assert any(env.layout.lava[g] for g in goals)  # goals are drawn among all states
    assert len(goals) > 40


@pytest.mark.parametrize("options", [{"goal": 8}, {"goal": -1}, {"state": 1.0}, {"state": "3"}, {"state": True}])
def test_reset_bad_options(tiny, options):
    with pytest.raises(ValueError):
        LavaWorldEnv(tiny).reset(options=options)


@pytest.mark.parametrize("action", [4, -1, 1.5, "up", None])
def test_invalid_action_raises(tiny, action):
    env = LavaWorldEnv(tiny)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(action)


def test_env_kwargs_and_bad_gamma(registered):
    env = gym.make("uvfa/LavaWorld-2x10-v0", gamma=0.8).unwrapped
    assert env.gamma == 0.8
    assert env.observation_space["observation"].shape == (10, 10, 4)
    assert env.observation_space["desired_goal"].shape == (10, 10, 4)
    with pytest.raises(ConfigError, match="env.gamma"):
        LavaWorldEnv("one_room_7x7", gamma=0.0)


def test_render_ansi(tiny):
    env = LavaWorldEnv(tiny, render_mode="ansi")
    env.reset(options={"goal": 4, "state": 6})
    assert env.render() == "EL.\n.A.\nDww\nroom 1\n".replace("EL.", "ELG")
    assert LavaWorldEnv(tiny).render() is None
