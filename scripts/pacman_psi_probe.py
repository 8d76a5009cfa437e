"""Where a Ms Pacman UVFA falls below its span: psi from (x, y) against psi's best on the same phi (a probe).

Over a pacman run's artefacts (goals, both Hordes of tabular demons, the UVFA), plays three soft-max policies on the
evaluate stage's starts, temperature and run seeds, ghosts active and frozen:
  uvfa           phi(c, a) . psi(g), psi the regress stage's MLP on the pellet's (x, y): the evaluate stage's `uvfa`;
  psi_ls         phi(c, a) . w_g, w_g the least-squares fit of g's own demon's Q table on the same rank-n phi table:
                 the best psi this phi allows, so uvfa -> psi_ls is what psi's regression from (x, y) costs;
  span           the own demon's Q fitted from the training demons' tables (uvfa.experiments.pacman.span_q): the
                 evaluate stage's `span`, so psi_ls -> span is what the rank costs.
`uvfa` and `span` use the stage's run seeds, so they reproduce its `reach_rates.csv` rows exactly. Prints one line
per (policy, ghosts): the pooled reach rate, its 95% Wilson interval, the runs, and how often the policy's greedy
action is the own demon's over the legal cells.

Usage: python scripts/pacman_psi_probe.py [--project pacman] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "stages"))

import _common  # noqa: E402, F401  first: it pins the CPU kernels before numpy and torch load

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import torch  # noqa: E402

from uvfa.envs import ms_pacman as mp  # noqa: E402
from uvfa.experiments import pacman as P  # noqa: E402
from uvfa.experiments.pacman import read_goals  # noqa: E402
from uvfa.learn.pacman import load_tabular_horde  # noqa: E402
from uvfa.learn.pacman_config import SECTIONS  # noqa: E402
from uvfa.pipeline.params import load_params  # noqa: E402

#: policy -> the policy index behind its run seeds (P.run_seed): the evaluate stage's for uvfa and
#: span; for psi_ls 10, an index no stage policy has
PROBE_POLICIES = {
    "uvfa": P.POLICIES.index("uvfa"),
    "psi_ls": 10,
    "span": P.POLICIES.index("span"),
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--project", default=str(ROOT / "pacman"), help="the pacman DVC project whose artefacts to read")
    p.add_argument("--workers", type=int, default=None, help="reach-run processes (default: evaluate.workers)")
    args = p.parse_args()
    proj = Path(args.project)
    params = load_params(str(proj / "params.yaml"), SECTIONS)
    cfg = params.config("evaluate")
    goals = read_goals(str(proj / "data/horde/goals.parquet"))
    split = goals["split"].to_numpy()
    train, test = np.flatnonzero(split == "train"), np.flatnonzero(split == "test")
    specs = [P.horde_spec(str(proj / f"models/{n}.json")) for n in ("horde", "reference")]
    if any(kind != "tabular" for _, _, kind in specs):
        raise SystemExit("error: the probe reads tabular demons (horde.demons: tabular)")
    q_horde = load_tabular_horde(str(proj / "models/horde.pt"), len(train))
    q_own = load_tabular_horde(str(proj / "models/reference.pt"), len(test))
    psi, phi, kind = P.load_uvfa(str(proj / "models/uvfa.pt"), str(proj / "models/uvfa.json"), "cpu")
    if kind != "tabular":
        raise SystemExit("error: the probe reads a tabular phi (regress.phi: tabular)")
    with torch.no_grad():
        psi_test = psi(torch.as_tensor(mp.pellet_features()[test], dtype=torch.float32)).double().numpy()
    tables = {
        "uvfa": P.uvfa_q(phi, psi_test),
        # phi(c, a) . w_g with w_g the least-squares best: span_q with the n columns of phi as the basis tables
        "psi_ls": P.span_q(np.moveaxis(phi, 2, 0), q_own),
        "span": P.span_q(q_horde, q_own),
    }
    env, cells = P.reach_env(cfg.max_steps, "active"), mp.legal_cells()
    jobs, plan = [], []
    for j, g in enumerate(test):
        starts = P.pellet_starts(env, int(g), cfg, cells)
        for name, k in PROBE_POLICIES.items():
            for m, ghosts in enumerate(mp.GHOSTS):
                seed = P.run_seed(cfg, int(g), k, m)
                jobs.append(P.ReachJob(int(g), starts, tables[name][j], cfg.tau, cfg.max_steps, seed, ghosts))
                plan.append((name, ghosts))
    runs = P.run_reach_jobs(jobs, cfg.workers if args.workers is None else args.workers)
    reach = pd.concat(
        [
            pd.DataFrame({"ghosts": ghosts, "policy": name, "reached": r.reached})
            for r, (name, ghosts) in zip(runs, plan)
        ]
    )
    # pooled over the test pellets with its 95% Wilson interval, as the stage pools reach_rates.csv
    pooled = P.reach_table(reach).set_index(["policy", "ghosts"])
    for name in PROBE_POLICIES:
        agree = float((tables[name].argmax(axis=2) == q_own.argmax(axis=2)).mean())
        for ghosts in mp.GHOSTS:
            row = pooled.loc[(name, ghosts)]
            print(
                f"{name}, ghosts {ghosts}: reach {row.rate:.3f} [{row.low:.3f}, {row.high:.3f}] of {int(row.runs)} "
                f"runs; greedy action as the own demon's {agree:.3f}"
            )


if __name__ == "__main__":
    main()
