"""Smoke runs of every script under benchmarks/ and scripts/: each runs as `python <script> <tiny args>`.

Nobody runs the benchmarks in the suite otherwise, so an import or API change that breaks one went unnoticed. Each
case runs one file as its own process at the tiniest size its options allow, and checks its exit status and a line
or file it must produce. Scripts that write (or run dvc) get a temp dir or a temp copy of the project; nothing is
written into the repository. A new file under benchmarks/ or scripts/ fails test_every_script_has_a_smoke_run until
it gets an entry in SMOKE.

The process is a fork of the test process (tests/stage_runner.py: the script runs as ``__main__`` with its own argv,
cwd, env and stdout), not a fresh interpreter: imports are most of a tiny run (numpy, torch: 1 to 2 s a script), and
the test process has loaded them once. What the scripts start themselves (dvc, stages, Ray) are fresh processes.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from dvc_repo import BIN, ROOT, copy_project
from stage_runner import load_script, run_stage

pytestmark = pytest.mark.slow  # end to end: a process per script (and for some, dvc or Ray)

#: the tiny Ms Pacman params of tests/test_pacman_pipeline.py (its generate stage: 300 steps)
PACMAN_TINY = {
    "generate": {"steps": 300, "episode_length": 60, "seed": 0},
    "pellets": {"train": 2, "test": 1, "seed": 3},
    "compute": {"device": "cpu", "threads": 1},
}

#: cells.py's sweep: one fig5_rank cell of one seed, a few iterations (tests/test_cluster.py's SWEEP)
FIG5_TINY = {"ranks": [1], "seeds": 1, "iterations": 5, "steps": 200, "envs": ["four_rooms"], "forms": ["V"]}


def _copy(tmp: Path) -> Path:
    """A temp copy of the project: the working folder of a script that writes beside itself (ROOT-relative)."""
    return copy_project(tmp / "repo", skip=("reports/experiments/", "tests/"))


def _pacman_copy(tmp: Path) -> Path:
    repo = _copy(tmp)
    (repo / "pacman/dvc.lock").unlink(missing_ok=True)
    params = yaml.safe_load((repo / "pacman/params.yaml").read_text())
    for section, values in PACMAN_TINY.items():
        params[section].update(values)
    (repo / "pacman/params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    return repo


def _committed_copy(tmp: Path) -> Path:
    """A copy whose files are committed (its own git repo): verify.py compares the tree with a revision."""
    repo = _copy(tmp)
    git = ["git", "-c", "user.name=smoke", "-c", "user.email=smoke@invalid", "-c", "commit.gpgsign=false"]
    subprocess.run([*git, "add", "-A"], cwd=repo, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "smoke"], cwd=repo, check=True)
    return repo


def _trivial_project(tmp: Path) -> Path:
    """An up-to-date two-stage DVC project (noop_repro.py's own trivial pipeline), in place of this repository."""
    module = load_script("benchmarks/noop_repro.py")
    (tmp / "project").mkdir()
    module.trivial_pipeline(tmp / "project", 2)
    return ROOT


def _wrote(name: str, check: Callable[[str], bool]) -> Callable[[Path], None]:
    """Asserts that the file ``name`` under tmp exists and ``check`` holds for its text."""

    def checked(tmp: Path) -> None:
        assert check((tmp / name).read_text()), f"{name}:\n{(tmp / name).read_text()[:3000]}"

    return checked


def _json(name: str, check: Callable[[object], bool]) -> Callable[[Path], None]:
    return _wrote(name, lambda text: check(json.loads(text)))


@dataclass(frozen=True)
class Smoke:
    """One script's smoke run: ``argv`` ("{tmp}" is the case's temp dir), regexes its stdout must match (each
    somewhere, multiline), the working folder (``prepare(tmp)``'s result; default the repository root, for scripts
    that only read there), a check of what it wrote under tmp, and a committed file its stdout must equal."""

    argv: tuple[str, ...] = ()
    expect: tuple[str, ...] = ()
    prepare: Callable[[Path], Path] | None = None
    wrote: Callable[[Path], None] | None = None
    stdout_is: str | None = None
    timeout: float = 60


SMOKE: dict[str, Smoke] = {
    "benchmarks/baselines.py": Smoke(
        (
            "--worlds",
            "four_rooms",
            "--steps",
            "300",
            "--repeats",
            "1",
            "--rounds",
            "1",
            "--matmul-reps",
            "20",
            "--json",
            "{tmp}/baselines.json",
        ),
        (r"^\| four_rooms \| \d+ \| \d+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \| ",),
        wrote=_json("baselines.json", lambda r: r["steps"] == 300 and r["rows"][0]["read_max_abs_diff"] < 1e-4),
    ),
    "benchmarks/cell_startup.py": Smoke(
        ("--cells", "four_rooms-uvfa_horde-0", "--steps", "200", "--repeats", "1", "--json", "{tmp}/startup.json"),
        (
            r"^\| four_rooms-uvfa_horde-0 \| [\d.]+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \|$",
            r"^\| torch \| [\d.]+ \| [\d.]+ \|$",
        ),
        wrote=_json("startup.json", lambda r: r["steps"] == 200 and r["cells"][0]["fixed"] > 0),
    ),
    "benchmarks/bootstrap.py": Smoke(
        ("--quick", "--updates", "5", "--root-updates", "5", "--threads", "1"),
        (
            r"^root bootstrap stage setting, compiled: [\d.]+ ms/update",
            r"^seed stacking, model literal, 5 seeds",
            r"^fig11 default cell: [\d.]+ s, 2 rows$",
            r"^fig12 default cell: ",
            r"^figD default cell: [\d.]+ s, 3 rows$",
        ),
    ),
    "benchmarks/bootstrap_goal_sampling.py": Smoke(
        ("--steps", "10", "--goal-batch", "4", "--batch-size", "4", "--target-update-every", "5"),
        (r"^four_rooms, h dot, goal_batch 4, 10 updates of 4", r"^  step     10  policy quality -?[\d.]+  MSE [\d.]+$"),
    ),
    "benchmarks/cells.py": Smoke(
        (
            "--experiment",
            "fig5_rank",
            "--trimmed",
            "--workers",
            "1",
            *(a for key, value in FIG5_TINY.items() for a in ("--set", f"fig5_rank.{key}={json.dumps(value)}")),
            "--json",
            "{tmp}/cells.json",
        ),
        (r"^stages\s+2$", r"^outputs_identical\s+True$", r"^dvc_lock_identical\s+True$"),
        wrote=_json("cells.json", lambda r: r["stages"] == 2 and r["outputs_identical"] and r["dvc_lock_identical"]),
        timeout=180,  # two dvc repros and a local Ray: about 15 s
    ),
    # pacman's small lock, HEAD against itself: two temp git worktrees, one stage, one repeat (about 5 s)
    "benchmarks/dvc_overhead.py": Smoke(
        tuple("--project pacman --stages 1 --repeats 1 --before HEAD --after HEAD --json {tmp}/overhead.json".split()),
        (
            r"^DVC bookkeeping per stage, project pacman: before HEAD \(\w+\), after HEAD ",
            r"^\| dvc.lock lines \| [\d,]+ \| [\d,]+ \| 1\.00 \|$",
            r"^\| stage\.save\(\), mean s \| [\d.]+ \| [\d.]+ \| [\d.]+ \|$",
            r"^\| lock rewrite \(dump_stages, 1 stage\), mean s \| [\d.]+ \| [\d.]+ \| [\d.]+ \|$",
        ),
        wrote=_json(
            "overhead.json",
            lambda r: [len(v["picked"]) for v in r["revs"].values()] == [1, 1] and r["revs"]["before"]["status_s"],
        ),
    ),
    "benchmarks/factorise.py": Smoke(
        ("--quick",),
        (r"^rank-3 60x40\s+3\s+0.5 ", r"^four-rooms V\* 68x68\s+7\s+0.5 (.*\d){4}", r"^total [\d.]+ s"),
    ),
    "benchmarks/horde.py": Smoke(
        ("--updates", "2000", "--loop-updates", "500", "--steps", "500", "--repeats", "1"),
        (r"^numba \(train_horde\)\s+2,000 ", r"equal the loop on its 500-update prefix \(np.array_equal\): yes$"),
    ),
    "benchmarks/mcap_observations.py": Smoke(
        ("--steps", "200", "--repeats", "1"),
        (r"^env three_rooms_7x7, 200 transitions, observation 7x7x4", r"round trip exact: True$"),
    ),
    "benchmarks/noop_repro.py": Smoke(
        ("--project", "{tmp}/project", "--repeats", "1"),
        (r"^no-op `dvc repro`, 2 stages", r"^project\s+[\d.]+\s+[\d.]+$", r"^ratio project / trivial \(CPU\): "),
        prepare=_trivial_project,
    ),
    "benchmarks/pacman.py": Smoke(
        ("--stages", "generate", "--force", "--json", "{tmp}/pacman.json"),
        (r"^generate\s+[\d.]+\s+[\d.]+ ", r"^total\s+[\d.]+"),
        prepare=_pacman_copy,
        wrote=_json("pacman.json", lambda r: [s["stage"] for s in r["stages"]] == ["generate"]),
    ),
    "benchmarks/policy.py": Smoke(
        ("--goals", "2", "--repeats", "1"),
        (r"^four_rooms\s+68\s+2 one-hot ", r"^layouts/rooms_100x100.txt\s+10040\s+2 policy_quality of a noisy Q\*"),
    ),
    "benchmarks/regress.py": Smoke(("--steps", "10"), (r"^compiled \+ FTZ\s+[\d.]+\s+[\d.]+\s+[\d.e+-]+$",)),
    "benchmarks/scale_io.py": Smoke(
        ("--steps", "500", "--goals", "2", "--repeats", "1"),
        (r"equal bit for bit: yes$", r"same states: yes$"),
    ),
    # no options: it is a few small probes already (about 2 s)
    "benchmarks/separate_horde_blocks.py": Smoke(
        (), (r"^MLP torso, 6 demons, block 2..4: forward equal, per-demon gradient equal",)
    ),
    "benchmarks/stage_times.py": Smoke(
        ("--stages", "env", "--json", "{tmp}/stages.json"),
        (r"^four_rooms\s+68 env\s+[\d.]+", r"^four_rooms\s+68 whole\s+[\d.]+"),
        wrote=_json(
            "stages.json", lambda rows: [(r["stage"], r["ok"]) for r in rows] == [("env", True), ("whole", True)]
        ),
    ),
    # a fresh clone of HEAD, only the root project's status (about 1 s)
    "benchmarks/status.py": Smoke(
        ("--repeats", "1", "--projects", ".", "--json", "{tmp}/status.json"),
        (
            r"^no-op `dvc status -q`, fresh clone of ",
            r"^\| \. \| \d+ \| [\d,]+ \| [\d.]+ \| [\d.]+ \| [\d.]+ \| 1\.00 \|$",
        ),
        wrote=_json("status.json", lambda r: [p["project"] for p in r["projects"]] == ["."] and r["repeats"] == 1),
    ),
    "benchmarks/two_stage_vs_e2e.py": Smoke(
        ("--seeds", "0", "--steps", "100", "--eval-every", "25"),
        (r"^four_rooms: 68 states, half of them training goals", r"^   0 ", r"^median: e2e [\d.]+ s, two-stage"),
    ),
    "scripts/baselines_grid.py": Smoke(
        ("--steps", "300,600", "--only", "base,hidden=64", "--out", "{tmp}/grid.csv"),
        (r"^her_dqn on four_rooms, seed 0: greedy quality", r"^base\s+-?[\d.]+\s+-?[\d.]+\s+-?[\d.]+\s+[\d.]+$"),
        wrote=_wrote("grid.csv", lambda text: text.startswith("setting,steps,greedy_quality_train")),
    ),
    "scripts/figd_ceiling.py": Smoke(
        ("--env", "four_rooms_8x8", "--iterations", "1", "--sharing", "shared,unshared"),
        (r"^truth \(no embedding\): policy quality 1.0000", r"^da table, unshared, rank 7, 1 iterations: fit loss "),
    ),
    # --help only: its artefacts are a whole pacman pipeline's; tests/test_pacman_pipeline.py runs it end to end on
    # the tiny project (test_the_psi_probe_reproduces_the_stages_uvfa_and_span_rows)
    "scripts/pacman_psi_probe.py": Smoke(("--help",), (r"^usage: pacman_psi_probe.py ",)),
    "scripts/params_doc.py": Smoke(
        (),
        (r"^wrote docs/params.md$",),
        prepare=_copy,
        wrote=_wrote("repo/docs/params.md", lambda text: "## `params.yaml`" in text),
    ),
    "scripts/plots_template.py": Smoke(("--check",), (r"^vendor/vega/plots.html is what the vendored builds give$",)),
    "scripts/results_page.py": Smoke(
        ("--check",), (r"^docs/results.md is what docs/claims.yaml and the result files give$",)
    ),
    "scripts/rooms_layout.py": Smoke(("--rooms", "4", "--size", "8"), stdout_is="layouts/rooms_32x32.txt"),
    "scripts/sync_deps.py": Smoke(("--check",), (r"^every dvc.yaml's code deps are its stages' import closures$",)),
    "scripts/summary.py": Smoke((), (r"^uvfa: results of the pipeline", r"^  reports/metrics.json$")),
    "scripts/verify.py": Smoke(
        (), (r"^verify: [1-9]\d* numbers in [1-9]\d* metrics files, 0 outside",), prepare=_committed_copy
    ),
}


def scripts() -> list[str]:
    return sorted(p.relative_to(ROOT).as_posix() for d in ("benchmarks", "scripts") for p in (ROOT / d).glob("*.py"))


def run(rel: str, tmp: Path) -> subprocess.CompletedProcess:
    """``python <rel> <argv>`` as SMOKE says, in its working folder (its copy of ``rel`` when it is a copy)."""
    case = SMOKE[rel]
    cwd = case.prepare(tmp) if case.prepare else ROOT
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    env = {
        **os.environ,
        "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",  # dvc and the stages' `python`: this environment's
        "DVC_NO_ANALYTICS": "1",
        "MPLBACKEND": "Agg",
    }
    return run_stage(cwd / rel, argv, cwd=cwd, env=env, timeout=case.timeout)


def test_every_script_has_a_smoke_run():
    assert scripts() == sorted(SMOKE), "a file of benchmarks/ or scripts/ without a SMOKE entry, or a stale entry"


@pytest.mark.parametrize("rel", scripts())
def test_script_runs(rel, tmp_path):
    if rel not in SMOKE:
        pytest.fail(f"{rel}: no smoke run in SMOKE")
    proc = run(rel, tmp_path)
    assert proc.returncode == 0, f"{rel} exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    for pattern in SMOKE[rel].expect:
        assert re.search(pattern, proc.stdout, re.M), f"{rel}: no line matches {pattern!r} in:\n{proc.stdout[-3000:]}"
    if SMOKE[rel].stdout_is:
        assert proc.stdout == (ROOT / SMOKE[rel].stdout_is).read_text()
    if SMOKE[rel].wrote:
        SMOKE[rel].wrote(tmp_path)
