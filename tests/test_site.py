"""The course website in a real browser: every page of a built site, in headless Chromium.

Build the site first (``python -m cso_tutorial book --out site``), then run
``pytest -m browser tests/test_site.py`` (CI does both). ``CSO_TUTORIAL_SITE`` names another
built folder; ``CSO_TUTORIAL_CHROMIUM`` another browser binary (default: Debian's
``/usr/bin/chromium``). The test fails, never skips, when the site or the browser is missing:
in CI a missing site is a broken build.

Each page is served from localhost and must: have a title; load every image (a decoded picture,
not a broken icon); typeset every piece of math with the MathJax copy the site ships (no raw TeX
left, no MathJax error); log no JavaScript error; fetch nothing from another host (the site works
offline); and link only to pages and files that exist in the site, anchors included.
"""

from __future__ import annotations

import functools
import http.server
import os
import threading
from pathlib import Path
from urllib.parse import unquote, urljoin, urlparse

import pytest

from cso_tutorial.settings import repo_root

pytestmark = pytest.mark.browser

#: Chromium's flags for a closed network (no background connections, no first-run pages).
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

# Runs in the page: what the test checks, measured after MathJax has finished.
PAGE_FACTS = """async () => {
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    await MathJax.startup.promise;
  }
  const imgs = [...document.querySelectorAll('article img')];
  await Promise.all(imgs.map(i => i.complete ? null : new Promise(r => {
    i.addEventListener('load', r); i.addEventListener('error', r); })));
  const math = [...document.querySelectorAll('.math')];
  return {
    title: document.title,
    images: imgs.map(i => ({src: i.getAttribute('src'), ok: i.complete && i.naturalWidth > 0})),
    math: math.length,
    typeset: math.filter(m => m.querySelector('mjx-container')).length,
    mathErrors: document.querySelectorAll('mjx-merror').length,
    links: [...document.querySelectorAll('a[href]')].map(a => a.getAttribute('href')),
    ids: [...document.querySelectorAll('[id]')].map(e => e.id),
  };
}"""


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # one line per request would bury the report
        pass


def site_dir() -> Path:
    return Path(os.environ.get("CSO_TUTORIAL_SITE", repo_root() / "site"))


def pages(site: Path) -> list[Path]:
    """Every page: the HTML files outside ``_static`` (the theme's templates) and ``.book``."""
    skip = {".book", "_static"}
    return sorted(p for p in site.rglob("*.html") if not skip & set(p.relative_to(site).parts))


@pytest.fixture(scope="module")
def site():
    folder = site_dir()
    assert (folder / "index.html").is_file(), (
        f"no built site in {folder}: run `python -m cso_tutorial book --out {folder}` first"
    )
    return folder


@pytest.fixture(scope="module")
def server(site):
    handler = functools.partial(QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    binary = os.environ.get("CSO_TUTORIAL_CHROMIUM", "/usr/bin/chromium")
    assert Path(binary).is_file(), f"no Chromium at {binary}: apt-get install chromium"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=binary, args=CHROMIUM_ARGS)
        yield b
        b.close()


def visit(browser, url: str) -> dict:
    """Open ``url``; the page's facts, its JavaScript errors and its requests to other hosts."""
    page = browser.new_page()
    errors, foreign, failed = [], [], []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on(
        "request",
        lambda r: foreign.append(r.url) if urlparse(r.url).hostname not in ("127.0.0.1",) else None,
    )
    page.on("requestfailed", lambda r: failed.append(r.url))
    page.goto(url, wait_until="load")
    facts = page.evaluate(PAGE_FACTS)
    page.close()
    return {**facts, "errors": errors, "foreign": foreign, "failed": failed}


def broken_links(site: Path, page: Path, links: list[str], ids_of) -> list[str]:
    """The relative links of ``page`` whose file (or anchor) is not in the site."""
    bad = []
    base = "/" + page.relative_to(site).as_posix()
    for href in links:
        parsed = urlparse(href)
        if parsed.scheme or parsed.netloc or href.startswith("mailto:"):
            continue
        target = urlparse(urljoin(base, href))
        path = site / unquote(target.path).lstrip("/")
        if path.is_dir():
            path = path / "index.html"
        if not path.is_file():
            bad.append(href)
        elif target.fragment and path.suffix == ".html":
            if unquote(target.fragment) not in ids_of(path):
                bad.append(href)
    return bad


def test_every_page_loads_cleanly(site, server, browser):
    found = pages(site)
    assert len(found) > 10, f"only {len(found)} pages in {site}"
    ids: dict[Path, set[str]] = {}
    links: dict[Path, list[str]] = {}
    problems = []
    notebook_pages = 0
    for page in found:
        rel = page.relative_to(site).as_posix()
        facts = visit(browser, server + rel)
        ids[page], links[page] = set(facts["ids"]), facts["links"]
        if rel.startswith("notebooks/"):
            notebook_pages += 1
            if not facts["images"]:
                problems.append(f"{rel}: a notebook page without a single figure")
        if not facts["title"].strip() or "&lt;no title&gt;" in facts["title"]:
            problems.append(f"{rel}: no title")
        problems += [
            f"{rel}: image does not load: {i['src']}" for i in facts["images"] if not i["ok"]
        ]
        if facts["typeset"] < facts["math"] or facts["mathErrors"]:
            problems.append(
                f"{rel}: math typeset {facts['typeset']} of {facts['math']}, "
                f"{facts['mathErrors']} MathJax errors"
            )
        problems += [f"{rel}: JavaScript error: {e}" for e in facts["errors"]]
        problems += [f"{rel}: fetches from another host: {u}" for u in facts["foreign"]]
        problems += [f"{rel}: request failed: {u}" for u in facts["failed"]]
    # Links last: every page's anchors are known by then (a link into _static has none to check).
    for page, hrefs in links.items():
        rel = page.relative_to(site).as_posix()
        bad = broken_links(site, page, hrefs, lambda path: ids.get(path, set()))
        problems += [f"{rel}: broken link {h}" for h in bad]
    assert notebook_pages >= 1, "the site has no notebook pages"
    assert not problems, f"{len(problems)} problems:\n" + "\n".join(problems[:400])


def test_landing_page_and_a_notebook_page_screenshots(site, server, browser, tmp_path):
    """The landing page shows the course and its results; a notebook page has figures and math."""
    shots = Path(os.environ.get("CSO_TUTORIAL_SCREENSHOTS", tmp_path))
    shots.mkdir(parents=True, exist_ok=True)
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.goto(server + "index.html", wait_until="load")
    text = page.inner_text("article")
    assert "the CSO paper" in text and "the short-range paper" in text
    assert page.locator("article table").count() >= 3, "the results tables are missing"
    assert page.locator("nav a[href*='notebooks/']").count() >= 1, "no notebook in the sidebar"
    page.screenshot(path=str(shots / "landing.png"))
    notebooks = sorted((site / "notebooks").glob("*.html"))
    # The frontiers notebook shows math and figures together; any notebook in a partial build.
    chosen = [p for p in notebooks if p.name.startswith("03_")] or notebooks
    page.goto(server + chosen[0].relative_to(site).as_posix(), wait_until="load")
    page.evaluate("async () => { if (window.MathJax) await MathJax.startup.promise; }")
    assert page.locator("article img").count() >= 1
    page.locator("article img").first.scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "notebook.png"), full_page=False)
    page.close()
