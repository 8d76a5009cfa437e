"""The ``uvfa`` command: what this installation holds, without reading a params file.

uvfa envs      the registered ``uvfa/*`` Gymnasium environments: id, observation and action spaces
uvfa sweeps    the paper-figure sweeps of experiments/dvc.yaml: name, swept key, config class
"""

from __future__ import annotations

import argparse
import sys


def _envs() -> list[str]:
    import gymnasium as gym

    from uvfa.envs import register_all_envs

    lines = []
    for env_id in register_all_envs():
        env = gym.make(env_id)
        try:
            lines.append(f"{env_id}\tobservation {env.observation_space}\taction {env.action_space}")
        finally:
            env.close()
    return lines


def _sweeps() -> list[str]:
    from uvfa.experiments.registry import SWEEPS

    return [f"{name}\tsweeps {s.key}\t{s.config.__module__}.{s.config.__name__}" for name, s in SWEEPS.items()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="uvfa", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("what", choices=("envs", "sweeps"), help="what to list")
    args = parser.parse_args(argv)
    lines = _envs() if args.what == "envs" else _sweeps()
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
