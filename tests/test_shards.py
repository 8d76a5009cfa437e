"""The pieces of uvfa.cluster that need no cluster: the goal-sharding rule, a stage's command as a task body, the
argument checks and the ``uvfa ray-repro`` command's refusals (tests/test_cluster.py runs them on a real one)."""

from __future__ import annotations

import numpy as np
import pytest

from uvfa.cli import main
from uvfa.cluster import connect, run_command, run_stages
from uvfa.core.errors import ConfigError
from uvfa.data.experience import random_walk
from uvfa.learn.horde import goal_shards, shard_draws, train_horde


def test_goal_shards_are_contiguous_near_equal_blocks():
    assert [b.tolist() for b in goal_shards(7, 3)] == [[0, 1, 2], [3, 4], [5, 6]]
    assert [b.tolist() for b in goal_shards(2, 2)] == [[0], [1]]
    assert [b.tolist() for b in goal_shards(4, 1)] == [[0, 1, 2, 3]]
    assert all(b.dtype == np.int64 for b in goal_shards(5, 2))


@pytest.mark.parametrize("n_goals, shards", [(3, 4), (3, 0), (0, 1), (3, 1.5), (3, True)])
def test_goal_shards_refuse_empty_or_non_integer_splits(n_goals, shards):
    with pytest.raises(ValueError, match="n_goals|shards"):
        goal_shards(n_goals, shards)


def test_shard_draws_keep_the_order_and_renumber_the_goals():
    t = np.array([10, 11, 12, 13, 14, 15])
    g = np.array([0, 3, 2, 1, 3, 2])
    t_k, g_k = shard_draws(t, g, np.array([2, 3]))
    assert t_k.tolist() == [11, 12, 14, 15] and g_k.tolist() == [1, 0, 1, 0]
    with pytest.raises(ValueError, match="contiguous"):
        shard_draws(t, g, np.array([1, 3]))


def test_shards_trained_apart_concatenate_to_the_whole_horde(four_rooms, four_rooms_mdp):
    """The rule uvfa.cluster.horde runs on Ray, here in one process: np.array_equal, block by block."""
    rng = np.random.default_rng(4)
    history = random_walk(four_rooms_mdp, four_rooms, 1500, 40, rng)
    goals = np.array([1, 4, 9, 16, 25, 36, 49])
    t_draws, g_draws = rng.integers(len(history), size=30000), rng.integers(len(goals), size=30000)
    whole = train_horde(history, goals, 68, 4, 0.5, t_draws, g_draws, progress=False)
    parts = [
        train_horde(history, goals[b], 68, 4, 0.5, *shard_draws(t_draws, g_draws, b), progress=False)
        for b in goal_shards(len(goals), 3)
    ]
    assert np.array_equal(np.concatenate(parts), whole) and np.abs(whole).max() > 0.1


def test_run_command_deletes_the_outs_first_and_reports_the_exit_and_output(tmp_path):
    out_file, out_dir = tmp_path / "old.csv", tmp_path / "old_dir"
    out_file.write_text("stale")
    out_dir.mkdir()
    (out_dir / "x").write_text("stale")
    seen = run_command(
        ["test ! -e old.csv && test ! -e old_dir && echo fresh > old.csv", "echo $UVFA_X"],
        str(tmp_path),
        {"PATH": "/usr/bin:/bin", "UVFA_X": "from the env"},
        [str(out_file), str(out_dir)],
        "/bin/sh",
    )
    assert seen["returncode"] == 0 and out_file.read_text() == "fresh\n" and not out_dir.exists()
    assert "> echo $UVFA_X\nfrom the env\n" in seen["log"] and seen["seconds"] >= 0
    failed = run_command(["echo before; exit 3", "echo never"], str(tmp_path), {"PATH": "/bin"}, [], "/bin/sh")
    assert failed["returncode"] == 3 and "before" in failed["log"] and "never" not in failed["log"]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_connect_refuses_a_bad_worker_count(bad):
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        connect(None, bad)


def test_run_stages_checks_its_arguments_before_touching_ray_or_dvc(tmp_path):
    with pytest.raises(ValueError, match="retries must be an integer >= 0"):
        run_stages(tmp_path, retries=-1)
    with pytest.raises(ValueError, match="lock_every must be a number of seconds >= 0"):
        run_stages(tmp_path, lock_every=-2)
    with pytest.raises(RuntimeError, match="Ray is not initialised"):
        run_stages(tmp_path)


def test_ray_repro_refuses_a_folder_that_is_no_dvc_project(tmp_path, capsys):
    assert main(["ray-repro", "-C", str(tmp_path)]) == 2
    assert "is not a DVC project" in capsys.readouterr().err


def test_ray_repro_refuses_a_worker_count_below_one(capsys):
    with pytest.raises(SystemExit) as info:
        main(["ray-repro", "--workers", "0"])
    assert info.value.code == 2 and "must be >= 1" in capsys.readouterr().err


@pytest.mark.parametrize("shards", [0, 4])
def test_tabular_pellet_shards_refuse_more_blocks_than_pellets(shards):
    """Tabular demons are exact in any split, down to one pellet a block (unlike separate DQN demons, which need 2):
    only 1 ... G shards are refused otherwise, before any log is read or Ray is touched."""
    from uvfa.cluster.horde import train_tabular_demons_sharded
    from uvfa.learn.pacman_config import HordeConfig

    with pytest.raises(ConfigError, match=f"^horde.workers: at most 3 shards for 3 pellets, got {shards}$"):
        train_tabular_demons_sharded("no-such-log.mcap", np.array([4, 9, 11]), HordeConfig(demons="tabular"), 0, shards)
