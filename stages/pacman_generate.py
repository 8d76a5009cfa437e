"""Stage pacman_generate: the uniform random behaviour policy's Ms Pacman stream as MCAP (Algorithm 1, lines 2-5; supplement C).

Output: pacman/data/experience.mcap (zstd): /pacman/step (JSON uvfa.PacmanStep: action, Pacman's
position and cell, lives, pellet bitmaps before and after) and /pacman/frame (foxglove.RawImage
mono8 84 x 84, shown by Foxglove's Image panel). See uvfa.data.pacman_log. Deterministic bytes.
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import time

import numpy as np

from uvfa.data import pacman_log
from uvfa.envs.ms_pacman import MsPacmanEnv
from uvfa.learn.pacman_config import SECTIONS, as_dict
from uvfa.pipeline.params import load_params, params_done


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="pacman/params.yaml")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    cfg = load_params(args.params, SECTIONS).config("generate")
    params_done()
    start = time.perf_counter()
    env = MsPacmanEnv(episode_length=cfg.episode_length)
    stats = pacman_log.generate(
        env,
        cfg.steps,
        np.random.default_rng(cfg.seed),
        args.out,
        {"stage": "pacman_generate", "generate": as_dict(cfg)},
        persistence=cfg.persistence,
    )
    seconds = time.perf_counter() - start
    print(
        f"pacman_generate: {stats['steps']} steps ({4 * stats['steps']} emulator frames), {stats['episodes']} episodes, "
        f"{stats['frames']} logged frames in {seconds:.1f} s -> {args.out}"
    )


if __name__ == "__main__":
    _common.run(main)
