"""Render docs/results.md, the results page, from the paper's claims (docs/claims.yaml) and the committed result
files (results.csv, metrics.json, ... of the root, experiments/ and pacman/): per claim, the paper's number, ours
(mean and [min, max] over seeds), a verdict, our figure and the command that regenerates it; then where the paper is
silent and what we chose; then the results beyond the paper (``beyond``: each a generated table, included as it is).

  python scripts/results_page.py            # writes docs/results.md (make results)
  python scripts/results_page.py --check    # exit 1 if docs/results.md is not what the files give now

Verdicts: ``at or above`` (ours is at least the paper's number, or at most it where lower is better), ``below``, or
``not comparable`` (the paper gives no number, or the claim says our protocol differs: ``comparable: false``).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from pathlib import Path

import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
CLAIMS = ROOT / "docs" / "claims.yaml"
PAGE = ROOT / "docs" / "results.md"
VERDICTS = ("at or above", "below", "not comparable")
CLAIM_KEYS = {"id", "where", "claim", "paper", "better", "ours", "comparable", "figure", "command", "note"}
SILENT_KEYS = {"what", "choice", "param"}
BEYOND_KEYS = {"title", "what", "table", "figure", "command"}
#: an optional key of a beyond entry: a table of per-group means of some columns of a results file (floors, say)
MEANS_KEYS = {"file", "by", "columns", "caption"}


class ClaimError(ValueError):
    """A claim that cannot be rendered; the message names the claim."""


def _json_value(data, key: str, where: str) -> float:
    for part in key.split("."):
        if not isinstance(data, dict) or part not in data:
            raise ClaimError(f"{where}: no key {key!r}")
        data = data[part]
    if not isinstance(data, (int, float)) or isinstance(data, bool):
        raise ClaimError(f"{where}: {key!r} is not a number")
    return float(data)


@functools.lru_cache(maxsize=None)
def _csv(path: Path) -> pd.DataFrame:
    """A results CSV, read once per render however many claims and beside entries read it (do not modify it)."""
    return pd.read_csv(path)


def ours(claim: dict, root: Path = ROOT, spec: dict | None = None) -> dict:
    """Our value of a claim: {"mean", "min", "max", "n"} over the rows (seeds) its ``ours`` selects (or ``spec``, a
    selection of the same form: file, column or key, filter)."""
    where = f"claim {claim.get('id')!r}"
    spec = (claim.get("ours") or {}) if spec is None else spec
    path = root / str(spec.get("file", ""))
    if not path.is_file():
        raise ClaimError(f"{where}: no results file {spec.get('file')!r}")
    if path.suffix == ".json":
        value = _json_value(json.loads(path.read_text()), str(spec.get("key", "")), where)
        return {"mean": value, "min": value, "max": value, "n": 1}
    frame = _csv(path)
    column = spec.get("column")
    if column not in frame.columns:
        raise ClaimError(f"{where}: {spec['file']} has no column {column!r}")
    for key, value in (spec.get("filter") or {}).items():
        if key not in frame.columns:
            raise ClaimError(f"{where}: {spec['file']} has no column {key!r} to filter on")
        frame = frame[frame[key] == value]
    if frame.empty:
        raise ClaimError(f"{where}: the filter keeps no row of {spec['file']}")
    if "seed" in frame.columns and frame["seed"].duplicated().any():
        raise ClaimError(f"{where}: the filter keeps two rows of one seed; filter on what else varies")
    values = frame[column].astype(float)
    return {"mean": values.mean(), "min": values.min(), "max": values.max(), "n": len(values)}


def beside(claim: dict, root: Path = ROOT) -> list[tuple[str, dict]]:
    """The numbers drawn beside ours (``ours.beside``: each a label and a column of the same file, read on the same
    rows, or on those of its own ``filter``, which extends the claim's): floors, another variant, the same run at
    another budget. [(label, value)]."""
    spec = claim.get("ours") or {}
    out = []
    for entry in spec.get("beside") or []:
        if not isinstance(entry, dict) or set(entry) - {"label", "column", "filter"} or not entry.get("label"):
            raise ClaimError(f"claim {claim.get('id')!r}: each beside entry has a label, a column and maybe a filter")
        other = {
            "file": spec.get("file"),
            "column": entry.get("column"),
            "filter": {**(spec.get("filter") or {}), **(entry.get("filter") or {})},
        }
        out.append((entry["label"], ours(claim, root, other)))
    return out


def verdict(claim: dict, value: dict) -> str:
    """The claim's verdict (:data:`VERDICTS`)."""
    paper = claim.get("paper")
    if paper is None or claim.get("comparable", True) is False or math.isnan(value["mean"]):
        return "not comparable"
    better = claim.get("better")
    if better not in ("higher", "lower"):
        raise ClaimError(f"claim {claim.get('id')!r}: better must be higher or lower when paper is a number")
    ok = value["mean"] >= paper if better == "higher" else value["mean"] <= paper
    return "at or above" if ok else "below"


def _number(x: float) -> str:
    if math.isnan(x):
        return "NaN"
    return f"{x:.3g}" if abs(x) >= 1000 or (x != 0 and abs(x) < 0.01) else f"{x:.3f}"


def _stats(value: dict) -> str:
    """mean, and [min, max] over the seeds where there are several."""
    text = _number(value["mean"])
    if value["n"] > 1:
        text += f" [{_number(value['min'])}, {_number(value['max'])}], {value['n']} seeds"
    return text


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def check(data: dict, root: Path = ROOT) -> None:
    """Refuse a claims file that does not follow its schema (unknown keys, repeated ids, missing figures)."""
    if not isinstance(data, dict) or set(data) - {"claims", "silent", "beyond"}:
        raise ClaimError("docs/claims.yaml: must be a mapping with claims, silent and beyond")
    seen = set()
    for claim in data.get("claims") or []:
        cid = claim.get("id")
        unknown = set(claim) - CLAIM_KEYS
        if unknown:
            raise ClaimError(f"claim {cid!r}: unknown keys {sorted(unknown)}")
        for key in ("id", "where", "claim", "ours", "command"):
            if not claim.get(key):
                raise ClaimError(f"claim {cid!r}: {key} is required")
        if cid in seen:
            raise ClaimError(f"claim {cid!r}: the id is used twice")
        seen.add(cid)
        if claim.get("figure") and not (root / claim["figure"]).is_file():
            raise ClaimError(f"claim {cid!r}: no figure {claim['figure']!r}")
    for entry in data.get("silent") or []:
        if set(entry) != SILENT_KEYS:
            raise ClaimError(f"silent: each entry has exactly {sorted(SILENT_KEYS)}, got {sorted(entry)}")
    for entry in data.get("beyond") or []:
        if set(entry) - {"means"} != BEYOND_KEYS:
            raise ClaimError(
                f"beyond: each entry has exactly {sorted(BEYOND_KEYS)} (and maybe means), got {sorted(entry)}"
            )
        if "means" in entry and set(entry["means"]) != MEANS_KEYS:
            raise ClaimError(f"beyond {entry['title']!r}: means has exactly {sorted(MEANS_KEYS)}")
        for key in ("table", "figure"):
            if not (root / entry[key]).is_file():
                raise ClaimError(f"beyond {entry['title']!r}: no {key} {entry[key]!r}")


def render(data: dict, root: Path = ROOT) -> str:
    """The page's Markdown."""
    _csv.cache_clear()  # the files as they are now
    check(data, root)
    rows, counts = [], dict.fromkeys(VERDICTS, 0)
    for claim in data.get("claims") or []:
        value = ours(claim, root)
        v = verdict(claim, value)
        counts[v] += 1
        ours_text = _stats(value)
        extra = "; ".join(f"{label} {_stats(v)}" for label, v in beside(claim, root))
        paper = "none given" if claim.get("paper") is None else _number(float(claim["paper"]))
        figure = f"[figure]({Path('..') / claim['figure']})" if claim.get("figure") else ""
        source = claim["ours"]
        what = source.get("column") or source.get("key")
        note = f" {claim['note']}" if claim.get("note") else ""
        number = _cell(f"`{what}` of {source['file']}.{note}" + (f" Beside it: {extra}." if extra else ""))
        rows.append(
            f"| {_cell(claim['where'])} | {_cell(claim['claim'])} | {paper} | {ours_text} | {v} | {number} | "
            f"{figure} | `{_cell(claim['command'])}` |"
        )
    lines = [
        "# Results: the paper's claims beside ours",
        "",
        "This page says what reproduced and how well: one line per claim of the paper, its number where it gives "
        "one, ours from the committed result files (mean and [min, max] over seeds), and a verdict. It is generated "
        "by `python scripts/results_page.py` (`make results`) from `docs/claims.yaml` and those files; do not edit it "
        "by hand (a test fails when it is stale).",
        "",
        f"Verdicts: {counts['at or above']} at or above the paper, {counts['below']} below, "
        f"{counts['not comparable']} not comparable (the paper gives no number, or our protocol differs).",
        "",
        "| where | the paper's claim | paper | ours | verdict | our number | figure | regenerate |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
        *rows,
        "",
        "## Where the paper is silent, and what we chose",
        "",
        "| what | our choice | param |",
        "| --- | --- | --- |",
        *(f"| {_cell(s['what'])} | {_cell(s['choice'])} | `{_cell(s['param'])}` |" for s in data.get("silent") or []),
        "",
    ]
    for entry in data.get("beyond") or []:  # results beyond the paper: their generated tables, as they are
        lines += [
            f"## Beyond the paper: {entry['title']}",
            "",
            " ".join(str(entry["what"]).split()),
            f"Figure: [{entry['figure']}]({Path('..') / entry['figure']}); regenerate: `{entry['command']}`.",
            "",
            (root / entry["table"]).read_text().rstrip("\n"),
            "",
        ]
        if "means" in entry:
            lines += [*_means_table(entry["means"], root), ""]
    return "\n".join(lines)


def _means_table(spec: dict, root: Path) -> list[str]:
    """A caption and a Markdown table: the mean of each of ``columns`` over the rows of ``file`` per ``by`` group."""
    path = root / spec["file"]
    if not path.is_file():
        raise ClaimError(f"means: no results file {spec['file']!r}")
    frame = _csv(path)
    missing = [c for c in [*spec["by"], *spec["columns"]] if c not in frame.columns]
    if missing:
        raise ClaimError(f"means: {spec['file']} has no column {missing[0]!r}")
    means = frame.groupby(list(spec["by"]), sort=True)[list(spec["columns"])].mean()
    head = [*spec["by"], *spec["columns"]]
    rows = [
        "| " + " | ".join([*(str(k) for k in (key if isinstance(key, tuple) else (key,))), *map(_number, vals)]) + " |"
        for key, vals in zip(means.index, means.to_numpy())
    ]
    return [
        " ".join(str(spec["caption"]).split()),
        "",
        "| " + " | ".join(head) + " |",
        "| " + " | ".join("---" for _ in head) + " |",
        *rows,
    ]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if docs/results.md is stale")
    args = p.parse_args()
    try:
        text = render(yaml.safe_load(CLAIMS.read_text()))
    except ClaimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    if args.check:
        if PAGE.read_text() != text:
            print("docs/results.md is stale: run python scripts/results_page.py (make results)", file=sys.stderr)
            sys.exit(1)
        print("docs/results.md is what docs/claims.yaml and the result files give")
        return
    PAGE.write_text(text)
    print(f"wrote {PAGE.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
