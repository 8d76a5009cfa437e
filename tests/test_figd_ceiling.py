"""scripts/figd_ceiling.py: the arrival values by hand on a corridor, and the script end to end on four-rooms."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from stage_runner import load_script

ROOT = Path(__file__).resolve().parents[1]
figd_ceiling = load_script("scripts/figd_ceiling.py")


def test_arrival_values_by_hand():
    """Goal 2 of a 3-state corridor with gamma 0.5: Q*(s, a) maxima 0.5, 1, and 0 at the goal; arriving is worth
    gamma * max_a Q* away from the goal (0.25 from state 0, 0.5 from state 1) and 1 at the goal; 0 at a terminal."""
    q_star = np.array([[[0.5, 0.1], [1.0, 0.25], [0.0, 0.0]]])
    w = figd_ceiling.arrival_values(q_star, np.array([2]), np.array([0.5, 0.5, 0.5]), 0.5)
    np.testing.assert_allclose(w, [[0.25, 0.5, 1.0]])
    w = figd_ceiling.arrival_values(q_star, np.array([2]), np.array([0.0, 0.5, 0.5]), 0.5)
    np.testing.assert_allclose(w, [[0.0, 0.5, 1.0]])


def test_four_rooms_is_symmetric_and_the_script_reports_each_fit():
    out = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "figd_ceiling.py"), "--env", "four_rooms_8x8", "--iterations", "3"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "mean |steps(s -> g) - steps(g -> s)| over goal pairs: 0.00" in out
    assert " mean (no embedding): policy quality 1.0000" in out  # symmetric steps: symmetrising changes nothing
    assert "ds table, shared, rank 7, 3 iterations" in out and "da table, shared, rank 7, 3 iterations" in out


def test_the_unshared_fit_frees_the_goal_table_and_starts_where_the_shared_one_starts():
    """With no iteration both fits are the same start; a few iterations move only the unshared goal table apart."""
    prob_w = np.array([[1.0, 0.5, 0.25], [0.5, 1.0, 0.5]])
    goals = np.array([0, 1])
    shared0, _ = figd_ceiling.fit(prob_w, goals, "ds", 2, 0.5, 1, 0, shared=True)
    unshared0, _ = figd_ceiling.fit(prob_w, goals, "ds", 2, 0.5, 1, 0, shared=False)
    np.testing.assert_allclose(unshared0, shared0)  # the values of the first iteration, before any step
    shared, _ = figd_ceiling.fit(prob_w, goals, "ds", 2, 0.5, 50, 0, shared=True)
    unshared, _ = figd_ceiling.fit(prob_w, goals, "ds", 2, 0.5, 50, 0, shared=False)
    np.testing.assert_allclose(np.diag(shared[:, goals]), 1.0, atol=1e-4)  # shared: every goal at distance 0
    assert not np.allclose(unshared, shared)


def test_a_bad_sharing_is_refused():
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "figd_ceiling.py"), "--sharing", "both", "--iterations", "1"],
        capture_output=True,
        text=True,
    )
    assert run.returncode != 0 and "--sharing: each of shared, unshared, got 'both'" in run.stderr


def test_portal_doors_make_the_lavaworld_steps_symmetric():
    """lava_2x10's doors lead to the far corner of the next room, so steps between rooms differ by direction;
    lava_2x10_portal's entry cells sit beside their rooms' own doors, and every pair's steps agree both ways."""
    from uvfa.experiments.reachability import FigDConfig, figd_world

    cfg = FigDConfig()
    asym = {}
    for env in ("lava_2x10", "lava_2x10_portal"):
        world = figd_world(env, cfg.gamma)
        goals = world.goal_candidates(cfg.lava_goals)
        w = figd_ceiling.arrival_values(world.q_star[goals], goals, world.mdp.gamma_ext, cfg.gamma)
        with np.errstate(divide="ignore"):
            steps = np.rint(np.log(w[:, goals]) / np.log(cfg.gamma))
        assert np.isfinite(steps).all()  # every non-lava goal reaches every other
        asym[env] = np.abs(steps - steps.T)
    assert asym["lava_2x10_portal"].max() == 0
    assert asym["lava_2x10"].mean() > 4
