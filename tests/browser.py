"""Headless Chromium for the Meshcat tests: screenshots, the page's DOM, and
the scene paths that Meshcat's control panel lists."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-quic", "--no-first-run", "--disable-component-update", "--disable-sync",
    "--hide-scrollbars", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
]


def chromium_or_skip() -> str:
    """Chromium's executable; skips where it is missing (fails in CI, which
    must run these tests: scripts/setup.sh --test installs it)."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        message = ("chromium is not installed (apt-get install chromium, or "
                   "scripts/setup.sh --test as root): the browser tests are skipped")
        if os.environ.get("CI"):
            pytest.fail(message.replace("are skipped", "cannot run in CI"))
        pytest.skip(message)
    return exe


def load_page(exe: str, url: str, png: Path, size: tuple[int, int] = (960, 600),
              budget_ms: int = 1000, timeout_s: float = 90.0) -> str:
    """Opens ``url``, waits ``budget_ms`` of the page's (virtual) time, writes a
    screenshot to ``png`` and returns the DOM."""
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run(
            [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--screenshot={png}",
             f"--window-size={size[0]},{size[1]}", f"--virtual-time-budget={budget_ms}",
             "--dump-dom", url],
            capture_output=True, text=True, timeout=timeout_s, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert png.is_file(), done.stderr[-2000:]
    return done.stdout


def changed_share(png_a: Path, png_b: Path, tolerance: int = 24) -> float:
    """The share of pixels whose colour differs between two screenshots."""
    from PIL import Image

    a = np.asarray(Image.open(png_a).convert("RGB"), dtype=int)
    b = np.asarray(Image.open(png_b).convert("RGB"), dtype=int)
    assert a.shape == b.shape
    return float(np.mean(np.abs(a - b).max(axis=2) > tolerance))


class _SceneTree(HTMLParser):
    """Meshcat's control panel nests one ``li.folder`` per scene node, titled
    by ``li.title``; this rebuilds the paths from that nesting."""

    def __init__(self):
        super().__init__()
        self.stack: list[tuple[str, str | None]] = []  # (tag, folder name)
        self.paths: set[str] = set()
        self._title = False

    def handle_starttag(self, tag, attrs):
        classes = (dict(attrs).get("class") or "").split()
        if tag == "li" and "title" in classes:
            self._title = True
        self.stack.append((tag, "" if tag == "li" and "folder" in classes else None))

    def handle_endtag(self, tag):
        while self.stack:
            if self.stack.pop()[0] == tag:
                break
        self._title = False

    def handle_data(self, data):
        if not self._title:
            return
        # The title names the innermost open folder.
        for i in range(len(self.stack) - 1, -1, -1):
            if self.stack[i][1] == "":
                self.stack[i] = (self.stack[i][0], data.strip())
                break
        names = [name for _, name in self.stack if name]
        # The outermost folder is the panel's own "Scene" folder.
        if len(names) > 1:
            self.paths.add("/" + "/".join(names[1:]))


def scene_paths(dom: str) -> set[str]:
    """Every scene path listed in the page's control panel."""
    parser = _SceneTree()
    parser.feed(dom)
    return parser.paths


def control_names(dom: str) -> set[str]:
    """The names of the page's buttons and sliders (Meshcat's controls)."""

    class Names(HTMLParser):
        def __init__(self):
            super().__init__()
            self.names: set[str] = set()
            self._in = False

        def handle_starttag(self, tag, attrs):
            self._in = tag == "span" and "property-name" in (dict(attrs).get("class") or "")

        def handle_data(self, data):
            if self._in:
                self.names.add(data.strip())
                self._in = False

    parser = Names()
    parser.feed(dom)
    return parser.names
