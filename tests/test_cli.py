"""The ``uvfa`` command lists the registered environments and the sweeps."""

from __future__ import annotations

import pytest

from uvfa.cli import main


def test_envs_lists_every_registered_world(capsys):
    assert main(["envs"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    ids = [line.split("\t")[0] for line in lines]
    assert "uvfa/FourRooms-v0" in ids and "uvfa/LavaWorld-1x7-v0" in ids
    assert ids == sorted(ids) and all(i.startswith("uvfa/") for i in ids)
    assert all("action Discrete(4)" in line for line in lines)


def test_sweeps_lists_the_registry(capsys):
    from uvfa.experiments.registry import SWEEPS

    assert main(["sweeps"]) == 0
    names = [line.split("\t")[0] for line in capsys.readouterr().out.strip().splitlines()]
    assert names == list(SWEEPS)


def test_unknown_listing_is_refused(capsys):
    with pytest.raises(SystemExit) as info:
        main(["pellets"])
    assert info.value.code == 2
    assert "invalid choice: 'pellets'" in capsys.readouterr().err
