"""Stage horde: one Q-learning demon per training goal, off-policy from the MCAP log (Algorithm 1, lines 6-10).

horde.demons: tabular (a table over state indices) or neural (Q-networks over the pixel observations
logged in the MCAP file, or, for a gym world, whose log holds state indices only, over the env's observation of
each logged state from the env stage's observations table; the demons never see a state index, only R_g and
gamma_g come from the log).

Outputs:
  data/horde/goals.parquet    goal, split, room, row, col    (split: train | test; the goals scored downstream;
                              a world whose goals are sets of states adds value, the goal function's value)
  data/horde/demons.parquet   goal, state, action, value
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import dataclasses

import numpy as np

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.goals import split_goals
from uvfa.data.experience import read_mcap, with_goals
from uvfa.data.io import provenance, write_parquet
from uvfa.data.tables import read_gym_observations, read_world
from uvfa.learn.horde import draw_updates, train_horde
from uvfa.pipeline.params import as_dict, load_params, params_done


def neural_demons(cfg, history, world, goals: np.ndarray, path: str) -> np.ndarray:
    """Neural demons trained on the logged observations; returns their Q (G, S, A) at every state's observation.

    With horde.workers = k > 1 the goals are split into k blocks (uvfa.learn.horde.goal_shards), each its own
    shared-torso Horde seeded horde.seed + its block's index, trained on a Ray task that reads the log itself
    (uvfa.cluster.horde.neural_horde_sharded; docs/cluster.md): a different model from k = 1, by rule."""
    import torch

    from uvfa.learn.neural_horde import NeuralHordeConfig, observation_demons
    from uvfa.models.networks import resolve_device

    if history.observation is None and world.kind != "gym":
        raise InputError(f"{path}: has no observations; the neural demons learn from them (set env.observations: true)")
    if history.observation is not None and history.observation.shape[1:] != world.observations.shape[1:]:
        raise InputError(
            f"{path}: observations of shape {history.observation.shape[1:]} do not fit the env's "
            f"{world.observations.shape[1:]}"
        )
    device = resolve_device(cfg.device, "horde.device")
    if device.type == "cpu":
        torch.set_num_threads(1)  # small MLPs: threads cost more than they give
    net_cfg = NeuralHordeConfig(
        updates=cfg.neural_updates,
        batch_size=cfg.neural_batch_size,
        lr=cfg.neural_lr,
        loss=cfg.neural_loss,
        target_update_every=cfg.neural_target_update_every,
        seed=cfg.seed,
    )
    if cfg.workers > 1:
        from uvfa.cluster import connect, neural_horde_sharded

        connect(workers=cfg.workers)
        return neural_horde_sharded(
            path, goals, world.observations, world.n_actions, net_cfg, cfg.neural_hidden, str(device), cfg.workers
        )
    return observation_demons(history, goals, world.observations, world.n_actions, net_cfg, cfg.neural_hidden, device)


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--transitions", required=True)
    p.add_argument("--states", required=True)
    p.add_argument("--dynamics", required=True)
    p.add_argument("--observations", help="the env stage's observations table (read for a gym world's neural demons)")
    p.add_argument("--goals", required=True)
    p.add_argument("--demons", required=True)
    args = p.parse_args()
    cfg = load_params(args.params).config("horde")
    params_done()
    world = read_world(args.states, args.dynamics)
    n_states, n_actions = world.n_states, world.n_actions
    rng = np.random.default_rng(cfg.seed)
    train, test = split_goals(world.n_goals, cfg.train_goal_fraction, rng)  # checks the param before any work
    if cfg.test_goals > len(test):
        raise ConfigError(
            f"horde.test_goals: {cfg.test_goals} test goals asked for, but only {len(test)} goals are not training "
            "goals (0 scores them all)"
        )
    if cfg.test_goals:  # its own generator: the demons' draws below do not depend on it
        test = np.sort(np.random.default_rng([cfg.seed, 1]).choice(test, cfg.test_goals, replace=False))
    if cfg.workers > len(train):
        raise ConfigError(f"horde.workers: {cfg.workers} shards of {len(train)} training goals leave one empty")
    history = with_goals(read_mcap(args.transitions), world.mdp.achieved)  # achieved(s_{t+1}) for the pseudo-reward
    if history.state.max() >= n_states or history.next_state.max() >= n_states:
        raise InputError(f"{args.transitions}: states beyond the {n_states} of {args.states}")
    if cfg.demons == "neural" and world.kind == "gym":  # its log holds state indices: the env's observation of each
        if args.observations is None:
            raise ConfigError(
                "horde.demons: neural on a gym world learns from the env's observations: pass --observations"
            )
        obs = read_gym_observations(args.observations, n_states, args.states)
        if obs is None:
            raise ConfigError(
                f"horde.demons: neural learns from the env's observations, and {args.observations} holds none (set "
                "env.observations: true, or use tabular)"
            )
        world = dataclasses.replace(world, observations=obs)
    if cfg.workers > 1 and not world.goals_are_states:
        raise ConfigError("horde.workers: the sharded Horde takes goals that are states; use 1 for this world")
    if cfg.demons == "tabular":
        t_draws, g_draws = draw_updates(len(history), len(train), cfg.updates, rng)
        if cfg.workers > 1:  # the same tables, split by goal over Ray tasks that each read the log
            from uvfa.cluster import connect, train_horde_sharded

            connect(workers=cfg.workers)
            q = train_horde_sharded(args.transitions, train, n_states, n_actions, cfg.lr, t_draws, g_draws, cfg.workers)
        else:
            q = train_horde(history, train, n_states, n_actions, cfg.lr, t_draws, g_draws)
        budget = f"{cfg.updates} updates"
    else:
        q = neural_demons(cfg, history, world, train, args.transitions)
        budget = f"{cfg.neural_updates} minibatch updates of {cfg.neural_batch_size}"

    # workers is left out of the provenance: the tables do not depend on it, so the file's bytes do not either and
    # DVC reruns nothing downstream when only the worker count changes
    # test_goals is left out of the demons' provenance for the same reason (the goal table keeps it)
    settings = {k: v for k, v in as_dict(cfg).items() if k != "workers"}
    # the dynamics only rebuild a gym world (the others' come from the states table's layout)
    inputs = [args.transitions, args.states] + ([args.dynamics] if world.kind == "gym" else [])
    if world.kind == "gym" and cfg.demons == "neural":
        inputs.append(args.observations)
    meta = provenance("horde", {"horde": settings}, inputs)
    demon_meta = provenance("horde", {"horde": {k: v for k, v in settings.items() if k != "test_goals"}}, inputs)
    goals = np.concatenate([train, test])
    split = np.array(["train"] * len(train) + ["test"] * len(test))
    order = np.argsort(goals)
    cells = world.goal_cell(goals[order])
    columns = {"goal": goals[order], "split": split[order], "room": cells[:, 0], "row": cells[:, 1], "col": cells[:, 2]}
    described = {
        "goal": "goal state g",
        "split": "train: a demon learns it (G_T); test: held out for generalisation (horde.test_goals of them)",
        "room": "room of g",
        "row": "grid row of g",
        "col": "grid column of g",
    }
    if not world.goals_are_states:
        columns["value"] = np.array(world.goal_values, dtype=object)[goals[order]].astype(str)
        described.update(
            goal="goal g: an index of the world's goals (the set of states whose achieved goal it is)",
            room="room of g's cell (that of its first state)",
            row="row of g's cell",
            col="column of g's cell",
            value="the goal function's value of g (env.goal), as text",
        )
    write_parquet(args.goals, columns, described, meta)
    g, s, a = np.meshgrid(train, np.arange(n_states), np.arange(n_actions), indexing="ij")
    write_parquet(
        args.demons,
        {"goal": g.ravel(), "state": s.ravel(), "action": a.ravel(), "value": q.ravel()},
        {
            "goal": "training goal g",
            "state": "state s",
            "action": "action a",
            "value": "Q_g(s, a) of goal g's demon after b2 off-policy Q-learning updates",
        },
        demon_meta,
    )
    print(f"horde: {len(train)} {cfg.demons} demons, {budget} on {len(history)} transitions -> {args.demons}")


if __name__ == "__main__":
    _common.run(main)
