"""A probe for sharding separate-network demons (issue 16; docs/cluster.md): does a block of a SeparateHorde
compute the same bits as the same demons inside the whole Horde?

  python benchmarks/separate_horde_blocks.py

For an MLP torso (6 demons, block 2..4) and the Atari torso (3 demons, block 1..2): a SeparateHorde of the block,
its weights copied from the whole's, against the whole's slice, for the forward pass (vmap), the gradient of a
per-demon loss (mean over the batch, summed over demons: each demon's own gradient, no 1/G), one foreach Adam
step, and 3 training steps with each demon's gradient clipped to its own norm (clip_per_demon below). One thread,
the stages' kernel pins. Prints equal/DIFFERENT per check; exit status 1 if any of the first two rows differs. A
third row shows a block of one demon, whose gradient differs (kept out of the exit status).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "stages"))
import _common  # noqa: E402,F401  (the kernel pins, before torch loads)

import torch  # noqa: E402

from uvfa.learn.neural_horde import SeparateHorde, atari_torso, mlp_torso  # noqa: E402


def clip_per_demon(params: list[torch.Tensor], max_norm: float) -> None:
    """Each demon's gradient (the leading axis of every stacked parameter) scaled to L2 norm <= max_norm, with
    torch.nn.utils.clip_grad_norm_'s coefficient max_norm / (norm + 1e-6), clamped to 1."""
    sq = sum(p.grad.pow(2).flatten(1).sum(1) for p in params)
    coef = (max_norm / (sq.sqrt() + 1e-6)).clamp(max=1.0)
    for p in params:
        p.grad.mul_(coef.view(-1, *([1] * (p.grad.dim() - 1))))


def probe(make, n_features: int, x: torch.Tensor, n_goals: int, block: slice) -> dict[str, bool]:
    whole = SeparateHorde(make, n_features, n_goals, 4, generator=torch.Generator().manual_seed(0))
    part = SeparateHorde(make, n_features, block.stop - block.start, 4)
    with torch.no_grad():
        for name, p in whole.named_parameters():
            getattr(part, name).copy_(p[block])
    q_whole, q_part = whole(x), part(x)
    forward = torch.equal(q_whole[:, block], q_part)
    (q_whole**2).mean(0).sum().backward()
    (q_part**2).mean(0).sum().backward()
    pairs = list(zip(whole.parameters(), part.parameters()))
    grad = all(torch.equal(pw.grad[block], pp.grad) for pw, pp in pairs)
    torch.optim.Adam(whole.parameters(), lr=1e-3, foreach=True).step()
    torch.optim.Adam(part.parameters(), lr=1e-3, foreach=True).step()
    adam = all(torch.equal(pw[block], pp) for pw, pp in pairs)
    optimisers = [torch.optim.Adam(m.parameters(), lr=1e-3, foreach=True) for m in (whole, part)]
    for _ in range(3):
        for model, opt in zip((whole, part), optimisers):
            opt.zero_grad()
            (model(x) ** 2).mean(0).sum().backward()
            clip_per_demon(list(model.parameters()), 0.5)
            opt.step()
    trained = all(torch.equal(pw[block], pp) for pw, pp in pairs)
    return {"forward": forward, "per-demon gradient": grad, "Adam step": adam, "3 clipped steps": trained}


def main() -> int:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rows = {
        "MLP torso, 6 demons, block 2..4": probe(lambda: mlp_torso(17, 64), 64, torch.rand(32, 17), 6, slice(2, 5)),
        "Atari torso, 3 demons, block 1..2": probe(
            atari_torso, 256, torch.randint(0, 256, (8, 4, 84, 84), dtype=torch.uint8), 3, slice(1, 3)
        ),
    }
    ok = True
    for name, checks in rows.items():
        print(f"{name}: " + ", ".join(f"{k} {'equal' if v else 'DIFFERENT'}" for k, v in checks.items()))
        ok &= all(checks.values())
    # not in the exit status: a block of one demon (vmap over a batch of one) sums its output bias's gradient in
    # another order, so uvfa.cluster.horde.train_demons_sharded keeps every block at 2 demons or more
    one = probe(lambda: mlp_torso(17, 64), 64, torch.rand(32, 17), 6, slice(3, 4))
    print(
        "MLP torso, 6 demons, block 3..3 (one demon; blocks are kept >= 2): "
        + ", ".join(f"{k} {'equal' if v else 'DIFFERENT'}" for k, v in one.items())
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
