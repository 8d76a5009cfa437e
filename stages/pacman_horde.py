"""Stage pacman_horde: DQN demons for pellets, off-policy from the MCAP replay (Algorithm 1, lines 6-10; supplement C).

--split train (stage pacman_horde): draws the training and test pellets (pellets.*) and trains
one demon per training pellet: the Horde that seeds the matrix.
--split test (stage pacman_reference): one demon per test pellet, in a Horde of its own (own
torso, seed horde.seed + 1) that the UVFA never sees: the "larger Horde" Fig. 10 compares with.

Outputs (train | test):
  pacman/data/horde/goals.parquet           pellet, split, x, y, fx, fy, col, row (train only)
  pacman/models/{horde,reference}.pt        state dict of uvfa.learn.pacman.make_horde(mode, G)
  pacman/models/{horde,reference}.json      mode, pellets, replay size, settings
  reports/pacman/{horde,reference}/loss.csv step, loss (DVC plot)
  reports/pacman/figures/{horde,reference}_loss.png
"""

from __future__ import annotations

import _common  # first: it pins the CPU kernels before numpy and torch load

import time

import numpy as np
import pandas as pd
import torch

from uvfa.core.errors import ConfigError
from uvfa.data import pacman_log
from uvfa.data.io import provenance, write_csv, write_json, write_parquet
from uvfa.data.replay import load_replay
from uvfa.envs import ms_pacman as mp
from uvfa.experiments.pacman import read_goals, split_pellets
from uvfa.learn.pacman import pellet_eats, train_demons, train_tabular_demons
from uvfa.learn.pacman_config import SECTIONS, as_dict
from uvfa.models.networks import resolve_device
from uvfa.models.state import save_state
from uvfa.pipeline.params import load_params, params_done
from uvfa.plots.pipeline import loss_curve


def main() -> None:
    p = _common.parser(__doc__)
    p.set_defaults(params="pacman/params.yaml")
    p.add_argument("--split", choices=("train", "test"), default="train")
    p.add_argument("--log", required=True)
    p.add_argument("--goals", required=True)
    p.add_argument("--model", required=True, help="the Horde's state dict")
    p.add_argument("--model-config", required=True, help="its JSON description (mode, pellets, settings)")
    p.add_argument("--loss", required=True)
    p.add_argument("--loss-figure", required=True)
    args = p.parse_args()
    name = "horde" if args.split == "train" else "reference"
    model_path, loss_path, figure_path = args.model, args.loss, args.loss_figure
    params = load_params(args.params, SECTIONS)
    cfg = params.config("horde")
    compute = params.config("compute")
    pel = params.config("pellets") if args.split == "train" else None  # the test split reads the goals table
    params_done()
    device = resolve_device(compute.device, "compute.device")
    torch.set_num_threads(compute.threads)

    if args.split == "train":
        train, test = split_pellets(pel.train, pel.test, np.random.default_rng(pel.seed))
        split = np.full(mp.N_PELLETS, "unused", dtype=object)
        split[train], split[test] = "train", "test"
        feats, rc = mp.pellet_features(), mp.pellet_cell(np.arange(mp.N_PELLETS))
        write_parquet(
            args.goals,
            {
                "pellet": np.arange(mp.N_PELLETS),
                "split": split.astype(str),
                "x": mp.PELLETS[:, 0],
                "y": mp.PELLETS[:, 1],
                "fx": feats[:, 0],
                "fy": feats[:, 1],
                "col": rc[:, 0],
                "row": rc[:, 1],
            },
            {
                "pellet": "goal g: pellet index, row-major over the pellet grid (uvfa.envs.ms_pacman.PELLETS)",
                "split": "train: has a demon in the training Horde; test: held out (reference Horde only); unused",
                "x": "screen x of the pellet's 4 x 2 blob (top-left pixel)",
                "y": "screen y of the blob",
                "fx": "psi's input: x normalised to [0, 1]",
                "fy": "psi's input: y normalised to [0, 1]",
                "col": "column of the 37 x 14 Pacman grid the pellet is eaten from",
                "row": "row of that grid",
            },
            provenance("pacman_horde", {"pellets": as_dict(pel)}),
        )
        pellets, seed = train, cfg.seed
    else:
        goals = read_goals(args.goals)
        pellets, seed = goals["pellet"].to_numpy()[goals["split"].to_numpy() == "test"], cfg.seed + 1

    per_shard = 2 if cfg.demons == "neural" else 1  # separate demons: blocks of 2 or more (train_demons_sharded)
    if cfg.workers > 1 and (
        cfg.workers * per_shard > len(pellets) or (cfg.demons == "neural" and cfg.mode != "separate")
    ):
        raise ConfigError(
            f"horde.workers: {cfg.workers} shards need at least {per_shard} pellet(s) each ({len(pellets)} pellets), "
            f"and neural demons need horde.mode: separate (a shared torso is one network for all demons)"
        )
    start = time.perf_counter()
    if cfg.demons == "tabular":  # the cells and pellet bits of the log suffice: no frames are read
        steps = pacman_log.read_index(args.log)
        loaded = time.perf_counter() - start
        if cfg.workers > 1:  # the same tables, split by pellet over Ray tasks that each read the log
            from uvfa.cluster import connect, train_tabular_demons_sharded

            connect(workers=cfg.workers)
            q, curve = train_tabular_demons_sharded(args.log, pellets, cfg, seed, cfg.workers)
        else:
            q, curve = train_tabular_demons(steps, pellets, cfg, seed)
        trained = time.perf_counter() - start - loaded
        save_state(model_path, {"q": torch.from_numpy(q)})
        described = {
            "class": "tabular demons: {'q': (G, C, 4) float64} over uvfa.envs.ms_pacman.legal_cells()",
            "frames": 0,
            "replay_bytes": 0,
        }
        budget = f"{cfg.tabular_updates} transition draws"
    else:
        replay = load_replay(args.log)
        steps = replay.steps
        loaded = time.perf_counter() - start
        if cfg.workers > 1:  # separate demons split by pellet over Ray tasks: the same per-demon weights
            from uvfa.cluster import connect, train_demons_sharded

            if device.type != "cpu":
                raise ConfigError("horde.workers: the split Horde trains on the CPU; use compute.device: cpu")
            connect(workers=cfg.workers)
            model, curve = train_demons_sharded(args.log, pellets, cfg, seed, cfg.workers, compute.threads)
        else:
            model, curve = train_demons(replay, pellets, cfg, seed, device)
        trained = time.perf_counter() - start - loaded
        save_state(model_path, model.state_dict())
        described = {
            # the name the horde.json outputs have always recorded (now uvfa.learn.pacman.make_horde): kept, so
            # that the output's bytes do not change with where the code lives
            "class": f"uvfa.experiments.pacman.make_horde('{cfg.mode}', {len(pellets)})",
            "frames": int(len(replay.frames)),
            "replay_bytes": replay.nbytes,
        }
        budget = f"{cfg.updates} updates of {cfg.batch_size}"
    eats = pellet_eats(steps, pellets)
    write_json(
        args.model_config,
        {
            **described,
            "demons": cfg.demons,
            "mode": cfg.mode,
            "pellets": [int(g) for g in pellets],
            "eats": [int(n) for n in eats],  # logged steps on which each pellet is eaten, pellet by pellet
            "split": args.split,
            "seed": int(seed),
            "n_actions": 4,
            "transitions": len(steps),
            # not workers: the tables do not depend on it, so neither do these bytes (nothing downstream reruns)
            "horde": {k: v for k, v in as_dict(cfg).items() if k != "workers"},
            "compute": as_dict(compute),
        },
    )
    write_csv(loss_path, pd.DataFrame({"step": curve.step, "loss": curve.loss}))
    loss_curve(figure_path, curve.step, {f"{name} ({len(pellets)} demons)": curve.loss}, "TD loss")
    kind = "tabular" if cfg.demons == "tabular" else f"{cfg.mode} torso"
    print(
        f"pacman_{name}: {len(pellets)} {kind} demons, {budget} on {len(steps)} transitions (pellets eaten "
        f"{eats.min()}-{eats.max()} times, median {int(np.median(eats))}); log read in {loaded:.1f} s, trained in "
        f"{trained:.1f} s -> {model_path}"
    )


if __name__ == "__main__":
    _common.run(main)
