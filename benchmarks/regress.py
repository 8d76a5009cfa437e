"""Seconds per step of the two-stage regression (the regress stage's setting), side by side in one run (a benchmark).

The regress stage's shapes on four-rooms: phi on (state, action) rows of one-hot state + one-hot action (68 x 4 rows,
72 inputs), psi on 34 goals' (row, col) coordinates, rank 7, two hidden layers of 128, minibatch 20 (supplement B),
random targets (the cost does not depend on their values). Rows, each the same steps from the same seed:

    loop            train_two_stage, autograd, torch's per-parameter Adam loop (fused_adam=False)
    fused           autograd, fused Adam (regress.fused_adam: true, regress.compiled: false)
    fused + FTZ     the same with subnormals flushed to zero, as the regress stage runs it
    compiled + FTZ  uvfa.learn.kernels.regress_updates: one numba kernel, written-out backward, Adam in its own loop
                    (regress.compiled: true, as the stage runs it); compiled before the timed run, as a stage finds
                    it in numba's on-disk cache

Also prints the largest weight difference of each row against ``loop`` after 50 steps (same draws and initial
weights: float rounding only; over thousands of steps training amplifies it until the runs are unrelated).
Usage: python benchmarks/regress.py [--steps 2000]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "stages"))
import _common  # noqa: E402,F401  (the kernel pins, before numpy and torch load)

import numpy as np  # noqa: E402
import torch  # noqa: E402

from uvfa.learn.training import train_two_stage  # noqa: E402
from uvfa.models.architectures import build_uvfa  # noqa: E402

S, A, G, RANK, HIDDEN, BATCH = 68, 4, 34, 7, 128, 20


def problem(seed: int = 0):
    rng = np.random.default_rng(seed)
    x_phi = np.zeros((S * A, S + A), np.float32)
    x_phi[np.arange(S * A), np.repeat(np.arange(S), A)] = 1.0
    x_phi[np.arange(S * A), S + np.tile(np.arange(A), S)] = 1.0
    x_psi = rng.random((G, 2)).astype(np.float32)
    return (
        x_phi,
        rng.standard_normal((S * A, RANK)).astype(np.float32),
        x_psi,
        rng.standard_normal((G, RANK)).astype(np.float32),
    )


def run(steps: int, fused: bool, compiled: bool, ftz: bool):
    torch.set_flush_denormal(ftz)
    x_phi, t_phi, x_psi, t_psi = problem()
    g = torch.Generator().manual_seed(2)
    model = build_uvfa("two_stream", "V", "dot", x_phi.shape[1], 2, None, RANK, HIDDEN, generator=g)
    start = time.perf_counter()
    train_two_stage(model, x_phi, t_phi, x_psi, t_psi, steps, generator=g, fused_adam=fused, compiled=compiled)
    seconds = time.perf_counter() - start
    torch.set_flush_denormal(False)
    return seconds, [p.detach().clone() for p in model.parameters()]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=2000)
    args = p.parse_args()
    torch.set_num_threads(1)
    rows = {
        "loop": (False, False, False),
        "fused": (True, False, False),
        "fused + FTZ": (True, False, True),
        "compiled + FTZ": (True, True, True),
    }
    run(2, *rows["compiled + FTZ"])  # the compile (or the cache load), outside the timing
    results = {name: run(args.steps, *flags)[0] for name, flags in rows.items()}
    short = {name: run(50, *flags)[1] for name, flags in rows.items()}
    base_s, base_w = results["loop"], short["loop"]
    print(f"{'row':<16}{'ms/step':>10}{'x loop':>9}{'max |w - w_loop| at 50 steps':>31}")
    for name, seconds in results.items():
        diff = max(float((a - b).abs().max()) for a, b in zip(short[name], base_w))
        print(f"{name:<16}{1e3 * seconds / args.steps:>10.3f}{base_s / seconds:>9.2f}{diff:>31.2e}")


if __name__ == "__main__":
    main()
