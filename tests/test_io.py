"""Atomic, deterministic Parquet / JSON / CSV output and checked input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from uvfa.core.errors import InputError
from uvfa.data.io import (
    atomic_path,
    provenance,
    read_json,
    read_parquet,
    read_parquet_metadata,
    sha256,
    write_csv,
    write_json,
    write_parquet,
)

COLUMNS = {
    "t": np.arange(50, dtype=np.int64),
    "goal": np.arange(50, dtype=np.int64) % 7,
    "value": np.linspace(-1.0, 2.0, 50),
}
DESCRIPTIONS = {"t": "time index", "goal": "goal state", "value": "Q_g(s_t, a_t)"}


@pytest.fixture
def parquet_file(tmp_path):
    inp = tmp_path / "input.bin"
    inp.write_bytes(b"abc")
    meta = provenance("matrix", {"rank": 7, "gamma": 0.9}, [inp])
    path = tmp_path / "out" / "m.parquet"  # parent directory is created
    write_parquet(path, COLUMNS, DESCRIPTIONS, meta)
    return path


def test_parquet_round_trip(parquet_file):
    frame = read_parquet(parquet_file, None)
    assert list(frame.columns) == ["t", "goal", "value"]
    for name, values in COLUMNS.items():
        np.testing.assert_array_equal(frame[name].to_numpy(), values)
        assert frame[name].dtype == values.dtype
    sub = read_parquet(parquet_file, ["value", "t"])
    assert list(sub.columns) == ["value", "t"]
    np.testing.assert_array_equal(sub["value"].to_numpy(), COLUMNS["value"])


def test_parquet_metadata(parquet_file, tmp_path):
    meta = read_parquet_metadata(parquet_file)
    assert meta["stage"] == "matrix"
    assert meta["params"] == {"rank": 7, "gamma": 0.9}
    assert meta["columns"] == DESCRIPTIONS
    inp = tmp_path / "input.bin"
    # sha256 of b"abc"
    assert meta["inputs"] == {str(inp): "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"}


def test_parquet_deterministic_bytes(tmp_path):
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    meta = {"stage": "s", "params": {"x": 1}}
    write_parquet(a, COLUMNS, DESCRIPTIONS, meta)
    write_parquet(b, dict(COLUMNS), dict(DESCRIPTIONS), dict(meta))
    assert a.read_bytes() == b.read_bytes()
    assert sha256(a) == sha256(b)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.parquet", "b.parquet"]


def test_write_parquet_needs_descriptions(tmp_path):
    path = tmp_path / "x.parquet"
    with pytest.raises(ValueError, match="value"):
        write_parquet(path, COLUMNS, {"t": "a", "goal": "b"}, {})
    assert not path.exists()


def test_read_parquet_missing_file(tmp_path):
    path = tmp_path / "absent.parquet"
    with pytest.raises(InputError, match="missing input file") as info:
        read_parquet(path, None)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("keep", [0, 4, 0.5, -1, -8])
def test_read_parquet_truncated(tmp_path, parquet_file, keep):
    data = parquet_file.read_bytes()
    n = int(len(data) * keep) if isinstance(keep, float) else (keep if keep >= 0 else len(data) + keep)
    path = tmp_path / "cut.parquet"
    path.write_bytes(data[:n])
    with pytest.raises(InputError) as info:
        read_parquet(path, None)
    assert str(path) in str(info.value)
    with pytest.raises(InputError) as info:
        read_parquet_metadata(path)
    assert str(path) in str(info.value)


def test_read_parquet_garbage(tmp_path):
    path = tmp_path / "garbage.parquet"
    path.write_bytes(b"PAR1" + b"\x13" * 200 + b"PAR1")
    with pytest.raises(InputError, match="not a readable Parquet file") as info:
        read_parquet(path, ["t"])
    assert str(path) in str(info.value)
    path.write_text("t,goal\n1,2\n")
    with pytest.raises(InputError) as info:
        read_parquet(path, None)
    assert str(path) in str(info.value)


def test_read_parquet_missing_column(parquet_file):
    with pytest.raises(InputError, match="missing column\\(s\\) state, action") as info:
        read_parquet(parquet_file, ["t", "state", "action"])
    assert str(parquet_file) in str(info.value)
    assert "found t, goal, value" in str(info.value)


def test_read_parquet_metadata_missing_record(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = tmp_path / "plain.parquet"
    pq.write_table(pa.table({"a": [1, 2]}), path)
    with pytest.raises(InputError, match="no readable uvfa metadata") as info:
        read_parquet_metadata(path)
    assert str(path) in str(info.value)
    with pytest.raises(InputError, match=str(tmp_path / "absent.parquet")):
        read_parquet_metadata(tmp_path / "absent.parquet")


# --------------------------------------------------------------------------- atomic_path


def test_atomic_path_success(tmp_path):
    target = tmp_path / "sub" / "file.txt"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp != target
        tmp.write_text("hello")
        assert not target.exists()
    assert target.read_text() == "hello"
    assert [p.name for p in target.parent.iterdir()] == ["file.txt"]
    assert (target.stat().st_mode & 0o777) == 0o644


def test_atomic_path_failure_leaves_nothing(tmp_path):
    target = tmp_path / "file.txt"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target) as tmp:
            tmp.write_text("partial")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_atomic_path_failure_keeps_old_file(tmp_path):
    target = tmp_path / "file.txt"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_text("new")
            raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["file.txt"]


def test_write_parquet_failure_leaves_nothing(tmp_path):
    path = tmp_path / "bad.parquet"
    with pytest.raises(Exception):
        # unequal column lengths: pyarrow refuses the table
        write_parquet(path, {"a": np.arange(3), "b": np.arange(4)}, {"a": "", "b": ""}, {})
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- JSON / CSV


def test_json_round_trip_and_format(tmp_path):
    path = tmp_path / "m.json"
    obj = {"b": [1, 2.5], "a": {"y": None, "x": "s"}}
    write_json(path, obj)
    assert read_json(path) == obj
    text = path.read_text()
    assert text == json.dumps(obj, indent=2, sort_keys=True) + "\n"
    assert text.index('"a"') < text.index('"b"')


def test_read_json_errors(tmp_path):
    with pytest.raises(InputError, match=str(tmp_path / "none.json")):
        read_json(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match=str(bad)):
        read_json(bad)


def test_write_csv(tmp_path):
    path = tmp_path / "f.csv"
    write_csv(path, pd.DataFrame({"a": [1, 2], "b": [0.1, 1 / 3]}))
    assert path.read_text() == "a,b\n1,0.1\n2,0.3333333333\n"
