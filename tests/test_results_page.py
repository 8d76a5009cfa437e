"""The generated results page (scripts/results_page.py): the committed docs/results.md is what docs/claims.yaml and
the committed result files give; verdicts and our numbers on hand-made files; every malformed claim refused."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml
from stage_runner import load_script

ROOT = Path(__file__).resolve().parents[1]


page = load_script("scripts/results_page.py")


def test_the_committed_page_is_current():
    text = page.render(yaml.safe_load(page.CLAIMS.read_text()))
    assert page.PAGE.read_text() == text, "docs/results.md is stale: run python scripts/results_page.py"


@pytest.fixture
def files(tmp_path):
    rows = [
        {"env": e, "seed": s, "q": q} for e, base in (("a", 0.5), ("b", 0.1)) for s, q in enumerate([base, base + 0.2])
    ]
    pd.DataFrame(rows).to_csv(tmp_path / "r.csv", index=False)
    (tmp_path / "m.json").write_text(json.dumps({"test": {"quality": 0.75}}))
    (tmp_path / "f.png").write_bytes(b"png")
    return tmp_path


def claim(**changes):
    base = {
        "id": "c",
        "where": "Fig. 1",
        "claim": "it works",
        "paper": 0.55,
        "better": "higher",
        "ours": {"file": "r.csv", "column": "q", "filter": {"env": "a"}},
        "command": "make it",
    }
    return {**base, **changes}


def test_ours_is_the_mean_and_range_over_the_kept_seeds(files):
    value = page.ours(claim(), files)
    assert value["n"] == 2 and value["min"] == 0.5 and value["max"] == 0.7
    assert value["mean"] == pytest.approx(0.6, rel=1e-12)
    assert page.ours(claim(ours={"file": "m.json", "key": "test.quality"}), files) == {
        "mean": 0.75,
        "min": 0.75,
        "max": 0.75,
        "n": 1,
    }


@pytest.mark.parametrize(
    "changes, expected",
    [
        ({}, "at or above"),  # 0.6 >= 0.55
        ({"paper": 0.65}, "below"),
        ({"paper": 0.65, "better": "lower"}, "at or above"),
        ({"paper": 0.55, "better": "lower"}, "below"),
        ({"paper": None}, "not comparable"),
        ({"comparable": False}, "not comparable"),
    ],
)
def test_verdicts(files, changes, expected):
    c = claim(**changes)
    assert page.verdict(c, page.ours(c, files)) == expected


def test_the_page_counts_verdicts_and_links_the_figure(files):
    data = {
        "claims": [claim(figure="f.png"), claim(id="d", paper=0.9), claim(id="e", paper=None)],
        "silent": [{"what": "gamma", "choice": "0.9", "param": "env.gamma"}],
    }
    text = page.render(data, files)
    assert "Verdicts: 1 at or above the paper, 1 below, 1 not comparable" in text
    assert "| Fig. 1 | it works | 0.550 | 0.600 [0.500, 0.700], 2 seeds | at or above |" in text
    assert "[figure](../f.png)" in text
    assert "| gamma | 0.9 | `env.gamma` |" in text


def test_numbers_beside_ours_are_read_from_the_file(files):
    c = claim(ours={**claim()["ours"], "beside": [{"label": "env b", "column": "q", "filter": {"env": "b"}}]})
    assert page.beside(c, files)[0][0] == "env b"
    assert page.beside(c, files)[0][1]["mean"] == pytest.approx(0.2, rel=1e-12)
    text = page.render({"claims": [c]}, files)
    assert "Beside it: env b 0.200 [0.100, 0.300], 2 seeds." in text
    with pytest.raises(page.ClaimError, match="each beside entry has a label"):
        page.render({"claims": [claim(ours={**claim()["ours"], "beside": [{"column": "q"}]})]}, files)


def test_a_beyond_entry_may_add_a_table_of_means(files):
    (files / "t.md").write_text("table\n")
    means = {"file": "r.csv", "by": ["env"], "columns": ["q"], "caption": "Means per env."}
    entry = {"title": "x", "what": "w", "table": "t.md", "figure": "f.png", "command": "c", "means": means}
    text = page.render({"claims": [claim()], "beyond": [entry]}, files)
    assert text.endswith("Means per env.\n\n| env | q |\n| --- | --- |\n| a | 0.600 |\n| b | 0.200 |\n")
    with pytest.raises(page.ClaimError, match="means: r.csv has no column 'z'"):
        page.render({"beyond": [{**entry, "means": {**means, "columns": ["z"]}}]}, files)
    with pytest.raises(page.ClaimError, match="means has exactly"):
        page.render({"beyond": [{**entry, "means": {"file": "r.csv"}}]}, files)


def test_a_table_beyond_the_paper_is_included_as_it_is(files):
    (files / "t.md").write_text("| a | b |\n| --- | --- |\n| 1 | 2 |\n")
    entry = {"title": "baselines", "what": "HER beside the UVFA.", "table": "t.md", "figure": "f.png", "command": "c"}
    text = page.render({"claims": [claim()], "beyond": [entry]}, files)
    assert text.endswith(
        "## Beyond the paper: baselines\n\nHER beside the UVFA.\nFigure: [f.png](../f.png); "
        "regenerate: `c`.\n\n| a | b |\n| --- | --- |\n| 1 | 2 |\n"
    )


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"ours": {"file": "nope.csv", "column": "q"}}, "no results file"),
        ({"ours": {"file": "r.csv", "column": "z"}}, "no column 'z'"),
        ({"ours": {"file": "r.csv", "column": "q"}}, "two rows of one seed"),
        ({"ours": {"file": "r.csv", "column": "q", "filter": {"env": "c"}}}, "keeps no row"),
        ({"ours": {"file": "r.csv", "column": "q", "filter": {"x": 1}}}, "no column 'x' to filter on"),
        ({"ours": {"file": "m.json", "key": "test.nope"}}, "no key 'test.nope'"),
        ({"better": "sideways"}, "better must be higher or lower"),
    ],
)
def test_a_bad_claim_is_refused(files, changes, match):
    with pytest.raises(page.ClaimError, match=match):
        page.render({"claims": [claim(**changes)]}, files)


@pytest.mark.parametrize(
    "data, match",
    [
        ({"claims": [claim(colour="red")]}, "unknown keys"),
        ({"claims": [claim(), claim()]}, "used twice"),
        ({"claims": [claim(command="")]}, "command is required"),
        ({"claims": [claim(figure="nope.png")]}, "no figure"),
        ({"silent": [{"what": "x"}]}, "silent: each entry has exactly"),
        ({"other": []}, "must be a mapping with claims, silent and beyond"),
        ({"beyond": [{"title": "t"}]}, "beyond: each entry has exactly"),
        (
            {"beyond": [{"title": "t", "what": "w", "table": "no.md", "figure": "f.png", "command": "c"}]},
            "beyond 't': no table 'no.md'",
        ),
    ],
)
def test_a_malformed_claims_file_is_refused(files, data, match):
    with pytest.raises(page.ClaimError, match=match):
        page.render(data, files)
