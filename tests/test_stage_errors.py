"""Stage scripts report bad input as one line, ``error: ...``, with exit status 2 and no traceback.

Each case runs one stage script (``python <repo>/stages/<stage>.py``) as a subprocess with its
cwd set to a fresh temp folder, a params file written there, and every path option given
explicitly: inputs point at a valid tiny pipeline built once per session (the ``pipeline``
fixture runs all eight stages), outputs point into the case's folder. Nothing is written to
the repository.

Cases marked ``early`` must fail on a param before any input is read: they run with every
input path absent (so a stage that read an input first would report the file, not the param),
and they start while the pipeline is still being built.

Stage start-up costs ~0.5 s (~2 s for regress and evaluate, which import torch), so the
``results`` fixture runs all selected cases at once, in parallel, and the parametrised
tests then check each case's result.

The cases under "bugs found while writing this suite" fail until the stages are fixed.

Every error case checks: exit status 2; stderr is exactly one line starting with
``error: ``; no ``Traceback``; the line holds the expected words (the param, e.g.
``env.gamma``, and what is allowed, or the file's path); and the stage created no file
at all in its folder (no output, no ``.*.tmp`` left behind).
"""

from __future__ import annotations

import copy
import io
import json
import os
import random
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest
import yaml
from stage_runner import run_stage

pytestmark = pytest.mark.slow  # end to end: stage processes or whole pipelines

ROOT = Path(__file__).resolve().parents[1]
STAGES = ROOT / "stages"
BIN = Path(sys.executable).parent
ENV = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "MPLBACKEND": "Agg"}
TIMEOUT_S = 180

#: Complete params, tiny budgets: every stage of the session pipeline runs in about a second.
TINY = {
    "env": {"name": "four_rooms", "layout_file": "layouts/example.txt", "gamma": 0.9},
    "generate": {"steps": 500, "episode_length": 100, "seed": 0},
    "horde": {"train_goal_fraction": 0.5, "updates": 20000, "lr": 0.5, "seed": 1},
    "matrix": {"rows": "transitions"},
    "factorise": {"rank": 7},
    "regress": {
        "steps": 50,
        "lr": 0.005,
        "batch_size": 20,
        "hidden": 16,
        "state_features": "onehot",
        "goal_features": "coords",
        "seed": 2,
        "device": "cpu",
        "log_every": 10,
    },
    "evaluate": {"tau": 0.05, "figure_goals": 1, "device": "cpu"},
}
N_STATES = 68  # four_rooms
N_TRAIN = round(TINY["horde"]["train_goal_fraction"] * N_STATES)  # 34 training goals
N_TRANSITIONS = TINY["generate"]["steps"]  # so M is 500 x 34

#: Artefacts, at the paths dvc.yaml uses (relative to the pipeline folder or a case folder).
ART = {
    "states": "data/env/states.parquet",
    "dynamics": "data/env/dynamics.parquet",
    "observations": "data/env/observations.parquet",
    "q_star": "data/truth/q_star.parquet",
    "transitions": "data/experience/transitions.mcap",
    "goals": "data/horde/goals.parquet",
    "demons": "data/horde/demons.parquet",
    "values": "data/matrix/values.parquet",
    "state_emb": "data/factors/state_embeddings.parquet",
    "goal_emb": "data/factors/goal_embeddings.parquet",
    "factorise_metrics": "reports/factorise.json",
    "singular_values": "reports/factorise/singular_values.csv",
    "model": "models/uvfa.pt",
    "model_config": "models/uvfa.json",
    "loss": "reports/regress/loss.csv",
    "loss_figure": "reports/figures/regress_loss.png",
    "predictions": "data/eval/predictions.parquet",
    "metrics": "reports/metrics.json",
    "floors": "reports/floors.json",
    "per_goal": "reports/per_goal.csv",
    "figures": "reports/figures",
}

#: Each stage's path options: inputs (read from the pipeline) and outputs (written to the case folder).
IO = {
    "env": ({}, {"--states": "states", "--dynamics": "dynamics", "--observations": "observations"}),
    "truth": ({"--states": "states", "--dynamics": "dynamics", "--goals": "goals"}, {"--q-star": "q_star"}),
    "generate": ({}, {"--out": "transitions"}),
    "horde": (
        {"--transitions": "transitions", "--states": "states", "--dynamics": "dynamics"},
        {"--goals": "goals", "--demons": "demons"},
    ),
    "matrix": ({"--transitions": "transitions", "--demons": "demons"}, {"--out": "values"}),
    "factorise": (
        {"--matrix": "values"},
        {
            "--state-embeddings": "state_emb",
            "--goal-embeddings": "goal_emb",
            "--metrics": "factorise_metrics",
            "--singular-values": "singular_values",
        },
    ),
    "regress": (
        {
            "--state-embeddings": "state_emb",
            "--goal-embeddings": "goal_emb",
            "--states": "states",
            "--dynamics": "dynamics",
        },
        {"--model": "model", "--model-config": "model_config", "--loss": "loss", "--loss-figure": "loss_figure"},
    ),
    "evaluate": (
        {
            "--model": "model",
            "--model-config": "model_config",
            "--states": "states",
            "--dynamics": "dynamics",
            "--q-star": "q_star",
            "--goals": "goals",
        },
        {
            "--predictions": "predictions",
            "--metrics": "metrics",
            "--floors": "floors",
            "--per-goal": "per_goal",
            "--figures": "figures",
        },
    ),
}
ORDER = ["env", "generate", "horde", "truth", "matrix", "factorise", "regress", "evaluate"]


def _stage_cmd(stage: str, args: dict[str, str]) -> tuple[Path, list[str]]:
    """The stage script and its argv (run by stage_runner.run_stage: a fork of this process)."""
    return STAGES / f"{stage}.py", [x for kv in args.items() for x in kv]


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


def _temp_files(folder: Path) -> list[str]:
    return sorted(p.as_posix() for p in folder.rglob(".*.tmp"))


# --- the valid tiny pipeline -------------------------------------------------------------------


@pytest.fixture(scope="session")
def pipeline(tmp_path_factory) -> Path:
    """A folder holding every artefact of the eight stages, run with TINY params."""
    base = tmp_path_factory.mktemp("pipeline")
    (base / "params.yaml").write_text(yaml.safe_dump(TINY, sort_keys=False))
    for stage in ORDER:
        ins, outs = IO[stage]
        args = {"--params": str(base / "params.yaml")}
        args.update({opt: str(base / ART[art]) for opt, art in {**ins, **outs}.items()})
        proc = run_stage(*_stage_cmd(stage, args), cwd=base, env=ENV, timeout=TIMEOUT_S)
        assert proc.returncode == 0, f"{stage} failed on valid tiny input:\n{proc.stdout}\n{proc.stderr}"
    return base


# --- building bad inputs -----------------------------------------------------------------------

Content = bytes | str | Callable[[Path], bytes]  # a callable gets the pipeline folder


def truncated(art: str) -> Callable[[Path], bytes]:
    """The pipeline's artefact cut to half its bytes."""

    def make(base: Path) -> bytes:
        data = (base / ART[art]).read_bytes()
        return data[: len(data) // 2]

    return make


def corrupt(art: str) -> Callable[[Path], bytes]:
    """Seeded random bytes, as many as the pipeline's artefact has."""

    def make(base: Path) -> bytes:
        return random.Random(art).randbytes((base / ART[art]).stat().st_size)

    return make


def edited_parquet(art: str, edit: Callable) -> Callable[[Path], bytes]:
    """The pipeline's Parquet artefact with ``edit(table) -> table`` applied."""

    def make(base: Path) -> bytes:
        import pyarrow.parquet as pq

        buffer = io.BytesIO()
        pq.write_table(edit(pq.read_table(base / ART[art])), buffer)
        return buffer.getvalue()

    return make


def edited_json(art: str, edit: Callable[[dict], dict]) -> Callable[[Path], bytes]:
    def make(base: Path) -> bytes:
        return json.dumps(edit(json.loads((base / ART[art]).read_text()))).encode()

    return make


def _without(key: str) -> Callable[[dict], dict]:
    return lambda d: {k: v for k, v in d.items() if k != key}


def _with(**changes) -> Callable[[dict], dict]:
    return lambda d: {**d, **changes}


def _goals_beyond_the_states(table):
    import pyarrow as pa

    return table.set_column(table.schema.get_field_index("goal"), "goal", pa.array(table["goal"].to_numpy() + N_STATES))


def _zero_values(table):
    import pyarrow as pa

    return table.set_column(table.schema.get_field_index("value"), "value", pa.array([0.0] * len(table)))


def _states_meta_without_shape(table):
    meta = json.loads(table.schema.metadata[b"uvfa"])
    for key in ("kind", "layout", "gamma"):
        meta.pop(key, None)
    return table.replace_schema_metadata({b"uvfa": json.dumps(meta).encode()})


# --- cases -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One run of one stage.

    params: "section.key" -> value (or "section" -> value for the whole section), applied to TINY;
        a string value may hold "{dir}", the case folder.
    raw_params: the params file's text instead (params is then ignored).
    paths: option -> path relative to the case folder (so a path no file is written to is missing).
    files: path relative to the case folder -> content, written before the run.
    dirs: folders (relative to the case folder) created before the run, e.g. an output's folder.
    expect: substrings of the error line.
    names_file: options whose path must appear in the error line.
    options: option -> value, passed as given (options that are not paths).
    ok: the run must succeed instead (and leave only its outputs, no temp file).
    early: the stage must fail on its params before it reads any input, so the case runs with
        every input path absent (and does not wait for the session pipeline): a stage that read
        an input first would report the missing file instead of the param.
    """

    id: str
    stage: str
    params: dict = field(default_factory=dict)
    raw_params: str | None = None
    paths: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)
    dirs: tuple = ()
    expect: tuple = ()
    names_file: tuple = ()
    options: dict = field(default_factory=dict)
    ok: bool = False
    needs_no_cuda: bool = False
    early: bool = False

    @property
    def needs_pipeline(self) -> bool:
        return bool(IO[self.stage][0]) and not self.early


def _unknown_key(section: str, stage: str, some_key: str) -> Case:
    return Case(
        f"{section}-unknown-key",
        stage,
        {f"{section}.bogus": 1},
        expect=(f"{section}.bogus", "unknown key", f"allowed keys of '{section}'", some_key),
        early=True,
    )


def _layout(file: str, content: Content | None = None, **kw) -> dict:
    """Case arguments for env.name 'file' reading ``file`` (relative to the case folder, the stage's cwd)."""
    params = {"env.name": "file", "env.layout_file": file, **kw.pop("params", {})}
    files = dict(kw.pop("files", {}))
    if content is not None:
        files[file.replace("{dir}/", "")] = content
    return {"params": params, "files": files, **kw}


GOOD_LAYOUT = "wwwww\nw   w\nw w w\nwwwww\n"  # 5 free cells

CASES: list[Case] = [
    # ---- the params file ----
    Case(
        "params-file-missing",
        "env",
        paths={"--params": "no_such_params.yaml"},
        expect=("no_such_params.yaml", "params file not found"),
    ),
    Case(
        "params-file-bad-yaml", "env", raw_params="env: [oops\n  gamma: :\n", expect=("params.yaml", "not valid YAML")
    ),
    Case(  # PyYAML raises ValueError for an integer past Python's 4,300-digit limit (a traceback before)
        "params-file-huge-integer",
        "env",
        raw_params="env:\n  gamma: " + "9" * 5000 + "\n",
        expect=("params.yaml", "not valid YAML", "4300 digits"),
    ),
    Case("params-section-not-mapping", "horde", {"horde": 5}, expect=("horde:", "mapping"), early=True),
    # ---- env (the env and generate stages read it; neither has other inputs) ----
    Case("env-name-unknown", "env", {"env.name": "nope"}, expect=("env.name", "'nope'", "four_rooms", "file")),
    Case("env-name-not-string", "env", {"env.name": 3}, expect=("env.name", "must be a string")),
    Case(
        "env-layout-file-missing",
        "env",
        **_layout("layouts/missing.txt", dirs=("layouts",)),
        expect=("env.layout_file", "layouts/missing.txt"),
    ),
    Case(
        "env-layout-no-free-cell",
        "env",
        **_layout("layouts/walls.txt", "wwww\nwwww\nwwww\n"),
        expect=("layouts/walls.txt", "no free cell"),
    ),
    Case("env-layout-empty", "env", **_layout("layouts/empty.txt", "\n\n"), expect=("layouts/empty.txt", "empty")),
    Case(
        "env-layout-unknown-char",
        "generate",
        **_layout("layouts/bad.txt", "wwwww\nw x w\nwwwww\n"),
        expect=("layouts/bad.txt", "line 2, column 3", "'x'", "'w' (wall)", "' ' (free)"),
    ),
    Case(
        "env-layout-not-utf8",
        "env",
        **_layout("layouts/binary.txt", b"www\n\xff\xfe \n"),
        expect=("layouts/binary.txt",),
    ),
    # the file exists and is a good layout: only its place is wrong
    Case(
        "env-layout-absolute-path-refused",
        "env",
        **_layout("{dir}/layouts/ok.txt", GOOD_LAYOUT),
        expect=("env.layout_file", "under layouts/", "/layouts/ok.txt"),
    ),
    Case(
        "env-layout-outside-layouts-refused",
        "env",
        **_layout("elsewhere/ok.txt", GOOD_LAYOUT),
        expect=("env.layout_file", "under layouts/", "elsewhere/ok.txt"),
    ),
    Case(
        "env-layout-dotdot-escape-refused",
        "env",
        **_layout("layouts/../elsewhere/ok.txt", files={"elsewhere/ok.txt": GOOD_LAYOUT}),
        expect=("env.layout_file", "under layouts/", "layouts/../elsewhere/ok.txt"),
    ),
    Case("env-gamma-0", "env", {"env.gamma": 0}, expect=("env.gamma", "(0, 1)", "got 0")),
    Case("env-gamma-1", "generate", {"env.gamma": 1}, expect=("env.gamma", "(0, 1)", "got 1")),
    Case("env-gamma-1.2", "env", {"env.gamma": 1.2}, expect=("env.gamma", "(0, 1)", "got 1.2")),
    Case("env-gamma-string", "env", {"env.gamma": "0.9"}, expect=("env.gamma", "must be a number", "'0.9'")),
    Case(
        "env-gamma-before-missing-layout",
        "env",
        **_layout("layouts/missing.txt", params={"env.gamma": 1.2}),
        expect=("env.gamma", "(0, 1)"),
    ),
    _unknown_key("env", "env", "gamma"),
    # ---- generate ----
    Case("generate-steps-0", "generate", {"generate.steps": 0}, expect=("generate.steps", "positive integer", "got 0")),
    Case(
        "generate-steps-negative",
        "generate",
        {"generate.steps": -3},
        expect=("generate.steps", "positive integer", "got -3"),
    ),
    Case(
        "generate-steps-string", "generate", {"generate.steps": "many"}, expect=("generate.steps", "integer", "'many'")
    ),
    Case("generate-seed-bool", "generate", {"generate.seed": True}, expect=("generate.seed", "integer", "True")),
    Case(
        "generate-steps-0-before-missing-layout",
        "generate",
        **_layout("layouts/missing.txt", params={"generate.steps": 0}),
        expect=("generate.steps", "positive integer"),
    ),
    _unknown_key("generate", "generate", "steps"),
    # ---- horde (early: with its MCAP and states.parquet absent, the param is still what is reported) ----
    Case(
        "horde-fraction-0",
        "horde",
        {"horde.train_goal_fraction": 0},
        expect=("horde.train_goal_fraction", "(0, 1)"),
        early=True,
    ),
    Case(
        "horde-fraction-1",
        "horde",
        {"horde.train_goal_fraction": 1},
        expect=("horde.train_goal_fraction", "(0, 1)"),
        early=True,
    ),
    Case(
        "horde-fraction-1.5",
        "horde",
        {"horde.train_goal_fraction": 1.5},
        expect=("horde.train_goal_fraction", "(0, 1)"),
        early=True,
    ),
    # a fraction in (0, 1) that rounds to no training (or no test) goal needs the number of states, not the MCAP
    Case(
        "horde-fraction-rounds-to-no-goal-before-missing-mcap",
        "horde",
        {"horde.train_goal_fraction": 0.001},
        paths={"--transitions": "missing/transitions.mcap"},
        expect=("horde.train_goal_fraction", "0 training goals", "at least one training and one test goal"),
    ),
    Case(
        "horde-fraction-rounds-to-no-test-goal",
        "horde",
        {"horde.train_goal_fraction": 0.995},
        expect=("horde.train_goal_fraction", f"{N_STATES} training goals", "at least one training and one test goal"),
    ),
    Case(
        "horde-updates-0",
        "horde",
        {"horde.updates": 0},
        expect=("horde.updates", "positive integer", "got 0"),
        early=True,
    ),
    Case(
        "horde-updates-float", "horde", {"horde.updates": 1.5}, expect=("horde.updates", "integer", "1.5"), early=True
    ),
    Case("horde-lr-0", "horde", {"horde.lr": 0}, expect=("horde.lr", "(0, 1]"), early=True),
    Case(
        "horde-test-goals-negative",
        "horde",
        {"horde.test_goals": -1},
        expect=("horde.test_goals", "integer >= 0", "-1"),
        early=True,
    ),
    Case(
        "horde-test-goals-more-than-the-test-states",
        "horde",
        {"horde.test_goals": N_STATES - N_TRAIN + 1},
        expect=("horde.test_goals", f"only {N_STATES - N_TRAIN} goals"),
    ),
    # ---- matrix ----
    Case(
        "matrix-rows-unknown",
        "matrix",
        {"matrix.rows": "unique"},
        expect=("matrix.rows", "'unique'", "transitions", "distinct"),
        early=True,
    ),
    # ---- truth: the goal table it solves for ----
    Case(
        "truth-goals-repeated",
        "truth",
        paths={"--goals": "in/goals.parquet"},
        files={"in/goals.parquet": edited_parquet("goals", lambda t: t.take([0, 0, 1]))},
        expect=("more than once",),
        names_file=("--goals",),
    ),
    Case(
        "truth-goals-beyond-the-states",
        "truth",
        paths={"--goals": "in/goals.parquet"},
        files={"in/goals.parquet": edited_parquet("goals", _goals_beyond_the_states)},
        names_file=("--goals",),
    ),
    Case(
        "truth-goals-empty",
        "truth",
        paths={"--goals": "in/goals.parquet"},
        files={"in/goals.parquet": edited_parquet("goals", lambda t: t.slice(0, 0))},
        expect=("lists no goals",),
        names_file=("--goals",),
    ),
    _unknown_key("horde", "horde", "train_goal_fraction"),
    # ---- factorise ----
    Case(
        "factorise-rank-0", "factorise", {"factorise.rank": 0}, expect=("factorise.rank", ">= 1", "got 0"), early=True
    ),
    Case(
        "factorise-rank-string",
        "factorise",
        {"factorise.rank": "7"},
        expect=("factorise.rank", "integer", "'7'"),
        early=True,
    ),
    Case(
        "factorise-rank-too-large",
        "factorise",
        {"factorise.rank": N_TRAIN + 1},
        expect=("factorise.rank", f"[1, {N_TRAIN}]", f"{N_TRANSITIONS} x {N_TRAIN}", f"got {N_TRAIN + 1}"),
    ),
    _unknown_key("factorise", "factorise", "rank"),
    # the names that differ between the root and the Ms Pacman pipelines (pacman/dvc.yaml passes them)
    Case(
        "factorise-state-column-clashes",
        "factorise",
        options={"--state-column": "t"},
        expect=("--state-column", "'t'"),
        early=True,
    ),
    Case(
        "factorise-columns-equal",
        "factorise",
        options={"--state-column": "cell", "--goal-column": "cell"},
        expect=("--state-column", "--goal-column", "must differ"),
        early=True,
    ),
    Case(
        "factorise-goals-key-clashes",
        "factorise",
        options={"--goals-key": "rank"},
        expect=("--goals-key", "'rank'"),
        early=True,
    ),
    Case(
        "factorise-energy-key-is-goals-key",
        "factorise",
        options={"--energy-key": "goals"},
        expect=("--goals-key", "--energy-key", "must differ"),
        early=True,
    ),
    Case(
        "factorise-pacman-sections-of-root-params",
        "factorise",
        options={"--sections": "pacman"},
        expect=("unknown section 'env'", "pellets"),
        early=True,
    ),
    Case(
        "factorise-state-column-not-in-matrix",
        "factorise",
        options={"--state-column": "cell"},
        expect=("cell",),
        names_file=("--matrix",),
    ),
    # ---- regress (each run imports torch: ~2 s) ----
    Case(
        "regress-steps-0",
        "regress",
        {"regress.steps": 0},
        expect=("regress.steps", "positive integer", "got 0"),
        early=True,
    ),
    Case(
        "regress-device-cuda-unavailable",
        "regress",
        {"regress.device": "cuda"},
        expect=("regress.device", "cuda", "available"),
        needs_no_cuda=True,
        early=True,
    ),
    _unknown_key("regress", "regress", "batch_size"),
    # ---- evaluate (each run imports torch: ~2 s) ----
    Case("evaluate-tau-0", "evaluate", {"evaluate.tau": 0}, expect=("evaluate.tau", "> 0", "got 0"), early=True),
    Case(
        "evaluate-tau-negative", "evaluate", {"evaluate.tau": -1}, expect=("evaluate.tau", "> 0", "got -1"), early=True
    ),
    Case(
        "evaluate-device-cuda-unavailable",
        "evaluate",
        {"evaluate.device": "cuda"},
        expect=("evaluate.device", "cuda", "available"),
        needs_no_cuda=True,
        early=True,
    ),
    _unknown_key("evaluate", "evaluate", "tau"),
    # ---- MCAP input (horde, matrix) ----
    Case(
        "horde-mcap-missing",
        "horde",
        paths={"--transitions": "in/transitions.mcap"},
        names_file=("--transitions",),
        expect=("missing input file",),
    ),
    Case(
        "horde-mcap-truncated",
        "horde",
        paths={"--transitions": "in/transitions.mcap"},
        files={"in/transitions.mcap": truncated("transitions")},
        names_file=("--transitions",),
        expect=("MCAP",),
    ),
    # atomic outputs: the output folder exists and the stage fails on its input: nothing may appear in it
    Case(
        "horde-mcap-corrupt-output-dir-stays-empty",
        "horde",
        paths={"--transitions": "in/transitions.mcap"},
        files={"in/transitions.mcap": corrupt("transitions")},
        dirs=("data/horde",),
        names_file=("--transitions",),
        expect=("MCAP",),
    ),
    Case(
        "horde-mcap-empty-file",
        "horde",
        paths={"--transitions": "in/transitions.mcap"},
        files={"in/transitions.mcap": b""},
        names_file=("--transitions",),
    ),
    Case(
        "matrix-mcap-corrupt-output-dir-stays-empty",
        "matrix",
        paths={"--transitions": "in/transitions.mcap"},
        files={"in/transitions.mcap": corrupt("transitions")},
        dirs=("data/matrix",),
        names_file=("--transitions",),
    ),
    # ---- Parquet inputs ----
    Case(
        "horde-states-missing",
        "horde",
        paths={"--states": "in/states.parquet"},
        names_file=("--states",),
        expect=("missing input file",),
    ),
    Case(
        "horde-states-truncated",
        "horde",
        paths={"--states": "in/states.parquet"},
        files={"in/states.parquet": truncated("states")},
        names_file=("--states",),
        expect=("Parquet",),
    ),
    Case(
        "horde-states-corrupt",
        "horde",
        paths={"--states": "in/states.parquet"},
        files={"in/states.parquet": corrupt("states")},
        names_file=("--states",),
        expect=("Parquet",),
    ),
    Case(
        "factorise-values-missing",
        "factorise",
        paths={"--matrix": "in/values.parquet"},
        names_file=("--matrix",),
        expect=("missing input file",),
    ),
    Case(
        "factorise-values-truncated",
        "factorise",
        paths={"--matrix": "in/values.parquet"},
        files={"in/values.parquet": truncated("values")},
        names_file=("--matrix",),
        expect=("Parquet",),
    ),
    Case(
        "factorise-values-corrupt-output-dirs-stay-empty",
        "factorise",
        paths={"--matrix": "in/values.parquet"},
        files={"in/values.parquet": corrupt("values")},
        dirs=("data/factors", "reports/factorise"),
        names_file=("--matrix",),
        expect=("Parquet",),
    ),
    Case(
        "matrix-demons-truncated",
        "matrix",
        paths={"--demons": "in/demons.parquet"},
        files={"in/demons.parquet": truncated("demons")},
        names_file=("--demons",),
    ),
    # ---- the model state dict of evaluate ----
    Case(
        "evaluate-model-corrupt-output-dirs-stay-empty",
        "evaluate",
        paths={"--model": "in/uvfa.pt"},
        files={"in/uvfa.pt": corrupt("model")},
        dirs=("data/eval", "reports/figures"),
        names_file=("--model",),
        expect=("model state dict",),
    ),
    # ---- bugs found while writing this suite: these fail until fixed (see the report) ----
    # uvfa/config.py _seed accepts any int >= 0, but torch.Generator().manual_seed overflows from 2**64.
    Case("regress-seed-too-large-for-torch", "regress", {"regress.seed": 2**64}, expect=("regress.seed",)),
    # stages/matrix.py: int(demons["state"].max()) of an empty table is int(nan).
    Case(
        "matrix-demons-empty-table",
        "matrix",
        paths={"--demons": "in/demons.parquet"},
        files={"in/demons.parquet": edited_parquet("demons", lambda t: t.slice(0, 0))},
        names_file=("--demons",),
    ),
    # stages/matrix.py: demons over fewer states than the MCAP visits -> IndexError in value_matrix.
    Case(
        "matrix-demons-fewer-states-than-mcap",
        "matrix",
        paths={"--demons": "in/demons.parquet"},
        files={"in/demons.parquet": edited_parquet("demons", lambda t: t.filter(t["state"].to_numpy() < 10))},
        names_file=("--demons",),
    ),
    # stages/factorise.py: an empty matrix is blamed on factorise.rank ("[1, 0] for the 0 x 0 matrix").
    Case(
        "factorise-values-empty-table-names-file",
        "factorise",
        paths={"--matrix": "in/values.parquet"},
        files={"in/values.parquet": edited_parquet("values", lambda t: t.slice(0, 0))},
        names_file=("--matrix",),
    ),
    # stages/evaluate.py load_model checks only four keys of models/uvfa.json, and not their values.
    Case(
        "evaluate-model-config-without-state-features",
        "evaluate",
        paths={"--model-config": "in/uvfa.json"},
        files={"in/uvfa.json": edited_json("model_config", _without("state_features"))},
        names_file=("--model-config",),
    ),
    Case(
        "evaluate-model-config-negative-rank",
        "evaluate",
        paths={"--model-config": "in/uvfa.json"},
        files={"in/uvfa.json": edited_json("model_config", _with(rank=-1))},
        names_file=("--model-config",),
    ),
    Case(
        "evaluate-model-config-unknown-features-names-file",
        "evaluate",
        paths={"--model-config": "in/uvfa.json"},
        files={"in/uvfa.json": edited_json("model_config", _with(state_features="bogus"))},
        names_file=("--model-config",),
    ),
    # stages/regress.py: a states.parquet that does not match the embeddings, or lacks its shape metadata.
    Case(
        "regress-states-fewer-than-embeddings",
        "regress",
        paths={"--states": "in/states.parquet"},
        files={"in/states.parquet": edited_parquet("states", lambda t: t.slice(0, 2))},
        names_file=("--states",),
    ),
    Case(
        "regress-states-metadata-without-shape",
        "regress",
        paths={"--states": "in/states.parquet"},
        files={"in/states.parquet": edited_parquet("states", _states_meta_without_shape)},
        names_file=("--states",),
    ),
    # an output path that cannot be written (an existing folder): OSError traceback from uvfa.data.io.atomic_path
    # (the temp file is cleaned up, which this case checks too).
    Case(
        "generate-output-path-is-a-folder",
        "generate",
        paths={"--out": "data/experience/transitions.mcap"},
        dirs=("data/experience/transitions.mcap",),
        names_file=("--out",),
    ),
]

OK_CASES: list[Case] = [
    # A layout under layouts/ relative to the cwd (a temp folder), the stage given by absolute path;
    # its output folder exists beforehand; the run must leave exactly its outputs, no temp file.
    Case(
        "env-layout-file-in-tmp-cwd",
        "env",
        **_layout("layouts/ok.txt", GOOD_LAYOUT, dirs=("data/env",)),
        expect=("5 states",),
        ok=True,
    ),
    Case(
        "generate-layout-file-in-tmp-cwd",
        "generate",
        **_layout("layouts/ok.txt", GOOD_LAYOUT, dirs=("data/experience",)),
        expect=("generate: 500 transitions",),
        ok=True,
    ),
    # An all-zero matrix (every value 0): the cumulative energy is 0, not 0/0 (NaN, and a RuntimeWarning).
    Case(
        "factorise-all-zero-matrix",
        "factorise",
        paths={"--matrix": "in/values.parquet"},
        files={"in/values.parquet": edited_parquet("values", _zero_values)},
        expect=("factorise: rank 7",),
        ok=True,
    ),
]

assert len({c.id for c in CASES + OK_CASES}) == len(CASES + OK_CASES), "case ids must be unique"


# --- running the cases -------------------------------------------------------------------------


@dataclass
class Result:
    case: Case
    folder: Path
    args: dict[str, str]
    returncode: int
    stdout: str
    stderr: str
    before: set[str]
    after: set[str]

    def describe(self) -> str:
        return f"exit status {self.returncode}; stderr:\n{self.stderr[-3000:]}\nstdout:\n{self.stdout[-1000:]}"


def _case_params(case: Case, folder: Path) -> dict:
    params = copy.deepcopy(TINY)
    for key, value in case.params.items():
        if isinstance(value, str):
            value = value.replace("{dir}", str(folder))
        section, _, name = key.partition(".")
        if name:
            params[section][name] = value
        else:
            params[section] = value
    return params


def _run_case(case: Case, pipeline: Path | None, folder: Path) -> Result:
    folder.mkdir(parents=True)
    for d in case.dirs:
        (folder / d).mkdir(parents=True, exist_ok=True)
    for rel, content in case.files.items():
        target = folder / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if callable(content):
            content = content(pipeline)
        target.write_bytes(content.encode() if isinstance(content, str) else content)
    params_path = folder / "params.yaml"
    if case.raw_params is not None:
        params_path.write_text(case.raw_params)
    else:
        params_path.write_text(yaml.safe_dump(_case_params(case, folder), sort_keys=False))
    ins, outs = IO[case.stage]
    args = {"--params": str(params_path)}
    inputs = folder / "absent" if pipeline is None else pipeline  # early cases: no input exists
    args.update({opt: str(inputs / ART[art]) for opt, art in ins.items()})
    args.update({opt: str(folder / ART[art]) for opt, art in outs.items()})
    args.update({opt: str(folder / rel) for opt, rel in case.paths.items()})
    args.update(case.options)
    before = _files(folder)
    proc = run_stage(*_stage_cmd(case.stage, args), cwd=folder, env=ENV, timeout=TIMEOUT_S)
    return Result(case, folder, args, proc.returncode, proc.stdout, proc.stderr, before, _files(folder))


@pytest.fixture(scope="session")
def results(request, tmp_path_factory) -> dict[str, Result]:
    """Run every case this session selected, in parallel; case id -> Result.

    Cases that need no pipeline artefact start at once, while the pipeline is built; the rest
    follow. The torch stages (regress, evaluate) go first within each group: they take longest.
    """
    selected = {
        item.callspec.params["case"].id
        for item in request.session.items
        if hasattr(item, "callspec") and isinstance(item.callspec.params.get("case"), Case)
    }
    todo = sorted(
        (c for c in CASES + OK_CASES if c.id in selected), key=lambda c: c.stage not in ("regress", "evaluate")
    )
    root = tmp_path_factory.mktemp("cases")
    # One after another: each case is a fork of this process (stage_runner), which must not fork from threads.
    found = {c.id: _run_case(c, None, root / c.id) for c in todo if not c.needs_pipeline}
    later = [c for c in todo if c.needs_pipeline]
    if later:
        pipeline = request.getfixturevalue("pipeline")
        found.update({c.id: _run_case(c, pipeline, root / c.id) for c in later})
    return found


def _cuda_available() -> bool:
    import torch

    return torch.cuda.is_available()


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_bad_input_is_one_error_line_with_exit_status_2(case: Case, results):
    if case.needs_no_cuda and _cuda_available():
        pytest.skip("a CUDA device is available here")
    r = results[case.id]
    lines = r.stderr.splitlines()
    assert "Traceback" not in r.stderr, f"traceback instead of an error line: {r.describe()}"
    assert r.returncode == 2, r.describe()
    assert len(lines) == 1, f"expected exactly one stderr line: {r.describe()}"
    line = lines[0]
    assert line.startswith("error: "), line
    for word in case.expect:
        assert word in line, f"{word!r} not in {line!r}"
    for opt in case.names_file:
        assert r.args[opt] in line, f"the error does not name the file {r.args[opt]} ({opt}): {line!r}"
    # Nothing written: no output, no temp file, even where the output folders existed beforehand.
    assert not _temp_files(r.folder), _temp_files(r.folder)
    assert r.after == r.before, f"the failed stage created files: {sorted(r.after - r.before)}"


@pytest.mark.parametrize("case", OK_CASES, ids=lambda c: c.id)
def test_good_run_leaves_its_outputs_and_no_temp_file(case: Case, results):
    r = results[case.id]
    assert r.returncode == 0, r.describe()
    for word in case.expect:
        assert word in r.stdout, f"{word!r} not in {r.stdout!r}"
    assert not _temp_files(r.folder), _temp_files(r.folder)
    outputs = {ART[art] for art in IO[case.stage][1].values()}
    assert r.after - r.before == outputs


@pytest.mark.parametrize("case", [c for c in OK_CASES if c.id == "factorise-all-zero-matrix"], ids=lambda c: c.id)
def test_factorise_energy_of_an_all_zero_matrix_is_zero(case: Case, results):
    import pandas as pd

    r = results[case.id]
    assert r.returncode == 0 and "RuntimeWarning" not in r.stderr, r.describe()
    energy = pd.read_csv(r.folder / ART["singular_values"])["cumulative_energy"]
    assert energy.notna().all() and (energy == 0).all(), energy.tolist()


def test_pipeline_leaves_no_temp_file(pipeline):
    assert not _temp_files(pipeline)
    expected = {path for name, path in ART.items() if name != "figures"}
    expected |= {"reports/figures/value_maps.png", "reports/figures/embeddings.png"}
    assert _files(pipeline) - {"params.yaml"} == expected
