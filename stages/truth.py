"""Stage truth: exact Q*_g(s, a) of every goal the goal table lists (supplement A), by value iteration.

A goal is a state, or, in a world whose goals are sets of states (a gym world), an index of its goals (the goal
table's value column); the pseudo-reward then pays on entering any state that achieves it (uvfa.core.goals).

The goals are those of data/horde/goals.parquet (training goals and the test goals scored, horde.test_goals), so a
large world pays S x A floats for each scored goal, not for every state; the world is the env stage's tables.

Output: data/truth/q_star.parquet   goal, state, action, value
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np

from uvfa.core.truth import value_iteration
from uvfa.data.io import provenance, read_parquet, write_parquet
from uvfa.data.tables import check_goals, read_world
from uvfa.pipeline.params import params_done


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--states", required=True)
    p.add_argument("--dynamics", required=True)
    p.add_argument("--goals", required=True)
    p.add_argument("--q-star", required=True)
    args = p.parse_args()
    params_done()  # reads no params: gamma and the layout are the env stage's table metadata
    world = read_world(args.states, args.dynamics)
    mdp = world.mdp
    goals = np.sort(read_parquet(args.goals, ["goal"])["goal"].to_numpy())
    check_goals(goals, world.n_goals, args.goals, args.states)
    q_star = value_iteration(mdp, goals)  # (G, S, A)
    meta = provenance("truth", {}, [args.states, args.dynamics, args.goals])
    g, s, a = np.meshgrid(goals, np.arange(mdp.n_states), np.arange(mdp.n_actions), indexing="ij")
    write_parquet(
        args.q_star,
        {"goal": g.ravel(), "state": s.ravel(), "action": a.ravel(), "value": q_star.ravel()},
        {
            "goal": "goal state g",
            "state": "state s",
            "action": "action a",
            "value": "Q*_g(s, a) by value iteration with the section 4 pseudo-reward and pseudo-discount",
        },
        meta,
    )
    print(f"truth: Q* of {len(goals)} goals over {world.n_states} states -> {args.q_star}")


if __name__ == "__main__":
    _common.run(main)
