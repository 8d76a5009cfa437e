"""The behaviour policy's history (Algorithm 1, lines 2-5) and its MCAP log.

One MCAP message per transition on topic ``/transitions``, JSON-encoded with a JSON
schema (``uvfa.Transition``), zstd-compressed chunks, and ``log_time`` =
``publish_time`` = t * LOG_PERIOD_NS so the file's bytes depend only on the data.
Fields:

    t           int    time index of the transition, 0 .. b1 - 1
    episode     int    episode index (an episode lasts ``episode_length`` steps)
    state       int    s_t, the free cell numbered row-major
    room        int    room of s_t (LavaWorld; 0 in one-room gridworlds)
    row, col    int    grid cell of s_t
    action      int    a_t: 0 up, 1 right, 2 down, 3 left
    next_state  int    s_{t+1}
    next_room, next_row, next_col int  room and grid cell of s_{t+1}
    reward      float  external reward (0 in the gridworlds; the pseudo-rewards R_g are per goal)
    discount    float  gamma_ext(s_{t+1}), the external discount of the state entered
    state_discount float  gamma_ext(s_t), which the pseudo-reward R_g(s_t, a_t, s_{t+1}) tests against 0
    observation, next_observation  string  (when logged) the pixel observations of s_t and s_{t+1}:
                base64 of ``numpy.packbits`` of the (H, W, C) 0/1 uint8 array in C order; H, W and
                the channel names are in the ``/transitions`` channel metadata
                (``observation_shape`` "H,W,C", ``observation_channels``)

With observations, a second topic ``/observation`` carries the observation of s_t as a
``foxglove.RawImage`` (JSON, ``rgb8``, one pixel per cell: agent blue, lava red, empty white,
door green, wall dark grey) at the same log_time, so Foxglove's Image panel plays the history.
Readers never need the environment: :func:`read_mcap` rebuilds the observations from the log.
"""

from __future__ import annotations

import base64
import json
import os
import struct
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from tqdm import tqdm

from uvfa.core.errors import ConfigError, InputError
from uvfa.core.mdp import TabularMDP
from uvfa.data.io import atomic_path, check_input_file

TOPIC = "/transitions"
IMAGE_TOPIC = "/observation"
SCHEMA_NAME = "uvfa.Transition"
IMAGE_SCHEMA_NAME = "foxglove.RawImage"
LOG_PERIOD_NS = 100_000_000  # 10 transitions per second of log time

_INT_FIELDS = (
    "t",
    "episode",
    "state",
    "room",
    "row",
    "col",
    "action",
    "next_state",
    "next_room",
    "next_row",
    "next_col",
)
_FLOAT_FIELDS = ("reward", "discount", "state_discount")

TRANSITION_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": SCHEMA_NAME,
    "description": "One transition (s_t, a_t, gamma_ext, s_{t+1}) of the behaviour policy's history (Algorithm 1, line 4).",
    "type": "object",
    "properties": {
        "t": {"type": "integer", "description": "time index"},
        "episode": {"type": "integer", "description": "episode index"},
        "state": {"type": "integer", "description": "s_t, free cells numbered row-major"},
        "room": {"type": "integer", "description": "room of s_t (0 in one-room worlds)"},
        "row": {"type": "integer", "description": "row of s_t"},
        "col": {"type": "integer", "description": "column of s_t"},
        "action": {"type": "integer", "description": "a_t: 0 up, 1 right, 2 down, 3 left"},
        "next_state": {"type": "integer", "description": "s_{t+1}"},
        "next_room": {"type": "integer", "description": "room of s_{t+1}"},
        "next_row": {"type": "integer", "description": "row of s_{t+1}"},
        "next_col": {"type": "integer", "description": "column of s_{t+1}"},
        "reward": {"type": "number", "description": "external reward"},
        "discount": {"type": "number", "description": "gamma_ext(s_{t+1})"},
        "state_discount": {"type": "number", "description": "gamma_ext(s_t)"},
        "observation": {
            "type": "string",
            "contentEncoding": "base64",
            "description": "pixel observation of s_t: numpy.packbits of the (H, W, C) 0/1 array (shape in the channel metadata)",
        },
        "next_observation": {
            "type": "string",
            "contentEncoding": "base64",
            "description": "pixel observation of s_{t+1}, encoded as observation",
        },
    },
    "required": list(_INT_FIELDS + _FLOAT_FIELDS),
}

# foxglove.RawImage as JSON schema (foxglove/schemas, schemas/jsonschema/RawImage.json).
IMAGE_SCHEMA = {
    "title": IMAGE_SCHEMA_NAME,
    "description": "A raw image",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "title": "Time",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
        },
        "frame_id": {"type": "string"},
        "width": {"type": "integer", "minimum": 0},
        "height": {"type": "integer", "minimum": 0},
        "encoding": {"type": "string"},
        "step": {"type": "integer", "minimum": 0},
        "data": {"type": "string", "contentEncoding": "base64"},
    },
}

#: rgb8 colour of each observation channel in the /observation images (walls: all channels 0).
CHANNEL_COLOURS = {"agent": (30, 90, 255), "lava": (230, 40, 20), "empty": (255, 255, 255), "door": (40, 180, 60)}
WALL_COLOUR = (40, 40, 40)


def observation_image(observations: np.ndarray, channels: tuple[str, ...]) -> np.ndarray:
    """(..., H, W, C) one-hot pixels -> (..., H, W, 3) uint8 rgb8 colours of :data:`CHANNEL_COLOURS`."""
    palette = np.array([CHANNEL_COLOURS.get(c, (128, 128, 128)) for c in channels] + [WALL_COLOUR], dtype=np.uint8)
    code = np.where(observations.any(axis=-1), observations.argmax(axis=-1), len(channels))
    return palette[code]


def _pack(observations: np.ndarray) -> list[str]:
    packed = np.packbits(observations.reshape(len(observations), -1).astype(np.uint8), axis=1)
    return [base64.b64encode(row).decode("ascii") for row in packed]


def _unpack(strings: list[str], shape: tuple[int, ...], path) -> np.ndarray:
    size = int(np.prod(shape))
    try:
        raw = b"".join(base64.b64decode(x, validate=True) for x in strings)
    except (ValueError, TypeError) as exc:
        raise InputError(f"{path}: an observation is not valid base64 ({exc})") from None
    n_bytes = (size + 7) // 8
    if len(raw) != n_bytes * len(strings):
        raise InputError(f"{path}: observations do not match observation_shape {shape}")
    bits = np.unpackbits(np.frombuffer(raw, dtype=np.uint8).reshape(len(strings), n_bytes), axis=1, count=size)
    return bits.reshape(len(strings), *shape)


@dataclass(frozen=True)
class History:
    """A transition history: each field a (T,) array, named as in the MCAP messages."""

    t: np.ndarray
    episode: np.ndarray
    state: np.ndarray
    row: np.ndarray
    col: np.ndarray
    action: np.ndarray
    next_state: np.ndarray
    next_row: np.ndarray
    next_col: np.ndarray
    reward: np.ndarray
    discount: np.ndarray
    state_discount: np.ndarray
    room: np.ndarray | None = None
    next_room: np.ndarray | None = None
    observation: np.ndarray | None = None  # (T, H, W, C) uint8 0/1 pixels of s_t, when logged
    next_observation: np.ndarray | None = None  # (T, H, W, C) of s_{t+1}
    channels: tuple[str, ...] = ()  # observation channel names
    # achieved(s_{t+1}), the goal the next state achieves (goals as sets of states, uvfa.core.goals); None: goals are
    # states, and it is next_state itself. Derived from the world (with_goals), not logged.
    next_goal: np.ndarray | None = None

    def __post_init__(self) -> None:
        # Gridworlds have one room: room and next_room default to 0.
        for name in ("room", "next_room"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros_like(np.asarray(self.t, dtype=np.int64)))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def next_achieved(self) -> np.ndarray:
        """(T,) achieved(s_{t+1}): what the pseudo-reward compares with the goal (next_state where goals are states)."""
        return self.next_state if self.next_goal is None else self.next_goal


def random_walk(
    mdp: TabularMDP, layout, steps: int, episode_length: int, rng: np.random.Generator, stepper=None
) -> History:
    """b1 = ``steps`` transitions of the uniform random behaviour policy (Algorithm 1, lines 3-5).

    Each episode starts at a state drawn uniformly among the non-terminal ones (gamma_ext != 0) and
    lasts ``episode_length`` steps, or ends earlier on entering an externally terminal state.
    ``layout`` is a gridworld Layout (cells (S, 2) row, col) or a LavaLayout (cells (S, 3) room, row, col).
    ``stepper``: None steps ``mdp.next_state``; else an object with ``restart(s)`` and ``step(a) -> s'`` that steps
    a real env (uvfa.envs.gym_world.env_walk), with the same draws.
    """
    actions = rng.integers(mdp.n_actions, size=steps)
    candidates = np.flatnonzero(mdp.gamma_ext != 0)
    if len(candidates) == 0:
        raise ValueError("every state is terminal (gamma_ext = 0): there is nowhere to start an episode")
    n_episodes_max = steps  # an upper bound: one restart draw per possible episode
    starts = candidates[rng.integers(len(candidates), size=n_episodes_max)]
    state = np.empty(steps, dtype=np.int64)
    episode = np.empty(steps, dtype=np.int64)
    nxt_table = mdp.next_state.tolist()
    gamma = mdp.gamma_ext.tolist()
    act = actions.tolist()
    ep, k, s = 0, 0, int(starts[0])
    if stepper is not None:
        stepper.restart(s)
    for t in tqdm(range(steps), desc="generate", unit="step", disable=None, mininterval=1.0):
        if k == episode_length:
            ep, k = ep + 1, 0
            s = int(starts[ep])
            if stepper is not None:
                stepper.restart(s)
        state[t] = s
        episode[t] = ep
        s = nxt_table[s][act[t]] if stepper is None else stepper.step(act[t])
        k += 1
        if gamma[s] == 0.0:
            k = episode_length  # externally terminal: restart next step
    next_state = mdp.next_state[state, actions]
    cells = np.asarray(layout.cells)
    rooms = cells[:, 0] if cells.shape[1] == 3 else np.zeros(len(cells), dtype=np.int64)
    cells = cells[:, -2:]
    return History(
        t=np.arange(steps, dtype=np.int64),
        episode=episode,
        state=state,
        room=rooms[state],
        row=cells[state, 0],
        col=cells[state, 1],
        action=actions.astype(np.int64),
        next_state=next_state,
        next_room=rooms[next_state],
        next_row=cells[next_state, 0],
        next_col=cells[next_state, 1],
        reward=np.zeros(steps, dtype=np.float64),
        discount=mdp.gamma_ext[next_state].astype(np.float64),
        state_discount=mdp.gamma_ext[state].astype(np.float64),
    )


def env_walk(cfg, steps: int, episode_length: int, rng: np.random.Generator):
    """The uniform random behaviour policy's history (Algorithm 1, lines 2-5) stepped on the real env.

    ``cfg``: the ``env`` config of a gym world (uvfa.envs.gym_world). The draws and the episode rule are
    :func:`random_walk`'s (restarts at a uniformly drawn
    non-terminal state, here by restoring the copy of the env standing in it; an episode ends after
    ``episode_length`` steps or on entering a terminal state); each step's state index is the index of its key.
    Returns the History. A step that reaches another state than the enumeration's model is a ConfigError
    (the env is not deterministic).
    """
    import copy

    from uvfa.envs.gym_enum import KEY_BUILTINS, resolve_function
    from uvfa.envs.gym_world import cells_and_terrain, enumerate_env, gym_mdp

    enum, walls = enumerate_env(cfg, keep_copies=True)
    cells, _ = cells_and_terrain(enum, walls)
    world_mdp = gym_mdp(enum, cfg.gamma)
    key_fn = resolve_function(cfg.state_key, "env.state_key", KEY_BUILTINS)
    index = {k: i for i, k in enumerate(enum.keys)}
    kept = tuple(cfg.actions) or tuple(range(world_mdp.n_actions))

    class RealEnv:
        """random_walk's stepper: the live env, restored from a copy at each restart."""

        def restart(self, s: int) -> None:
            self.env = copy.deepcopy(enum.copies[s])
            self.s = s

        def step(self, a: int) -> int:
            self.env.step(kept[a])
            key = key_fn(self.env.unwrapped)
            s_next = index.get(key, -1)
            if s_next != world_mdp.next_state[self.s, a]:
                raise ConfigError(
                    f"env.id: {cfg.id!r} is not deterministic: state {self.s} action {a} reached key {key!r}, "
                    f"not the enumerated state {int(world_mdp.next_state[self.s, a])}"
                )
            self.s = s_next
            return s_next

    layout = type("Cells", (), {"cells": cells})()
    return random_walk(world_mdp, layout, steps, episode_length, rng, stepper=RealEnv())


def with_observations(history: History, observations: np.ndarray, channels: tuple[str, ...]) -> History:
    """``history`` with the observations of s_t and s_{t+1} looked up in ``observations`` (S, H, W, C)."""
    return replace(
        history,
        observation=observations[history.state],
        next_observation=observations[history.next_state],
        channels=tuple(channels),
    )


def with_goals(history: History, achieved: np.ndarray | None) -> History:
    """``history`` with the achieved goal of each s_{t+1} looked up in ``achieved`` (S,) (a world's
    ``mdp.achieved``); None leaves goals as states."""
    if achieved is None:
        return history
    return replace(history, next_goal=np.asarray(achieved, dtype=np.int64)[history.next_state])


def _json_floats(values: list[float]) -> list[str]:
    """json.dumps of each float, character for character: float.__repr__ is what json writes for a finite float
    (a third of the cost of json.dumps per value); NaN and infinities go through json.dumps."""
    if np.isfinite(np.asarray(values, dtype=np.float64)).all():
        return list(map(float.__repr__, values))
    return [json.dumps(x) for x in values]


def write_mcap(path: str | Path, history: History, metadata: Mapping[str, Any]) -> None:
    """Write ``history`` to ``path`` as MCAP (see module doc); ``metadata`` goes in a ``uvfa`` metadata record.

    When ``history.observation`` is set, each message carries the observations and the
    ``/observation`` topic the images.
    """
    from mcap.writer import CompressionType, Writer

    ints = {name: np.asarray(getattr(history, name), dtype=np.int64).tolist() for name in _INT_FIELDS}
    floats = {name: np.asarray(getattr(history, name), dtype=np.float64).tolist() for name in _FLOAT_FIELDS}
    has_obs = history.observation is not None
    if has_obs:
        obs, nxt = np.asarray(history.observation), np.asarray(history.next_observation)
        if (
            obs.ndim != 4
            or obs.shape != nxt.shape
            or len(obs) != len(history)
            or obs.shape[-1] != len(history.channels)
        ):
            raise ValueError("observation and next_observation must be (T, H, W, C) with C channel names")
        obs_strings, next_strings = _pack(obs), _pack(nxt)
        images = observation_image(obs, history.channels)
        height, width = int(obs.shape[1]), int(obs.shape[2])
        image_strings = [base64.b64encode(img.tobytes()).decode("ascii") for img in images]
    with atomic_path(path) as tmp, open(tmp, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library="uvfa")
        schema_id = writer.register_schema(
            name=SCHEMA_NAME, encoding="jsonschema", data=json.dumps(TRANSITION_SCHEMA).encode()
        )
        channel_meta = {}
        if has_obs:
            channel_meta = {
                "observation_shape": ",".join(str(d) for d in obs.shape[1:]),
                "observation_channels": ",".join(history.channels),
            }
        channel_id = writer.register_channel(
            topic=TOPIC, message_encoding="json", schema_id=schema_id, metadata=channel_meta
        )
        if has_obs:
            image_schema = writer.register_schema(
                name=IMAGE_SCHEMA_NAME, encoding="jsonschema", data=json.dumps(IMAGE_SCHEMA).encode()
            )
            image_channel = writer.register_channel(topic=IMAGE_TOPIC, message_encoding="json", schema_id=image_schema)
        writer.add_metadata("uvfa", {k: json.dumps(v, sort_keys=True) for k, v in metadata.items()})
        # Messages are formatted from templates: json.dumps per message costs as much as the MCAP writer.
        keys = _INT_FIELDS + _FLOAT_FIELDS + (("observation", "next_observation") if has_obs else ())
        template = "{{" + ",".join(f'"{k}":{{}}' for k in keys) + "}}"
        values = [ints[k] for k in _INT_FIELDS] + [_json_floats(floats[k]) for k in _FLOAT_FIELDS]
        if has_obs:
            values += [[f'"{x}"' for x in obs_strings], [f'"{x}"' for x in next_strings]]
            image_template = (
                '{{"timestamp":{{"sec":{},"nsec":{}}},"frame_id":"room","width":%d,"height":%d,'
                '"encoding":"rgb8","step":%d,"data":"{}"}}' % (width, height, 3 * width)
            )
        rows = zip(*values)
        for i, row in enumerate(
            tqdm(rows, total=len(history), desc="write mcap", unit="msg", disable=None, mininterval=1.0)
        ):
            t_ns = ints["t"][i] * LOG_PERIOD_NS
            writer.add_message(
                channel_id=channel_id, log_time=t_ns, publish_time=t_ns, sequence=i, data=template.format(*row).encode()
            )
            if has_obs:
                image = image_template.format(t_ns // 1_000_000_000, t_ns % 1_000_000_000, image_strings[i])
                writer.add_message(
                    channel_id=image_channel, log_time=t_ns, publish_time=t_ns, sequence=i, data=image.encode()
                )
        writer.finish()


_RECORD_HEAD = struct.Struct("<BQ")  # an MCAP record: opcode, length of the body
_FOOTER = struct.Struct("<QQI")  # the Footer's body: summary_start, summary_offset_start, summary_crc
_MAGIC_SIZE = 8
_CHANNEL_ID = struct.Struct("<H")  # a Message body: channel_id, sequence (4), log_time (8), publish_time (8), data
_MESSAGE_OPCODE, _MESSAGE_HEAD, _CHUNK_OPCODE = 0x05, 22, 0x06


def _topic_payloads(stream, summary, channel_ids: set[int]) -> list[bytes]:
    """The data of every Message record on ``channel_ids``, chunk by chunk in file order (the writer's t order).

    The chunks are found through the summary's chunk index, read by mcap's ``Chunk.read`` and decompressed by its
    ``get_chunk_data_stream``, which checks each chunk's CRC of its uncompressed records (a flipped bit in the zstd
    data may decompress without error into other numbers); their Message records are cut out by offset here. The
    reader's ``iter_messages`` (record objects, the message indexes, a log-time heap) costs about 50 us a message,
    10^2 s for a 2 x 10^6-transition log. Messages outside chunks are not read (this module's writer chunks every
    message; the caller's count against the summary's statistics catches any other file)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk
    from mcap.stream_reader import get_chunk_data_stream

    out: list[bytes] = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        stream.seek(index.chunk_start_offset)
        opcode, _ = _RECORD_HEAD.unpack(stream.read(_RECORD_HEAD.size))
        if opcode != _CHUNK_OPCODE:
            raise ValueError(f"the chunk index points at a record of opcode {opcode:#x}, not a chunk")
        data_stream, size = get_chunk_data_stream(Chunk.read(ReadDataStream(stream)), validate_crc=True)
        data = data_stream.read(size)
        offset = 0
        while offset < size:
            opcode, length = _RECORD_HEAD.unpack_from(data, offset)
            offset += _RECORD_HEAD.size
            if opcode == _MESSAGE_OPCODE and _CHANNEL_ID.unpack_from(data, offset)[0] in channel_ids:
                out.append(data[offset + _MESSAGE_HEAD : offset + length])
            offset += length
    return out


def _check_summary_crc(stream) -> None:
    """A ValueError unless the Footer's summary CRC (when not 0) matches the summary section: the CRC32 of every byte
    from the summary's start through the Footer's summary_offset_start field (MCAP specification, Footer). The
    channels' metadata (observation shape, channel names) and the message counts live there, outside any chunk."""
    stream.seek(0, os.SEEK_END)
    footer_body = stream.tell() - _MAGIC_SIZE - _FOOTER.size
    stream.seek(footer_body)
    summary_start, _, crc = _FOOTER.unpack(stream.read(_FOOTER.size))
    if crc == 0:
        return
    covered = footer_body + _FOOTER.size - 4  # up to the summary_crc field itself
    if not 0 < summary_start < covered:
        raise ValueError(f"the footer's summary start {summary_start} lies outside the file")
    stream.seek(summary_start)
    if zlib.crc32(stream.read(covered - summary_start)) != crc:
        raise ValueError("the summary section does not match the footer's CRC")


def read_mcap(path: str | Path) -> History:
    """Read a history written by :func:`write_mcap` (observations too, when logged).

    An :class:`InputError` names the file on any fault. The summary section's CRC and each chunk's are checked, so a
    flipped bit anywhere that the history is read from is an error, not other numbers.
    """
    from mcap.reader import make_reader

    path = Path(path)
    check_input_file(path)
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            if summary is None:
                raise InputError(f"{path}: MCAP file has no summary section (truncated?)")
            _check_summary_crc(stream)
            channels = [c for c in summary.channels.values() if c.topic == TOPIC]
            expected = sum(
                n
                for cid, n in (summary.statistics.channel_message_counts if summary.statistics else {}).items()
                if summary.channels[cid].topic == TOPIC
            )
            payloads = _topic_payloads(stream, summary, {c.id for c in channels})
    except InputError:
        raise
    except Exception as exc:  # the mcap reader raises many kinds (McapError, struct.error, zstd errors...)
        raise InputError(
            f"{path}: not a readable MCAP file, truncated or corrupt ({type(exc).__name__}: {exc})"
        ) from None
    if not payloads:
        raise InputError(f"{path}: no messages on topic {TOPIC}")
    if len(payloads) != expected:
        raise InputError(f"{path}: {len(payloads)} messages on {TOPIC} but the summary counts {expected}")
    channel_meta = dict(channels[0].metadata) if channels else {}
    try:
        records = json.loads(b"[" + b",".join(payloads) + b"]")
        columns = {name: np.array([r[name] for r in records], dtype=np.int64) for name in _INT_FIELDS}
        columns.update({name: np.array([r[name] for r in records], dtype=np.float64) for name in _FLOAT_FIELDS})
        if "observation_shape" in channel_meta:
            shape = tuple(int(d) for d in channel_meta["observation_shape"].split(","))
            names = tuple(channel_meta.get("observation_channels", "").split(","))
            if len(shape) != 3 or len(names) != shape[2]:
                raise InputError(f"{path}: observation_shape and observation_channels of {TOPIC} disagree")
            columns["observation"] = _unpack([r["observation"] for r in records], shape, path)
            columns["next_observation"] = _unpack([r["next_observation"] for r in records], shape, path)
            columns["channels"] = names
    except InputError:
        raise
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: a message on {TOPIC} does not match {SCHEMA_NAME} ({exc!r})") from None
    history = History(**columns)
    if not np.array_equal(history.t, np.arange(len(history))):
        raise InputError(f"{path}: transitions are not numbered t = 0 .. {len(history) - 1} in order")
    return history
