"""Stage generate: the uniform random behaviour policy's history as MCAP (Algorithm 1, lines 2-5).

Output: data/experience/transitions.mcap, topic /transitions (see uvfa.experience).
"""

from __future__ import annotations

import numpy as np

import _common
from uvfa.experience import random_walk, write_mcap
from uvfa.gridworld import grid_mdp


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--out", default="data/experience/transitions.mcap")
    args = p.parse_args()
    params = _common.load_params(args.params)
    env = _common.config(params, "env")
    gen = _common.config(params, "generate")
    layout = _common.env_layout(env)
    mdp = grid_mdp(layout, env.gamma)
    history = random_walk(mdp, layout, gen.steps, gen.episode_length, np.random.default_rng(gen.seed))
    write_mcap(args.out, history, {"stage": "generate", "env": _common.as_dict(env), "generate": _common.as_dict(gen),
                                   "behaviour": "uniform random"})
    print(f"generate: {len(history)} transitions in {int(history.episode[-1]) + 1} episodes -> {args.out}")


if __name__ == "__main__":
    _common.run(main)
