"""GoalEnvView: the gymnasium-robotics GoalEnv view of every world (uvfa.envs.goal_env).

Every WORLDS entry passes Gymnasium's env checker; rewards and terminations recomputed by the vectorised
compute_* functions equal those of stepping, relabelled goals included; Minigrid's goals are cells (sets of
states); bad inputs are refused.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uvfa.core.config import EnvConfig
from uvfa.core.errors import ConfigError
from uvfa.core.mdp import TabularMDP
from uvfa.envs import GOAL_VIEW_ID, GoalEnvView, goal_env, register_all_envs
from uvfa.envs.lavaworld import FREE, LAVA_LAYOUTS, LAYOUT_DIR
from uvfa.envs.world import GYM_WORLDS, WORLDS, World, load_world

ROOT = Path(__file__).resolve().parents[1]
UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
MG_LEFT, MG_RIGHT, MG_FORWARD = 0, 1, 2

MINIGRID_FOUR_ROOMS = EnvConfig(name="gym", id="MiniGrid-FourRooms-v0", seed=0, actions=(0, 1, 2), gamma=0.95)
MINIGRID_DOORKEY = EnvConfig(name="gym", id="MiniGrid-DoorKey-8x8-v0", seed=0, actions=(0, 1, 2, 3, 5), gamma=0.95)

#: One or more configs of every WORLDS entry, by a label: a new entry without a case fails
#: test_every_world_has_a_case (and its check_env case).
CASES: dict[str, dict[str, EnvConfig]] = {
    "four_rooms": {"four_rooms": EnvConfig(name="four_rooms")},
    # supplement D's worlds: the 8 x 8 gridworlds and the 2-room 10x10 LavaWorld with its entry cells moved
    "four_rooms_8x8": {"four_rooms_8x8": EnvConfig(name="four_rooms_8x8")},
    "open_grid_8x8": {"open_grid_8x8": EnvConfig(name="open_grid_8x8")},
    "two_rooms_10x10_portal": {"two_rooms_10x10_portal": EnvConfig(name="two_rooms_10x10_portal")},
    "file": {"file-example": EnvConfig(name="file", layout_file=str(ROOT / "layouts" / "example.txt"))},
    **{name: {name: EnvConfig(name=name)} for name in LAVA_LAYOUTS},
    "lava_file": {
        "lava_file-two_rooms_7x7": EnvConfig(name="lava_file", layout_file=str(LAYOUT_DIR / "two_rooms_7x7.txt"))
    },
    "gym": {"minigrid-fourrooms": MINIGRID_FOUR_ROOMS, "minigrid-doorkey": MINIGRID_DOORKEY},
    # the named gym worlds (uvfa.envs.world.GYM_WORLDS): the same Minigrid worlds by name
    **{name: {name: EnvConfig(name=name, gamma=0.95)} for name in GYM_WORLDS},
}
LABELS = {label: cfg for cases in CASES.values() for label, cfg in cases.items()}
CHECK_CASES = [(name, label) for name in WORLDS for label in CASES.get(name, {f"{name}-MISSING": None})]
KIND_PAIRS = [("onehot", "onehot"), ("coords", "coords"), ("observation", "coords")]


@pytest.fixture(scope="module")
def worlds():
    """label -> World, each built once per module (the Minigrid ones take seconds)."""
    cache: dict[str, World] = {}

    def get(label: str) -> World:
        if label not in cache:
            cache[label] = load_world(LABELS[label])
        return cache[label]

    return get


def no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args, **kwargs)
    assert not caught, [str(w.message) for w in caught]
    return out


# ---- every world passes the env checker ---------------------------------------------------------------------


def test_every_world_has_a_case():
    assert set(CASES) == set(WORLDS)
    assert all(CASES[name] for name in CASES)


@pytest.mark.parametrize("kinds", KIND_PAIRS, ids="-".join)
@pytest.mark.parametrize(("name", "label"), CHECK_CASES, ids=[label for _, label in CHECK_CASES])
def test_check_env_passes_on_every_world(worlds, name, label, kinds):
    assert label in LABELS, f"WORLDS entry {name!r} has no test case in CASES"
    view = GoalEnvView(worlds(label), observation=kinds[0], goal=kinds[1])
    no_warnings(check_env, view, skip_render_check=True)


@pytest.mark.parametrize("label", ["four_rooms", "two_rooms_7x7", "minigrid-doorkey"])
def test_the_spaces_are_bounded_by_the_feature_tables(worlds, label):
    world = worlds(label)
    view = GoalEnvView(world, observation="observation", goal="onehot")
    space = view.observation_space
    obs_table = world.features("observation")
    assert space["observation"].dtype == np.float32 and space["observation"].shape == (obs_table.shape[1],)
    assert np.all(space["observation"].low == obs_table.min()) and np.all(space["observation"].high == obs_table.max())
    for key in ("achieved_goal", "desired_goal"):
        assert np.all(space[key].low == 0.0) and np.all(space[key].high == 1.0)  # onehot in [0, 1]
    for s in np.flatnonzero(world.mdp.gamma_ext != 0)[:50]:
        obs, _ = view.reset(options={"state": int(s)})
        assert obs in space
        np.testing.assert_array_equal(obs["observation"], obs_table[s])


# ---- hand-computed cases -------------------------------------------------------------------------------------


def test_four_rooms_step_into_the_goal_by_hand():
    """four_rooms' first row is ``w    w    w``: states 0 = (1, 1) and 1 = (1, 2); right from 0 enters 1."""
    world = load_world(EnvConfig(name="four_rooms"))
    assert world.cells[0].tolist() == [0, 1, 1] and world.cells[1].tolist() == [0, 1, 2]
    view = GoalEnvView(world)  # onehot over the 11 x 11 cells: state 0 is column 12, state 1 column 13
    obs, info = view.reset(seed=0, options={"goal": 1, "state": 0})
    assert np.flatnonzero(obs["observation"]).tolist() == [12]
    assert np.flatnonzero(obs["achieved_goal"]).tolist() == [12]
    assert np.flatnonzero(obs["desired_goal"]).tolist() == [13]
    assert info == {"state": 0, "goal": 1, "achieved": 0, "is_success": False, "terminal": False}
    obs, reward, terminated, truncated, info = view.step(RIGHT)
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert info == {"state": 1, "goal": 1, "achieved": 1, "is_success": True, "terminal": False}
    assert view.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == 1.0
    assert view.compute_terminated(obs["achieved_goal"], obs["desired_goal"], info) is True

    # a batch mixing hits and misses: achieved states 1, 0, 1, 2 against goals 1, 1, 0, 2
    achieved = view.goal_features([1, 0, 1, 2])
    desired = view.goal_features([1, 1, 0, 2])
    rewards = view.compute_reward(achieved, desired, None)
    assert rewards.dtype == np.float32 and rewards.tolist() == [1.0, 0.0, 0.0, 1.0]
    assert view.compute_terminated(achieved, desired, None).tolist() == [True, False, False, True]
    assert view.compute_truncated(achieved, desired, None).tolist() == [False] * 4

    # a step that misses: up from state 0 bumps the wall
    view.reset(options={"goal": 1, "state": 0})
    obs, reward, terminated, truncated, info = view.step(UP)
    assert (reward, terminated, info["state"]) == (0.0, False, 0)
    assert view.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == 0.0


def test_lava_terminates_without_reward_unless_it_is_the_goal(worlds):
    world = worlds("one_room_7x7")
    view = GoalEnvView(world, goal="coords")
    lava = np.flatnonzero(world.mdp.gamma_ext == 0)
    entries = [(s, a) for s in np.flatnonzero(world.mdp.gamma_ext != 0) for a in range(4)]
    s, a = next((int(s), a) for s, a in entries if world.mdp.next_state[s, a] in lava)
    lava_state = int(world.mdp.next_state[s, a])
    other = next(g for g in range(world.n_goals) if g not in (s, lava_state))
    view.reset(options={"goal": other, "state": s})
    obs, reward, terminated, _, info = view.step(a)
    assert (reward, terminated, info["terminal"], info["is_success"]) == (0.0, True, True, False)
    assert view.compute_terminated(obs["achieved_goal"], obs["desired_goal"], info) is True
    assert view.compute_terminated(obs["achieved_goal"], obs["desired_goal"], None) is False
    view.reset(options={"goal": lava_state, "state": s})
    obs, reward, terminated, _, info = view.step(a)
    assert (reward, terminated, info["terminal"], info["is_success"]) == (1.0, True, True, True)


# ---- goals as sets of states (Minigrid: a goal is a cell, whatever the heading) ---------------------------


def test_minigrid_goals_are_cells_whatever_the_heading(worlds):
    world = worlds("minigrid-fourrooms")
    view = GoalEnvView(world, observation="coords", goal="coords")
    nonterminal = np.flatnonzero(world.mdp.gamma_ext != 0)
    # two states of one cell with different headings achieve the same goal
    s0 = int(nonterminal[0])
    same_cell = [int(s) for s in nonterminal if (world.cells[s] == world.cells[s0]).all() and s != s0]
    assert same_cell and all(world.dirs[s] != world.dirs[s0] for s in same_cell)
    obs0, _ = view.reset(options={"state": s0})
    for s in same_cell:
        obs, info = view.reset(options={"state": s})
        np.testing.assert_array_equal(obs["achieved_goal"], obs0["achieved_goal"])
        assert not np.array_equal(obs["observation"], obs0["observation"])  # the heading is observed
        assert info["achieved"] == world.mdp.goal_of(s0)

    # entering the desired cell from any heading terminates with reward 1: every (s, a) into every goal cell
    achieved = world.mdp.goal_of(np.arange(world.n_states))
    headings_in: dict[int, set[int]] = {}
    for s in nonterminal:
        for a in range(world.n_actions):
            s_next = int(world.mdp.next_state[s, a])
            g = int(achieved[s_next])
            if g == achieved[s]:
                continue  # a turn, or a bump, within the cell
            view.reset(options={"goal": g, "state": int(s)})
            obs, reward, terminated, _, info = view.step(a)
            assert (reward, terminated, info["is_success"]) == (1.0, True, True)
            assert view.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == 1.0
            headings_in.setdefault(g, set()).add(int(world.dirs[s_next]))
    assert len(headings_in) == world.n_goals  # every cell is entered
    assert max(len(h) for h in headings_in.values()) == 4  # a cell entered from all four sides


# ---- the vectorised functions reproduce stepping, relabelled goals included ------------------------------


def rollout(view: GoalEnvView, episodes: int, seed: int) -> list[list[dict]]:
    """Random episodes: per step the pre-state, the action and what step returned."""
    rng = np.random.default_rng(seed)
    out = []
    obs, info = view.reset(seed=seed)
    for _ in range(episodes):
        steps = []
        while True:
            s = info["state"]
            a = int(rng.integers(view.action_space.n))
            obs, reward, terminated, truncated, info = view.step(a)
            steps.append({"s": s, "a": a, "obs": obs, "reward": reward, "terminated": terminated, "info": info})
            if terminated or truncated:
                break
        out.append(steps)
        obs, info = view.reset()
    return out


@pytest.mark.parametrize(
    ("label", "goal"),
    [("four_rooms", "onehot"), ("two_rooms_7x7", "coords"), ("minigrid-doorkey", "onehot"), ("file-example", "coords")],
)
def test_compute_functions_equal_a_loop_over_steps(worlds, label, goal):
    view = GoalEnvView(worlds(label), observation="coords", goal=goal, max_episode_steps=40)
    episodes = rollout(view, 30, seed=1)
    steps = [step for episode in episodes for step in episode]
    achieved = np.stack([st["obs"]["achieved_goal"] for st in steps])
    desired = np.stack([st["obs"]["desired_goal"] for st in steps])
    infos = np.array([st["info"] for st in steps], dtype=object)  # as SB3's HerReplayBuffer passes them
    rewards = np.array([st["reward"] for st in steps], dtype=np.float32)
    terminated = np.array([st["terminated"] for st in steps])
    assert rewards.sum() > 0 and terminated.sum() >= rewards.sum()
    np.testing.assert_array_equal(view.compute_reward(achieved, desired, infos), rewards)
    np.testing.assert_array_equal(view.compute_terminated(achieved, desired, infos), terminated)
    np.testing.assert_array_equal(view.compute_terminated(achieved, desired, list(infos)), terminated)
    success = np.array([st["info"]["is_success"] for st in steps])
    np.testing.assert_array_equal(view.compute_terminated(achieved, desired, None), success)
    for i, st in enumerate(steps):  # one pair at a time
        assert view.compute_reward(achieved[i], desired[i], st["info"]) == st["reward"]
        assert view.compute_terminated(achieved[i], desired[i], st["info"]) is st["terminated"]

    # relabelling (HER's "future"): the desired goal replaced by the achieved goal of a later step in the episode
    replayed = 0
    for episode in episodes:
        a_goals = np.stack([st["obs"]["achieved_goal"] for st in episode])
        index = np.array([st["info"]["achieved"] for st in episode])
        t, later = np.triu_indices(len(episode))
        relabelled = view.compute_reward(a_goals[t], a_goals[later], None)
        np.testing.assert_array_equal(relabelled, (index[t] == index[later]).astype(np.float32))
        for i, j in zip(t[:: max(1, len(t) // 8)], later[:: max(1, len(t) // 8)]):
            step, new_goal = episode[i], int(index[j])
            if view.goal_of([step["s"]])[0] == new_goal:
                continue  # not a start for that goal: the transition leaves the relabelled goal
            view.reset(options={"goal": new_goal, "state": step["s"]})
            obs, reward, term, _, info = view.step(step["a"])
            np.testing.assert_array_equal(obs["achieved_goal"], a_goals[i])
            assert reward == view.compute_reward(a_goals[i], a_goals[j], step["info"])
            assert term == view.compute_terminated(a_goals[i], a_goals[j], step["info"])
            replayed += 1
    assert replayed > 20


def test_compute_functions_shapes_and_info_forms(worlds):
    view = GoalEnvView(worlds("four_rooms"))
    a = view.goal_features(np.arange(6)).reshape(2, 3, -1)
    d = view.goal_features([0, 1, 9, 3, 9, 5]).reshape(2, 3, -1)
    reward = view.compute_reward(a, d, None)
    assert reward.shape == (2, 3) and reward.dtype == np.float32
    assert reward.tolist() == [[1.0, 1.0, 0.0], [1.0, 0.0, 1.0]]
    assert view.compute_reward(a, d[0, 0], None).tolist() == [[1, 0, 0], [0, 0, 0]]  # one goal broadcast
    single = view.compute_reward(a[0, 0], d[0, 0], {})
    assert isinstance(single, float) and single == 1.0
    hit = np.array([True, True, False])
    flags = [False, False, True]
    for info in (
        [{"terminal": f} for f in flags],
        np.array([{"terminal": f} for f in flags], dtype=object),
        {"terminal": np.array(flags)},
        [{"terminal": f, "state": 0} for f in flags],
    ):
        done = view.compute_terminated(a[0], d[0], info)
        assert done.dtype == bool and done.tolist() == (hit | flags).tolist()
    assert view.compute_terminated(a[0], d[0], [{}, {}, {}]).tolist() == hit.tolist()
    assert view.compute_terminated(a[0], d[0], {"terminal": True}).tolist() == [True] * 3
    assert view.compute_truncated(a[0, 0], d[0, 0], None) is False
    assert view.compute_truncated(a, d, None).shape == (2, 3)


# ---- truncation, resets, rendering -------------------------------------------------------------------------


def test_truncation_at_max_episode_steps_and_never_without(worlds):
    world = worlds("four_rooms")
    view = GoalEnvView(world, max_episode_steps=3)
    view.reset(options={"goal": 67, "state": 0})
    assert [view.step(UP)[3] for _ in range(3)] == [False, False, True]  # bumping the wall at state 0
    view.reset(options={"goal": 67, "state": 0})
    assert view.step(UP)[3] is False  # reset restarts the count
    endless = GoalEnvView(world, max_episode_steps=None)
    endless.reset(options={"goal": 67, "state": 0})
    assert not any(endless.step(UP)[3] for _ in range(500))


def test_reset_draws_goals_and_starts_uniformly_among_the_allowed(worlds):
    world = worlds("two_rooms_7x7")
    view = GoalEnvView(world, goal="coords")
    terminal = world.mdp.gamma_ext == 0
    goals, starts = [], []
    view.reset(seed=5)
    for _ in range(3000):
        _, info = view.reset()
        assert not terminal[info["state"]] and info["achieved"] != info["goal"] and not info["is_success"]
        goals.append(info["goal"])
        starts.append(info["state"])
    assert set(goals) == set(range(world.n_goals))  # lava goals included
    assert set(starts) == set(np.flatnonzero(~terminal))
    counts = np.bincount(goals, minlength=world.n_goals)
    assert counts.min() > 0.4 * len(goals) / world.n_goals  # uniform-ish (expected 40 each)
    # one option fixed: the other drawn around it
    for _ in range(50):
        _, info = view.reset(options={"goal": 3})
        assert info["goal"] == 3 and info["state"] != 3 and not terminal[info["state"]]
        _, info = view.reset(options={"state": 3})
        assert info["state"] == 3 and info["goal"] != 3
    # seeded resets repeat
    a = [view.reset(seed=11)[1] for _ in range(2)]
    assert a[0] == a[1]


def test_minigrid_starts_avoid_the_goal_cell_and_terminal_states(worlds):
    world = worlds("minigrid-fourrooms")
    view = GoalEnvView(world)
    terminal = world.mdp.gamma_ext == 0
    assert terminal.sum() == 4  # the green goal square, four headings
    g = int(world.mdp.goal_of(np.flatnonzero(~terminal)[0]))
    view.reset(seed=0)
    for _ in range(200):
        _, info = view.reset(options={"goal": g})
        assert info["achieved"] != g and not terminal[info["state"]]


def test_render_ansi_draws_the_agent_and_the_goal(worlds):
    view = GoalEnvView(worlds("four_rooms"), render_mode="ansi")
    view.reset(options={"goal": 1, "state": 0})
    text = view.render()
    assert text.splitlines()[1] == "wAG  w    w" and len(text.splitlines()) == 11
    lava = GoalEnvView(worlds("two_rooms_7x7"), render_mode="ansi")
    lava.reset(seed=0)
    rooms = lava.render().rstrip("\n").split("\n\n")
    assert len(rooms) == 2 and "L" in rooms[0] and "D" in rooms[0]
    minigrid = GoalEnvView(worlds("minigrid-doorkey"), render_mode="ansi")
    minigrid.reset(seed=0)
    assert sum(minigrid.render().count(c) for c in ">v<^") == 1 and "G" in minigrid.render()
    assert GoalEnvView(worlds("four_rooms")).render() is None


# ---- gymnasium registration ----------------------------------------------------------------------------------


def test_goal_view_is_registered_and_made_from_env_config_fields():
    assert GOAL_VIEW_ID in register_all_envs()
    env = gym.make(GOAL_VIEW_ID, name="four_rooms")
    assert env.spec.max_episode_steps == 100 and isinstance(env.unwrapped, GoalEnvView)
    env.reset(seed=0)
    assert env.unwrapped.world.n_states == 68
    env = gym.make(GOAL_VIEW_ID, name="two_rooms_10x10", gamma=0.5, observation="coords", goal="coords")
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (3,) and env.unwrapped.world.mdp.gamma_ext.max() == 0.5
    env = gym.make(GOAL_VIEW_ID, name="file", layout_file=str(ROOT / "layouts" / "example.txt"), max_episode_steps=4)
    env.reset(options={"goal": 18, "state": 0})
    assert [env.step(0)[3] for _ in range(4)] == [False, False, False, True]  # gym.make's TimeLimit
    with pytest.raises(ConfigError, match="env.nme: unknown key"):
        gym.make(GOAL_VIEW_ID, nme="four_rooms")
    with pytest.raises(TypeError):  # gym.make takes `id` itself: the gym world's id is `env_id`
        gym.make(GOAL_VIEW_ID, name="gym", id="MiniGrid-DoorKey-8x8-v0")


def test_goal_view_of_a_gym_world_by_gym_make(worlds):
    env = gym.make(GOAL_VIEW_ID, name="gym", env_id="MiniGrid-DoorKey-8x8-v0", actions=[0, 1, 2, 3, 5], gamma=0.95)
    view = env.unwrapped
    expected = worlds("minigrid-doorkey")
    assert (view.world.n_states, view.world.n_goals) == (expected.n_states, expected.n_goals) == (426, 31)
    np.testing.assert_array_equal(view.world.mdp.next_state, expected.mdp.next_state)
    same = goal_env(EnvConfig(name="two_rooms_7x7"), goal="coords", max_episode_steps=None)
    assert same.observation_space["desired_goal"].shape == (3,) and same.max_episode_steps is None


def test_importing_uvfa_envs_does_not_load_minigrid():
    code = "import sys, uvfa.envs; assert 'minigrid' not in sys.modules; print(uvfa.envs.GOAL_VIEW_ID)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == GOAL_VIEW_ID


# ---- bad inputs --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"goal": True}, r"options\['goal'\] must be a goal index in \[0, 68\)"),
        ({"goal": -1}, "must be a goal index"),
        ({"goal": 68}, "must be a goal index"),
        ({"goal": np.int64(68)}, "must be a goal index"),
        ({"goal": 1.0}, "must be a goal index"),
        ({"goal": "0"}, "must be a goal index"),
        ({"goal": [0]}, "must be a goal index"),
        ({"state": False}, r"options\['state'\] must be a state index in \[0, 68\)"),
        ({"state": -1}, "must be a state index"),
        ({"state": 10**6}, "must be a state index"),
        ({"state": 2.0}, "must be a state index"),
        ({"state": np.bool_(True)}, "must be a state index"),
        ({"goal": 5, "state": 5}, "state 5 already achieves goal 5"),
        ({"start": 0}, r"options\['start'\]: unknown option"),
        ("goal", "options must be a dict"),
        ([("goal", 1)], "options must be a dict"),
    ],
)
def test_reset_refuses_bad_options(worlds, options, match):
    view = GoalEnvView(worlds("four_rooms"))
    with pytest.raises(ValueError, match=match):
        view.reset(options=options)


def test_reset_refuses_a_terminal_start_or_one_in_the_goal_set(worlds):
    world = worlds("minigrid-fourrooms")
    view = GoalEnvView(world)
    terminal = int(np.flatnonzero(world.mdp.gamma_ext == 0)[0])
    with pytest.raises(ValueError, match=f"state {terminal} is externally terminal"):
        view.reset(options={"state": terminal})
    s = int(np.flatnonzero(world.mdp.gamma_ext != 0)[0])
    g = int(world.mdp.goal_of(s))
    with pytest.raises(ValueError, match=f"state {s} already achieves goal {g}"):
        view.reset(options={"goal": g, "state": s})
    lava = worlds("one_room_7x7")
    on_lava = int(np.flatnonzero(lava.mdp.gamma_ext == 0)[0])
    with pytest.raises(ValueError, match="externally terminal"):
        GoalEnvView(lava).reset(options={"state": on_lava})


def twin_world(goal_cells) -> World:
    """Two states of one cell (room 0, row 0, col 0), each its own goal, with ``goal_cells`` (2, 3)."""
    mdp = TabularMDP(np.array([[1], [0]]), np.array([0.9, 0.9]), np.array([0, 1]))
    cells = np.zeros((2, 3), dtype=np.int64)
    terrain = np.full((1, 1, 2), FREE, dtype=np.uint8)
    return World("gym", "  \n", mdp, cells, terrain, None, (), goal_cells=np.asarray(goal_cells, dtype=np.int64))


def test_refuses_a_goal_kind_under_which_goals_coincide():
    same = twin_world([[0, 0, 0], [0, 0, 0]])
    for kind in ("onehot", "coords"):
        with pytest.raises(ValueError, match=f"goal feature kind '{kind}' gives goals 0 and 1 the same features"):
            GoalEnvView(same, goal=kind)
    apart = GoalEnvView(twin_world([[0, 0, 0], [0, 0, 1]]), goal="onehot")  # distinct cells: fine
    obs, _ = apart.reset(seed=0, options={"goal": 1, "state": 0})
    assert apart.step(0)[1:3] == (1.0, True)


def test_refuses_goal_features_that_alias_in_a_pixel_world(worlds):
    """Observation goals of two states that look alike (twin rooms) coincide: refused, naming the kind."""
    world = worlds("two_rooms_7x7")
    pixels = world.observations.copy()
    pixels[1] = pixels[0]
    with pytest.raises(ValueError, match="goal feature kind 'observation' gives goals 0 and 1"):
        GoalEnvView(dataclasses.replace(world, observations=pixels), goal="observation")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"observation": "pixels"}, "observation must be one of onehot, coords, observation, got 'pixels'"),
        ({"goal": "state"}, "goal must be one of"),
        ({"goal": None}, "goal must be one of"),
        ({"max_episode_steps": 0}, "max_episode_steps must be an integer >= 1 or None"),
        ({"max_episode_steps": True}, "max_episode_steps must be"),
        ({"max_episode_steps": 2.5}, "max_episode_steps must be"),
        ({"render_mode": "human"}, "render_mode must be None or 'ansi'"),
    ],
)
def test_refuses_bad_view_arguments(worlds, kwargs, match):
    with pytest.raises(ValueError, match=match):
        GoalEnvView(worlds("four_rooms"), **kwargs)


def test_refuses_observation_features_a_world_lacks(worlds):
    bare = dataclasses.replace(worlds("four_rooms"), observations=None)  # e.g. a gym world rebuilt from tables
    with pytest.raises(ValueError, match="observation='observation' needs the world's observations"):
        GoalEnvView(bare, observation="observation")
    with pytest.raises(ValueError, match="goal='observation' needs the world's observations"):
        GoalEnvView(bare, goal="observation")
    GoalEnvView(bare, observation="coords")  # other kinds are fine
    with pytest.raises(ValueError, match="goal='observation' needs goals that are states"):
        GoalEnvView(worlds("minigrid-doorkey"), goal="observation")
    with pytest.raises(TypeError, match="must be a uvfa.envs.world.World"):
        GoalEnvView("four_rooms")


def test_step_refuses_bad_actions_and_terminated_episodes(worlds):
    view = GoalEnvView(worlds("four_rooms"))
    with pytest.raises(RuntimeError, match="call reset"):
        view.step(0)
    view.reset(options={"goal": 1, "state": 0})
    for bad in (4, -1, True, 1.0, "0", np.array([1])):
        with pytest.raises(ValueError, match=r"action must be an action index in \[0, 4\)"):
            view.step(bad)
    assert view.step(np.int64(UP))[0] in view.observation_space
    assert view.step(np.array(UP))[0] in view.observation_space
    assert view.step(RIGHT)[2] is True
    with pytest.raises(RuntimeError, match="terminated"):
        view.step(RIGHT)


def test_compute_functions_refuse_bad_shapes_and_infos(worlds):
    view = GoalEnvView(worlds("four_rooms"))
    goals = view.goal_features([0, 1, 2])
    with pytest.raises(ValueError, match=r"achieved_goal: must have shape \(F,\) or \(..., F\) with F = 121"):
        view.compute_reward(goals[:, :10], goals, None)
    with pytest.raises(ValueError, match="desired_goal: must have shape"):
        view.compute_reward(goals, 1.0, None)
    with pytest.raises(ValueError, match="do not broadcast"):
        view.compute_reward(goals, goals[:2], None)
    with pytest.raises(ValueError, match="'terminal' flags have shape"):
        view.compute_terminated(goals, goals, [{}, {}])
    with pytest.raises(ValueError, match="info: must be a dict"):
        view.compute_terminated(goals, goals, [1, 2, 3])
