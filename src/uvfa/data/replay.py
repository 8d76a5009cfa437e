"""The Ms Pacman log as a replay: the behaviour policy's MCAP log (:mod:`uvfa.data.pacman_log`) streamed into a
random-access uint8 frame store.

(F, 84, 84) uint8 = 7,056 bytes a frame, every logged frame once; stacks of 4 are cut from it per minibatch
(:meth:`Replay.observe`), so the history is never in memory as float frames (only a minibatch is). The DQN demons
and conv phi of the Ms Pacman pipeline (:mod:`uvfa.learn.pacman`) train from it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch

from uvfa.core.errors import InputError
from uvfa.data import pacman_log
from uvfa.data.io import check_input_file
from uvfa.envs import ms_pacman as mp

__all__ = ["Replay", "load_replay"]


@dataclass(frozen=True)
class Replay:
    """The logged history with its frames as a random-access uint8 store.

    steps: :class:`uvfa.data.pacman_log.Steps` of T steps (no frames); frames: (F, 84, 84) uint8,
    every logged frame once; frame_first: (F,) int64, the first frame of each frame's episode.
    """

    steps: pacman_log.Steps
    frames: np.ndarray
    frame_first: np.ndarray

    def __len__(self) -> int:
        return len(self.steps)

    @property
    def nbytes(self) -> int:
        """Bytes of the frame store (frames and frame_first)."""
        return int(self.frames.nbytes + self.frame_first.nbytes)

    def _stack(self, newest: np.ndarray, idx) -> torch.Tensor:
        idx = np.asarray(idx, dtype=np.int64)
        return torch.from_numpy(pacman_log.stack_observations(self.frames, self.frame_first, newest[idx]))

    def observe(self, idx) -> torch.Tensor:
        """(B, 4, 84, 84) uint8: s_t's stacked observation for the (B,) step indices idx."""
        return self._stack(self.steps.frame, idx)

    def observe_next(self, idx) -> torch.Tensor:
        """(B, 4, 84, 84) uint8: s_{t+1}'s stacked observation for the (B,) step indices idx."""
        return self._stack(self.steps.next_frame, idx)


def load_replay(path: str | Path, chunk_size: int = 4096) -> Replay:
    """Stream a :func:`uvfa.data.pacman_log.generate` log into a :class:`Replay`, chunk by chunk.

    Frames are written into a store preallocated from the file's summary counts, so memory is
    the store (7,056 bytes a frame) plus one chunk; never float frames. InputError naming the
    file when it is missing, corrupt or not such a log.
    """
    path = Path(path)
    check_input_file(path)
    try:
        n_frames = pacman_log.expected_counts(path)[pacman_log.FRAME_TOPIC]
    except InputError:
        raise
    except Exception as exc:
        raise InputError(
            f"{path}: not a readable MCAP file, truncated or corrupt ({type(exc).__name__}: {exc})"
        ) from None
    frames = np.zeros((n_frames, mp.OBS_SIZE, mp.OBS_SIZE), dtype=np.uint8)
    frame_first = np.zeros(n_frames, dtype=np.int64)
    names = [f.name for f in fields(pacman_log.Steps)]
    parts: dict[str, list[np.ndarray]] = {name: [] for name in names}
    for chunk in pacman_log.iter_chunks(path, chunk_size):
        lo, hi = chunk.frame_start, chunk.frame_start + len(chunk.frames)
        if hi > n_frames:
            raise InputError(f"{path}: holds more frames than its summary counts ({n_frames})")
        frames[lo:hi] = chunk.frames
        frame_first[lo:hi] = chunk.frame_first
        for name in names:
            parts[name].append(getattr(chunk, name))
    steps = pacman_log.Steps(**{name: np.concatenate(parts[name]) for name in names})
    return Replay(steps, frames, frame_first)
