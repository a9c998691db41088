"""The viewer apps that tests/viewer and `make live-figures` drive: Lichtblick's web builds (read
from ../shared/viewers beside the checkout, or $RIG_VIEWERS), each unpacked once into a cache
folder and served on 127.0.0.1 with the rig's layout as its default layout, and Debian's Chromium
driven by Playwright (no browser download); read as a user reads the app.

The site answers HTTP range requests (a recorded bag opened as a remote file reads its MCAP in
ranges; Python's http.server does not)."""
from __future__ import annotations

import base64
import datetime
import hashlib
import http.server
import json
import os
import re
import shutil
import socket
import tarfile
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from aofc_rig.configs import source_root
from rig_foxglove import layout

LAYOUT = layout.LAYOUT_FILE
BUILDS_ENV = "RIG_VIEWERS"
"""The folder that holds the viewer archives, if not ../shared/viewers beside the repository."""
CACHE_ENV = "RIG_VIEWERS_CACHE"
PLACEHOLDER = "/*LICHTBLICK_SUITE_DEFAULT_LAYOUT_PLACEHOLDER*/"
"""What index.html holds where a deployment puts its default layout (Lichtblick's Dockerfile)."""
CHROMIUM_ARGS = ("--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader")
VIEWPORT = {"width": 1600, "height": 1000}
WAIT_S = 120.0
"""[s] Wall time for the app to show a thing (it renders after a few seconds; 2 shared cores)."""
LOOP_NODES = ("aofc_node", "actuator_node", "pendulum_node", "reference_node")
LOOP_ROWS = {"aofc_node": "aofc_controller: aofc_node: controller",
             "actuator_node": "ecp205_amplifier: actuator_node: amplifier",
             "pendulum_node": "ecp205_pendulum: pendulum_node: plant",
             "reference_node": "reference_gen: reference_node: reference"}
"""The Diagnostics panel's row of each loop node (hardware id: name)."""
PLOTS = [(panel, [series["label"] for series in config["paths"]])
         for panel, config in layout.panels(json.loads(LAYOUT.read_text())) if panel.startswith("Plot!")]


@dataclass(frozen=True)
class Viewer:
    """One Lichtblick web build: its version and the WebSocket subprotocols it offers, in its order."""

    version: str
    subprotocols: tuple[str, ...]

    @property
    def archive(self) -> str:
        return f"lichtblick-{self.version}-web.tar.xz"

    @property
    def label(self) -> str:
        return f"lichtblick-{self.version}"


NEWEST = Viewer("1.28.1", ("foxglove.sdk.v1", "foxglove.websocket.v1"))
OLDER = Viewer("1.19.0", ("foxglove.websocket.v1",))
VIEWERS = (NEWEST, OLDER)


def builds_folder() -> Path:
    return Path(os.environ.get(BUILDS_ENV) or source_root().parent.parent / "shared" / "viewers")


def missing_builds() -> str | None:
    """None, or the one line that says which archive is missing and where to get it."""
    folder = builds_folder()
    missing = [v.archive for v in VIEWERS if not (folder / v.archive).is_file()]
    if not missing:
        return None
    return (f"the viewer apps need {', '.join(missing)} in {folder} (set {BUILDS_ENV} to the folder that holds "
            "them): Lichtblick's web builds, built from github.com/lichtblick-suite/lichtblick as "
            "shared/viewers/README.md says")


def cache_folder() -> Path:
    return Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "rig-viewers")


def unpacked(viewer: Viewer) -> Path:
    """The folder of ``viewer``'s static files (index.html and its assets), unpacked once per archive."""
    archive = builds_folder() / viewer.archive
    digest = hashlib.sha256(archive.read_bytes()).hexdigest()[:16]
    target = cache_folder() / f"{viewer.label}-{digest}"
    if not (target / "index.html").is_file():
        partial = target.with_name(target.name + f".part{os.getpid()}")
        shutil.rmtree(partial, ignore_errors=True)
        with tarfile.open(archive, "r:xz") as tar:
            tar.extractall(partial, filter="data")
        (inner,) = [p for p in partial.iterdir() if p.is_dir()]
        shutil.rmtree(target, ignore_errors=True)
        inner.rename(target)
        shutil.rmtree(partial, ignore_errors=True)
    return target


def with_layout(index_html: str, layout_json: str) -> str:
    """index.html with ``layout_json`` as the app's default layout."""
    if PLACEHOLDER not in index_html:
        raise AssertionError(f"index.html holds no {PLACEHOLDER}: not a Lichtblick web build")
    return index_html.replace(PLACEHOLDER, layout_json)


_RANGE = re.compile(r"bytes=(\d*)-(\d*)$")


class Site:
    """``root``'s files on http://127.0.0.1:PORT/, index.html with ``layout`` as its default layout,
    and ``files`` (URL path -> file) beside them; every file answers range requests."""

    def __init__(self, root: Path, layout: Path = LAYOUT, files: dict[str, Path] | None = None) -> None:
        index = with_layout((root / "index.html").read_text(), layout.read_text()).encode()
        self.files = {"/layout.json": layout, **(files or {})}
        """URL path -> file, served beside the build's own files (add a recorded bag here)."""
        served = self.files
        site = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (http.server's name)
                path = self.path.split("?", 1)[0]
                if path in ("/", "/index.html"):
                    return self.send(index, "text/html")
                file = served.get(path) or root / path.lstrip("/")
                if ".." in Path(path).parts or not file.is_file():
                    return self.send_error(404)
                site.requested.append(path)
                return self.send(file.read_bytes(), self.guess(file))

            def guess(self, file: Path) -> str:
                return {".js": "text/javascript", ".wasm": "application/wasm", ".json": "application/json",
                        ".html": "text/html", ".css": "text/css", ".svg": "image/svg+xml",
                        ".png": "image/png"}.get(file.suffix, "application/octet-stream")

            def send(self, body: bytes, content_type: str) -> None:
                match = _RANGE.match(self.headers.get("Range", ""))
                start, end, status = 0, len(body) - 1, 200
                if match and (match[1] or match[2]):
                    if match[1]:
                        start, end = int(match[1]), min(int(match[2] or end), end)
                    else:
                        start = max(0, len(body) - int(match[2]))
                    status = 206
                    site.ranges += 1
                self.send_response(status)
                self.send_header("Content-Type", content_type)
                self.send_header("Accept-Ranges", "bytes")
                self.send_header("Content-Length", str(end - start + 1))
                if status == 206:
                    self.send_header("Content-Range", f"bytes {start}-{end}/{len(body)}")
                self.end_headers()
                self.wfile.write(body[start:end + 1])

            def log_message(self, *args) -> None:
                pass

        self.requested: list[str] = []
        self.ranges = 0
        """Range requests answered (206)."""
        self._server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self._server.server_port}"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    def live(self, ws_url: str) -> str:
        """The app's address that connects to the bridge at ``ws_url`` on load."""
        return f"{self.url}/?ds=foxglove-websocket&ds.url={ws_url}"

    def remote_file(self, path: str) -> str:
        return f"{self.url}/?ds=remote-file&ds.url={self.url}{path}"

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def chromium() -> str | None:
    return shutil.which("chromium")


MISSING_BROWSER = "the viewer apps need Debian's chromium: `make browser` installs it (as root)"


@contextmanager
def browser() -> Iterator[object]:
    """Debian's Chromium, headless, through Playwright; closed with Playwright's driver on the way out."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=chromium(), args=list(CHROMIUM_ARGS))
        try:
            yield launched
        finally:
            launched.close()


DIAGNOSTICS_JS = """() => [...document.querySelectorAll('[data-testid^="diagnostic-summary-node-row-"]')].map(row => {
  const name = row.querySelector('.MuiListItemText-primary');
  const message = row.querySelector('.MuiListItemText-secondary');
  return [name ? name.textContent : '', message ? message.textContent : '',
          message ? getComputedStyle(message).color : ''];
})"""
LEVELS = {"rgb(16, 124, 16)": "OK", "rgb(235, 168, 0)": "WARN", "rgb(219, 53, 83)": "ERROR",
          "rgb(111, 109, 121)": "STALE"}
"""The colour of a Diagnostics row's message at each level, as both versions' light theme gives it
(read from the panel's own level menu, which colours each level's name alike)."""
PANEL = '[data-testid="panel-mouseenter-container {}"]'
CLOCK_JS = r"""() => {
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  for (let node = walker.nextNode(); node; node = walker.nextNode()) {
    const text = node.textContent.trim();
    const found = text.match(/\d{4}-\d\d-\d\d \d{1,2}:\d\d:\d\d\.\d{3} [AP]M/) || text.match(/^\d+\.\d{9}$/);
    if (found) return found[0];
  }
  return null;
}"""
"""The app's clock in its bar ("ws://... rig /foxglove_node / 2026-12-24 9:37:00.717 AM GMT"; a time
near the epoch, as simulated time is, in seconds: "29.992000000"): the first such text on the page
(the Log panel's times have no date)."""
LOAD_TIMEOUT_MS = 120_000


def open_app(browser, url: str) -> "App":
    """A new tab in a fresh profile (so that the default layout applies) at ``url``."""
    context = browser.new_context(viewport=VIEWPORT, timezone_id="UTC", locale="en-US")
    context.set_default_timeout(LOAD_TIMEOUT_MS)  # each step of a busy app can take seconds here
    page = context.new_page()
    page.goto(url, timeout=LOAD_TIMEOUT_MS)
    return App(page)


class App:
    """One tab of the app, read as a user reads it: the title, the panels' text, the colour of each
    Diagnostics row."""

    def __init__(self, page) -> None:
        self.page = page

    def close(self) -> None:
        self.page.context.close()

    def second_tab(self) -> "App":
        """Another tab of the same profile (its saved layout, as a user's second tab has)."""
        page = self.page.context.new_page()
        page.goto(self.page.url, timeout=LOAD_TIMEOUT_MS)
        return App(page)

    def title(self) -> str:
        return self.page.title()

    def clock_s(self) -> float | None:
        """The app's current time [s since the epoch], from its bar (None before it has one)."""
        found = self.page.evaluate(CLOCK_JS)
        if found is None or "-" not in found:
            return None if found is None else float(found)
        stamp = datetime.datetime.strptime(found, "%Y-%m-%d %I:%M:%S.%f %p")
        return stamp.replace(tzinfo=datetime.timezone.utc).timestamp()

    def panel(self, panel_id: str):
        return self.page.locator(PANEL.format(panel_id))

    def text(self, panel_id: str) -> str:
        return self.panel(panel_id).inner_text()

    def diagnostics(self) -> dict[str, tuple[str, str]]:
        """{row name: (level, message)} of the Diagnostics panel's rows."""
        rows = self.page.evaluate(DIAGNOSTICS_JS)
        return {name: (LEVELS.get(color, color), message) for name, message, color in rows}

    def legend_values(self, panel_id: str, labels: list[str], hover: bool = True) -> dict[str, str]:
        """{series label: the value the legend shows beside it} of a Plot panel, hovering over its
        chart (both versions show each series' value at the hovered time there; 1.19.0 its latest
        too), or as it is (``hover`` False: at a run's end, both show each series' latest value)."""
        if hover:
            box = self.panel(panel_id).bounding_box()
            self.page.mouse.move(box["x"] + box["width"] * 0.75, box["y"] + box["height"] * 0.75)
        lines = [line.strip() for line in self.text(panel_id).splitlines() if line.strip()]
        return {line: lines[i + 1] for i, line in enumerate(lines[:-1]) if line in labels}

    def legend_numbers(self, panel_id: str, labels: list[str], hover: bool = True) -> dict[str, float] | None:
        """{series label: its number in the legend} if every one of ``labels`` shows a number, else None."""
        shown = self.legend_values(panel_id, labels, hover)
        try:
            return {label: float(shown[label]) for label in labels}
        except (KeyError, ValueError):
            return None


def screenshot(page, path: Path) -> Path | None:
    """``page`` as a PNG at ``path`` (through the DevTools protocol: Playwright's own screenshot waits
    for fonts that this app never reports loaded); None if the page did not answer."""
    try:
        shot = page.context.new_cdp_session(page).send("Page.captureScreenshot", {"format": "png"})
    except Exception:  # noqa: BLE001 (a picture for a report: a page gone is no picture, not an error)
        return None
    path.write_bytes(base64.b64decode(shot["data"]))
    return path
