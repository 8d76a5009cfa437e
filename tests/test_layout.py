"""The house rules of src/uvfa (issue 11): subpackages by layer, a public surface, no private names across modules.

Layers, lowest first: a module may import the uvfa subpackages of its own layer and those below it, never above.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "uvfa"
#: ``pipeline`` (what the stage scripts share: the one place that reads params files, the DVC contract) sits on top.
LAYERS = ("core", "envs", "data", "models", "learn", "cluster", "plots", "experiments", "pipeline")
MODULES = sorted(p for p in SRC.rglob("*.py"))
CLIENTS = sorted(
    [*MODULES, *(ROOT / "stages").glob("*.py"), *(ROOT / "scripts").glob("*.py"), *(ROOT / "benchmarks").glob("*.py")]
)


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def layer_of(path: Path) -> str | None:
    parts = path.relative_to(SRC).parts
    return parts[0] if len(parts) > 1 else None


def uvfa_imports(tree: ast.AST):
    """(module, names, node) for each ``import uvfa.x`` / ``from uvfa.x import ...`` anywhere in ``tree``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "uvfa":
                    yield a.name, [], node
        elif (
            isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "uvfa" and node.level == 0
        ):
            yield node.module, [a.name for a in node.names], node


def test_the_layers_are_the_subpackages():
    found = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert found == set(LAYERS)
    # every module lives in a layer's subpackage; cli.py (the `uvfa` command) sits above them all
    assert {p.name for p in SRC.glob("*.py")} == {"__init__.py", "cli.py"}, "every module lives in a layer's subpackage"


@pytest.mark.parametrize("path", MODULES, ids=rel)
def test_no_module_imports_a_higher_layer(path):
    own = layer_of(path)
    rank = LAYERS.index(own) if own else len(LAYERS)
    for module, names, node in uvfa_imports(ast.parse(path.read_text())):
        parts = module.split(".")
        targets = [parts[1]] if len(parts) > 1 else [n for n in names if n in LAYERS]
        for target in targets:
            assert LAYERS.index(target) <= rank, (
                f"{rel(path)}:{node.lineno} ({own}) imports uvfa.{target}, a higher layer"
            )


@pytest.mark.parametrize("path", CLIENTS, ids=rel)
def test_no_private_name_crosses_a_module(path):
    tree = ast.parse(path.read_text())
    modules = {}
    for module, names, node in uvfa_imports(tree):
        for name in names:
            assert not name.startswith("_"), f"{rel(path)}:{node.lineno} imports private {module}.{name}"
        if isinstance(node, ast.ImportFrom):
            modules.update({(a.asname or a.name): module for a in node.names})
        else:
            modules.update({(a.asname or a.name): a.name for a in node.names})
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules:
            assert not node.attr.startswith("_") or node.attr.startswith("__"), (
                f"{rel(path)}:{node.lineno} uses private {node.value.id}.{node.attr}"
            )


@pytest.mark.parametrize("layer", LAYERS)
def test_each_subpackage_has_a_public_surface(layer):
    package = importlib.import_module(f"uvfa.{layer}")
    assert package.__doc__, f"uvfa.{layer} has no docstring"
    names = getattr(package, "__all__", None)
    assert names, f"uvfa.{layer} has no __all__"
    assert len(set(names)) == len(names), f"uvfa.{layer}.__all__ repeats a name"
    for name in names:
        assert not name.startswith("_") and hasattr(package, name), f"uvfa.{layer}.__all__ names {name!r}"


def test_modules_with_an_all_export_what_they_define():
    for path in MODULES:
        if path.name == "__init__.py":
            continue
        module = importlib.import_module(".".join(path.relative_to(SRC.parent).with_suffix("").parts))
        for name in getattr(module, "__all__", ()):
            assert hasattr(module, name), f"{rel(path)}: __all__ names {name!r}, which it does not define"


def _root_stage_scripts() -> list[Path]:
    import yaml

    from uvfa.pipeline.contract import script_of

    dvc_file = ROOT / "dvc.yaml"
    return sorted({script_of(dvc_file, e) for e in yaml.safe_load(dvc_file.read_text())["stages"].values()})


@pytest.mark.parametrize("script", _root_stage_scripts(), ids=rel)
def test_no_root_stage_imports_the_experiments(script):
    """A stage imports ``uvfa.experiments`` only if it runs an experiment (experiments/ and pacman/, section 5.2):
    the root pipeline's stages never do, so editing a figure's module reruns none of them."""
    from uvfa.pipeline.contract import import_closure

    experiments = SRC / "experiments"
    found = sorted(rel(p) for p in import_closure(script) if experiments in p.parents)
    assert not found, f"{rel(script)} imports the experiments layer: {found}"
