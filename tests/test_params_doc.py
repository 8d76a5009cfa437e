"""docs/params.md: every param documented once, on its field, and the generated file current.

(a) every field of every schema dataclass has a meaning: a non-empty attribute docstring, or the doc of the shared
    field it is declared with (uvfa.core.validate.SharedField, kept in the field's metadata), never both;
(b) docs/params.md is what scripts/params_doc.py writes now;
(c) every key of every params file has a row in the generated text, under its file and section.
Each check is also run on a hand-made case that must fail, so that a broken check does not pass silently.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
import yaml
from stage_runner import load_script

from uvfa.core.validate import SharedField, check_int, check_positive_int, param

ROOT = Path(__file__).resolve().parents[1]


def _load_generator():
    return load_script("scripts/params_doc.py")


params_doc = _load_generator()
SCHEMA_CLASSES = sorted(
    {(section, cls) for _, schema, _ in params_doc.PARAMS_FILES for section, cls in schema.items()},
    key=lambda item: (item[0], item[1].__module__, item[1].__qualname__),
)


@pytest.fixture(scope="module")
def generated() -> str:
    return params_doc.render()


# --- (a) attribute docstrings -------------------------------------------------------------------


@pytest.mark.parametrize("section, cls", SCHEMA_CLASSES, ids=[f"{s}:{c.__module__}" for s, c in SCHEMA_CLASSES])
def test_every_field_has_a_docstring(section, cls):
    assert params_doc.undocumented(cls) == [], f"{cls.__module__}.{cls.__qualname__} ({section})"
    assert params_doc.documented_twice(cls) == [], f"{cls.__module__}.{cls.__qualname__} ({section})"


def test_schemas_are_those_the_stages_read():
    from uvfa.core.config import SECTIONS
    from uvfa.learn import pacman_config

    import _experiments

    schemas = {rel: schema for rel, schema, _ in params_doc.PARAMS_FILES}
    assert schemas["params.yaml"] is SECTIONS  # uvfa.pipeline.params.load_params's default
    assert schemas["experiments/params.yaml"] is _experiments.SECTIONS
    assert schemas["pacman/params.yaml"] is pacman_config.SECTIONS
    assert schemas["pacman/params_paper.yaml"] is pacman_config.SECTIONS


@dataclasses.dataclass(frozen=True)
class _Base:
    inherited: int = 1
    """documented in the base."""


_shared = SharedField(
    5,
    check_positive_int,
    doc="""a meaning written once,
    for every config that has the field.""",
)


@dataclasses.dataclass(frozen=True)
class _HandMade(_Base):
    """``hand``: a config written for this test."""

    documented: int = 1
    """what it means."""
    bare: int = 2
    blank: float = 0.5
    """ """
    after_a_comment: str = "x"
    # a comment is no docstring
    commented: str = "y"  # nor is a trailing one
    shared: int = _shared()
    shared_more: int = _shared(7, suffix=" (here: 7)")
    blank_shared: int = param(3, doc=" ")
    both: int = _shared()
    """an attribute docstring wins over the shared doc, and is reported."""


def test_missing_docstrings_are_reported():
    assert params_doc.undocumented(_HandMade) == ["bare", "blank", "after_a_comment", "commented", "blank_shared"]
    assert params_doc.documented_twice(_HandMade) == ["both"]
    docs = params_doc.field_docs(_HandMade)
    assert docs == {
        "inherited": "documented in the base.",
        "documented": "what it means.",
        "shared": "a meaning written once,\nfor every config that has the field.",
        "shared_more": "a meaning written once,\nfor every config that has the field (here: 7).",
        "both": "an attribute docstring wins over the shared doc, and is reported.",
    }


def test_a_shared_field_call_changes_only_what_it_names():
    """A shared field's call keeps its default, check and doc but for what it names; a check given replaces the
    shared one whole, its arguments included (so each config keeps its own check and message)."""
    by_name = {f.name: f for f in dataclasses.fields(_HandMade)}
    assert by_name["shared"].default == 5 and by_name["shared"].metadata["check"] == (check_positive_int, (), {})
    assert by_name["shared_more"].default == 7 and by_name["shared_more"].metadata["check"] == (
        check_positive_int,
        (),
        {},
    )
    rank = SharedField(7, check_positive_int, what="an integer >= 1", doc="n.")
    assert rank().metadata["check"] == (check_positive_int, (), {"what": "an integer >= 1"})
    assert rank(15, check_int).metadata["check"] == (check_int, (), {})
    assert "check" not in rank(15, None).metadata  # None: no check of its own
    assert rank.variant(suffix=" (the paper: 7)")().metadata["doc"] == "n (the paper: 7)."
    with pytest.raises(TypeError, match="without a check"):
        rank(15, what="an integer")


# --- (b) the committed file is current ----------------------------------------------------------


def test_docs_params_md_is_current(generated):
    current = params_doc.OUTPUT.read_text() if params_doc.OUTPUT.is_file() else None
    problem = params_doc.stale(generated, current)
    assert problem is None, f"{problem}\nrun: python scripts/params_doc.py"


def test_stale_file_is_reported(generated):
    changed = generated.replace("| `steps` |", "| `stepz` |", 1)
    assert changed != generated
    assert "stale" in params_doc.stale(generated, changed)
    assert "missing" in params_doc.stale(generated, None)
    assert params_doc.stale(generated, generated) is None


def test_check_exits_1_when_stale(tmp_path, monkeypatch, capsys):
    stale_file = tmp_path / "params.md"
    stale_file.write_text("# Params\n")
    monkeypatch.setattr(params_doc, "OUTPUT", stale_file)
    monkeypatch.setattr(params_doc, "ROOT", tmp_path)
    assert params_doc.main(["--check"]) == 1
    assert "run: python scripts/params_doc.py" in capsys.readouterr().err
    assert stale_file.read_text() == "# Params\n"  # --check writes nothing


def test_meaning_changes_the_text(generated, monkeypatch):
    """The generated text follows the docstrings: a reworded docstring makes the committed file stale."""
    cls = params_doc.PARAMS_FILES[0][1]["factorise"]
    real = params_doc.field_docs

    def reworded(klass):
        docs = real(klass)
        return {k: "reworded." for k in docs} if klass is cls else docs

    monkeypatch.setattr(params_doc, "field_docs", reworded)
    assert params_doc.render() != generated


# --- (c) every key of every params file is documented -------------------------------------------


def documented_keys(text: str) -> dict[str, dict[str, dict[str, str]]]:
    """file -> section -> key -> meaning, read back from the generated Markdown."""
    found: dict[str, dict[str, dict[str, str]]] = {}
    file = section = None
    for line in text.splitlines():
        if m := re.fullmatch(r"## `(.+)`", line):
            file, section = m.group(1), None
            found[file] = {}
        elif m := re.fullmatch(r"### `(.+)`", line):
            section = m.group(1)
            found[file][section] = {}
        elif section and (m := re.match(r"\| `([^`]+)` \|", line)):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            found[file][section][m.group(1)] = cells[-1]
    return found


def undocumented_keys(params: dict[str, dict], text: str) -> list[str]:
    """``file: section.key`` of every key set in ``params`` (file -> parsed YAML) with no row, or an empty meaning."""
    found = documented_keys(text)
    missing = []
    for rel, raw in params.items():
        for section, values in (raw or {}).items():
            for key in values or {}:
                if not found.get(rel, {}).get(section, {}).get(key):
                    missing.append(f"{rel}: {section}.{key}")
    return missing


def test_every_params_key_documented(generated):
    params = {rel: yaml.safe_load((ROOT / rel).read_text()) for rel, _, _ in params_doc.PARAMS_FILES}
    assert undocumented_keys(params, generated) == []
    # and every section of every schema has its table
    found = documented_keys(generated)
    for rel, schema, _ in params_doc.PARAMS_FILES:
        assert set(found[rel]) == set(schema), rel
        for section, cls in schema.items():
            assert list(found[rel][section]) == [f.name for f in dataclasses.fields(cls)], (rel, section)


def test_undocumented_key_is_reported(generated):
    params = {"params.yaml": {"regress": {"steps": 1, "momentum": 0.9}, "warmup": {"steps": 3}}}
    assert undocumented_keys(params, generated) == ["params.yaml: regress.momentum", "params.yaml: warmup.steps"]
    assert undocumented_keys({"nowhere.yaml": {"env": {"name": "x"}}}, generated) == ["nowhere.yaml: env.name"]


def test_values_differing_from_the_default_are_shown(generated):
    """pacman/params.yaml sets generate.steps to 40000 against the dataclass's 25000: both appear on its row."""
    rel = "pacman/params.yaml"
    steps = yaml.safe_load((ROOT / rel).read_text())["generate"]["steps"]
    generate_cls = params_doc.pacman_config.SECTIONS["generate"]
    block = generated.split(f"## `{rel}`")[1].split("### `generate`")[1].split("###")[0]
    row = next(line for line in block.splitlines() if line.startswith("| `steps` |"))
    assert f"`{generate_cls().steps}`" in row
    if steps != generate_cls().steps:
        assert "value here" in block and f"`{steps}`" in row
