"""Look at the built documentation in a real browser: headless Chromium, driven by Playwright.

Serves ``docs/_build/html`` on a loopback port, loads the index, one API page, one gallery page and
the page with the paper's equations (which MathJax must typeset), and fails (exit 1) on a console
error, an uncaught page error, a request that failed or was answered with an error status, a
request for anything off this machine (the site must work offline), or an image that did not
load. Saves a full-page screenshot of each page to
``docs/_build/screenshots/``.

Usage (after ``make docs``)::

    .venv/bin/python docs/check_site.py
    .venv/bin/python docs/check_site.py --skip-if-no-browser   # CI where chromium cannot be had

Chromium is Debian's package (``apt-get install chromium``); Playwright only drives it, so nothing
is downloaded at run time.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import shutil
import sys
import tempfile
import threading
from pathlib import Path
from urllib.parse import urlsplit

DOCS = Path(__file__).resolve().parent
SITE = DOCS / "_build" / "html"
SHOTS = DOCS / "_build" / "screenshots"
PAGES = {
    "index": "index.html",
    "api": "api/generated/infocontrol.control_information.html",
    "gallery": "generated_gallery/plot_rank_gridworld.html",
    # The equations: MathJax is served by the site itself and must typeset them offline.
    "equations": "guide/control_information.html",
}
# Pages whose equations must have been typeset (MathJax replaces each with an mjx-container).
TYPESET = {"equations"}
# The flags that work in this sandbox: no GPU, no network services of Chrome's own.
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# Every <img> must have loaded and have a size; returns the sources of those that did not.
BROKEN_IMAGES = """() => Array.from(document.images)
    .filter(img => !img.complete || img.naturalWidth === 0)
    .map(img => img.currentSrc || img.src)"""


def find_chromium() -> str | None:
    """The Chromium binary: Debian's real executable, else whatever ``chromium`` is on PATH."""
    for candidate in ("/usr/lib/chromium/chromium", shutil.which("chromium"),
                      shutil.which("chromium-browser")):  # fmt: skip
        if candidate and Path(candidate).is_file():
            return candidate
    return None


def serve(root: Path) -> tuple[http.server.ThreadingHTTPServer, str]:
    """A quiet static server for ``root`` on 127.0.0.1 and a free port, in a daemon thread."""

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):  # the problems are reported below, not per request
            pass

    handler = functools.partial(Quiet, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}/"


def check_page(context, base: str, name: str, path: str) -> list[str]:
    """Load one page, wait for it to settle, screenshot it; the problems found."""
    problems: list[str] = []
    page = context.new_page()
    page.set_viewport_size({"width": 1280, "height": 900})
    page.on(
        "console",
        lambda msg: problems.append(f"console {msg.type}: {msg.text}")
        if msg.type == "error" else None,
    )
    page.on("pageerror", lambda exc: problems.append(f"page error: {exc}"))
    page.on("requestfailed", lambda req: problems.append(
        f"request failed: {req.url} ({req.failure})"))
    page.on("response", lambda resp: problems.append(
        f"HTTP {resp.status}: {resp.url}") if resp.status >= 400 else None)

    def offline_only(route):
        if urlsplit(route.request.url).hostname == "127.0.0.1":
            route.continue_()
        else:
            problems.append(f"request off this machine: {route.request.url}")
            route.abort()

    page.route("**/*", offline_only)
    response = page.goto(base + path, wait_until="networkidle")
    if response is None or not response.ok:
        problems.append(f"could not load {path}")
    page.wait_for_timeout(500)  # MathJax and the theme's scripts finish their work
    problems += [f"image did not load: {src}" for src in page.evaluate(BROKEN_IMAGES)]
    if name in TYPESET and not page.evaluate("document.querySelectorAll('mjx-container').length"):
        problems.append("no equation was typeset (MathJax did not run)")
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=True)
    title = page.title()
    page.close()
    print(f"{name:8s} {path}: {title!r}, {len(problems)} problem(s), "
          f"screenshot {SHOTS / (name + '.png')}")  # fmt: skip
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--skip-if-no-browser",
        action="store_true",
        help="print a warning and exit 0 when chromium or playwright is missing (else exit 2)",
    )
    args = parser.parse_args(argv)
    missing = []
    chromium = find_chromium()
    if chromium is None:
        missing.append("chromium (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing.append("playwright (pip install -e '.[docs]')")
    if missing:
        banner = "!" * 78
        print(f"{banner}\ndocs/check_site.py: NOT RUN -- the site was NOT looked at in a browser:"
              f"\n  missing {', '.join(missing)}\n{banner}", file=sys.stderr)  # fmt: skip
        return 0 if args.skip_if_no_browser else 2
    if not (SITE / "index.html").is_file():
        print(f"docs/check_site.py: no built site at {SITE}: run `make docs` first",
              file=sys.stderr)  # fmt: skip
        return 2
    missing_pages = [p for p in PAGES.values() if not (SITE / p).is_file()]
    if missing_pages:
        print(f"docs/check_site.py: pages missing from the build: {missing_pages}",
              file=sys.stderr)  # fmt: skip
        return 1

    server, base = serve(SITE)
    problems: dict[str, list[str]] = {}
    try:
        with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
            # A fresh profile every run: nothing cached from an earlier build.
            context = p.chromium.launch_persistent_context(
                profile, executable_path=chromium, headless=True, args=FLAGS
            )
            try:
                for name, path in PAGES.items():
                    problems[name] = check_page(context, base, name, path)
            finally:
                context.close()
    finally:
        server.shutdown()
    failed = {name: found for name, found in problems.items() if found}
    for name, found in failed.items():
        for problem in found:
            print(f"FAIL {name}: {problem}", file=sys.stderr)
    # Not "N passed, N failed": CI reads such a line as the test runner's count.
    print(f"site check: {len(PAGES) - len(failed)} of {len(PAGES)} pages without a problem")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
