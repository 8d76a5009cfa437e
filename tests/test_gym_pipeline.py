"""The root pipeline on a gym world (env.name: gym), end to end.

* Q* of the truth stage against an enumeration and a value iteration written here from scratch (deep copies of
  the env stepped breadth first, numpy Jacobi sweeps), on Minigrid's FourRooms and on the hand-counted Empty 5x5;
* the whole pipeline through ``dvc repro`` in a temp copy of the project, on Empty 5x5 with tiny params, and the
  ``uvfa preset`` command line;
* bad env params: one ``error: env.<param>`` line, exit status 2 and no file written, from the env stage (and
  the generate stage).

The stage scripts run as their own processes (``python stages/<name>.py``, the venv's python), with the
project's src/ and tests/ (tests/gym_fixtures.py: worlds and functions the stages must refuse) on PYTHONPATH.
"""

from __future__ import annotations

import copy
import json
import os
import shlex
import shutil
import subprocess
import sys
from collections import deque
from pathlib import Path

import gymnasium as gym
import minigrid  # noqa: F401  (registers the MiniGrid-* ids)
import numpy as np
import pandas as pd
import pytest
import yaml
from dvc_repo import BIN, CHECK, copy_project, dvc, ran
from PIL import Image

from uvfa.data.io import write_parquet

pytestmark = pytest.mark.slow  # end to end: stage processes and a whole pipeline

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent


def params_with(env: dict, **sections: dict) -> dict:
    """The project's params.yaml with the env keys (and any other section's keys) replaced."""
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["env"].update(env)
    for section, values in sections.items():
        params[section].update(values)
    return params


def gym_env(env_id: str, **keys) -> dict:
    """A gym world's env keys: seed 0, left / right / forward, gamma 0.95, agent_cell goals, Minigrid's keys."""
    return {
        "name": "gym",
        "id": env_id,
        "kwargs": {},
        "seed": 0,
        "actions": [0, 1, 2],
        "gamma": 0.95,
        "goal": "agent_cell",
        "state_key": "minigrid",
        **keys,
    }


def stage(folder: Path, script: str, *args: str, params: dict) -> subprocess.CompletedProcess:
    """``python stages/<script> --params params.yaml ARGS`` in ``folder`` (the venv's python first on PATH)."""
    (folder / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    env = {
        **os.environ,
        "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
        "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(TESTS)]),
        "MPLBACKEND": "Agg",
    }
    return subprocess.run(
        [sys.executable, str(ROOT / "stages" / script), "--params", "params.yaml", *args],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def env_stage(folder: Path, params: dict) -> subprocess.CompletedProcess:
    data = folder / "data"
    data.mkdir(exist_ok=True)
    args = ["--states", "data/states.parquet", "--dynamics", "data/dynamics.parquet"]
    return stage(folder, "env.py", *args, "--observations", "data/observations.parquet", params=params)


def succeeded(proc: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


# ------------------------------------------------------------------- Q* against an independent solution


def bfs(env_id: str, seed: int, actions: tuple[int, ...]):
    """States reachable from ``gym.make(env_id).reset(seed=seed)`` by breadth-first search over ``copy.deepcopy``,
    keyed by (x, y, heading) (worlds whose objects do not change); a step into a terminated state is absorbing.

    Returns (keys (S, 3) of (x, y, dir), next_state (S, A), terminal (S,))."""
    env = gym.make(env_id)
    env.reset(seed=seed)

    def key(e) -> tuple[int, int, int]:
        u = e.unwrapped
        return int(u.agent_pos[0]), int(u.agent_pos[1]), int(u.agent_dir)

    index = {key(env): 0}
    standing, terminal, rows = [env], [False], {}
    queue = deque([0])
    while queue:
        s = queue.popleft()
        if terminal[s]:
            rows[s] = [s] * len(actions)
            continue
        row = []
        for a in actions:
            e = copy.deepcopy(standing[s])
            _obs, _reward, terminated, _truncated, _info = e.step(a)
            k = key(e)
            if k not in index:
                index[k] = len(standing)
                standing.append(e)
                terminal.append(bool(terminated))
                queue.append(index[k])
            assert terminal[index[k]] == bool(terminated)  # a state is terminal however it is entered
            row.append(index[k])
        rows[s] = row
    keys = np.array(list(index), dtype=np.int64)
    return keys, np.array([rows[s] for s in range(len(keys))], dtype=np.int64), np.array(terminal)


def goal_value_iteration(next_state, terminal, cell, goal_cells, gamma: float) -> np.ndarray:
    """Q*_g (G, S, A): R = 1 iff the cell entered is g's and the state left is not terminal; the discount is 0 on
    entering g's cell or a terminal state, else gamma; Jacobi sweeps until the largest change is below 1e-12."""
    entered = cell[next_state]  # (S, A) cell index of each successor
    hit = entered[None] == goal_cells[:, None, None]  # (G, S, A)
    reward = (hit & ~terminal[None, :, None]).astype(np.float64)
    discount = np.where(hit | terminal[next_state][None], 0.0, gamma)
    q = np.zeros(reward.shape)
    for _ in range(100_000):
        q_new = reward + discount * q.max(axis=2)[:, next_state]
        change = np.abs(q_new - q).max()
        q = q_new
        if change < 1e-12:
            return q
    raise AssertionError("value iteration did not converge")


WORLDS = {  # id -> (states, goals): FourRooms seed 0 (docs/worlds.md), Empty 5x5 counted by hand
    "MiniGrid-FourRooms-v0": (1040, 260),
    # 3 x 3 free cells, the goal square in a corner: 8 cells x 4 headings, and the goal cell (terminal, not
    # turned on) entered by moving forward from its left heading east and from above heading south
    "MiniGrid-Empty-5x5-v0": (8 * 4 + 2, 9),
}


@pytest.fixture(scope="module", params=list(WORLDS))
def solved(request, tmp_path_factory):
    """The env and truth stages on ``request.param`` (the goal table: every goal, split alternating), read back."""
    env_id = request.param
    folder = tmp_path_factory.mktemp("truth")
    params = params_with(gym_env(env_id))
    succeeded(env_stage(folder, params))
    states = pd.read_parquet(folder / "data/states.parquet")
    first = states.sort_values("state").groupby("goal", sort=True).first()
    n_goals = len(first)
    write_parquet(
        folder / "data/goals.parquet",
        {
            "goal": np.arange(n_goals),
            "split": np.array(["train", "test"] * n_goals)[:n_goals],
            "room": first["room"].to_numpy(),
            "row": first["row"].to_numpy(),
            "col": first["col"].to_numpy(),
        },
        {"goal": "goal g", "split": "train | test", "room": "room", "row": "row of g's cell", "col": "column"},
        {},
    )
    args = ["--states", "data/states.parquet", "--dynamics", "data/dynamics.parquet", "--goals", "data/goals.parquet"]
    succeeded(stage(folder, "truth.py", *args, "--q-star", "data/q_star.parquet", params=params))
    return {
        "id": env_id,
        "gamma": params["env"]["gamma"],
        "states": states,
        "dynamics": pd.read_parquet(folder / "data/dynamics.parquet"),
        "goals": pd.read_parquet(folder / "data/goals.parquet"),
        "q_star": pd.read_parquet(folder / "data/q_star.parquet"),
    }


def test_env_stage_counts_states_and_goals(solved):
    n_states, n_goals = WORLDS[solved["id"]]
    states = solved["states"]
    assert len(states) == n_states and states["goal"].nunique() == n_goals
    assert {"state", "room", "row", "col", "lava", "gamma_ext", "goal", "dir"} <= set(states.columns)
    np.testing.assert_array_equal(states["state"], np.arange(n_states))
    assert len(solved["dynamics"]) == n_states * 3
    assert len(solved["goals"]) == n_goals
    # agent_cell: a goal is a cell, whatever the heading
    assert (states.groupby("goal")[["row", "col"]].nunique() == 1).all().all()
    assert len(states.drop_duplicates(["row", "col"])) == n_goals


def test_q_star_matches_an_independent_enumeration_and_value_iteration(solved):
    keys, next_state, terminal = bfs(solved["id"], 0, (0, 1, 2))
    states = solved["states"]
    n_states, n_goals = WORLDS[solved["id"]]
    assert len(keys) == n_states
    # my state -> the stage's, by (row, col, dir) = (agent_pos[1], agent_pos[0], agent_dir)
    stage_of = {(int(r), int(c), int(d)): int(s) for s, r, c, d in states[["state", "row", "col", "dir"]].to_numpy()}
    perm = np.array([stage_of[(y, x, d)] for x, y, d in keys])
    assert sorted(perm) == list(range(n_states))
    dyn = solved["dynamics"]
    stage_next = np.zeros((n_states, 3), dtype=np.int64)
    stage_next[dyn["state"], dyn["action"]] = dyn["next_state"]
    np.testing.assert_array_equal(stage_next[perm], perm[next_state])
    gamma_ext = states["gamma_ext"].to_numpy()
    np.testing.assert_array_equal(gamma_ext[perm] == 0, terminal)
    np.testing.assert_allclose(gamma_ext[perm][~terminal], solved["gamma"], rtol=1e-12)

    cells = sorted({(x, y) for x, y, _ in keys})
    cell_index = {c: i for i, c in enumerate(cells)}
    cell = np.array([cell_index[(x, y)] for x, y, _ in keys])
    mine = goal_value_iteration(next_state, terminal, cell, np.arange(len(cells)), solved["gamma"])
    assert mine.shape == (n_goals, n_states, 3)

    goals = solved["goals"]
    goal_of = {(int(r), int(c)): int(g) for g, r, c in goals[["goal", "row", "col"]].to_numpy()}
    goal_perm = np.array([goal_of[(y, x)] for x, y in cells])
    assert sorted(goal_perm) == list(range(n_goals))
    q = solved["q_star"]
    assert len(q) == n_goals * n_states * 3
    stage_q = np.full((n_goals, n_states, 3), np.nan)
    stage_q[q["goal"], q["state"], q["action"]] = q["value"]
    assert not np.isnan(stage_q).any()
    np.testing.assert_allclose(stage_q[np.ix_(goal_perm, perm)], mine, rtol=0, atol=1e-9)
    assert mine.max() == 1.0 and (mine[:, terminal] == 0).all()  # one step to a goal pays 1; terminal states 0


# ----------------------------------------------------------------------------- the pipeline under dvc

STAGES = [CHECK, "env", "generate", "horde", "truth", "matrix", "factorise", "regress", "evaluate", "bootstrap"]

SMALL = {
    "generate": {"steps": 3000, "episode_length": 50},
    "horde": {"updates": 200_000},
    "matrix": {"rows": "distinct"},
    "factorise": {"rank": 3},  # of 4 or 5 training goals
    "regress": {"steps": 500, "log_every": 50, "goal_features": "coords"},
    "evaluate": {"figure_goals": 2},
    "bootstrap": {"steps": 300, "log_every": 50, "hidden": 16, "rank": 4, "goal_features": "coords"},
}


def repro(repo: Path) -> str:
    """``dvc repro`` in ``repo``, its stages importing the copy's own src/."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PYTHONPATH", str(repo / "src"))
        mp.setenv("MPLBACKEND", "Agg")
        return dvc(repo, "repro")


@pytest.fixture(scope="module")
def gym_repo(tmp_path_factory):
    """A temp copy of the project on MiniGrid-Empty-5x5-v0 with small params, after one ``dvc repro``."""
    if shutil.which("dvc", path=str(BIN)) is None:
        pytest.skip("dvc is not installed in this environment")
    repo = copy_project(tmp_path_factory.mktemp("gym_repo"))
    params = params_with(gym_env("MiniGrid-Empty-5x5-v0"), **SMALL)
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    return repo, repro(repo)


def test_repro_runs_every_stage(gym_repo):
    _repo, output = gym_repo
    assert sorted(ran(output)) == sorted(STAGES), output


def test_repro_reports_train_and_test(gym_repo):
    repo, _ = gym_repo
    metrics = json.loads((repo / "reports/metrics.json").read_text())
    floors = json.loads((repo / "reports/floors.json").read_text())
    for report, keys in ((metrics, ("mse", "policy_quality")), (floors, ("goal_blind", "random"))):
        for split in ("train", "test"):
            for key in keys:
                assert np.isfinite(report[split][key]), (split, key, report)
    assert metrics["train"]["goals"] + metrics["test"]["goals"] == 9  # every goal is scored (horde.test_goals: 0)
    goals = pd.read_parquet(repo / "data/horde/goals.parquet")
    assert {"goal", "split", "room", "row", "col", "value"} <= set(goals.columns)
    assert sorted(goals["goal"]) == list(range(9)) and set(goals["split"]) == {"train", "test"}
    assert list(goals["value"]) == [f"({r}, {c})" for r, c in goals[["row", "col"]].to_numpy()]  # agent_cell's value
    assert len(pd.read_parquet(repo / "data/env/states.parquet")) == 34
    with Image.open(repo / "reports/figures/value_maps.png") as image:  # a real figure, not an empty file
        assert image.format == "PNG" and min(image.size) >= 200
        pixels = np.asarray(image.convert("RGB")).reshape(-1, 3)
    assert len(np.unique(pixels, axis=0)) > 16


def test_second_repro_runs_nothing(gym_repo):
    repo, _ = gym_repo
    output = repro(repo)
    assert ran(output) == [], output


def test_neural_demons_learn_from_the_env_observations_of_a_gym_world(gym_repo, tmp_path):
    """horde.demons: neural on a gym world, whose log holds state indices only: the demons read the env stage's
    observations table (the env's own observation of each logged state), never a state index; with the table empty
    (env.observations: false) the stage refuses in one line naming the param and writes nothing."""
    repo, _ = gym_repo
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["horde"].update(demons="neural", neural_updates=60, neural_batch_size=16, neural_hidden=16)
    data = repo / "data"
    args = ["--transitions", str(data / "experience/transitions.mcap"), "--states", str(data / "env/states.parquet")]
    args += ["--dynamics", str(data / "env/dynamics.parquet"), "--goals", "goals.parquet", "--demons", "demons.parquet"]
    succeeded(
        stage(tmp_path, "horde.py", *args, "--observations", str(data / "env/observations.parquet"), params=params)
    )
    demons = pd.read_parquet(tmp_path / "demons.parquet")
    n_train = int((pd.read_parquet(tmp_path / "goals.parquet")["split"] == "train").sum())
    assert len(demons) == n_train * 34 * 3 and np.isfinite(demons["value"]).all()
    assert demons["value"].std() > 0  # a network's values, not a constant
    empty = tmp_path / "empty"
    empty.mkdir()
    write_parquet(
        empty / "observations.parquet",
        {"state": np.zeros(0, np.int64), "index": np.zeros(0, np.int64), "value": np.zeros(0, np.float32)},
        {"state": "state s", "index": "position", "value": "the env's observation"},
        {},
    )
    proc = stage(empty, "horde.py", *args, "--observations", str(empty / "observations.parquet"), params=params)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [proc.stderr.strip()], proc.stderr
    assert proc.stderr.startswith("error: horde.demons: neural learns from the env's observations"), proc.stderr
    assert not (empty / "demons.parquet").exists() and not (empty / "goals.parquet").exists()


def test_preset_prints_every_key():
    proc = subprocess.run(
        [str(BIN / "uvfa"), "preset", "minigrid_fourrooms", "--print"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    (line,) = proc.stdout.strip().splitlines()
    assert line.startswith("dvc exp run -n minigrid_fourrooms -S env.name=gym "), line
    words = shlex.split(line)
    assert words[:5] == ["dvc", "exp", "run", "-n", "minigrid_fourrooms"]
    flags, settings = words[5::2], words[6::2]
    assert set(flags) == {"-S"} and len(flags) == len(settings)
    given = {}
    for setting in settings:
        name, _, value = setting.partition("=")
        given[name] = yaml.safe_load(value)
    preset = yaml.safe_load((ROOT / "presets/minigrid_fourrooms.yaml").read_text())
    expected = {f"{section}.{key}": value for section, values in preset.items() for key, value in values.items()}
    assert given == expected


# --------------------------------------------------------------------------------------------- bad input

BAD = {
    "unregistered id": (
        gym_env("MiniGrid-FourRoom-v0"),
        "env.id",
        ["unknown Gymnasium id 'MiniGrid-FourRoom-v0'", "did you mean 'MiniGrid-FourRooms-v0'"],
    ),
    "continuous actions": (gym_env("Pendulum-v1", actions=[]), "env.id", ["'Pendulum-v1' has a continuous action"]),
    "not deterministic": (
        gym_env(
            "gym_fixtures:UvfaTestCoin-v0", actions=[], goal="gym_fixtures:position", state_key="gym_fixtures:position"
        ),
        "env.id",
        ["is not deterministic", "state 2 (key 2) action 1 "],
    ),
    "too many states": (gym_env("MiniGrid-FourRooms-v0", max_states=100), "env.max_states", ["more than 100 states"]),
    "goal not importable": (gym_env("MiniGrid-Empty-5x5-v0", goal="nope:nothing"), "env.goal", ["'nope:nothing'"]),
    "goal raises": (
        gym_env("MiniGrid-Empty-5x5-v0", goal="gym_fixtures:raises"),
        "env.goal",
        ["gym_fixtures:raises raised RuntimeError: no value for this state"],
    ),
    "goal unhashable": (
        gym_env("MiniGrid-Empty-5x5-v0", goal="gym_fixtures:as_list"),
        "env.goal",
        ["gym_fixtures:as_list returned an unhashable list"],
    ),
    "key raises": (
        gym_env("MiniGrid-Empty-5x5-v0", state_key="gym_fixtures:raises"),
        "env.state_key",
        ["gym_fixtures:raises raised RuntimeError"],
    ),
    "key unhashable": (
        gym_env("MiniGrid-Empty-5x5-v0", state_key="gym_fixtures:as_list"),
        "env.state_key",
        ["gym_fixtures:as_list returned an unhashable list"],
    ),
    "kwargs refused": (gym_env("MiniGrid-Empty-5x5-v0", kwargs={"bogus": 1}), "env.kwargs", ["bogus"]),
    # a keyword the env takes, a value its constructor refuses (Minigrid asserts a grid of at least 3 x 3)
    "kwargs value refused": (gym_env("MiniGrid-Empty-5x5-v0", kwargs={"size": 2}), "env.kwargs", ["'size': 2"]),
}

#: Cases the library gets wrong today: uvfa.envs.gym_enum.make_env turns only a TypeError of gym.make into an
#: env.kwargs error; Minigrid's AssertionError escapes as a traceback and exit status 1. Strict: drop the mark
#: once make_env catches it.
KNOWN_BUGS: dict[str, str] = {}  # case name -> why it fails today (xfail, strict: a fix makes it fail loudly)


def cases(names) -> list:
    return [
        pytest.param(n, marks=pytest.mark.xfail(reason=KNOWN_BUGS[n], strict=True)) if n in KNOWN_BUGS else n
        for n in names
    ]


def written(folder: Path) -> list[str]:
    """Every file under ``folder`` but the params file."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() and p.name != "params.yaml")


def refused(proc: subprocess.CompletedProcess, param: str, parts: list[str]) -> None:
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: {param}: "), lines[0]
    for part in parts:
        assert part in lines[0], f"{part!r} not in {lines[0]!r}"


@pytest.mark.parametrize("case", cases(BAD))
def test_env_stage_refuses(tmp_path, case):
    env, param, parts = BAD[case]
    proc = env_stage(tmp_path, params_with(env))
    refused(proc, param, parts)
    assert written(tmp_path) == []


@pytest.mark.parametrize("case", ["not deterministic", "too many states"])
def test_generate_stage_refuses(tmp_path, case):
    env, param, parts = BAD[case]
    proc = stage(tmp_path, "generate.py", "--out", "transitions.mcap", params=params_with(env, generate={"steps": 50}))
    refused(proc, param, parts)
    assert written(tmp_path) == []
