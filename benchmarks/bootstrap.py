"""Benchmark: updates per second of the direct-bootstrapping learner (uvfa.learn.bootstrap.train_bootstrap)
and the wall time of each direct-bootstrapping experiment's default cell.

Configs come from experiments/params.yaml (the experiments' defaults), as the DVC cells read them.

Updates/s and (transition, goal) pairs/s: the fig11_bootstrap setting (2-room 10x10 LavaWorld, pixel inputs,
each model of its ``models``, its minibatch), one goal per transition, its goal_batch and all goals,
``--updates`` updates (default 2,000), training time only (LearningCurve.seconds),
torch.set_num_threads(``--threads``, default 2); side by side in one run, the straightforward learner
(parameters checked every update, psi computed twice, Adam's per-parameter loop) and today's (check_every 50, psi
once, fused Adam), at one goal per transition, the default goal_batch, every goal, and 10x the transitions with
every goal; each row's pairs/s also against the reference setting issue 13 was measured in (the literal model,
24 transitions x every goal, the straightforward learner).

Seed stacking: the core of one update for 2 and 5 separate models against the same models stacked into one
(torch.func.stack_module_state and vmap), seed-updates/s side by side.

Default cells (each run once, params as the config defaults): fig11_cell at held-out fraction 0.5,
fig12_bootstrap_cell at seed 0, figD_cell at its first run (four_rooms_8x8/ds_shared); ``--cells`` picks
some, ``--skip-cells`` none. fig11's default cell must take under 5 minutes: exit status 1 if not.
Rows of each cell's results are summarised (mean policy quality) so the numbers can be reported.

Root stage (first, ``--root-only`` for it alone): the root bootstrap stage's setting (params.yaml: its env, a random
walk of generate.steps, the bootstrap section's model and minibatch: two_stream Q distance, 16 transitions x all 68
goals), ms per update of ``--root-updates`` updates (default 2,000) for autograd (the learner of
bootstrap.compiled: false, fused Adam, psi once) against the compiled kernel (uvfa.learn.kernels.bootstrap_updates,
bootstrap.compiled: true, compiled before the timed run as a stage finds it in numba's cache), both on one thread
with subnormals flushed as the stage runs them, and the largest weight difference between the two after 50 updates.

Run from the repository root:  python benchmarks/bootstrap.py [--cells fig11,fig12,figD] [--root-only]

``--quick`` (a smoke run, tests/test_scripts.py): the experiments' configs shrunk to QUICK (tiny nets, histories,
seeds and steps) for the fig11 setting and the cells; with small ``--updates`` and ``--root-updates`` every row runs
in seconds, its numbers meaningless.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "stages"))
import _common  # noqa: E402  (the kernel pins and numba's cache, before numpy and torch load)

import numpy as np  # noqa: E402
import torch  # noqa: E402
import yaml  # noqa: E402

from uvfa.core.config import from_mapping  # noqa: E402
from uvfa.data.experience import random_walk  # noqa: E402
from uvfa.envs.world import make_world  # noqa: E402
from uvfa.experiments import bootstrapping, reachability, transfer  # noqa: E402
from uvfa.experiments.registry import SECTIONS
from uvfa.learn.bootstrap import BootstrapConfig, held_out_pairs, train_bootstrap  # noqa: E402
from uvfa.models.architectures import build_uvfa  # noqa: E402

PARAMS = yaml.safe_load(open("experiments/params.yaml"))

_TINY = {"hidden": 8, "rank": 3, "history_steps": 300, "episode_length": 30}
#: --quick: experiments/params.yaml's values overridden by these (the sizes of tests/test_bootstrap_experiments.py)
QUICK = {
    "fig11_bootstrap": {**_TINY, "seeds": 1, "steps": 15},
    "fig12_bootstrap": {**_TINY, "seeds": [0], "pretrain_steps": 15, "max_samples": 100},
    "figD_embeddings": {**_TINY, "seeds": 1, "steps": 10, "eval_every": 5},
}
_overrides: dict[str, dict] = {}  # QUICK under --quick, else nothing


def config(name: str):
    return from_mapping(SECTIONS[name], name, {**(PARAMS.get(name) or {}), **_overrides.get(name, {})})


def setting(model_name: str, seed: int = 0):
    """(cfg, world, inputs, history, model) of the fig11 setting for ``model_name`` (bootstrapping.FIG11_MODELS) and
    ``seed``; the inputs of states and goals are the world's pixel observations, as fig11_cell's."""
    cfg = config("fig11_bootstrap")
    world = make_world(cfg.layout, None, cfg.gamma)
    x = world.features("observation")
    hist = bootstrapping.history_for(world, cfg.history_steps, cfg.episode_length, seed)
    return cfg, world, x, hist, bootstrapping.fig11_model(cfg, model_name, x.shape[1], world.n_actions, seed)


def updates_per_second(updates: int, goal_batch: int, model_name: str, batch_size: int, **learner) -> float:
    """Updates/s of train_bootstrap in the fig11 setting with ``model_name``, ``batch_size`` transitions and
    ``goal_batch`` goals per update; ``learner`` overrides BootstrapConfig fields (check_every, reuse_psi, fused_adam)."""
    cfg, world, x, hist, model = setting(model_name)
    boot = BootstrapConfig(steps=updates, batch_size=batch_size, lr=cfg.lr, goal_batch=goal_batch, **learner)
    curve = train_bootstrap(
        model,
        hist,
        x,
        x,
        np.arange(world.n_states),
        boot,
        generator=torch.Generator().manual_seed(0),
        eval_every=updates,
        next_state_table=world.mdp.next_state if model.form == "V" else None,
    )
    return updates / float(curve.seconds[-1])


class _Table(torch.nn.Module):
    """model.table as a forward, for torch.func.functional_call."""

    def __init__(self, model):
        super().__init__()
        self.m = model

    def forward(self, x_s, x_g):
        return self.m.table(x_s, x_g)


def stacking(model_name: str, n_seeds: int, updates: int, batch_size: int, goal_batch: int) -> tuple[float, float]:
    """Seed-updates/s of the core of one update (table values of the trained states, a no-grad target table of the
    next states, squared error, backward, fused Adam) for ``n_seeds`` separate models run one after another, and
    for the same models stacked into one (torch.func.stack_module_state, vmap over the seeds, one Adam)."""
    from torch.func import functional_call, stack_module_state, vmap

    cfg, world, x_world, _, _ = setting(model_name)
    x = torch.as_tensor(np.asarray(x_world, dtype=np.float32))
    n, k, b = x.shape[0], goal_batch, batch_size
    models = [
        _Table(bootstrapping.fig11_model(cfg, model_name, x.shape[1], world.n_actions, seed)) for seed in range(n_seeds)
    ]
    gen = torch.Generator().manual_seed(0)

    def draw(*lead):
        return torch.randint(n, (*lead, b), generator=gen), torch.randint(n, (*lead, k), generator=gen)

    def separate():
        for m, opt in zip(models, opts):
            s, g = draw()
            with torch.no_grad():
                y = 0.9 * m(x[s], x[g]).flatten(1).amax(1, keepdim=True)
            loss = ((m(x[s], x[g]).flatten(1) - y) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()

    params, _ = stack_module_state(models)
    params = {key: v.detach().requires_grad_() for key, v in params.items()}
    base = models[0]
    values = vmap(lambda p, x_s, x_g: functional_call(base, p, (x_s, x_g)))

    def stacked():
        s, g = draw(n_seeds)
        with torch.no_grad():
            y = 0.9 * values({key: v.detach() for key, v in params.items()}, x[s], x[g]).flatten(2).amax(
                2, keepdim=True
            )
        loss = ((values(params, x[s], x[g]).flatten(2) - y) ** 2).mean((1, 2)).sum()  # seeds' losses never mix
        stacked_opt.zero_grad(set_to_none=True)
        loss.backward()
        stacked_opt.step()

    opts = [torch.optim.Adam(m.parameters(), lr=1e-3, fused=True) for m in models]
    stacked_opt = torch.optim.Adam(list(params.values()), lr=1e-3, fused=True)
    rates = []
    for fn in (separate, stacked):
        for _ in range(10):
            fn()
        t0 = time.perf_counter()
        for _ in range(updates):
            fn()
        rates.append(n_seeds * updates / (time.perf_counter() - t0))
    return rates[0], rates[1]


#: the straightforward learner: parameters checked after every update, psi computed for the target and again,
#: Adam's per-parameter loop
STRAIGHTFORWARD = {"check_every": 1, "reuse_psi": False, "fused_adam": False}


def root_stage(updates: int, compiled: bool) -> tuple[float, list[torch.Tensor]]:
    """(seconds, weights) of ``updates`` updates of the root bootstrap stage's learner (params.yaml)."""
    params = yaml.safe_load(open("params.yaml"))
    env, gen, bp = params["env"], params["generate"], params["bootstrap"]
    world = make_world(env["name"], env["layout_file"], env["gamma"])
    hist = random_walk(world.mdp, world, gen["steps"], gen["episode_length"], np.random.default_rng(gen["seed"]))
    goals = np.arange(world.n_states)
    x_s, x_g = world.features(bp["state_features"], goals), world.features(bp["goal_features"], goals)
    generator = torch.Generator().manual_seed(bp["seed"])
    model = build_uvfa(
        "two_stream",
        "Q",
        bp["h"],
        x_s.shape[1],
        x_g.shape[1],
        world.n_actions,
        bp["rank"],
        bp["hidden"],
        gamma=bp["gamma_h"],
        generator=generator,
    )
    held = held_out_pairs(world.n_states, world.n_states, bp["held_out_fraction"], generator)
    cfg = BootstrapConfig(
        steps=updates, batch_size=bp["batch_size"], goal_batch=bp["goal_batch"], lr=bp["lr"], compiled=compiled
    )
    torch.set_flush_denormal(True)
    start = time.perf_counter()
    train_bootstrap(model, hist, x_s, x_g, goals, cfg, generator, held_out=held, eval_every=bp["log_every"])
    seconds = time.perf_counter() - start
    torch.set_flush_denormal(False)
    return seconds, [p.detach().clone() for p in model.parameters()]


def root_rows(updates: int) -> None:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the stage runs
    root_stage(2, True)  # the compile (or the cache load), outside the timing
    rows = {name: root_stage(updates, compiled)[0] for name, compiled in (("autograd", False), ("compiled", True))}
    diff = max(float((a - b).abs().max()) for a, b in zip(root_stage(50, False)[1], root_stage(50, True)[1]))
    base = rows["autograd"]
    for name, seconds in rows.items():
        print(
            f"root bootstrap stage setting, {name}: {1e3 * seconds / updates:.3f} ms/update, x{base / seconds:.2f} "
            "autograd"
        )
    print(f"  max |w_compiled - w_autograd| after 50 updates: {diff:.2e}")
    torch.set_num_threads(threads)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--updates", type=int, default=2000)
    ap.add_argument("--cells", default="fig11,fig12,figD")
    ap.add_argument("--skip-cells", action="store_true")
    ap.add_argument("--root-updates", type=int, default=2000)
    ap.add_argument("--root-only", action="store_true")
    ap.add_argument("--quick", action="store_true", help="tiny experiment configs, for a smoke run (see above)")
    args = ap.parse_args()
    if args.quick:
        _overrides.update(QUICK)
    torch.set_num_threads(args.threads)
    # the MKL branch decides torch's SGEMM bits and speed (COMPATIBLE on every CPU: stages/_common.KERNEL_PINS)
    print(
        f"torch {torch.__version__}, {platform.processor() or platform.machine()}, threads {torch.get_num_threads()}, "
        f"MKL_CBWR={_common.KERNEL_PINS['MKL_CBWR']}"
    )
    root_rows(args.root_updates)
    if args.root_only:
        return 0
    cfg = config("fig11_bootstrap")
    b = cfg.batch_size
    n_goals = make_world(cfg.layout, None, cfg.gamma).n_states
    # the setting issue 13 was measured in: the literal model, every goal for each of 24 transitions, the
    # straightforward learner; each row's pairs/s is set against it
    reference = updates_per_second(args.updates, n_goals, "literal", b, **STRAIGHTFORWARD) * b * n_goals
    print(
        f"reference: literal model, {b} x G = {b * n_goals} pairs per update, straightforward: {reference:,.0f} pairs/s"
    )
    for model_name in cfg.models:
        for batch, gb, name in (
            (b, 0, f"one goal per transition ({b} pairs)"),
            (b, cfg.goal_batch, f"goal_batch {cfg.goal_batch}, the default ({b} x min({cfg.goal_batch}, G) pairs)"),
            (b, n_goals, f"all goals per transition ({b} x G pairs)"),
            (10 * b, n_goals, f"10x the transitions, all goals ({10 * b} x G pairs)"),
        ):
            pairs = batch * (min(gb, n_goals) if gb else 1)
            before = updates_per_second(args.updates, gb, model_name, batch, **STRAIGHTFORWARD)
            after = updates_per_second(args.updates, gb, model_name, batch)
            print(
                f"train_bootstrap, fig11 setting, model {model_name}, {name}: straightforward {before:,.0f} updates/s "
                f"({before * pairs:,.0f} pairs/s), now {after:,.0f} updates/s ({after * pairs:,.0f} pairs/s), "
                f"x{after / before:.2f}; pairs/s x{after * pairs / reference:.2f} the reference"
            )
        for n_seeds in (2, 5):
            sep, st = stacking(model_name, n_seeds, max(args.updates // 10, 20), b, cfg.goal_batch)
            print(
                f"seed stacking, model {model_name}, {n_seeds} seeds, {b} x {cfg.goal_batch} pairs: separate "
                f"{sep:,.0f} seed-updates/s, stacked (vmap) {st:,.0f} seed-updates/s, x{st / sep:.2f}"
            )
    if args.skip_cells:
        return 0
    status = 0
    cells = {
        "fig11": lambda: bootstrapping.fig11_cell(config("fig11_bootstrap"), 0.5),
        "fig12": lambda: transfer.fig12_bootstrap_cell(config("fig12_bootstrap"), 0)[0],
        "figD": lambda: reachability.figD_cell(config("figD_embeddings"), config("figD_embeddings").runs[0])[0],
    }
    for name in [c for c in args.cells.split(",") if c]:
        t0 = time.perf_counter()
        rows = cells[name]()
        seconds = time.perf_counter() - t0
        print(f"{name} default cell: {seconds:.1f} s, {len(rows)} rows")
        if name == "fig11":
            print(
                "  policy quality per seed:",
                [round(r["policy_quality"], 4) for r in rows],
                "held-out:",
                [round(r["policy_quality_held_out"], 4) for r in rows],
            )
            if seconds >= 300:
                print("  FAIL: fig11's default cell must run in under 5 minutes")
                status = 1
        elif name == "fig12":
            last = max(r["samples"] for r in rows)
            for m in ("transfer", "scratch"):
                print(
                    f"  {m}: policy quality (test goals) at 0 / {last} added samples:",
                    [
                        round(r["policy_quality_test"], 4)
                        for r in rows
                        if r["method"] == m and r["samples"] in (0, last)
                    ],
                )
        else:
            last = max(r["step"] for r in rows)
            print(
                "  final policy quality per seed:", [round(r["policy_quality"], 4) for r in rows if r["step"] == last]
            )
    return status


if __name__ == "__main__":
    sys.exit(main())
