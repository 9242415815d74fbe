"""Pages checked in headless Chromium find what a reader would: a page wider than the window,
content cut off, an image that does not load, console errors; and take screenshots. Skipped,
with the reason, where Debian's chromium package is not installed."""

from __future__ import annotations

import base64
import io

import matplotlib.pyplot as plt
import pytest

from rsrl.publish import browser

CHROMIUM = browser.find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium installed (Debian: apt-get install chromium)"
)


def png() -> str:
    """A small PNG as a data URL."""
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [0, 1])
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode()


PAGES = {
    "whole": "<p>Fits.</p><img src='{png}' alt='a line'><table class='matrix'><tr><td>x</td>"
    "</tr></table>",
    "wide": "<div style='width: 2000px'>too wide</div>",
    "cut": "<div style='width: 400px; overflow-x: auto'><div style='width: 900px'>x</div></div>",
    "broken": "<img src='missing.png' alt='gone'>",
    "noisy": "<script>console.error('something broke')</script><p>text</p>",
    "throws": "<script>undefined_function()</script>",
}


@pytest.fixture(scope="module")
def checked(tmp_path_factory) -> dict[str, browser.PageCheck]:
    folder = tmp_path_factory.mktemp("pages")
    image = png()
    for name, body in PAGES.items():
        text = f"<!doctype html><html><head><meta charset='utf-8'></head><body>{body}</body></html>"
        (folder / f"{name}.html").write_text(text.replace("{png}", image))
    pages = sorted(folder.glob("*.html"))
    assert CHROMIUM is not None
    return {c.page.stem: c for c in browser.check_pages(pages, folder / "shots", CHROMIUM)}


def test_a_whole_page_passes_and_gets_its_screenshot(checked):
    whole = checked["whole"]
    assert whole.problems == []
    assert whole.screenshot is not None and whole.screenshot.read_bytes().startswith(b"\x89PNG")


def test_what_a_reader_would_notice_is_named(checked):
    (wide,) = checked["wide"].problems
    assert wide.startswith("horizontal overflow: ") and "px wide in a 1280 px window (div" in wide
    assert checked["cut"].problems == ["content cut off: div (900 px in 400)"]
    broken = checked["broken"].problems
    assert "image does not load: missing.png" in broken
    assert any("missing.png" in p and "error" in p for p in broken)  # the failed load, logged
    assert checked["noisy"].problems == ["console error: something broke"]
    (thrown,) = checked["throws"].problems
    assert thrown.startswith("uncaught exception: ReferenceError: undefined_function")


def test_an_element_is_pictured_alone(tmp_path, checked):
    page = checked["whole"].page
    out = browser.element_screenshot(CHROMIUM, page, "table.matrix", tmp_path / "m.png", 0.5)
    data = out.read_bytes()
    assert data.startswith(b"\x89PNG")
    width = int.from_bytes(data[16:20], "big")
    assert 0 < width < 100  # a one-cell table at half scale, not the page


def test_the_command_checks_a_folder_and_fails_on_a_problem(tmp_path, checked, capsys):
    folder = checked["whole"].page.parent
    assert browser.main([str(folder)]) == 1
    out = capsys.readouterr().out
    assert "whole.html: ok" in out and "wide.html: 1 problem(s)" in out
    assert "check-pages: 1 page(s) whole, 5 with problems" in out
    assert browser.main([str(tmp_path)]) == 2  # no pages


def test_without_chromium_the_command_says_so_and_passes(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("RSRL_CHROMIUM", "no-such-browser")
    assert browser.find_chromium() is None
    assert browser.main([str(tmp_path)]) == 0
    assert "no Chromium here" in capsys.readouterr().out
