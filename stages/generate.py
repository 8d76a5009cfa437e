"""Stage generate: the uniform random behaviour policy's history as MCAP (Algorithm 1, lines 2-5).

Output: data/experience/transitions.mcap, topic /transitions with each transition's pixel
observations, and /observation with the observation of s_t as a foxglove.RawImage (see uvfa.data.experience);
with env.observations: false, /transitions carries state indices only and there is no /observation. A gym world is
stepped for real (restarts restore a copy of the env in the drawn state) and logs state indices only.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np

from uvfa.data.experience import env_walk, random_walk, with_observations, write_mcap
from uvfa.data.tables import env_settings, env_world
from uvfa.envs.world import check_world_name, gym_config
from uvfa.pipeline.params import as_dict, load_params, params_done


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--out", required=True)
    args = p.parse_args()
    params = load_params(args.params)
    env = params.config("env")
    gen = params.config("generate")
    params_done()
    rng = np.random.default_rng(gen.seed)
    check_world_name(env.name)
    gym_env = gym_config(env)
    if gym_env is not None:  # the real env, stepped from copies of it
        history = env_walk(gym_env, gen.steps, gen.episode_length, rng)
    else:
        world = env_world(env)
        history = random_walk(world.mdp, world, gen.steps, gen.episode_length, rng)
    if env.observations and gym_env is None:  # a gym world's log holds state indices only
        history = with_observations(history, world.observations, world.channels)
    write_mcap(
        args.out,
        history,
        {
            "stage": "generate",
            "env": env_settings(env),
            "generate": as_dict(gen),
            "behaviour": "uniform random",
        },
    )
    print(f"generate: {len(history)} transitions in {int(history.episode[-1]) + 1} episodes -> {args.out}")


if __name__ == "__main__":
    _common.run(main)
