"""The ``neurospike`` command line.

    neurospike run SCENARIO [--out FILE.rrd] [--spawn | --connect [URL] | --serve] [--plot FIG.png]
                            [--samples-per-flow N] [--t-final T] [--max-jumps N] [--json] [--no-progress]
    neurospike plot SCENARIO [SCENARIO ...] [-o FIG.png] [--zoom T0 T1] [--t-final T]
    neurospike list
    neurospike guarantee SCENARIO            (needs neurospike.theory)

SCENARIO is a built-in name (``neurospike list``) or a TOML file (see :mod:`neurospike.scenarios`).
User errors print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["main", "build_parser", "summarize", "CliError", "EXTRA_COMMANDS"]

EXIT_USAGE = 2
DEFAULT_MAX_ROWS = 1_000_000
# RerunStreamer's defaults (used to decide whether ns.simulate(recording=...) logs what was asked)
_STREAMER_DEFAULTS = {"samples_per_flow": 16, "max_rows": DEFAULT_MAX_ROWS}

# Hook for more subcommands: callables ``add(subparsers)`` that add a parser and ``set_defaults(func=...)``,
# where ``func(args) -> int``.  main() calls them all when building the parser.
EXTRA_COMMANDS: list[Callable[[Any], None]] = []


def _add_sweep(sub) -> None:
    from .cli_sweep import add_sweep_parser

    add_sweep_parser(sub)


EXTRA_COMMANDS.append(_add_sweep)


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr (exit 2)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (try '{self.prog} --help')\n")


def _one_line(msg: Any) -> str:
    return " ".join(str(msg).split())


# ----------------------------------------------------------------------------------------------- summary
def summarize(result, window: tuple[float, float]) -> dict[str, Any]:
    """Run statistics: spikes, termination, ultimate bound and inter-spike times over the steady-state window."""
    from .plot import steady_state_bound

    sp = result.spikes
    ts = np.asarray(sp.time, float)
    neuron = np.asarray(sp.neuron, int)
    t0, t1 = float(window[0]), float(window[1])
    t1c = min(t1, float(result.t_end))
    in_w = (ts >= t0) & (ts <= t1c)

    isi = np.diff(ts)
    # an inter-spike time belongs to the window when its later spike does (as in the paper / res.summary())
    isi_w = isi[(ts[1:] >= t0) & (ts[1:] <= t1c)] if len(ts) >= 2 else isi

    term = result.termination
    ub = steady_state_bound(result, (t0, t1c)) if t1c > t0 else np.array([math.nan])
    return {
        "spikes": int(len(ts)),
        "spikes_neuron1": int(np.sum(neuron == 1)),
        "spikes_neuron2": int(np.sum(neuron == 2)),
        "termination": getattr(term, "name", str(term)),
        "t_end": float(result.t_end),
        "t_final": float(result.t_final),
        "window": [t0, t1],
        "ultimate_bound": float(np.max(ub)) if len(ub) else math.nan,
        "ultimate_bound_per_state": [float(v) for v in ub],
        "min_inter_spike_time": float(isi.min()) if isi.size else math.nan,
        "min_inter_spike_time_window": float(isi_w.min()) if isi_w.size else math.nan,
        "spikes_window": int(np.sum(in_w)),
        "final_state": [float(v) for v in np.asarray(result.final_state, float).reshape(-1)],
    }


def _json_safe(v: Any) -> Any:
    """NaN / inf -> None (strict JSON), recursively."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v


def _fmt_num(v: float, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:.6g}{unit}"


def _print_summary(console, name: str, summary: dict, extra_rows: Sequence[tuple[str, str]] = ()) -> None:
    from rich.table import Table

    t0, t1 = summary["window"]
    tab = Table(title=f"neurospike run: {name}", show_header=True, header_style="bold")
    tab.add_column("quantity")
    tab.add_column("value", justify="right")
    tab.add_row("termination", f"{summary['termination']} at t = {summary['t_end']:.6g} s (t_final {summary['t_final']:g} s)")
    tab.add_row("spikes", f"{summary['spikes']} (neuron 1: {summary['spikes_neuron1']}, neuron 2: {summary['spikes_neuron2']})")
    tab.add_row(f"ultimate bound max|x|, t ∈ [{t0:g}, {t1:g}]", _fmt_num(summary["ultimate_bound"]))
    if len(summary["ultimate_bound_per_state"]) > 1:
        tab.add_row("  per state", ", ".join(_fmt_num(v) for v in summary["ultimate_bound_per_state"]))
    tab.add_row("min inter-spike time (overall)", _fmt_num(summary["min_inter_spike_time"], " s"))
    tab.add_row(f"min inter-spike time, t ∈ [{t0:g}, {t1:g}]",
                _fmt_num(summary["min_inter_spike_time_window"], " s") + f"  ({summary['spikes_window']} spikes)")
    for k, v in extra_rows:
        tab.add_row(k, v)
    console.print(tab)


# ----------------------------------------------------------------------------------------------- rerun sinks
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
                   grpc_port: int = 9876, web_port: int = 9090, open_browser: bool = False):
    """A RecordingStream with the requested sinks; returns ``(recording, list of human-readable sink notes)``."""
    import rerun as rr

    rec = rr.RecordingStream("neurospike", recording_id=None)
    sinks = []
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
            raise CliError(f"--spawn: cannot start the Rerun viewer: {_one_line(e)}") from None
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
            raise CliError(f"--connect: {_one_line(e)}") from None
        notes.append(f"connected to {url}")
    if serve:
        try:
            sinks.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=grpc_port))
        except Exception as e:
            raise CliError(f"--serve: cannot start the gRPC server on port {grpc_port}: {_one_line(e)}") from None
        url = _grpc_url(grpc_port)
        try:
            rr.serve_web_viewer(web_port=web_port, open_browser=open_browser, connect_to=url)
        except Exception as e:
            raise CliError(f"--serve: cannot start the web viewer on port {web_port}: {_one_line(e)}") from None
        notes.append(f"web viewer: http://localhost:{web_port}/?url={url}")
    if not sinks:  # pragma: no cover - main() always picks a sink
        raise CliError("no Rerun sink selected")
    rec.set_sinks(*sinks)
    rec.send_recording_name(name)
    return rec, notes


# ----------------------------------------------------------------------------------------------- running
def _load(spec: str, *, t_final: float | None = None, max_jumps: int | None = None, samples_per_flow: int | None = None):
    from .scenarios import load_scenario

    sc = load_scenario(spec)
    changes: dict[str, Any] = {}
    if t_final is not None:
        changes["t_final"] = float(t_final)
        if sc.steady_state_end is not None and sc.steady_state_end > t_final:
            changes["steady_state_end"] = None
        if sc.steady_state_start is not None and sc.steady_state_start >= t_final:
            changes["steady_state_start"] = None
    if max_jumps is not None:
        changes["max_jumps"] = int(max_jumps)
    if samples_per_flow is not None:
        changes["samples_per_flow"] = int(samples_per_flow)
    return sc.replace(**changes) if changes else sc


def _simulate(scenario, *, progress: bool, console=None, recording=None, rerun_options: dict | None = None):
    """Run the scenario (with a rich progress bar if requested).

    With ``recording``, the run is streamed to Rerun while it is computed, if ``ns.simulate`` supports it
    (``recording=``; options other than the streamer's defaults need ``rerun_options=``).  Returns
    ``(result, streamed)``; when not streamed, the caller logs the result afterwards.
    """
    import neurospike as ns

    try:
        params = inspect.signature(ns.simulate).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtin without signature
        params = {}
    extra: dict[str, Any] = {}
    streamed = False
    if recording is not None and "recording" in params:
        # each streamer option goes as a keyword of ns.simulate if it has one, else in rerun_options= if that
        # exists, else it must be the streamer's default (or the run is logged afterwards instead)
        direct, rest, ok = {}, {}, True
        for k, v in (rerun_options or {}).items():
            if k in params and k not in ("recording", "progress"):
                direct[k] = v
            elif "rerun_options" in params:
                rest[k] = v
            elif k != "stats" and _STREAMER_DEFAULTS.get(k, object()) != v:
                ok = False
        if ok:
            extra.update(direct, recording=recording)
            if rest:
                extra["rerun_options"] = rest
            streamed = True
    if not (progress and "progress" in params):
        return scenario.simulate(**extra), streamed

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    with Progress(
        TextColumn("[bold]simulating[/bold] {task.description}"),
        BarColumn(),
        TextColumn("t = {task.completed:.4g} / {task.total:g} s"),
        TextColumn("{task.fields[spikes]} spikes"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task(scenario.name, total=float(scenario.t_final), spikes=0)

        def cb(t_now: float, t_final: float | None = None, spikes: int | None = None, *_: Any) -> None:
            bar.update(task, completed=min(float(t_now), float(scenario.t_final)),
                       spikes=spikes if spikes is not None else "?")

        return scenario.simulate(progress=cb, **extra), streamed


def _rrd_default(spec: str, scenario) -> str:
    p = Path(spec)
    base = p.stem if p.suffix.lower() == ".toml" or p.exists() else scenario.name
    return f"{base}.rrd"


def _cmd_run(args) -> int:
    from rich.console import Console

    from .rerun_log import log_to_rerun

    out_console = Console(highlight=False, soft_wrap=False)
    err_console = Console(stderr=True)
    sc = _load(args.scenario, t_final=args.t_final, max_jumps=args.max_jumps, samples_per_flow=args.samples_per_flow)
    viewer = args.spawn or args.connect is not None or args.serve
    out = args.out
    if out is None and not viewer:
        out = _rrd_default(args.scenario, sc)
    if args.plot is not None:
        _check_writable(args.plot, "--plot")
    rec, notes = open_recording(sc.name, out=out, spawn=args.spawn, connect=args.connect, serve=args.serve,
                                grpc_port=args.grpc_port, web_port=args.web_port, open_browser=args.browser)
    stats: dict = {}
    rerun_options = {"samples_per_flow": sc.samples_per_flow, "max_rows": args.max_rows or None, "stats": stats}
    if sc.steady_state != (0.5 * sc.t_final, sc.t_final):
        rerun_options["zoom"] = sc.steady_state
    try:
        show_progress = (not args.no_progress) and err_console.is_terminal
        # live streaming only matters for a viewer; a file is written after the run (same content)
        result, streamed = _simulate(sc, progress=show_progress, console=err_console,
                                     recording=rec if viewer else None, rerun_options=rerun_options)
        if not streamed:
            log_to_rerun(result, rec, samples_per_flow=sc.samples_per_flow, zoom=sc.steady_state,
                         max_rows=args.max_rows or None, stats=stats)
        rec.flush()
    except RuntimeError as e:  # a sink failed (viewer gone, connection lost)
        raise CliError(f"Rerun: {_one_line(e)}") from None
    summary = summarize(result, sc.steady_state)
    summary["scenario"] = sc.name
    if stats:
        summary["rerun"] = {k: v for k, v in stats.items()}
        if stats.get("truncated_at") is not None:
            notes.append(f"Rerun log truncated at t = {stats['truncated_at']:.6g} s ({stats['spikes_logged']} of "
                         f"{summary['spikes']} spikes; row budget {stats['max_rows']}, see --max-rows)")
        elif stats.get("degraded_at") is not None:
            notes.append(f"jump sides only from t = {stats['degraded_at']:.6g} s (row budget {stats['max_rows']})")
    if out is not None:
        summary["rrd"] = str(out)
    if args.plot is not None:
        from .plot import plot_run

        plot_run(result, args.plot, zoom=sc.steady_state)
        summary["plot"] = str(args.plot)
        notes.append(f"figure: {args.plot}")
    if args.json:
        print(json.dumps(_json_safe(summary), indent=2))
    else:
        _print_summary(out_console, sc.name, summary, _theorem_rows(sc) + [("output", n) for n in notes])
    if args.serve:
        web = next(n for n in notes if n.startswith("web viewer"))
        err_console.print(f"Serving the recording, {web} -- press Ctrl-C to stop", highlight=False, soft_wrap=True)
        import signal
        import time

        def _stop(*_):
            raise KeyboardInterrupt

        old_term = signal.signal(signal.SIGTERM, _stop)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
        finally:
            signal.signal(signal.SIGTERM, old_term)
    try:
        rec.disconnect()
    except RuntimeError as e:
        raise CliError(f"Rerun: {_one_line(e)}") from None
    return 0


def _check_writable(path: str, opt: str) -> None:
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise CliError(f"{opt}: directory {str(parent)!r} does not exist")


def _cmd_plot(args) -> int:
    from .plot import plot_run

    scs = [_load(s, t_final=args.t_final, max_jumps=args.max_jumps) for s in args.scenario]
    out = args.output or f"{'_'.join(sc.name for sc in scs)}.png"
    _check_writable(out, "-o")
    results = [_simulate(sc, progress=False)[0] for sc in scs]
    zoom = tuple(args.zoom) if args.zoom else scs[0].steady_state
    if not zoom[1] > zoom[0]:
        raise CliError(f"--zoom: need T0 < T1, got {zoom[0]:g} {zoom[1]:g}")
    labels = [sc.name for sc in scs] if len(scs) > 1 else None
    plot_run(results if len(results) > 1 else results[0], out, zoom=zoom, labels=labels)
    print(out)
    return 0


def _cmd_list(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from .scenarios import builtin_scenarios

    tab = Table(title="built-in scenarios")
    tab.add_column("name")
    tab.add_column("description")
    for k, v in builtin_scenarios().items():
        tab.add_row(k, v)
    Console(highlight=False).print(tab)
    return 0


def _theorem_rows(sc) -> list[tuple[str, str]]:
    """Theorem 1's figures beside the run's, for scalar plants it applies to (else nothing)."""
    from . import theory

    x0 = sc.x0()
    if sc.plant.nstates != 1 or x0.size != 1:
        return []
    try:
        g = theory.guarantee_for(sc.plant, sc.pairs, x0=float(abs(x0[0])))
    except ValueError as e:
        return [("Theorem 1", _one_line(e))]
    verdict = "conditions hold" if g.holds else "conditions fail: " + ", ".join(
        c.name for c in g.conditions if not c.holds)
    return [("Theorem 1 (rho = %.3g)" % g.rho, verdict),
            ("guaranteed ultimate bound 2 alpha", _fmt_num(g.ultimate_bound)),
            ("guaranteed dwell time tau", _fmt_num(g.tau, " s")),
            ("guaranteed region |x(0)| <=", _fmt_num(g.region))]


def _cmd_guarantee(args) -> int:
    """Guarantees of the paper's theorem for a scenario.

    Hook for the lead: if ``neurospike.theory.guarantee_report(scenario)`` exists (a mapping label -> value,
    or text), it is printed; otherwise ``theory.guarantee_for(plant, pairs, x0=|x0|)`` is printed.
    """
    try:
        from . import theory  # type: ignore[attr-defined]
    except ImportError:
        raise CliError("guarantee: neurospike.theory is not available in this installation") from None
    sc = _load(args.scenario)
    try:
        x0 = sc.x0()
        report = theory.guarantee_for(sc.plant, sc.pairs, x0=float(abs(x0[0])) if x0.size == 1 else None)
    except ValueError as e:  # theory.NotApplicableError is a ValueError
        raise CliError(f"{sc.name}: {_one_line(e)}") from None
    # The run's own figures beside the guaranteed ones: the theorem is only worth what it
    # predicts about runs like this one.
    run = sc.simulate(record_events=True)
    emp = theory.empirical(run, steady_from=sc.steady_state[0])
    if not args.json:
        print(theory.format_guarantee(report, empirical=emp))
        return 0
    if args.json:
        import dataclasses

        if isinstance(report, dict):
            data = report
        elif dataclasses.is_dataclass(report):
            data = dataclasses.asdict(report)
        else:
            data = {"report": str(report)}
        print(json.dumps(data, indent=2, default=str))
    elif isinstance(report, dict):
        from rich.console import Console
        from rich.table import Table

        tab = Table(title=f"guarantees: {sc.name}")
        tab.add_column("quantity")
        tab.add_column("value", justify="right")
        for k, v in report.items():
            tab.add_row(str(k), _fmt_num(v) if isinstance(v, float) else str(v))
        Console(highlight=False).print(tab)
    else:
        print(report)
    return 0


def _nonneg_int(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {s!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {s!r}")
    return v


def _pos_float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {s!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {s!r}")
    return v


def _float(s: str) -> float:
    try:
        return float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None


def _port(s: str) -> int:
    v = _nonneg_int(s)
    if not 0 < v < 65536:
        raise argparse.ArgumentTypeError(f"expected a port number 1..65535, got {s!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="neurospike",
        description="Simulate neuromorphic (spiking) control of LTI plants; log to Rerun, plot paper-style figures.",
        epilog="SCENARIO is a built-in name (see 'neurospike list') or a TOML file.",
    )
    try:
        from importlib.metadata import version

        ver = version("neurospike")
    except Exception:
        ver = "unknown"
    p.add_argument("--version", action="version", version=f"neurospike {ver}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    r = sub.add_parser("run", help="simulate a scenario and log it to Rerun (an .rrd file by default)",
                       description="Simulate SCENARIO, log states, outputs, potentials and spikes to Rerun and print a "
                                   "summary. Without --spawn/--connect/--serve the recording is written to "
                                   "SCENARIO.rrd (basename of the TOML file or the built-in name).")
    r.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML file")
    r.add_argument("--out", "-o", metavar="FILE.rrd", help="write the recording to this .rrd file "
                   "(default SCENARIO.rrd unless a viewer sink is chosen)")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--spawn", action="store_true", help="stream to a newly spawned native Rerun viewer")
    g.add_argument("--connect", nargs="?", const="", metavar="URL",
                   help="stream to a running viewer/server (default rerun+http://127.0.0.1:9876/proxy)")
    g.add_argument("--serve", action="store_true", help="serve a web viewer on localhost (blocks until Ctrl-C)")
    r.add_argument("--grpc-port", type=_port, default=9876, help="gRPC port for --spawn/--serve (default 9876)")
    r.add_argument("--web-port", type=_port, default=9090, help="HTTP port of the web viewer for --serve (default 9090)")
    r.add_argument("--browser", action="store_true", help="with --serve: open the web viewer in a browser")
    r.add_argument("--plot", metavar="FIG.png", help="also save a paper-style figure")
    r.add_argument("--samples-per-flow", type=_nonneg_int, metavar="N",
                   help="samples strictly inside every flow interval for Rerun (default from the scenario, 16; "
                        "0 = jump sides only)")
    r.add_argument("--max-rows", type=_nonneg_int, metavar="N", default=DEFAULT_MAX_ROWS,
                   help=f"row budget of every Rerun series (default {DEFAULT_MAX_ROWS}; 0 = unlimited): past half "
                        "of it only the jump sides are logged, at the budget logging stops")
    r.add_argument("--t-final", type=_pos_float, metavar="T", help="override the final time")
    r.add_argument("--max-jumps", type=_nonneg_int, metavar="N", help="override the maximum number of jumps")
    r.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)

    pl = sub.add_parser("plot", help="simulate scenarios and save a paper-style figure (x and u, steady-state zoom)",
                        description="Simulate one or more scenarios and draw x(t) and the spiking input u(t) with a "
                                    "zoom on the steady state; several scenarios are overlaid (e.g. 'paper paper-noisy' "
                                    "for the paper's figure 2).")
    pl.add_argument("scenario", metavar="SCENARIO", nargs="+", help="built-in scenario names or TOML files")
    pl.add_argument("-o", "--output", metavar="FIG.png", help="output file (default <names>.png)")
    pl.add_argument("--zoom", nargs=2, type=_float, metavar=("T0", "T1"),
                    help="zoom window (default: the first scenario's steady-state window)")
    pl.add_argument("--t-final", type=_pos_float, metavar="T", help="override the final time")
    pl.add_argument("--max-jumps", type=_nonneg_int, metavar="N", help="override the maximum number of jumps")
    pl.set_defaults(func=_cmd_plot)

    ls = sub.add_parser("list", help="list the built-in scenarios", description="List the built-in scenarios.")
    ls.set_defaults(func=_cmd_list)

    gu = sub.add_parser("guarantee", help="theoretical guarantees for a scenario (ultimate bound, dwell time)",
                        description="Print the guarantees of the paper's theorem for SCENARIO (needs neurospike.theory).")
    gu.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML file")
    gu.add_argument("--json", action="store_true", help="print as JSON")
    gu.set_defaults(func=_cmd_guarantee)

    for add in EXTRA_COMMANDS:
        add(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (``neurospike = "neurospike.cli:main"``). Returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: --help / usage errors
        return int(e.code or 0) if not isinstance(e.code, str) else EXIT_USAGE
    from .scenarios import ScenarioError

    prog = f"neurospike {args.command}"
    try:
        return int(args.func(args) or 0)
    except (CliError, ScenarioError) as e:
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. piped into `head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:  # pragma: no cover
            pass
        return 0
    except OSError as e:
        print(f"{prog}: error: {_one_line(e.strerror or e)}{': ' + str(e.filename) if e.filename else ''}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, TypeError, RuntimeError) as e:  # invalid parameters rejected by the engine, sink failures
        if os.environ.get("NEUROSPIKE_DEBUG"):
            raise
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
