"""Atomic, deterministic file output and checked input (Parquet, JSON, CSV).

Every writer writes to a temporary file beside the target and renames it into place,
so an interrupted stage leaves no half-written file. Parquet files carry provenance
(stage, params, sha256 of inputs) and a description of each column in their
key-value metadata under the key ``uvfa``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from uvfa.core.errors import InputError, OutputError

METADATA_KEY = b"uvfa"


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it to ``path``, else remove it."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: cannot write the output, a folder of that name is in the way")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the output ({exc.strerror or exc})") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, path)
    except BaseException as exc:
        tmp_path.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(f"{path}: cannot write the output ({exc.strerror or exc})") from None
        raise


def sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def provenance(stage: str, params: Mapping[str, Any], inputs: Sequence[str | Path] = ()) -> dict:
    """Provenance record: the stage, its params and the sha256 of each input file."""
    return {
        "stage": stage,
        "params": dict(params),
        "inputs": {str(p): sha256(p) for p in inputs},
    }


def write_parquet(
    path: str | Path,
    columns: Mapping[str, np.ndarray],
    descriptions: Mapping[str, str],
    meta: Mapping[str, Any],
) -> None:
    """Write columns (equal-length 1-D arrays) as Parquet with ``meta`` and column descriptions."""
    missing = set(columns) - set(descriptions)
    if missing:
        raise ValueError(f"columns without a description: {sorted(missing)}")
    table = pa.table({name: pa.array(np.asarray(values)) for name, values in columns.items()})
    record = {**meta, "columns": {name: descriptions[name] for name in columns}}
    table = table.replace_schema_metadata({METADATA_KEY: json.dumps(record, sort_keys=True).encode()})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def check_input_file(path: str | Path) -> None:
    """An InputError naming ``path`` unless it is an existing file."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected an input file")
    if not path.is_file():
        raise InputError(f"{path}: missing input file (run the stage that writes it: dvc repro)")


def read_parquet(path: str | Path, columns: Sequence[str] | None) -> pd.DataFrame:
    """Read the named columns (all when None) of a Parquet file; an :class:`InputError` names the file on any fault."""
    path = Path(path)
    check_input_file(path)
    try:  # decoding goes on after read_table: a column name or string of invalid UTF-8 raises UnicodeDecodeError there
        table = pq.read_table(path)
        if columns is not None:
            found = table.column_names
            absent = [c for c in columns if c not in found]
            if absent:
                raise InputError(f"{path}: missing column(s) {', '.join(absent)}; found {', '.join(found)}")
            table = table.select(list(columns))
        return table.to_pandas()
    except (pa.ArrowException, OSError, ValueError, KeyError) as exc:
        raise InputError(f"{path}: not a readable Parquet file, truncated or corrupt ({exc})") from None


def read_parquet_metadata(path: str | Path) -> dict:
    """The ``uvfa`` metadata record of a Parquet file written by :func:`write_parquet` (a JSON object, as a dict)."""
    path = Path(path)
    try:
        raw = pq.read_schema(path).metadata or {}
        record = json.loads(raw[METADATA_KEY])
    except (pa.ArrowException, OSError, KeyError, ValueError) as exc:
        raise InputError(f"{path}: no readable uvfa metadata ({exc})") from None
    if not isinstance(record, dict):
        raise InputError(f"{path}: no readable uvfa metadata (a JSON {type(record).__name__}, not an object)")
    return record


def write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as indented, key-sorted JSON."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def read_json(path: str | Path) -> Any:
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: missing input file (run the stage that writes it: dvc repro)") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not readable JSON ({exc})") from None


def write_csv(path: str | Path, frame: pd.DataFrame) -> None:
    """Write a DataFrame as CSV without its index; floats in repr precision."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False, float_format="%.10g", lineterminator="\n")


def read_csvs(paths: Sequence[str | Path]) -> pd.DataFrame:
    """The CSVs ``paths`` (the cells of a sweep, say) read and concatenated in order, with a fresh index; an
    InputError names a file that is not a readable CSV."""
    frames = []
    for path in paths:
        try:
            frames.append(pd.read_csv(path))
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not a readable cell CSV ({exc})") from None
    return pd.concat(frames, ignore_index=True)
