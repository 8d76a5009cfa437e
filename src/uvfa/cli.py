"""The ``uvfa`` command: what this installation holds, without reading a params file.

uvfa envs      the registered ``uvfa/*`` Gymnasium environments: id, observation and action spaces
uvfa sweeps    the paper-figure sweeps of experiments/dvc.yaml: name, swept key, config class
uvfa ray-repro the stale stages of a DVC project (default: experiments/) as Ray tasks, recorded in its dvc.lock
               as `dvc repro` records them: `uvfa ray-repro fig5_rank --workers 2`, `--address HOST:PORT`
               (or RAY_ADDRESS) for a cluster that shares the repository (docs/cluster.md)
uvfa preset    a preset world of the root pipeline (presets/NAME.yaml) as one `dvc exp run -S ...`:
               `uvfa preset minigrid_fourrooms` runs it, `--print` only prints the command (docs/worlds.md)
"""

from __future__ import annotations

import argparse
import os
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


def _ray_repro(args: argparse.Namespace) -> int:
    from uvfa.cluster import connect, run_stages

    project = args.project
    if not (os.path.isfile(os.path.join(project, "dvc.yaml")) and os.path.isdir(os.path.join(project, ".dvc"))):
        print(f"uvfa ray-repro: {project!r} is not a DVC project (no dvc.yaml and .dvc there)", file=sys.stderr)
        return 2
    address = connect(args.address, args.workers)
    print(f"ray: {address}", flush=True)
    try:
        report = run_stages(project, args.targets, force=args.force, retries=args.retries, exclude=args.exclude)
    except ValueError as exc:
        print(f"uvfa ray-repro: {exc}", file=sys.stderr)
        return 2
    counts = {s: len(report.by_status(s)) for s in ("ran", "restored", "unchanged", "failed", "skipped")}
    print(f"{report.seconds:.1f} s: " + ", ".join(f"{n} {s}" for s, n in counts.items()), flush=True)
    for r in report.failed:
        print(f"failed: {r.stage}", file=sys.stderr)
    return 1 if report.failed else 0


def preset_command(path: str, name: str) -> list[str]:
    """``dvc exp run -n NAME -S section.key=value ...`` for every key of the preset file ``path`` (a mapping of
    params sections to the values they override), values in YAML's flow style as ``-S`` parses them."""
    import yaml

    with open(path) as f:
        preset = yaml.safe_load(f) or {}
    if not isinstance(preset, dict) or not all(isinstance(v, dict) for v in preset.values()):
        raise ValueError(f"{path}: must be a mapping of params sections to mappings of keys to values")
    command = ["dvc", "exp", "run", "-n", name]
    for section, values in preset.items():
        for key, value in values.items():
            text = yaml.safe_dump(value, default_flow_style=True, width=10**6).strip()
            text = text.removesuffix("\n...").strip()  # a scalar's document end marker
            command += ["-S", f"{section}.{key}={text}"]
    return command


def _preset(args: argparse.Namespace) -> int:
    import difflib
    import glob
    import shlex
    import subprocess

    names = sorted(os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(args.dir, "*.yaml")))
    if args.name not in names:
        close = difflib.get_close_matches(args.name, names, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        print(
            f"uvfa preset: no preset {args.name!r}{hint} in {args.dir}/; the presets are {', '.join(names)}",
            file=sys.stderr,
        )
        return 2
    try:
        command = preset_command(os.path.join(args.dir, f"{args.name}.yaml"), args.name)
    except ValueError as exc:
        print(f"uvfa preset: {exc}", file=sys.stderr)
        return 2
    print(shlex.join(command), flush=True)
    return 0 if args.print else subprocess.run(command).returncode


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="uvfa", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True, metavar="{envs,sweeps,ray-repro,preset}")
    sub.add_parser("envs", help="the registered uvfa/* environments")
    sub.add_parser("sweeps", help="the paper-figure sweeps")
    ray = sub.add_parser("ray-repro", help="the stale stages of a DVC project as Ray tasks")
    ray.add_argument("targets", nargs="*", help="stages or experiments, as dvc repro takes them (default: all)")
    ray.add_argument("-C", "--project", default="experiments", help="the DVC project's folder (default: experiments)")
    ray.add_argument("--address", help="a Ray cluster to join (default: RAY_ADDRESS, else a local Ray)")
    ray.add_argument("--workers", type=_positive, help="CPUs of a local Ray (default: one per core)")
    ray.add_argument("--retries", type=int, default=1, help="tries again after a lost worker (default 1)")
    ray.add_argument("--force", action="store_true", help="run every planned stage, as dvc repro --force")
    ray.add_argument(
        "--exclude",
        action="append",
        default=[],
        metavar="STAGE",
        help="leave this stage out of the targets (a matrix stage's name: all its cells); repeatable",
    )
    preset = sub.add_parser("preset", help="a preset world of the root pipeline as one dvc exp run")
    preset.add_argument("name", help="a preset: presets/NAME.yaml")
    preset.add_argument("--print", action="store_true", help="print the dvc exp run command, do not run it")
    preset.add_argument("--dir", default="presets", help="the presets' folder (default: presets)")
    args = parser.parse_args(argv)
    if args.what == "ray-repro":
        return _ray_repro(args)
    if args.what == "preset":
        return _preset(args)
    lines = _envs() if args.what == "envs" else _sweeps()
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
