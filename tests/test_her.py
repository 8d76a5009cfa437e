"""Hindsight relabelling that ends where the pseudo-discount says (uvfa.learn.her): on a corridor and a lava room,
every relabelled transition is terminal exactly where gamma_{g'}(s') = 0, where the stock SB3 buffer keeps the
stored done; and a DQN learns with it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import DQN, HerReplayBuffer
from stable_baselines3.common.vec_env import DummyVecEnv

from uvfa.envs.goal_env import GoalEnvView
from uvfa.envs.world import world_from_text
from uvfa.learn.her import PseudoDiscountHerReplayBuffer

CORRIDOR = "      \n"  # 6 free cells in a row: state k at column k; actions 0 up, 1 right, 2 down, 3 left
LAVA_ROOM = "E.L\n...\n..D\n"  # one room of a LavaWorld: L is lava (externally terminal)


def walk(world, start: int, goal: int, actions: list[int], buffer_cls, n_sampled_goal: int = 4):
    """The buffer after one episode from ``start`` towards ``goal`` by ``actions`` (the view's steps stored as SB3's
    off-policy loop stores them), its VecEnv, and the view's per-step infos."""
    venv = DummyVecEnv([lambda: GoalEnvView(world, max_episode_steps=None)])
    view = venv.envs[0]
    buffer = buffer_cls(
        100,
        venv.observation_space,
        venv.action_space,
        env=venv,
        device="cpu",
        n_sampled_goal=n_sampled_goal,
        goal_selection_strategy="future",
    )
    obs, info = view.reset(options={"goal": goal, "state": start})
    infos = [info]
    for k, a in enumerate(actions):
        next_obs, reward, terminated, truncated, info = view.step(a)
        done = terminated or truncated or k == len(actions) - 1  # the last step ends the stored episode
        buffer.add(
            {key: v[None] for key, v in obs.items()},
            {key: v[None] for key, v in next_obs.items()},
            np.array([[a]]),
            np.array([reward], dtype=np.float32),
            np.array([done]),
            [{**info, "TimeLimit.truncated": bool(done and not terminated)}],
        )
        infos.append(info)
        obs = next_obs
        if terminated:
            break
    return buffer, venv, infos


def virtual(buffer, n: int = 400):
    """n relabelled samples: (reward, done, next achieved == relabelled desired) as numpy arrays."""
    batch = np.random.default_rng(0).integers(0, buffer.size(), n)
    samples = buffer._get_virtual_samples(batch, np.zeros(n, dtype=np.int64))
    hit = (samples.next_observations["achieved_goal"] == samples.observations["desired_goal"]).all(dim=1)
    return samples.rewards.numpy().ravel(), samples.dones.numpy().ravel(), hit.numpy()


def test_a_relabelled_success_in_mid_episode_is_terminal_only_with_the_pseudo_discount():
    world = world_from_text("gridworld", CORRIDOR, 0.9)
    # from state 0 rightwards towards goal 5, stopped after 4 steps (truncated, not terminal): every stored done is
    # 0 but the last; relabelled goals are the states the walk went through
    for cls, terminal_on_success in ((HerReplayBuffer, False), (PseudoDiscountHerReplayBuffer, True)):
        np.random.seed(0)  # SB3's relabelling draws with numpy's global generator
        buffer, _, _ = walk(world, 0, 5, [1, 1, 1, 1], cls)
        reward, done, hit = virtual(buffer)
        assert hit.any() and (~hit).any()
        np.testing.assert_array_equal(reward, hit.astype(np.float32))  # both recompute the reward
        if terminal_on_success:
            np.testing.assert_array_equal(done, hit.astype(np.float32))  # gamma_g'(s') = 0 exactly on success
        else:  # the stock buffer: a relabelled success in mid-episode keeps done 0 and bootstraps past its goal
            assert ((reward == 1) & (done == 0)).any()


def test_entering_lava_stays_terminal_for_every_relabelled_goal():
    world = world_from_text("lavaworld", LAVA_ROOM, 0.9)
    lava = int(np.flatnonzero(world.lava)[0])
    start = int(np.flatnonzero((world.cells[:, 1] == 0) & (world.cells[:, 2] == 1))[0])  # the cell left of the lava
    goal = int(np.flatnonzero((world.cells[:, 1] == 2) & (world.cells[:, 2] == 0))[0])
    np.random.seed(0)
    buffer, _, infos = walk(world, start, goal, [1], PseudoDiscountHerReplayBuffer)
    assert infos[-1]["state"] == lava and infos[-1]["terminal"]
    assert buffer.terminals[0, 0]
    _, done, _ = virtual(buffer, 50)
    np.testing.assert_array_equal(done, np.ones(50, dtype=np.float32))  # gamma_ext(lava) = 0 whatever g'


def test_a_step_without_the_terminal_flag_is_refused():
    world = world_from_text("gridworld", CORRIDOR, 0.9)
    venv = DummyVecEnv([lambda: GoalEnvView(world, max_episode_steps=None)])
    buffer = PseudoDiscountHerReplayBuffer(10, venv.observation_space, venv.action_space, env=venv, device="cpu")
    obs, _ = venv.envs[0].reset(seed=0)
    one = {k: v[None] for k, v in obs.items()}
    with pytest.raises(ValueError, match=r"lacks 'terminal'"):
        buffer.add(one, one, np.array([[0]]), np.array([0.0], dtype=np.float32), np.array([False]), [{}])


def test_dqn_learns_with_the_buffer_on_the_goal_view():
    torch.manual_seed(0)
    world = world_from_text("gridworld", CORRIDOR, 0.9)
    venv = DummyVecEnv([lambda: GoalEnvView(world, max_episode_steps=20)])
    venv.seed(0)
    model = DQN(
        "MultiInputPolicy",
        venv,
        replay_buffer_class=PseudoDiscountHerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=40,
        train_freq=1,
        gamma=0.9,
        policy_kwargs={"net_arch": [32]},
        seed=0,
        device="cpu",
    )
    model.learn(300)
    assert isinstance(model.replay_buffer, PseudoDiscountHerReplayBuffer) and model.replay_buffer.size() == 300
    assert model.replay_buffer.terminals[: model.replay_buffer.size()].sum() == 0  # a corridor has no lava


def test_the_pair_observations_are_the_views_observation_of_each_pair():
    world = world_from_text("lavaworld", LAVA_ROOM, 0.9)
    view = GoalEnvView(world, observation="coords", goal="onehot", max_episode_steps=None)
    table = view.pair_observations()
    n_s = world.n_states
    assert table["observation"].shape == (world.n_goals * n_s, 2)
    for g in range(world.n_goals):
        for s in range(n_s):
            if world.mdp.gamma_ext[s] == 0 or s == g:
                continue  # the view starts nowhere terminal nor at its goal
            obs, _ = view.reset(options={"goal": g, "state": s})
            for key in obs:
                np.testing.assert_array_equal(table[key][g * n_s + s], obs[key])


@pytest.mark.parametrize("net_arch", [[8], [], [5, 4]], ids=["one hidden layer", "linear", "two hidden layers"])
def test_dqn_q_table_is_its_q_net_on_each_pair(net_arch):
    """The first layer applied to states and goals apart, summed per pair: q_net's values on every pair's
    observation, to float32 rounding, whatever the block size."""
    from uvfa.learn.her import dqn_q_table

    world = world_from_text("gridworld", CORRIDOR, 0.9)
    venv = DummyVecEnv([lambda: GoalEnvView(world, max_episode_steps=20)])
    model = DQN(
        "MultiInputPolicy", venv, policy_kwargs={"net_arch": net_arch}, seed=0, device="cpu", learning_starts=10
    )
    view = venv.envs[0]
    q = dqn_q_table(model, view, chunk=7)  # blocks of one goal
    assert q.shape == (world.n_goals, world.n_states, world.n_actions)
    pairs = {k: torch.as_tensor(v) for k, v in view.pair_observations().items()}
    with torch.no_grad():
        direct = model.policy.q_net(pairs).double().numpy().reshape(q.shape)
    np.testing.assert_allclose(q, direct, rtol=1e-5, atol=1e-6)
    assert np.abs(direct).max() > 1e-3  # not a table of zeros on both sides
    np.testing.assert_allclose(dqn_q_table(model, view, chunk=10**6), q, rtol=1e-6, atol=1e-7)  # one block
    np.testing.assert_allclose(dqn_q_table(model, view, goals=[4, 2]), q[[4, 2]], rtol=1e-6, atol=1e-7)


def test_dqn_q_table_refuses_a_network_it_cannot_split():
    from uvfa.learn.her import dqn_q_table

    world = world_from_text("gridworld", CORRIDOR, 0.9)
    venv = DummyVecEnv([lambda: GoalEnvView(world, max_episode_steps=20)])
    model = DQN("MultiInputPolicy", venv, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu", learning_starts=10)
    model.policy.q_net.q_net = torch.nn.Sequential(torch.nn.ReLU(), *model.policy.q_net.q_net)
    with pytest.raises(ValueError, match="MultiInputPolicy MLP"):
        dqn_q_table(model, venv.envs[0])


def _lookup_pair(world, hidden=(16,), observation="onehot", goal="coords"):
    """Two SB3 DQNs from the same seed on one view: the stock Q network and the one with LookupFirstLayer."""
    from uvfa.learn.her import DqnConfig, dqn_policy_kwargs

    view = GoalEnvView(world, observation=observation, goal=goal, max_episode_steps=20)
    models = []
    for lookup in (False, True):
        venv = DummyVecEnv([lambda: view])
        config = DqnConfig(hidden=hidden, lookup_first_layer=lookup)
        models.append(
            DQN("MultiInputPolicy", venv, policy_kwargs=dqn_policy_kwargs(view, config), seed=0, device="cpu")
        )
    return view, models


@pytest.mark.parametrize("hidden", [(16,), (16, 8)], ids=["one hidden layer", "two hidden layers"])
def test_the_lookup_first_layer_is_the_stock_network_to_rounding(hidden):
    """LookupFirstLayer starts from the stock network's very weights (drawn in the same order), gives its Q values
    and its gradients on a batch, to float32 rounding, and dqn_q_table reads it as it reads the stock network."""
    from uvfa.learn.her import LookupFirstLayer, dqn_q_table

    world = world_from_text("gridworld", CORRIDOR, 0.9)
    view, (stock, lookup) = _lookup_pair(world, hidden)
    assert isinstance(lookup.policy.q_net.features_extractor, LookupFirstLayer)
    assert not isinstance(stock.policy.q_net.features_extractor, LookupFirstLayer)
    for a, b in zip(stock.policy.q_net.parameters(), lookup.policy.q_net.parameters()):
        assert torch.equal(a, b)  # the same bits to start from
    batch = {k: torch.as_tensor(v) for k, v in view.pair_observations().items()}
    q_a, q_b = stock.policy.q_net(batch), lookup.policy.q_net(batch)
    torch.testing.assert_close(q_b, q_a, rtol=1e-6, atol=1e-6)
    assert q_a.abs().max() > 1e-3
    weights = torch.randn(q_a.shape, generator=torch.Generator().manual_seed(1))
    (q_a * weights).sum().backward()
    (q_b * weights).sum().backward()
    for a, b in zip(stock.policy.q_net.parameters(), lookup.policy.q_net.parameters()):
        torch.testing.assert_close(b.grad, a.grad, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(dqn_q_table(lookup, view), dqn_q_table(stock, view), rtol=1e-5, atol=1e-6)


def test_the_lookup_first_layer_reads_every_one_hot_key_and_refuses_a_row_that_is_not():
    from uvfa.learn.her import DqnConfig, dqn_policy_kwargs, onehot_keys

    world = world_from_text("gridworld", CORRIDOR, 0.9)
    both = GoalEnvView(world, observation="onehot", goal="onehot", max_episode_steps=20)
    assert onehot_keys(both) == ("achieved_goal", "desired_goal", "observation")
    assert onehot_keys(GoalEnvView(world, observation="coords", goal="coords")) == ()
    view, (stock, lookup) = _lookup_pair(world, observation="onehot", goal="onehot")
    batch = {k: torch.as_tensor(v) for k, v in view.pair_observations().items()}
    torch.testing.assert_close(lookup.policy.q_net(batch), stock.policy.q_net(batch), rtol=1e-6, atol=1e-6)
    for bad in (0.5, 2.0):
        wrong = dict(batch, observation=batch["observation"] * bad)
        with pytest.raises(ValueError, match="'observation' has a row that is not one-hot"):
            lookup.policy.q_net(wrong)
    two = batch["observation"].clone()
    two[0, -1] = 1.0 if two[0, -1] == 0 else 0.0
    with pytest.raises(ValueError, match="not one-hot"):
        lookup.policy.q_net(dict(batch, observation=two))
    # no one-hot key, no hidden layer or the switch off: SB3's stock network
    coords = GoalEnvView(world, observation="coords", goal="coords")
    assert "features_extractor_class" not in dqn_policy_kwargs(coords, DqnConfig())
    assert "features_extractor_class" not in dqn_policy_kwargs(view, DqnConfig(hidden=()))
    assert "features_extractor_class" not in dqn_policy_kwargs(view, DqnConfig(lookup_first_layer=False))


def test_the_lookup_first_layer_refuses_a_key_the_observation_lacks():
    from uvfa.learn.her import LookupFirstLayer

    view = GoalEnvView(world_from_text("gridworld", CORRIDOR, 0.9))
    with pytest.raises(ValueError, match=r"onehot_keys \['state'\] are not keys"):
        LookupFirstLayer(view.observation_space, 8, onehot_keys=("state",))
