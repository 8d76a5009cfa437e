"""Stage truth: the environment's tables and exact Q*_g(s, a) for every goal (supplement A).

Outputs:
  data/env/states.parquet     state, row, col, gamma_ext     (layout in the metadata)
  data/env/dynamics.parquet   state, action, next_state
  data/truth/q_star.parquet   goal, state, action, value
"""

from __future__ import annotations

import numpy as np

import _common
from uvfa.gridworld import grid_mdp
from uvfa.io import provenance, write_parquet
from uvfa.truth import value_iteration


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--states", default="data/env/states.parquet")
    p.add_argument("--dynamics", default="data/env/dynamics.parquet")
    p.add_argument("--q-star", default="data/truth/q_star.parquet")
    args = p.parse_args()
    env = _common.config(_common.load_params(args.params), "env")
    layout = _common.env_layout(env)
    mdp = grid_mdp(layout, env.gamma)
    states = np.arange(layout.n_states)
    q_star = value_iteration(mdp, states)  # (G, S, A), goals = all states

    meta = provenance("truth", {"env": _common.as_dict(env)})
    env_meta = {**meta, "layout": layout.to_text(), "height": layout.height, "width": layout.width, "n_actions": mdp.n_actions}
    write_parquet(
        args.states,
        {"state": states, "row": layout.cells[:, 0], "col": layout.cells[:, 1], "gamma_ext": mdp.gamma_ext},
        {"state": "state index: free cells numbered row-major from the top-left",
         "row": "grid row (0 = top)", "col": "grid column (0 = left)",
         "gamma_ext": "external discount gamma_ext(s)"},
        env_meta,
    )
    s_idx, a_idx = np.meshgrid(states, np.arange(mdp.n_actions), indexing="ij")
    write_parquet(
        args.dynamics,
        {"state": s_idx.ravel(), "action": a_idx.ravel(), "next_state": mdp.next_state.ravel()},
        {"state": "state s", "action": "action a: 0 up, 1 right, 2 down, 3 left", "next_state": "T(s, a), deterministic"},
        env_meta,
    )
    g, s, a = np.meshgrid(states, states, np.arange(mdp.n_actions), indexing="ij")
    write_parquet(
        args.q_star,
        {"goal": g.ravel(), "state": s.ravel(), "action": a.ravel(), "value": q_star.ravel()},
        {"goal": "goal state g", "state": "state s", "action": "action a",
         "value": "Q*_g(s, a) by value iteration with the section 4 pseudo-reward and pseudo-discount"},
        meta,
    )
    print(f"truth: {layout.n_states} states, Q* for {len(states)} goals -> {args.q_star}")


if __name__ == "__main__":
    _common.run(main)
