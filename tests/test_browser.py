"""The plots pages of `dvc plots show` in a real browser (marker `browser`: `make test-browser`, not `make test`).

For each DVC project of the repository, `dvc plots show --out <tmp>` writes its page through the offline template
(vendor/vega/plots.html); headless Chromium (Debian's `chromium` package, driven by playwright, never a browser that
playwright downloads) opens it from file:// and the test asserts that
(a) every plot div draws: a Vega plot a canvas or SVG whose scenegraph holds data marks (items of marks of role
    `mark`: points, lines, bars) and whose pixels are not all the background; an image plot its images loaded;
(b) the page logs no console error and throws no uncaught error;
(c) no request leaves the machine: every request is routed, and any URL that is not file:// is aborted and listed.
A full-page screenshot of each page is saved as reports/browser/<project>.png. experiments/ and pacman/ declare no
plots (the root dvc.yaml declares theirs: DVC reads plots only in the project whose dvc.yaml declares them), so
dvc plots show writes no page there and their cases skip. test_the_checks_catch_dvc_renders_cdn_page runs the checks
on dvc-render's own CDN page, which must fail them.

The tests skip, with the reason, when Chromium or playwright is missing (`apt-get install chromium`; playwright is
in the test extras); with UVFA_REQUIRE_BROWSER=1 (.ci/run) they fail instead. Chromium: UVFA_CHROMIUM, else
`chromium` on PATH, else /usr/bin/chromium.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SCREENSHOTS = ROOT / "reports" / "browser"
#: Each DVC project of the repository by the name of its screenshot. The root dvc.yaml declares the plots of all
#: three (DVC reads plots only in the project whose dvc.yaml declares them); experiments/ and pacman/ declare none.
PROJECTS = {"root": ROOT, "experiments": ROOT / "experiments", "pacman": ROOT / "pacman"}
#: How long the page may take to embed every Vega plot (about 2 s for the root page's 18 on 2 cores).
EMBED_TIMEOUT_MS = 60_000

#: Runs before the page's scripts: wraps vegaEmbed as vega-embed defines it, to keep each plot's view (and any
#: embed failure) for the checks. The page's own calls go through unchanged.
RECORD_VIEWS = """
window.__uvfaEmbedCalls = [];
window.__uvfaViews = {};
window.__uvfaEmbedErrors = [];
(() => {
  let real;
  function recorded(el, spec, opts) {
    window.__uvfaEmbedCalls.push(String(el));
    const result = real(el, spec, opts);
    result.then(
      (r) => { window.__uvfaViews[String(el)] = r.view; },
      (e) => { window.__uvfaEmbedErrors.push(String(el) + ": " + e); },
    );
    return result;
  }
  Object.defineProperty(window, "vegaEmbed", {
    configurable: true,
    get() { return real && recorded; },
    set(value) { real = value; },
  });
})();
"""

#: Every top-level plot div of the page: its id, whether it is a Vega plot (vegaEmbed was called on it: vega-embed
#: replaces the div's script with the plot), and what it drew.
INSPECT = """
() => Array.from(document.querySelectorAll("body > div[id]")).map((div) => {
  const id = div.id;
  const vega = window.__uvfaEmbedCalls.includes("#" + id);
  const out = { id, vega, marks: 0, markGroups: 0, surface: null, painted: 0, images: [] };
  if (vega) {
    const view = window.__uvfaViews["#" + id];
    if (view) {
      const walk = (mark) => {
        if (mark.role === "mark" && mark.marktype !== "group") out.marks += mark.items.length;
        for (const item of mark.items || []) for (const child of item.items || []) walk(child);
      };
      walk(view.scenegraph().root);
    }
    const canvas = div.querySelector("canvas.marks");
    const svg = div.querySelector("svg.marks");
    if (canvas && canvas.width > 0 && canvas.height > 0) {
      out.surface = "canvas";
      const ctx = canvas.getContext("2d");
      const data = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
      const bg = [data[0], data[1], data[2], data[3]];
      for (let i = 0; i < data.length; i += 4) {
        if (data[i] !== bg[0] || data[i + 1] !== bg[1] || data[i + 2] !== bg[2] || data[i + 3] !== bg[3]) out.painted++;
      }
    } else if (svg) {
      out.surface = "svg";
      out.markGroups = Array.from(svg.querySelectorAll("[class*='mark-']")).filter((g) => g.childElementCount).length;
      out.painted = out.markGroups;
    }
  } else {
    out.images = Array.from(div.querySelectorAll("img")).map(
      (img) => ({ src: img.getAttribute("src"), ok: img.complete && img.naturalWidth > 0 }));
  }
  return out;
})
"""


def _missing(reason: str):
    if os.environ.get("UVFA_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{reason} (UVFA_REQUIRE_BROWSER=1)")
    pytest.skip(reason)


def _chromium() -> str | None:
    """UVFA_CHROMIUM when set (and only it), else `chromium` on PATH, else /usr/bin/chromium."""
    chosen = os.environ.get("UVFA_CHROMIUM")
    for candidate in (chosen,) if chosen else (shutil.which("chromium"), "/usr/bin/chromium"):
        if candidate and os.access(candidate, os.X_OK):
            return candidate
    return None


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("playwright is not installed (pip install -c constraints.txt -e '.[test]')")
    executable = _chromium()
    if executable is None:
        _missing(
            f"no Chromium at {os.environ.get('UVFA_CHROMIUM') or 'chromium, /usr/bin/chromium'}: apt-get install chromium"
        )
    with sync_playwright() as pw:
        # Debian's Chromium, never a browser playwright would download; headless, no GPU.
        browser = pw.chromium.launch(executable_path=executable, headless=True, args=["--disable-gpu"])
        yield browser
        browser.close()


def _plots_page(project: str, out: Path, *extra: str) -> Path | None:
    """`dvc plots show --out out` in the project: its page, or None when the project declares no plots."""
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "DVC_NO_ANALYTICS": "1"}
    proc = subprocess.run(
        [str(BIN / "dvc"), "plots", "show", *extra, "--out", str(out)],
        cwd=PROJECTS[project],
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, f"{project}: dvc plots show failed:\n{proc.stdout}\n{proc.stderr}"
    page = out / "index.html"
    if not page.is_file():
        assert "No plots were loaded" in proc.stdout + proc.stderr, f"{project}: no page:\n{proc.stdout}{proc.stderr}"
        return None
    return page


@dataclass
class Visit:
    """What one page did in the browser."""

    plots: list[dict] = field(default_factory=list)  # INSPECT's record of each plot div
    n_vega: int = 0  # vegaEmbed calls
    outside: list[str] = field(default_factory=list)  # URLs of requests that are not file://
    errors: list[str] = field(default_factory=list)  # console errors and uncaught errors
    warnings: list[str] = field(default_factory=list)  # the other console messages
    embed_errors: list[str] = field(default_factory=list)

    @property
    def undrawn(self) -> list[str]:
        """The plot divs that drew nothing: a Vega plot without a painted canvas or SVG holding data marks, an image
        plot without its images."""
        out = []
        for plot in self.plots:
            if plot["vega"]:
                if not (plot["surface"] and plot["marks"] > 0 and plot["painted"] > 0):
                    out.append(f"{plot['id']}: {plot['surface'] or 'no canvas or svg'}, {plot['marks']} marks")
            elif not plot["images"] or not all(img["ok"] for img in plot["images"]):
                out.append(f"{plot['id']}: images {plot['images']}")
        return out


def _visit(browser, page_file: Path, screenshot: Path | None = None) -> Visit:
    """Open the page from file:// with every request routed (any other URL aborted and listed), wait until each
    vegaEmbed call has embedded or failed, and inspect every plot div."""
    visit = Visit()
    context = browser.new_context(viewport={"width": 1280, "height": 900}, service_workers="block")

    def route(route):
        if route.request.url.startswith("file://"):
            route.continue_()
        else:
            visit.outside.append(route.request.url)
            route.abort()

    def console(message):
        (visit.errors if message.type == "error" else visit.warnings).append(f"console.{message.type}: {message.text}")

    context.route("**/*", route)
    page = context.new_page()
    page.on("request", lambda r: None if r.url.startswith("file://") else visit.outside.append(r.url))
    page.on("websocket", lambda ws: visit.outside.append(ws.url))
    page.on("console", console)
    page.on("pageerror", lambda e: visit.errors.append(f"uncaught: {e}"))
    page.add_init_script(RECORD_VIEWS)
    try:
        page.goto(page_file.as_uri(), wait_until="load")
        visit.n_vega = page.evaluate("() => window.__uvfaEmbedCalls.length")  # the page's scripts have run by load
        page.wait_for_function(
            "(n) => Object.keys(window.__uvfaViews).length + window.__uvfaEmbedErrors.length >= n",
            arg=visit.n_vega,
            timeout=EMBED_TIMEOUT_MS,
        )
        visit.embed_errors = page.evaluate("() => window.__uvfaEmbedErrors")
        visit.plots = page.evaluate(INSPECT)
        if screenshot is not None:
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(screenshot), full_page=True)
    finally:
        context.close()
    return visit


@pytest.mark.parametrize("project", list(PROJECTS))
def test_plots_page_renders_offline(project, browser, tmp_path):
    page_file = _plots_page(project, tmp_path / "plots")
    if page_file is None:
        pytest.skip(
            f"{project}/dvc.yaml declares no plots: dvc plots show writes no page there "
            "(the root dvc.yaml declares them, and the root page is tested)"
        )
    visit = _visit(browser, page_file, SCREENSHOTS / f"{project}.png")
    n_images = sum(1 for p in visit.plots if not p["vega"])
    print(f"{project}: {len(visit.plots)} plots ({visit.n_vega} Vega, {n_images} image), reports/browser/{project}.png")
    for line in visit.warnings:
        print(f"{project}: {line}")
    assert visit.plots, f"{project}: the page holds no plot div"
    assert not visit.outside, f"{project}: requests that leave the machine: {sorted(set(visit.outside))}"
    assert not visit.embed_errors, f"{project}: vegaEmbed failed: {visit.embed_errors}"
    assert not visit.errors, f"{project}: console errors: {visit.errors}"
    assert not visit.undrawn, f"{project}: plots not drawn: {visit.undrawn}"
    assert sum(p["vega"] for p in visit.plots) == visit.n_vega, f"{project}: vegaEmbed called on other elements"


def test_the_checks_catch_dvc_renders_cdn_page(browser, tmp_path):
    """The same root page through dvc-render's own template (Vega from a CDN): the checks must see the CDN requests
    (aborted), the errors and the undrawn Vega plots, so that a broken check does not pass silently."""
    from dvc_render.html import PAGE_HTML

    template = tmp_path / "cdn.html"
    template.write_text(PAGE_HTML, encoding="utf8")
    page_file = _plots_page("root", tmp_path / "plots", "--html-template", str(template))
    visit = _visit(browser, page_file)
    assert visit.outside and all(url.startswith("https://cdn.jsdelivr.net/npm/vega") for url in visit.outside)
    assert any("vegaEmbed is not" in e for e in visit.errors), visit.errors  # vega-embed never loaded
    n_vega = page_file.read_text(encoding="utf8").count("vegaEmbed(")  # the page's Vega plots (18 now)
    assert n_vega > 0 and visit.n_vega == 0 and len(visit.undrawn) == n_vega, visit.undrawn
