"""Stage 2 of two-stage training: regress phi and psi onto the target embeddings (Algorithm 1, lines 18-24)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from uvfa.models.networks import TwoStreamUVFA


@dataclass(frozen=True)
class LossCurve:
    """Mean squared error of phi and psi against their targets, averaged over windows of steps. Each (P,)."""

    step: np.ndarray
    phi_loss: np.ndarray
    psi_loss: np.ndarray


def regress_embeddings(
    model: TwoStreamUVFA,
    x_phi: torch.Tensor,
    phi_hat: torch.Tensor,
    x_psi: torch.Tensor,
    psi_hat: torch.Tensor,
    steps: int,
    lr: float,
    batch_size: int,
    generator: torch.Generator,
    log_every: int = 100,
    progress: bool | None = None,
) -> LossCurve:
    """b3 = ``steps`` regression updates, each on a minibatch of random transitions and of random goals.

    x_phi: (T, F_phi) inputs of phi(s_t, a_t); phi_hat: (T, n) its targets (line 21);
    x_psi: (G, F_psi) inputs of psi(g) for the training goals; psi_hat: (G, n) its targets (line 23).
    Adam (supplement B) on each network. Draws come from ``generator`` (a CPU generator).
    """
    device = next(model.parameters()).device
    x_phi, phi_hat, x_psi, psi_hat = (x.to(device) for x in (x_phi, phi_hat, x_psi, psi_hat))
    # One Adam over both networks: Adam is elementwise per parameter and the two losses touch
    # disjoint parameters, so this equals one optimiser per network, with one backward pass.
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    n_t, n_g = x_phi.shape[0], x_psi.shape[0]
    steps_out, phi_out, psi_out = [], [], []
    phi_sum = torch.zeros((), device=device)
    psi_sum = torch.zeros((), device=device)
    window = 0
    for step in tqdm(
        range(1, steps + 1),
        desc="regress",
        unit="step",
        disable=None if progress is None else not progress,
        mininterval=1.0,
    ):
        t_idx = torch.randint(n_t, (batch_size,), generator=generator).to(device)  # line 20
        g_idx = torch.randint(n_g, (batch_size,), generator=generator).to(device)  # line 22
        loss_phi = torch.mean((model.phi(x_phi[t_idx]) - phi_hat[t_idx]) ** 2)  # line 21
        loss_psi = torch.mean((model.psi(x_psi[g_idx]) - psi_hat[g_idx]) ** 2)  # line 23
        opt.zero_grad(set_to_none=True)
        (loss_phi + loss_psi).backward()
        opt.step()
        phi_sum += loss_phi.detach()
        psi_sum += loss_psi.detach()
        window += 1
        if step % log_every == 0 or step == steps:
            steps_out.append(step)
            phi_out.append(float(phi_sum) / window)
            psi_out.append(float(psi_sum) / window)
            phi_sum.zero_()
            psi_sum.zero_()
            window = 0
    return LossCurve(np.array(steps_out), np.array(phi_out), np.array(psi_out))
