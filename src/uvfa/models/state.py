"""The one deterministic model writer: torch state dicts saved so that equal weights give equal bytes."""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path

import torch
from torch import nn

from uvfa.core.errors import InputError
from uvfa.data.io import atomic_path, check_input_file

__all__ = ["load_state", "save_state"]


def save_state(path: str | Path, state: Mapping[str, torch.Tensor] | nn.Module) -> None:
    """Write a state dict (or a module's), moved to the CPU, atomically to ``path``.

    torch names the zip's root folder after the file it writes to, so the dict is saved to memory first: the bytes
    then depend only on the weights, not on the file name (DVC compares outputs by hash).
    """
    if isinstance(state, nn.Module):
        state = state.state_dict()
    buffer = io.BytesIO()
    torch.save({k: v.detach().cpu() for k, v in state.items()}, buffer)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buffer.getvalue())


def load_state(path: str | Path) -> dict[str, torch.Tensor]:
    """A state dict saved by :func:`save_state`, on the CPU; an InputError naming the file if missing or unreadable."""
    path = Path(path)
    check_input_file(path)
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises RuntimeError, pickle and zip errors on corrupt files
        raise InputError(
            f"{path}: not a readable model state dict ({type(exc).__name__}: {exc})".splitlines()[0]
        ) from None
