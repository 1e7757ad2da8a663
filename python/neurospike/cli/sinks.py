"""Rerun sinks of ``neurospike run``: a file, a spawned viewer, a running viewer, a web viewer."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import CliError
from .args import one_line

__all__ = ["open_recording"]


def _grpc_url(port: int) -> str:
    return f"rerun+http://127.0.0.1:{port}/proxy"


def _reachable(url: str, timeout: float) -> bool:
    """True if something accepts TCP connections at the host:port of a rerun+http(s) URL within ``timeout`` s."""
    import socket
    import time
    from urllib.parse import urlsplit

    parts = urlsplit(url.replace("rerun+", "", 1) if url.startswith("rerun+") else url)
    host = parts.hostname or "127.0.0.1"
    try:
        port = parts.port or (443 if parts.scheme.endswith("s") else 80)
    except ValueError:
        return False
    deadline = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return True
        except OSError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.2)


def open_recording(name: str, *, out: str | None, spawn: bool, connect: str | None, serve: bool,
                   layout: dict[str, Any] | None = None, grpc_port: int = 9876, web_port: int = 9090,
                   open_browser: bool = False) -> tuple[Any, list[str]]:
    """A RecordingStream with the requested sinks; returns ``(recording, list of human-readable sink notes)``.
    ``layout`` (:func:`~neurospike.viz.rerun_layout.blueprint_layout`) is the layout the run will be drawn in."""
    import rerun as rr

    from ..viz.rerun_layout import application_id

    # one application id per scenario and layout: the viewer keeps one layout per id (see application_id)
    rec = rr.RecordingStream(application_id(name, layout), recording_id=None)
    sinks: list[Any] = []
    notes = []
    if out is not None:
        parent = Path(out).resolve().parent
        if not parent.is_dir():
            raise CliError(f"--out: directory {str(parent)!r} does not exist")
        sinks.append(rr.FileSink(str(out)))
        notes.append(f"recording file: {out}")
    if spawn:
        try:
            rec.spawn(port=grpc_port, connect=False, hide_welcome_screen=True)
        except Exception as e:  # rerun binary missing, ...
            raise CliError(f"--spawn: cannot start the Rerun viewer: {one_line(e)}") from None
        if not _reachable(_grpc_url(grpc_port), timeout=3.0):
            raise CliError(f"--spawn: the Rerun viewer did not come up on port {grpc_port} (no display?); "
                           "use --out FILE.rrd or --serve instead")
        sinks.append(rr.GrpcSink(_grpc_url(grpc_port)))
        notes.append(f"native viewer on {_grpc_url(grpc_port)}")
    if connect is not None:
        url = connect or _grpc_url(9876)
        if not url.startswith(("rerun://", "rerun+http://", "rerun+https://")):
            raise CliError(f"--connect: expected a URL like rerun+http://127.0.0.1:9876/proxy, got {url!r}")
        if not _reachable(url, timeout=3.0):
            raise CliError(f"--connect: no Rerun viewer or server is listening at {url}")
        try:
            sinks.append(rr.GrpcSink(url))
        except Exception as e:
            raise CliError(f"--connect: {one_line(e)}") from None
        notes.append(f"connected to {url}")
    if serve:
        try:
            sinks.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=grpc_port))
        except Exception as e:
            raise CliError(f"--serve: cannot start the gRPC server on port {grpc_port}: {one_line(e)}") from None
        url = _grpc_url(grpc_port)
        try:
            rr.serve_web_viewer(web_port=web_port, open_browser=open_browser, connect_to=url)
        except Exception as e:
            raise CliError(f"--serve: cannot start the web viewer on port {web_port}: {one_line(e)}") from None
        notes.append(f"web viewer: http://localhost:{web_port}/?url={url}")
    if not sinks:  # pragma: no cover - main() always picks a sink
        raise CliError("no Rerun sink selected")
    rec.set_sinks(*sinks)
    rec.send_recording_name(name)
    return rec, notes
