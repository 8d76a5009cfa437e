"""Write vendor/vega/plots.html, the offline HTML template of `dvc plots show`, from the vendored libraries.

  python scripts/plots_template.py           # (re)write vendor/vega/plots.html
  python scripts/plots_template.py --check   # exit 1 if vendor/vega/plots.html is not what this would write

dvc-render's own page loads Vega, Vega-Lite and Vega-Embed from a CDN (its `{scripts}` placeholder), so it draws
nothing offline. This template inlines the three minified builds of vendor/vega/ (vendor/vega/README.md: versions
and source) and leaves the scripts placeholder out, so the page that `dvc plots show` writes loads nothing from the
network and works from file:// wherever `--out` puts it (a template beside the page could not follow it there).
The three DVC projects point at it with `plots.html_template` in their `.dvc/config` (a path relative to `.dvc/`).
tests/test_plots_template.py checks that the template is current and configured; tests/test_browser.py opens the
pages in Chromium (`make test-browser`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENDOR = ROOT / "vendor" / "vega"
OUTPUT = VENDOR / "plots.html"

#: The vendored builds, in load order: vega-lite needs the global `vega`, vega-embed both.
LIBRARIES = ("vega.min.js", "vega-lite.min.js", "vega-embed.min.js")

#: The placeholders dvc-render fills (dvc_render.html.HTML.embed replaces each `{name}` it knows).
PLOTS_PLACEHOLDER = "{plot_divs}"
REFRESH_PLACEHOLDER = "{refresh_tag}"
SCRIPTS_PLACEHOLDER = "{scripts}"

HEAD = """<!DOCTYPE html>
<html>
<head>
    <meta charset="utf-8">
    {refresh}
    <title>DVC Plot</title>
    <!-- Offline template of dvc plots show: vega, vega-lite and vega-embed inlined from vendor/vega/ by
         scripts/plots_template.py (do not edit by hand). dvc-render's CDN script tags are left out on purpose. -->
"""

TAIL = """    <style>
        table {{
            border-spacing: 15px;
        }}
    </style>
</head>
<body>
    {plots}
</body>
</html>
"""


def _inline(name: str) -> str:
    """One vendored build as an inline script, without its source-map comment (the map is not vendored)."""
    code = (VENDOR / name).read_text(encoding="utf8")
    lines = [line for line in code.splitlines() if not line.startswith("//# sourceMappingURL=")]
    code = "\n".join(lines).strip()
    for bad in ("</script", PLOTS_PLACEHOLDER, REFRESH_PLACEHOLDER, SCRIPTS_PLACEHOLDER):
        if bad in code:
            raise SystemExit(f"error: {name} contains {bad!r}: it cannot be inlined into the template as it is")
    return f'    <script type="text/javascript">/* {name} */\n{code}\n    </script>\n'


def render() -> str:
    """The template text: dvc-render's page with the three libraries inline and no CDN scripts."""
    scripts = "".join(_inline(name) for name in LIBRARIES)
    return HEAD.format(refresh=REFRESH_PLACEHOLDER) + scripts + TAIL.format(plots=PLOTS_PLACEHOLDER)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the template is not current")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = OUTPUT.read_text(encoding="utf8") if OUTPUT.is_file() else None
        if current != text:
            print(f"{OUTPUT.relative_to(ROOT)} is stale: run python scripts/plots_template.py", file=sys.stderr)
            return 1
        print(f"{OUTPUT.relative_to(ROOT)} is what the vendored builds give")
        return 0
    OUTPUT.write_text(text, encoding="utf8")
    print(f"wrote {OUTPUT.relative_to(ROOT)} ({len(text.encode()):,} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
