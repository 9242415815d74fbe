"""Rendered pages checked in a real browser: headless Chromium, 1280 px wide, as a reader sees.

`check_pages` opens each page, waits for it to load, and reports what a reader would notice:
the page wider than the window (horizontal overflow) or a block whose content is cut off
(wider than its box, which scrolls or hides it), an image that does not load, and errors
on the browser's console (scripts, resources that fail). It writes a screenshot of each whole
page. `element_screenshot` takes a picture of one element (the README's verdict matrix).

Chromium is driven over its DevTools protocol on a pipe (``--remote-debugging-pipe``: JSON
messages ended by a NUL byte, commands on the child's fd 3, answers on its fd 4), so nothing
listens on a port and nothing beyond the standard library and the browser is needed. Where
no Chromium is installed (Debian's ``chromium`` package), `find_chromium` returns None and the
command says so and stops without failing (``make check-pages`` is then a note, not a check).
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rsrl.files import atomic_write

WIDTH = 1280
"""The window's width in CSS pixels: every page must fit it."""
HEIGHT = 900
"""The window's height (a screenshot takes the whole page)."""
LOAD_TIMEOUT = 60.0
"""Seconds a page may take to load before the check gives up on it."""
MATRIX = "table.matrix"
"""The index's verdict matrix, pictured for the README (`VERDICTS_PICTURE`)."""
VERDICTS_PICTURE = "verdicts.png"
"""The matrix's picture among the screenshots; the README shows a copy (docs/verdicts.png)."""
MAX_SHOT_HEIGHT = 30000
"""The tallest screenshot taken, in CSS pixels (a longer page is cut there)."""
BROWSERS = ("chromium", "chromium-browser", "google-chrome")
"""The executables tried, in order (`RSRL_CHROMIUM` names another)."""

_PROBE = """(() => {
  const width = window.innerWidth;
  const name = (e) => e.tagName.toLowerCase() + (e.id ? '#' + e.id : '') +
    (typeof e.className === 'string' && e.className.trim()
      ? '.' + e.className.trim().split(/\\s+/).join('.') : '');
  const cut = [], wide = [];
  for (const e of document.querySelectorAll('body *')) {
    const style = getComputedStyle(e), box = e.getBoundingClientRect();
    if (['auto', 'scroll', 'hidden'].includes(style.overflowX) && e.clientWidth > 0
        && e.scrollWidth > e.clientWidth + 1) {
      cut.push(name(e) + ' (' + e.scrollWidth + ' px in ' + e.clientWidth + ')');
    }
    if (box.right > width + 1 && box.width > 0) {
      wide.push(name(e) + ' (right edge ' + Math.round(box.right) + ' px)');
    }
  }
  const images = [...document.images].filter((i) => !i.complete || i.naturalWidth === 0)
    .map((i) => (i.getAttribute('src') || '').slice(0, 80));
  return {scrollWidth: document.documentElement.scrollWidth, width, cut: cut.slice(0, 5),
          wide: wide.slice(0, 5), images,
          height: Math.ceil(document.documentElement.scrollHeight)};
})()"""


@dataclass
class PageCheck:
    """What the browser found on one page; `problems` is empty when a reader sees it whole."""

    page: Path
    screenshot: Path | None = None
    problems: list[str] = field(default_factory=list)


def find_chromium() -> str | None:
    """The Chromium executable: `RSRL_CHROMIUM`, else the first of `BROWSERS` on the PATH."""
    named = os.environ.get("RSRL_CHROMIUM")
    if named:
        return shutil.which(named)
    return next((found for name in BROWSERS if (found := shutil.which(name))), None)


class BrowserError(RuntimeError):
    """The browser could not be started or stopped answering; the message says which."""


class _Browser:
    """One headless Chromium and its DevTools pipe: commands out, answers and events in."""

    def __init__(self, executable: str, profile: Path) -> None:
        to_browser_read, self._to_browser = os.pipe()
        self._from_browser, from_browser_write = os.pipe()
        high = [_high_fd(fd) for fd in (to_browser_read, from_browser_write)]
        for fd in (to_browser_read, from_browser_write):
            os.close(fd)

        def plumb() -> None:  # in the child: its fd 3 reads our commands, its fd 4 answers
            os.dup2(high[0], 3)
            os.dup2(high[1], 4)

        self.process = subprocess.Popen(
            [executable, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
             "--no-default-browser-check", "--hide-scrollbars", "--mute-audio",
             "--remote-debugging-pipe", f"--user-data-dir={profile}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            pass_fds=(3, 4, *high), preexec_fn=plumb,
        )  # fmt: skip
        for fd in high:
            os.close(fd)
        self._buffer = b""
        self._next = 0
        self.events: list[dict[str, Any]] = []

    def send(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float = LOAD_TIMEOUT) -> dict[str, Any]:  # fmt: skip
        """Send a command and wait for its answer; events that arrive meanwhile are kept."""
        self._next += 1
        message: dict[str, Any] = {"id": self._next, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._receive(deadline)
            if reply.get("id") == self._next:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error'].get('message', reply['error'])}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method: str, timeout: float = LOAD_TIMEOUT) -> dict[str, Any]:
        """The first event called `method`, kept or arriving within `timeout` seconds."""
        deadline = time.monotonic() + timeout
        while True:
            for k, event in enumerate(self.events):
                if event.get("method") == method:
                    return self.events.pop(k)
            self.events.append(self._receive(deadline))

    def _receive(self, deadline: float) -> dict[str, Any]:
        import select

        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_browser], [], [], left)[0]:
                raise BrowserError(f"the browser gave no answer within {LOAD_TIMEOUT:g} s")
            chunk = os.read(self._from_browser, 1 << 20)
            if not chunk:
                raise BrowserError("the browser closed its DevTools pipe (it exited)")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def close(self) -> None:
        with suppress(BrowserError, OSError):
            self.send("Browser.close", timeout=10)
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        for fd in (self._to_browser, self._from_browser):
            os.close(fd)


def _high_fd(fd: int) -> int:
    """A copy of `fd` numbered 10 or more, clear of the child's 3 and 4."""
    import fcntl

    return fcntl.fcntl(fd, fcntl.F_DUPFD, 10)


@contextmanager
def browser(executable: str) -> Iterator[_Browser]:
    """A headless Chromium for the block, with a throwaway profile."""
    with tempfile.TemporaryDirectory(prefix="rsrl-chromium-") as profile:
        opened = _Browser(executable, Path(profile))
        try:
            yield opened
        finally:
            opened.close()


def _open(chrome: _Browser, page: Path) -> tuple[str, str]:
    """A new tab showing `page` loaded, WIDTH wide: its target and session."""
    target = chrome.send("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = chrome.send("Target.attachToTarget", {"targetId": target, "flatten": True})[
        "sessionId"
    ]
    for domain in ("Page", "Runtime", "Log"):
        chrome.send(f"{domain}.enable", session=session)
    chrome.send("Emulation.setDeviceMetricsOverride", {"width": WIDTH, "height": HEIGHT,
                "deviceScaleFactor": 1, "mobile": False}, session=session)  # fmt: skip
    chrome.events.clear()
    chrome.send("Page.navigate", {"url": page.resolve().as_uri()}, session=session)
    chrome.wait_for("Page.loadEventFired")
    return target, session


def _console_errors(events: Sequence[dict[str, Any]]) -> list[str]:
    """The errors a page's console showed: console.error calls, exceptions, failed loads."""
    errors = []
    for event in events:
        method, params = event.get("method"), event.get("params", {})
        if method == "Runtime.consoleAPICalled" and params.get("type") == "error":
            texts = [str(a.get("value", a.get("description", ""))) for a in params.get("args", [])]
            errors.append("console error: " + " ".join(texts)[:200])
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            text = details.get("exception", {}).get("description") or details.get("text", "")
            errors.append(f"uncaught exception: {text[:200]}")
        elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
            entry = params["entry"]
            errors.append(f"{entry.get('source', 'log')} error: {entry.get('text', '')[:200]}"
                          + (f" ({entry['url'][:80]})" if entry.get("url") else ""))  # fmt: skip
    return errors


def check_page(chrome: _Browser, page: Path, screenshots: Path | None) -> PageCheck:
    """Open `page`, list what a reader would notice, and save a screenshot under `screenshots`."""
    check = PageCheck(page)
    target, session = _open(chrome, page)
    probe = chrome.send("Runtime.evaluate", {"expression": _PROBE, "returnByValue": True,
                        "awaitPromise": True}, session=session)["result"]["value"]  # fmt: skip
    time.sleep(0.2)  # let late console messages of the load arrive
    chrome.send("Runtime.evaluate", {"expression": "0"}, session=session)
    if probe["scrollWidth"] > probe["width"]:
        where = "; ".join(probe["wide"]) or "an element"
        check.problems.append(
            f"horizontal overflow: {probe['scrollWidth']} px wide in a {probe['width']} px "
            f"window ({where})"
        )
    check.problems += [f"content cut off: {where}" for where in probe["cut"]]
    check.problems += [f"image does not load: {src or '(no src)'}" for src in probe["images"]]
    check.problems += _console_errors(chrome.events)
    chrome.events.clear()
    if screenshots is not None:
        height = min(max(probe["height"], HEIGHT), MAX_SHOT_HEIGHT)
        check.screenshot = _capture(chrome, session, screenshots / f"{page.stem}.png",
                                    {"x": 0, "y": 0, "width": WIDTH, "height": height})  # fmt: skip
    chrome.send("Target.closeTarget", {"targetId": target})
    return check


def _capture(
    chrome: _Browser, session: str, out: Path, clip: dict[str, float], scale: float = 1.0
) -> Path:
    shot = chrome.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True,
                       "clip": {**clip, "scale": scale}}, session=session)  # fmt: skip
    data = base64.b64decode(shot["data"])
    return atomic_write(out, lambda t: t.write_bytes(data))


def element_screenshot(
    executable: str, page: Path, selector: str, out: Path, scale: float = 1.0
) -> Path:
    """A PNG of the first element of `page` matching the CSS `selector` (the page WIDTH wide),
    its pixels `scale` times the page's."""
    with browser(executable) as chrome:
        _, session = _open(chrome, page)
        box = chrome.send("Runtime.evaluate", {"expression": (
            f"(() => {{ const b = document.querySelector({json.dumps(selector)})"
            ".getBoundingClientRect(); return {x: b.x + window.scrollX, y: b.y + window.scrollY,"
            " width: b.width, height: b.height}; })()"), "returnByValue": True},
            session=session)["result"]["value"]  # fmt: skip
        return _capture(chrome, session, out, box, scale)


def check_pages(
    pages: Sequence[Path], screenshots: Path | None, executable: str
) -> list[PageCheck]:
    """Check every page in one browser (see the module docstring)."""
    with browser(executable) as chrome:
        return [check_page(chrome, page, screenshots) for page in pages]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m rsrl.publish.browser [REPORTS]``: check every page under REPORTS (default
    reports/), screenshots in REPORTS/screenshots/ (and the index's verdict matrix as
    `VERDICTS_PICTURE`); exit 1 when a page has a problem."""
    parser = argparse.ArgumentParser(
        prog="python -m rsrl.publish.browser", description=main.__doc__
    )
    parser.add_argument("reports", nargs="?", type=Path, default=Path("reports"))
    args = parser.parse_args(argv)
    executable = find_chromium()
    if executable is None:
        print("check-pages: no Chromium here (Debian: apt-get install chromium); pages not checked")
        return 0
    pages = sorted(args.reports.glob("*.html"))
    if not pages:
        print(f"check-pages: {args.reports}: no pages; run `rsrl report` first", file=sys.stderr)
        return 2
    failed = 0
    for check in check_pages(pages, args.reports / "screenshots", executable):
        state = "ok" if not check.problems else f"{len(check.problems)} problem(s)"
        print(f"{check.page.name}: {state} (screenshot {check.screenshot})")
        for problem in check.problems:
            print(f"  - {problem}")
        failed += bool(check.problems)
    index = args.reports / "index.html"
    if index.is_file():
        picture = args.reports / "screenshots" / VERDICTS_PICTURE
        element_screenshot(executable, index, MATRIX, picture, scale=0.6)
        print(f"the index's verdict matrix: {picture}")
    print(f"check-pages: {len(pages) - failed} page(s) whole, {failed} with problems")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
