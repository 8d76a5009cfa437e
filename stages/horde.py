"""Stage horde: one tabular Q-learning demon per training goal, off-policy from the MCAP log (Algorithm 1, lines 6-10).

Outputs:
  data/horde/goals.parquet    goal, split, row, col    (split: train | test)
  data/horde/demons.parquet   goal, state, action, value
"""

from __future__ import annotations

import numpy as np

import _common
from uvfa.experience import read_mcap
from uvfa.horde import draw_updates, split_goals, train_horde
from uvfa.io import provenance, read_parquet_metadata, write_parquet


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--transitions", default="data/experience/transitions.mcap")
    p.add_argument("--states", default="data/env/states.parquet")
    p.add_argument("--goals", default="data/horde/goals.parquet")
    p.add_argument("--demons", default="data/horde/demons.parquet")
    args = p.parse_args()
    cfg = _common.config(_common.load_params(args.params), "horde")
    states = _common.read_parquet(args.states, ["state", "row", "col"])
    n_actions = int(read_parquet_metadata(args.states).get("n_actions", 4))
    n_states = len(states)
    rng = np.random.default_rng(cfg.seed)
    train, test = split_goals(n_states, cfg.train_goal_fraction, rng)  # checks the param before any work
    history = read_mcap(args.transitions)
    if history.state.max() >= n_states or history.next_state.max() >= n_states:
        raise _common.InputError(f"{args.transitions}: states beyond the {n_states} of {args.states}")
    t_draws, g_draws = draw_updates(len(history), len(train), cfg.updates, rng)
    q = train_horde(history, train, n_states, n_actions, cfg.lr, t_draws, g_draws)

    meta = provenance("horde", {"horde": _common.as_dict(cfg)}, [args.transitions, args.states])
    goals = np.concatenate([train, test])
    split = np.array(["train"] * len(train) + ["test"] * len(test))
    order = np.argsort(goals)
    cells = states[["row", "col"]].to_numpy()
    write_parquet(
        args.goals,
        {"goal": goals[order], "split": split[order], "row": cells[goals[order], 0], "col": cells[goals[order], 1]},
        {"goal": "goal state g", "split": "train: a demon learns it (G_T); test: held out for generalisation",
         "row": "grid row of g", "col": "grid column of g"},
        meta,
    )
    g, s, a = np.meshgrid(train, np.arange(n_states), np.arange(n_actions), indexing="ij")
    write_parquet(
        args.demons,
        {"goal": g.ravel(), "state": s.ravel(), "action": a.ravel(), "value": q.ravel()},
        {"goal": "training goal g", "state": "state s", "action": "action a",
         "value": "Q_g(s, a) of goal g's demon after b2 off-policy Q-learning updates"},
        meta,
    )
    print(f"horde: {len(train)} demons, {cfg.updates} updates on {len(history)} transitions -> {args.demons}")


if __name__ == "__main__":
    _common.run(main)
