"""docs/check_site.py finds what a reader would see broken: console errors, missing images.

Runs the real check (headless Chromium through Playwright) on tiny sites made here, one broken in
each way and one sound, so the check that CI runs on the built documentation can fail. Skipped
where Chromium or Playwright is missing (.ci/run installs both before the tests).
"""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
check_site = runpy.run_path(str(ROOT / "docs" / "check_site.py"), run_name="check_site")
pytest.importorskip("playwright.sync_api")
pytestmark = pytest.mark.skipif(check_site["find_chromium"]() is None, reason="no chromium")

# A 1x1 PNG, so that a sound page's image loads.
PIXEL = bytes.fromhex(
    "89504e470d0a1a0a0000000d4948445200000001000000010806000000"
    "1f15c4890000000d49444154789c6360000002000154a24f5d0000000049454e44ae426082"
)
SOUND = '<html><head><title>ok</title></head><body><img src="pixel.png"><p>fine</p></body></html>'


def _site(tmp_path: Path, broken: str | None) -> Path:
    site = tmp_path / "html"
    for page in check_site["PAGES"].values():
        (site / page).parent.mkdir(parents=True, exist_ok=True)
        up = "../" * page.count("/")  # the image sits at the site's root
        (site / page).write_text(SOUND.replace('src="pixel.png"', f'src="{up}pixel.png"'))
    (site / "pixel.png").write_bytes(PIXEL)
    if broken == "console":
        script = "<script>console.error('boom')</script>"
        (site / "index.html").write_text(SOUND.replace("<p>", script + "<p>"))
    elif broken == "image":
        (site / "index.html").write_text(SOUND.replace("pixel.png", "missing.png"))
    elif broken == "offline":
        (site / "index.html").write_text(SOUND.replace("pixel.png", "https://example.org/x.png"))
    return site


def _run(site: Path, tmp_path: Path, monkeypatch) -> int:
    main = check_site["main"]
    monkeypatch.setitem(main.__globals__, "SITE", site)
    monkeypatch.setitem(main.__globals__, "SHOTS", tmp_path / "shots")
    monkeypatch.setitem(main.__globals__, "TYPESET", set())  # the tiny pages have no equations
    return main([])


@pytest.mark.parametrize("broken", ["console", "image", "offline"])
def test_a_broken_page_fails_the_check(broken, tmp_path, monkeypatch, capsys):
    assert _run(_site(tmp_path, broken), tmp_path, monkeypatch) == 1
    assert "FAIL index" in capsys.readouterr().err


def test_a_sound_site_passes_and_is_photographed(tmp_path, monkeypatch):
    assert _run(_site(tmp_path, None), tmp_path, monkeypatch) == 0
    shots = sorted(p.name for p in (tmp_path / "shots").glob("*.png"))
    assert shots == sorted(f"{name}.png" for name in check_site["PAGES"])
