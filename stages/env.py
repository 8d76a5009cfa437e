"""Stage env: the environment's tables, built from the env params (the world every later stage reads back).

Outputs:
  data/env/states.parquet        state, room, row, col, lava, gamma_ext   (layout, kind, gamma in the metadata)
                                 a gym world adds dir (Minigrid's heading), goal (the achieved goal's index), key
  data/env/dynamics.parquet      state, action, next_state
  data/env/observations.parquet  state, row, col, channel, value   (the pixel observation of every state, long;
                                 no rows with env.observations: false); a gym world's: state, index, value (the
                                 env's own observation, flattened)
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import numpy as np

from uvfa.data.io import provenance, write_parquet
from uvfa.data.tables import env_settings, env_world
from uvfa.envs.world import gym_config, world_metadata
from uvfa.pipeline.params import load_params, params_done


def write_gym_observations(path: str, obs, meta: dict) -> None:
    """A gym world's observations (S, D), long: state, index, value (no rows when obs is None)."""
    obs = np.zeros((0, 0), dtype=np.float32) if obs is None else obs
    o_s, o_i = np.meshgrid(np.arange(len(obs)), np.arange(obs.shape[1]), indexing="ij")
    write_parquet(
        path,
        {"state": o_s.ravel(), "index": o_i.ravel(), "value": obs.ravel()},
        {
            "state": "state s",
            "index": "position in the flattened observation (a Dict's numeric leaves in key order, Discrete one-hot)",
            "value": "the env's observation of s at that position",
        },
        meta,
    )


def main() -> None:
    p = _common.parser(__doc__)
    p.add_argument("--states", required=True)
    p.add_argument("--dynamics", required=True)
    p.add_argument("--observations", required=True)
    args = p.parse_args()
    env = load_params(args.params).config("env")
    params_done()
    world = env_world(env)
    mdp = world.mdp
    states = np.arange(world.n_states)

    meta = provenance("env", {"env": env_settings(env)})
    env_meta = {**meta, **world_metadata(world, env.gamma)}
    columns = {
        "state": states,
        "room": world.cells[:, 0],
        "row": world.cells[:, 1],
        "col": world.cells[:, 2],
        "lava": world.lava,
        "gamma_ext": mdp.gamma_ext,
    }
    described = {
        "state": "state index: non-wall cells numbered room-major, then row-major from the top-left",
        "room": "room of the state (0 in a one-room gridworld)",
        "row": "grid row in its room (0 = top)",
        "col": "grid column in its room (0 = left)",
        "lava": "LavaWorld lava cell (absorbing, gamma_ext = 0)",
        "gamma_ext": "external discount gamma_ext(s)",
    }
    if world.kind == "gym":
        described.update(
            state="state index, in the order a breadth-first search from the reset state found them",
            row="row of the agent's cell (0 = top)",
            col="column of the agent's cell (0 = left)",
            lava="always false (a gym world's terminal states have gamma_ext = 0)",
            gamma_ext="external discount gamma_ext(s): 0 where the step into s terminated the episode",
            goal="achieved(s): index of the goal the state achieves (its value: goal_values in the metadata)",
        )
        columns["goal"] = mdp.achieved
        if world.dirs is not None:
            columns["dir"] = world.dirs
            described["dir"] = "the agent's heading (Minigrid: 0 right, 1 down, 2 left, 3 up)"
    write_parquet(args.states, columns, described, env_meta)
    s_idx, a_idx = np.meshgrid(states, np.arange(mdp.n_actions), indexing="ij")
    write_parquet(
        args.dynamics,
        {"state": s_idx.ravel(), "action": a_idx.ravel(), "next_state": mdp.next_state.ravel()},
        {
            "state": "state s",
            "action": "action a: 0 up, 1 right, 2 down, 3 left"
            if world.kind != "gym"
            else f"action a: the env's action env.actions[a] ({', '.join(map(str, gym_config(env).actions)) or 'all'})",
            "next_state": "T(s, a), deterministic",
        },
        env_meta,
    )
    if world.kind == "gym":
        write_gym_observations(args.observations, world.observations if env.observations else None, env_meta)
        print(f"env: gym {gym_config(env).id}, {world.n_states} states, {world.n_goals} goals -> {args.states}")
        return
    obs = world.observations if env.observations else world.observations[:0]  # (S or 0, H, W, C)
    o_s, o_r, o_c, o_k = np.meshgrid(
        np.arange(len(obs)),
        np.arange(world.height),
        np.arange(world.width),
        np.arange(len(world.channels)),
        indexing="ij",
    )
    write_parquet(
        args.observations,
        {
            "state": o_s.ravel(),
            "row": o_r.ravel(),
            "col": o_c.ravel(),
            "channel": np.array(world.channels)[o_k.ravel()],
            "value": obs.ravel(),
        },
        {
            "state": "state s",
            "row": "pixel row of the observed room",
            "col": "pixel column",
            "channel": f"one of {', '.join(world.channels)} (section 4.2)",
            "value": "1 if the pixel shows the channel, else 0",
        },
        env_meta,
    )
    print(f"env: {world.kind}, {world.n_rooms} room(s), {world.n_states} states -> {args.states}")


if __name__ == "__main__":
    _common.run(main)
