"""The offline template of `dvc plots show` (vendor/vega/plots.html, scripts/plots_template.py).

(a) the template is what scripts/plots_template.py writes from the vendored builds now;
(b) it holds dvc-render's plots placeholder and no `{scripts}` placeholder or remote script: the page loads nothing;
(c) every DVC project of the repository points `plots.html_template` at it.
tests/test_browser.py (`make test-browser`) opens the written pages in Chromium.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from configobj import ConfigObj  # the parser DVC reads its config with
from stage_runner import load_script

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "vendor" / "vega" / "plots.html"
PROJECTS = {"root": ROOT, "experiments": ROOT / "experiments", "pacman": ROOT / "pacman"}


def _load_generator():
    return load_script("scripts/plots_template.py")


def test_the_template_is_current():
    generator = _load_generator()
    assert generator.main(["--check"]) == 0, "vendor/vega/plots.html is stale: run python scripts/plots_template.py"


def test_the_template_loads_nothing_from_the_network():
    text = TEMPLATE.read_text(encoding="utf8")
    assert text.count("{plot_divs}") == 1 and "{scripts}" not in text
    assert not re.search(r"<script[^>]*\bsrc=", text), "the template must inline its scripts"
    assert text.count("<script") == 3  # vega, vega-lite, vega-embed


@pytest.mark.parametrize("project", sorted(PROJECTS))
def test_every_project_uses_the_template(project):
    dvc_dir = PROJECTS[project] / ".dvc"
    path = ConfigObj(str(dvc_dir / "config")).get("plots", {}).get("html_template")
    assert path, f"{project}: no plots.html_template in {dvc_dir / 'config'}"
    # DVC resolves a relative html_template against the project's .dvc/ (dvc.commands.plots)
    assert Path(os.path.normpath(dvc_dir / path)) == TEMPLATE
