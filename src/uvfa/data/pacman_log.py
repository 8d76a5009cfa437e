"""The Ms Pacman behaviour policy's experience as an MCAP log, written and read in chunks.

Algorithm 1, lines 2-5, for Ms Pacman (section 5.2, supplement C). One file holds:

- topic ``/pacman/step``, JSON with JSON schema ``uvfa.PacmanStep``: one message per agent
  step t (fields in :data:`STEP_SCHEMA`): ``t``, ``episode``, ``step`` (steps since the
  restart), ``action``, ``reward`` (game score), ``x``, ``y``, ``cell``, ``lives`` of s_t and
  ``next_x``, ``next_y``, ``next_cell``, ``next_lives`` of s_{t+1}, ``pellets_before`` (s_t)
  and ``pellets_after`` (s_{t+1}), ``terminated``, ``truncated``, and ``frame``, ``next_frame``:
  the indices of s_t's and s_{t+1}'s newest frame on the frame topic.
- topic ``/pacman/frame``, JSON with schema ``foxglove.RawImage`` (``mono8``, 84 x 84,
  ``data`` base64), so Foxglove's Image panel shows it: each preprocessed frame once, in
  order, numbered k = 0, 1, ... by that order (also the MCAP ``sequence``). An episode
  logs its restart frame, then the one new frame of each step: episode e starting at step
  t0 has frames t0 + e (restart) .. t0 + e + L (after its L-th step), so ``frame`` = t + e
  and ``next_frame`` = t + e + 1.

Pellet bitmaps: the 150 bits in :mod:`uvfa.envs.ms_pacman` order, packed by ``np.packbits``
(pellet g is bit 7 - g % 8, counting from the least significant, of byte g // 8), as 38
lowercase hex digits.

Stacks: the observation of a state whose newest frame is k is frames
max(k - 3, k0) .. k, oldest first, where k0 is the first frame of k's episode: the restart
fills the stack with copies of its frame, exactly as :class:`uvfa.envs.ms_pacman.MsPacmanEnv`
does (:func:`stack_observations`).

Time: step t is logged at t * LOG_PERIOD_NS (about 15 steps per second, the game's pace of
60 frames/s over 4-frame steps), an episode's restart frame at the log time of its first
step and the frame a step produces half a period after the step. No wall-clock time and no
library version is written, so equal seeds give byte-identical files. zstd chunks.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np
from tqdm import tqdm

from uvfa.core.errors import InputError
from uvfa.data.io import atomic_path, check_input_file
from uvfa.envs import ms_pacman as mp

STEP_TOPIC = "/pacman/step"
FRAME_TOPIC = "/pacman/frame"
STEP_SCHEMA_NAME = "uvfa.PacmanStep"
FRAME_SCHEMA_NAME = "foxglove.RawImage"
FORMAT_METADATA = "uvfa.data.pacman_log"
FORMAT_VERSION = 1
LOG_PERIOD_NS = 66_666_666
FRAME_ID = "ms_pacman"
_BITMAP_HEX = 2 * ((mp.N_PELLETS + 7) // 8)

_INT_FIELDS = (
    "t", "episode", "step", "action", "x", "y", "cell", "lives",
    "next_x", "next_y", "next_cell", "next_lives", "frame", "next_frame",
)  # fmt: skip
_BOOL_FIELDS = ("terminated", "truncated")
_FLOAT_FIELDS = ("reward",)
_BITMAP_FIELDS = ("pellets_before", "pellets_after")

_DESCRIPTIONS = {
    "t": "time index of the step, 0 .. T-1",
    "episode": "episode index; an episode starts at a restart",
    "step": "steps since the episode's restart before this one (0 for its first)",
    "action": "a_t: 0 up, 1 right, 2 left, 3 down (uniform random)",
    "x": "Pacman x (RAM units, ram[10]) in s_t",
    "y": "Pacman y (RAM units, ram[16]) in s_t",
    "cell": "index of the legal cell nearest s_t's position (uvfa.envs.ms_pacman.legal_cells)",
    "lives": "lives in s_t",
    "next_x": "Pacman x in s_{t+1}",
    "next_y": "Pacman y in s_{t+1}",
    "next_cell": "legal cell nearest s_{t+1}'s position",
    "next_lives": "lives in s_{t+1}",
    "frame": "index on /pacman/frame of s_t's newest frame",
    "next_frame": "index on /pacman/frame of s_{t+1}'s newest frame",
    "terminated": "s_{t+1} is terminal: a life was lost or the game is over",
    "truncated": "the episode hit its step limit at s_{t+1}",
    "reward": "game score gained over the step's 4 frames",
    "pellets_before": "pellets present in s_t: 150 bits, np.packbits order, 38 hex digits",
    "pellets_after": "pellets present in s_{t+1}, same encoding",
}

STEP_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": STEP_SCHEMA_NAME,
    "description": "One step (s_t, a_t, r_t, s_{t+1}) of the Ms Pacman behaviour policy (Algorithm 1, line 4; supplement C).",
    "type": "object",
    "properties": {
        **{name: {"type": "integer", "description": _DESCRIPTIONS[name]} for name in _INT_FIELDS},
        **{name: {"type": "boolean", "description": _DESCRIPTIONS[name]} for name in _BOOL_FIELDS},
        **{name: {"type": "number", "description": _DESCRIPTIONS[name]} for name in _FLOAT_FIELDS},
        **{
            name: {"type": "string", "pattern": f"^[0-9a-f]{{{_BITMAP_HEX}}}$", "description": _DESCRIPTIONS[name]}
            for name in _BITMAP_FIELDS
        },
    },
    "required": list(_INT_FIELDS + _BOOL_FIELDS + _FLOAT_FIELDS + _BITMAP_FIELDS),
}

#: The JSON schema of Foxglove's ``foxglove.RawImage`` (docs.foxglove.dev, message schemas).
FRAME_SCHEMA = {
    "title": FRAME_SCHEMA_NAME,
    "description": "A raw image",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "title": "time",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
            "description": "Timestamp of image",
        },
        "frame_id": {"type": "string", "description": "Frame of reference for the image."},
        "width": {"type": "integer", "minimum": 0, "description": "Image width in pixels"},
        "height": {"type": "integer", "minimum": 0, "description": "Image height in pixels"},
        "encoding": {"type": "string", "description": "Encoding of the raw image data"},
        "step": {"type": "integer", "minimum": 0, "description": "Byte length of a single row"},
        "data": {"type": "string", "contentEncoding": "base64", "description": "Raw image data."},
    },
}


def _pack_bits(bits: np.ndarray) -> str:
    return np.packbits(bits).tobytes().hex()


def _unpack_bits(hexes: list[str]) -> np.ndarray:
    raw = np.frombuffer(bytes.fromhex("".join(hexes)), dtype=np.uint8).reshape(len(hexes), -1)
    return np.unpackbits(raw, axis=1, count=mp.N_PELLETS).astype(bool)


def _frame_message(frame: np.ndarray, log_time: int) -> bytes:
    sec, nsec = divmod(log_time, 1_000_000_000)
    data = base64.b64encode(frame.tobytes()).decode()
    return (
        f'{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"frame_id":"{FRAME_ID}","width":{mp.OBS_SIZE},'
        f'"height":{mp.OBS_SIZE},"encoding":"mono8","step":{mp.OBS_SIZE},"data":"{data}"}}'
    ).encode()


def generate(
    env, steps: int, rng: np.random.Generator, path: str | Path, metadata: Mapping[str, Any], persistence: float = 0.0
) -> dict:
    """Play ``steps`` steps of the random behaviour policy and log them to ``path`` (module doc).

    ``env``: a :class:`uvfa.envs.ms_pacman.MsPacmanEnv` (or a wrapper of one); its ``episode_length``
    truncates episodes. Every episode (the first, and after each termination or truncation)
    restarts at a legal cell drawn uniformly by ``rng`` (supplement C's random restarts);
    each action is drawn uniformly from the 4 by ``rng``, so ``rng`` alone fixes the file. ``persistence`` p > 0:
    after an episode's first step the previous action is kept with probability p, else drawn uniformly (a random
    walk that reverses less often and so covers more corridor per step; the paper does not state its behaviour
    policy). p = 0 draws exactly as the uniform policy always did.
    Written as it goes: memory does not grow with ``steps``. ``metadata`` goes, JSON-encoded,
    in a ``uvfa`` metadata record. Returns ``{"steps", "episodes", "frames"}``.
    """
    from mcap.writer import CompressionType, Writer

    if not (isinstance(steps, (int, np.integer)) and steps >= 1):
        raise ValueError(f"steps must be an int >= 1, got {steps!r}")
    if isinstance(persistence, bool) or not isinstance(persistence, (int, float)) or not 0 <= persistence < 1:
        raise ValueError(f"persistence must be a number in [0, 1), got {persistence!r}")
    cells = mp.legal_cells()
    episode_length = int(getattr(env.unwrapped, "episode_length", 0))
    fmt = {
        "format": FORMAT_VERSION,
        "behaviour": "uniform random over the 4 actions; restarts uniform over legal cells"
        + (f"; the previous action kept with probability {persistence}" if persistence else ""),
        "episode_length": episode_length,
        "frame_skip": mp.FRAME_SKIP,
        "start_frame": mp.START_FRAME,
        "log_period_ns": LOG_PERIOD_NS,
        "obs_size": mp.OBS_SIZE,
        "stack": mp.STACK,
        "n_pellets": mp.N_PELLETS,
    }
    half = LOG_PERIOD_NS // 2
    with atomic_path(path) as tmp, open(tmp, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library="uvfa")
        step_schema = writer.register_schema(
            name=STEP_SCHEMA_NAME, encoding="jsonschema", data=json.dumps(STEP_SCHEMA).encode()
        )
        frame_schema = writer.register_schema(
            name=FRAME_SCHEMA_NAME, encoding="jsonschema", data=json.dumps(FRAME_SCHEMA).encode()
        )
        step_channel = writer.register_channel(topic=STEP_TOPIC, message_encoding="json", schema_id=step_schema)
        frame_channel = writer.register_channel(topic=FRAME_TOPIC, message_encoding="json", schema_id=frame_schema)
        writer.add_metadata(FORMAT_METADATA, {k: json.dumps(v, sort_keys=True) for k, v in fmt.items()})
        writer.add_metadata("uvfa", {k: json.dumps(v, sort_keys=True) for k, v in metadata.items()})

        def log_frame(obs: np.ndarray, k: int, log_time: int) -> None:
            writer.add_message(
                channel_id=frame_channel,
                log_time=log_time,
                publish_time=log_time,
                sequence=k,
                data=_frame_message(obs[-1], log_time),
            )

        episode, k, info, done = -1, -1, None, True
        for t in tqdm(range(int(steps)), desc="generate", unit="step", disable=None, mininterval=1.0):
            t_ns = t * LOG_PERIOD_NS
            if done:
                episode += 1
                x, y = cells[rng.integers(len(cells))]
                obs, info = env.reset(options={"cell": (int(x), int(y))})
                k += 1
                log_frame(obs, k, t_ns)
            if done or not persistence or rng.random() >= persistence:
                action = int(rng.integers(len(mp.ACTIONS)))
            obs, reward, terminated, truncated, next_info = env.step(action)
            record = {
                "t": t, "episode": episode, "step": info["step"], "action": action, "reward": float(reward),
                "x": info["x"], "y": info["y"], "cell": info["cell"], "lives": info["lives"],
                "next_x": next_info["x"], "next_y": next_info["y"], "next_cell": next_info["cell"],
                "next_lives": next_info["lives"], "frame": k, "next_frame": k + 1,
                "terminated": bool(terminated), "truncated": bool(truncated),
                "pellets_before": _pack_bits(info["pellets"]), "pellets_after": _pack_bits(next_info["pellets"]),
            }  # fmt: skip
            writer.add_message(
                channel_id=step_channel,
                log_time=t_ns,
                publish_time=t_ns,
                sequence=t,
                data=json.dumps(record, separators=(",", ":")).encode(),
            )
            k += 1
            log_frame(obs, k, t_ns + half)
            info, done = next_info, bool(terminated or truncated)
        writer.finish()
    return {"steps": int(steps), "episodes": episode + 1, "frames": k + 1}


@dataclass(frozen=True)
class Steps:
    """Logged steps: every field an (n,) array, named as in the ``/pacman/step`` messages.

    ``pellets_before`` and ``pellets_after`` are (n, 150) bool (pellets in s_t, s_{t+1}).
    """

    t: np.ndarray
    episode: np.ndarray
    step: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    x: np.ndarray
    y: np.ndarray
    cell: np.ndarray
    lives: np.ndarray
    next_x: np.ndarray
    next_y: np.ndarray
    next_cell: np.ndarray
    next_lives: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    frame: np.ndarray
    next_frame: np.ndarray
    pellets_before: np.ndarray
    pellets_after: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class Chunk(Steps):
    """A run of consecutive steps and the frames that rebuild their observations.

    frames: (m, 84, 84) uint8, frames ``frame_start`` .. ``frame_start + m - 1`` of the log:
    all of the steps' newest frames and the up to 3 before each within its episode.
    frame_first: (m,) int64, the index of the first frame of each frame's episode.
    """

    frames: np.ndarray
    frame_start: int
    frame_first: np.ndarray

    @property
    def new_frames(self) -> np.ndarray:
        """(n, 84, 84) uint8: the frame each step produced (s_{t+1}'s newest)."""
        return self.frames[self.next_frame - self.frame_start]

    def observations(self, index: np.ndarray | None = None) -> np.ndarray:
        """(n, 4, 84, 84) uint8: s_t's stacked observation for the steps ``index`` (positions in this chunk; all when None)."""
        index = np.arange(len(self)) if index is None else np.asarray(index)
        return stack_observations(
            self.frames, self.frame_first - self.frame_start, self.frame[index] - self.frame_start
        )

    def next_observations(self, index: np.ndarray | None = None) -> np.ndarray:
        """(n, 4, 84, 84) uint8: s_{t+1}'s stacked observation for the steps ``index`` (all when None)."""
        index = np.arange(len(self)) if index is None else np.asarray(index)
        return stack_observations(
            self.frames, self.frame_first - self.frame_start, self.next_frame[index] - self.frame_start
        )


def stack_observations(frames: np.ndarray, frame_first: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(n, 4, 84, 84) uint8: the stacks whose newest frame is ``frames[index]``.

    frames: (F, 84, 84) uint8; frame_first: (F,) int, position in ``frames`` of the first frame
    of each frame's episode (may be negative when that frame is not in ``frames``, as long as
    the 3 frames before each indexed one are); index: (n,) int. Stack = frames
    max(i - 3, first_i) .. i, oldest first (the env's restart fill, module doc).
    """
    index = np.asarray(index, dtype=np.int64)
    idx = np.maximum(index[:, None] + np.arange(1 - mp.STACK, 1), np.asarray(frame_first)[index][:, None])
    return frames[idx]


def _columns(records: list[dict], path: Path) -> dict:
    try:
        cols = {name: np.array([r[name] for r in records], dtype=np.int64) for name in _INT_FIELDS}
        for name in _BOOL_FIELDS:
            values = [r[name] for r in records]
            if not all(isinstance(v, bool) for v in values):
                raise TypeError(f"{name} must be true or false")
            cols[name] = np.array(values, dtype=bool)
        cols["reward"] = np.array([r["reward"] for r in records], dtype=np.float64)
        for name in _BITMAP_FIELDS:
            values = [r[name] for r in records]
            if not all(isinstance(v, str) and len(v) == _BITMAP_HEX for v in values):
                raise ValueError(f"{name} must be {_BITMAP_HEX} hex digits")
            cols[name] = _unpack_bits(values)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: a message on {STEP_TOPIC} does not match {STEP_SCHEMA_NAME} ({exc!r})") from None
    return cols


def _decode_frame(data: bytes, path: Path, k: int) -> np.ndarray:
    try:
        msg = json.loads(data)
        if (msg["encoding"], msg["width"], msg["height"], msg["step"]) != (
            "mono8",
            mp.OBS_SIZE,
            mp.OBS_SIZE,
            mp.OBS_SIZE,
        ):
            raise ValueError("expected mono8 84 x 84")
        frame = np.frombuffer(base64.b64decode(msg["data"], validate=True), dtype=np.uint8)
        return frame.reshape(mp.OBS_SIZE, mp.OBS_SIZE)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(
            f"{path}: frame {k} on {FRAME_TOPIC} is not a mono8 84 x 84 {FRAME_SCHEMA_NAME} ({exc!r})"
        ) from None


def expected_counts(path: Path) -> dict[str, int]:
    """Message counts per topic from the summary; an InputError when there is none (truncated)."""
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    if summary is None or summary.statistics is None:
        raise InputError(f"{path}: MCAP file has no summary section (truncated?)")
    counts = {STEP_TOPIC: 0, FRAME_TOPIC: 0}
    for cid, n in summary.statistics.channel_message_counts.items():
        topic = summary.channels[cid].topic
        if topic in counts:
            counts[topic] += n
    return counts


def _iter(path: Path, chunk_size: int, with_frames: bool) -> Iterator[Steps]:
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    check_input_file(path)
    expected = expected_counts(path)
    schemas: dict[int, Schema] = {}
    topics: dict[int, str] = {}
    frames: list[np.ndarray] = []  # frames buf_start .. buf_start + len - 1
    firsts: list[int] = []
    buf_start, n_frames, episode_first, last_next_frame, last_done = 0, 0, 0, -1, True
    pending: list[dict] = []
    n_steps, fmt_ok, footer = 0, False, False

    def emit() -> Steps:
        cols = _columns(pending, path)
        if not with_frames:
            return Steps(**cols)
        hi = int(cols["next_frame"][-1]) + 1 - buf_start
        return Chunk(
            **cols,
            frames=np.stack(frames[:hi]),
            frame_start=buf_start,
            frame_first=np.array(firsts[:hi], dtype=np.int64),
        )

    with open(path, "rb") as stream:
        for record in StreamReader(stream, validate_crcs=True).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                want = {STEP_TOPIC: STEP_SCHEMA_NAME, FRAME_TOPIC: FRAME_SCHEMA_NAME}.get(record.topic)
                if want is not None:
                    schema = schemas.get(record.schema_id)
                    if schema is None or schema.name != want or record.message_encoding != "json":
                        raise InputError(f"{path}: topic {record.topic} does not carry JSON {want} messages")
                topics[record.id] = record.topic
            elif isinstance(record, Metadata) and record.name == FORMAT_METADATA:
                if record.metadata.get("format") != json.dumps(FORMAT_VERSION):
                    raise InputError(
                        f"{path}: Ms Pacman log format {record.metadata.get('format')}, expected {FORMAT_VERSION}"
                    )
                fmt_ok = True
            elif isinstance(record, Message):
                topic = topics.get(record.channel_id)
                if topic == FRAME_TOPIC:
                    if n_frames != last_next_frame:  # not the frame of the step before: a restart
                        if not last_done:
                            raise InputError(f"{path}: frame {n_frames} restarts an episode that did not end")
                        episode_first = n_frames
                    if with_frames:
                        frames.append(_decode_frame(record.data, path, n_frames))
                        firsts.append(episode_first)
                    n_frames += 1
                elif topic == STEP_TOPIC:
                    try:
                        rec = json.loads(record.data)
                        frame, next_frame, t = int(rec["frame"]), int(rec["next_frame"]), int(rec["t"])
                        done = rec["terminated"] is True or rec["truncated"] is True
                    except (KeyError, TypeError, ValueError) as exc:
                        raise InputError(
                            f"{path}: a message on {STEP_TOPIC} does not match {STEP_SCHEMA_NAME} ({exc!r})"
                        ) from None
                    if t != n_steps or frame != n_frames - 1 or next_frame != frame + 1:
                        raise InputError(
                            f"{path}: step {n_steps} is out of order (t {t}, frame {frame} after {n_frames} frames)"
                        )
                    if len(pending) == chunk_size:
                        yield emit()
                        pending = []
                        keep = max(episode_first, frame - (mp.STACK - 1))
                        del frames[: keep - buf_start], firsts[: keep - buf_start]
                        buf_start = keep
                    pending.append(rec)
                    n_steps += 1
                    last_next_frame, last_done = next_frame, done
            elif isinstance(record, Footer):
                footer = True
    if not footer or not fmt_ok:
        raise InputError(f"{path}: not a Ms Pacman experience log (no {FORMAT_METADATA} metadata or no footer)")
    if (n_steps, n_frames) != (expected[STEP_TOPIC], expected[FRAME_TOPIC]):
        raise InputError(
            f"{path}: read {n_steps} steps and {n_frames} frames but the summary counts {expected[STEP_TOPIC]} and {expected[FRAME_TOPIC]}"
        )
    if n_steps == 0:
        raise InputError(f"{path}: no messages on {STEP_TOPIC}")
    if pending:
        if int(pending[-1]["next_frame"]) != n_frames - 1:
            raise InputError(f"{path}: the last step's frame is missing")
        yield emit()


def _guard(path: Path, gen: Iterator[Steps]) -> Iterator[Steps]:
    try:
        yield from gen
    except InputError:
        raise
    except Exception as exc:  # the mcap reader raises many kinds (McapError, EndOfFile, struct.error, zstd errors...)
        raise InputError(
            f"{path}: not a readable MCAP file, truncated or corrupt ({type(exc).__name__}: {exc})"
        ) from None


def iter_chunks(path: str | Path, chunk_size: int = 4096) -> Iterator[Chunk]:
    """Stream a log written by :func:`generate` as :class:`Chunk` s of ``chunk_size`` steps (the last may be shorter).

    Memory is bounded by the chunk (and one MCAP chunk of the file), not the file. An
    :class:`InputError` names the file when it is missing, truncated, corrupt (CRCs are
    checked) or not of this schema; it can come after earlier chunks were yielded.
    """
    if not (isinstance(chunk_size, (int, np.integer)) and not isinstance(chunk_size, bool) and chunk_size >= 1):
        raise ValueError(f"chunk_size must be an int >= 1, got {chunk_size!r}")
    path = Path(path)
    return _guard(path, _iter(path, int(chunk_size), with_frames=True))


def read_index(path: str | Path) -> Steps:
    """Every logged step, without frames (about 0.4 kB a step in memory); errors as :func:`iter_chunks`."""
    path = Path(path)
    parts = list(_guard(path, _iter(path, 1 << 16, with_frames=False)))
    return Steps(**{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Steps)})


def read_metadata(path: str | Path) -> dict:
    """The ``uvfa`` metadata record of a log (values JSON-decoded)."""
    from mcap.reader import make_reader

    path = Path(path)
    check_input_file(path)
    try:
        with open(path, "rb") as stream:
            for record in make_reader(stream).iter_metadata():
                if record.name == "uvfa":
                    return {k: json.loads(v) for k, v in record.metadata.items()}
    except Exception as exc:
        raise InputError(
            f"{path}: not a readable MCAP file, truncated or corrupt ({type(exc).__name__}: {exc})"
        ) from None
    raise InputError(f"{path}: no uvfa metadata record")
