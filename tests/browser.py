"""Headless Chromium for the Meshcat tests, driven over the DevTools protocol
through a pipe (no extra packages): open a page, wait for Meshcat's scene,
read its scene paths and controls, press keys, click buttons, move sliders,
take screenshots."""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-quic", "--no-first-run", "--disable-component-update", "--disable-sync",
    "--hide-scrollbars", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
    "--remote-debugging-pipe",
]

REPLY_TIMEOUT_S = 60.0
# Every node of Meshcat's scene tree, as "/a/b" paths (``viewer`` is the page's).
_SCENE_PATHS_JS = """(() => {
  if (typeof viewer === 'undefined') return [];
  const out = [];
  const walk = (node, prefix) => {
    for (const [name, child] of Object.entries(node.children)) {
      out.push(prefix + '/' + name);
      walk(child, prefix + '/' + name);
    }
  };
  walk(viewer.scene_tree, '');
  return out;
})()"""
_CONTROL_JS = """(name => [...document.querySelectorAll('li.cr')].find(li => {
  const label = li.querySelector('.property-name');
  return label && label.textContent === name; }))"""


def find_chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def chromium_or_skip() -> str:
    """Chromium's executable; skips where it is missing (fails in CI, which
    must run these tests: scripts/setup.sh --test installs it)."""
    exe = find_chromium()
    if exe is None:
        message = ("chromium is not installed (apt-get install chromium, or "
                   "scripts/setup.sh --test as root): the browser tests are skipped")
        if os.environ.get("CI"):
            pytest.fail(message.replace("are skipped", "cannot run in CI"))
        pytest.skip(message)
    return exe


class Page:
    """One headless Chromium tab. Use as a context manager."""

    def __init__(self, exe: str, size: tuple[int, int] = (960, 600)):
        self._profile = tempfile.TemporaryDirectory()
        r, self._to_browser = os.pipe()  # the browser reads r
        self._from_browser, w = os.pipe()  # and writes w
        r, w = (_above_4(fd) for fd in (r, w))
        # The protocol's pipe is the browser's fds 3 (in) and 4 (out); bash
        # moves it there (no preexec_fn: this process runs Meshcat's threads).
        self._process = subprocess.Popen(
            [shutil.which("bash") or "/bin/bash", "-c",
             f'exec "$@" 3<&{r} 4>&{w} {r}<&- {w}>&-', "bash", exe, *CHROMIUM_FLAGS,
             f"--user-data-dir={self._profile.name}", f"--window-size={size[0]},{size[1]}",
             "about:blank"],
            pass_fds=(r, w), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(r)
        os.close(w)
        self._buffer, self._id = b"", 0
        targets = self._call("Target.getTargets")["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self._session = self._call("Target.attachToTarget", targetId=page["targetId"],
                                   flatten=True)["sessionId"]
        self.call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1],
                  deviceScaleFactor=1, mobile=False)

    def __enter__(self) -> Page:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _call(self, method: str, session: str | None = None, **params):
        self._id += 1
        message = {"id": self._id, "method": method, "params": params}
        if session:
            message["sessionId"] = session
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        while True:
            while b"\0" not in self._buffer:
                if not select.select([self._from_browser], [], [], REPLY_TIMEOUT_S)[0]:
                    raise RuntimeError(f"chromium did not answer {method}")
                chunk = os.read(self._from_browser, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"chromium closed during {method}")
                self._buffer += chunk
            raw, self._buffer = self._buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def call(self, method: str, **params):
        """A DevTools protocol command to the tab."""
        return self._call(method, self._session, **params)

    def eval(self, expression: str):
        reply = self.call("Runtime.evaluate", expression=expression, returnByValue=True,
                          awaitPromise=True)
        if "exceptionDetails" in reply:
            raise RuntimeError(f"{expression[:80]}: {reply['exceptionDetails']}")
        return reply["result"].get("value")

    def open(self, url: str, ready: list[str], timeout_s: float = 60.0) -> None:
        """Loads ``url`` and waits until the scene has every path in ``ready``."""
        self.call("Page.navigate", url=url)
        self.wait_for(lambda: set(ready) <= self.scene_paths(), timeout_s,
                      f"{url}: scene paths {ready}")

    def open_document(self, url: str, selector: str, timeout_s: float = 60.0) -> None:
        """Loads ``url`` (a page that is not Meshcat's) and waits until an
        element matches ``selector``."""
        self.call("Page.navigate", url=url)
        self.wait_for(lambda: self._matches(selector), timeout_s, f"{url}: {selector}")

    def _matches(self, selector: str) -> bool:
        try:
            return bool(self.eval(f"!!document.querySelector({json.dumps(selector)})"))
        except RuntimeError:  # the page is still loading
            return False

    def click_element(self, element_js: str) -> None:
        """A mouse click (press and release) at the middle of the element that
        the JavaScript expression ``element_js`` gives, scrolled into view."""
        x, y = self.eval(f"(() => {{ const e = {element_js}; e.scrollIntoView({{block: "
                         "'center', inline: 'center'}); const r = e.getBoundingClientRect(); "
                         "return [r.left + r.width / 2, r.top + r.height / 2]; })()")
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left",
                      clickCount=1)

    def wait_for(self, condition, timeout_s: float = 20.0, what: str = "") -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}")
            time.sleep(0.05)

    def scene_paths(self) -> set[str]:
        try:
            return set(self.eval(_SCENE_PATHS_JS))
        except RuntimeError:  # the page is still loading
            return set()

    def control_names(self) -> set[str]:
        """The labels of Meshcat's controls (buttons, sliders, ...)."""
        return set(self.eval(
            "[...document.querySelectorAll('li.cr .property-name')].map(e => e.textContent)"))

    def open_controls(self) -> None:
        """Unfolds Meshcat's control panel ("Open Controls")."""
        self.eval("void (viewer.gui.closed && viewer.gui.open())")

    def set_visible(self, path: str, visible: bool) -> None:
        """What the path's checkbox in the control panel does."""
        names = [n for n in path.split("/") if n]
        self.eval(f"viewer.set_property({json.dumps(names)}, 'visible', "
                  f"{json.dumps(visible)}); viewer.set_dirty()")

    def press_key(self, code: str, key_code: int) -> None:
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", type=kind, code=code, key=code,
                      windowsVirtualKeyCode=key_code)

    def click_button(self, name: str) -> None:
        self.eval(f"void {_CONTROL_JS}({json.dumps(name)}).querySelector('.button').click()")

    def set_slider(self, name: str, value: float) -> None:
        """Moves the slider to ``value`` (what dragging it or its keys do)."""
        self.eval(f"void viewer.gui_controllers[{json.dumps(name)}].setValue({float(value)!r})")

    def screenshot(self, png: Path) -> None:
        # Two animation frames: whatever arrived last has been drawn.
        self.eval("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        data = self.call("Page.captureScreenshot", format="png")["data"]
        Path(png).write_bytes(base64.b64decode(data))

    def close(self) -> None:
        if self._process.poll() is None:
            try:
                self._call("Browser.close")
            except (RuntimeError, OSError):
                pass
            try:
                self._process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        for fd in (self._to_browser, self._from_browser):
            try:
                os.close(fd)
            except OSError:
                pass
        self._profile.cleanup()


def _above_4(fd: int) -> int:
    """The same pipe end on a descriptor that fds 3 and 4 cannot clash with."""
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return moved


# Keys as the browser's events name them: (code, legacy key code).
KEY_CODES = {"ArrowLeft": 37, "ArrowUp": 38, "ArrowRight": 39, "ArrowDown": 40, "KeyR": 82}


def changed_pixels(png_a: Path, png_b: Path, tolerance: int = 24) -> np.ndarray:
    """Which pixels' colour differs between two screenshots (a boolean image)."""
    from PIL import Image

    a = np.asarray(Image.open(png_a).convert("RGB"), dtype=int)
    b = np.asarray(Image.open(png_b).convert("RGB"), dtype=int)
    assert a.shape == b.shape
    return np.abs(a - b).max(axis=2) > tolerance


def changed_share(png_a: Path, png_b: Path, tolerance: int = 24) -> float:
    """The share of pixels whose colour differs between two screenshots."""
    return float(np.mean(changed_pixels(png_a, png_b, tolerance)))
