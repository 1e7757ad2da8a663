"""Real Rerun viewers for the tests: the headless native viewer, the web viewer in headless Chromium,
and a gRPC receiver that a test can kill.

The rerun executable comes with rerun-sdk, a dependency of neurospike: a viewer that is missing or
fails to start fails the test. Only what the machine may lack (a graphics adapter, chromium) goes
through :func:`conftest.missing_tool`: skipped on a developer's machine, failed under CI=true.

Why the native screenshot is deterministic: ``rerun --headless FILE --screenshot-to PNG`` takes its
picture a fixed number of frames (10) after start-up, whatever has been loaded by then, and the
time-series plots fit their y range only on the frames after the data arrived; so the picture is
sometimes of a half-loaded recording or of plots still at their default range [-1, 1]. Instead the
viewer here is driven over its control API (``rerun.Viewer``, formerly ``rerun.experimental.ViewerClient``:
``neurospike.viz.rerun_compat.viewer_client``): open the file,
wait until the viewer reports nothing left to load and the recording's timelines reach their
expected ends, then take screenshots until two consecutive frames are identical (the view settled).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

from conftest import missing_tool

WINDOW = (1400, 900)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(port: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return True
        except OSError:
            time.sleep(0.1)
    return False


def rerun_exe() -> str:
    # rerun-sdk, a dependency, installs it beside the interpreter: missing, the install is broken
    beside = Path(sys.executable).with_name("rerun")
    exe = str(beside) if beside.exists() else shutil.which("rerun")
    if exe is None:
        pytest.fail("no rerun executable beside the interpreter or on PATH: a broken rerun-sdk install")
    return exe


def stop(proc: subprocess.Popen, sig: int = signal.SIGTERM) -> None:
    """Stop a process started with ``start_new_session=True`` and everything it started (its group)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)


@contextmanager
def headless_viewer(tmp_path: Path, size: tuple[int, int] = WINDOW) -> Iterator["HeadlessViewer"]:
    """A headless native viewer (``rerun --headless``) on a free port, with a fixed window size."""
    exe = rerun_exe()
    port = free_port()
    log = open(tmp_path / f"viewer-{port}.log", "w")
    # own session: `rerun` may be a launcher that starts the real binary as a child; stop the whole group
    proc = subprocess.Popen([exe, "--headless", "--port", str(port), "--window-size", f"{size[0]}x{size[1]}",
                             "--hide-welcome-screen"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        if not wait_port(port, 30) or proc.poll() is not None:
            text = (tmp_path / f"viewer-{port}.log").read_text()[-500:]
            if "adapter" in text.lower():  # no GPU or software renderer: a tool the machine lacks
                missing_tool(f"no graphics adapter for the headless Rerun viewer: {text}")
            pytest.fail(f"the headless Rerun viewer did not start: {text}")
        from neurospike.viz.rerun_compat import viewer_client

        yield HeadlessViewer(viewer_client(f"rerun+http://127.0.0.1:{port}/proxy"))
    finally:
        stop(proc)
        log.close()


class HeadlessViewer:
    def __init__(self, client) -> None:
        self.client = client

    def load(self, rrd: Path, ends: dict[str, int], timeout: float = 60.0):
        """Open ``rrd`` and wait until it is loaded: nothing left to load, and every timeline in ``ends``
        reaches its expected last value. Returns the viewer state."""
        self.client.open(str(rrd))
        deadline = time.monotonic() + timeout
        while True:
            st = self.client.get_state()
            reached = {tl.name: tl.end for rec in st.recordings if rec.store_id == st.active_recording
                       for tl in rec.timelines}
            if not st.loading and all(reached.get(k) == v for k, v in ends.items()):
                # From Rerun 0.45 on a file opens playing from its start (no play state in the blueprint):
                # put the time cursor at the end, as the older viewers did, so that the view settles.
                self.client.set_time(play_state="following")
                return st
            if time.monotonic() > deadline:
                raise AssertionError(f"recording not loaded after {timeout} s: {reached} (want {ends}), {st.loading}")
            time.sleep(0.1)

    def screenshot(self, png: Path, max_frames: int = 8) -> np.ndarray:
        """Screenshots until two consecutive ones are identical (the plots have fitted their ranges)."""
        last = None
        for _ in range(max_frames):
            data = self.client.take_screenshot()
            digest = hashlib.sha256(data).hexdigest()
            if digest == last:
                png.write_bytes(data)
                return rgb(png)
            last = digest
        raise AssertionError(f"the view did not settle in {max_frames} frames")

    def set_timeline(self, timeline: str) -> None:
        self.client.set_time(timeline, play_state="following")


def rgb(png: Path) -> np.ndarray:
    import matplotlib.image as mpimg

    img = mpimg.imread(str(png))
    if img.dtype != np.uint8:
        img = np.round(img * 255).astype(np.uint8)
    return img[..., :3].astype(int)


def near(img: np.ndarray, color, tol: int = 30) -> int:
    """Number of pixels within ``tol`` of ``color`` in every channel."""
    return int(np.sum(np.all(np.abs(img - np.array(color)) <= tol, axis=-1)))


def chromium_until(url: str, ready, timeout: float = 120.0, size: tuple[int, int] = WINDOW) -> np.ndarray:
    """Load ``url`` in headless Chromium (software WebGL) and return the first screenshot for
    which ``ready(img)`` is true, polling over the DevTools protocol.

    Why not ``chromium --screenshot``: it shoots once the page's load event has fired, and the
    Rerun web viewer then still fetches and compiles its wasm bundle, so the picture is of a
    loading screen. Over the DevTools protocol the test waits for what it checks, up to
    ``timeout`` seconds, and fails with the last picture's statistics if it never comes.
    """
    import asyncio
    import base64
    import io
    import json
    import urllib.request

    from PIL import Image
    from tornado.websocket import websocket_connect

    exe = shutil.which("chromium")
    if exe is None:
        missing_tool("chromium is not installed (apt-get install chromium)")
    port = free_port()
    proc = subprocess.Popen([exe, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                             f"--remote-debugging-port={port}", f"--window-size={size[0]},{size[1]}", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)

    async def drive() -> np.ndarray:
        deadline = time.monotonic() + timeout
        tabs: list = []
        while not tabs and time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as r:
                    tabs = [t for t in json.load(r) if t.get("type") == "page"]
            except OSError:
                await asyncio.sleep(0.2)
        assert tabs, "headless Chromium did not open its DevTools port"
        ws = await websocket_connect(tabs[0]["webSocketDebuggerUrl"], max_message_size=1 << 28)
        ids = iter(range(1, 1 << 30))

        async def call(method: str, **params) -> dict:
            i = next(ids)
            ws.write_message(json.dumps({"id": i, "method": method, "params": params}))
            while True:
                msg = await ws.read_message()
                assert msg is not None, "DevTools connection closed"
                reply = json.loads(msg)
                if reply.get("id") == i:
                    return reply.get("result", {})

        try:
            await call("Page.enable")
            await call("Page.navigate", url=url)
            img = np.zeros((1, 1, 3), int)
            while time.monotonic() < deadline:
                await asyncio.sleep(1.0)
                data = base64.b64decode((await call("Page.captureScreenshot", format="png"))["data"])
                img = np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)
                if ready(img):
                    return img
            raise AssertionError(f"the page never became ready in {timeout} s (last picture: shape {img.shape}, "
                                 f"std {img.std():.1f})")
        finally:
            ws.close()

    try:
        return asyncio.run(drive())
    finally:
        stop(proc)
