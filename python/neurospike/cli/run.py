"""``neurospike run``, ``plot``, ``list`` and ``guarantee``: one scenario at a time."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import signal
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
from rich.console import Console
from rich.table import Table

from .. import theory
from ..arc import figures, ultimate_bound
from ..errors import CliError, InvalidInputError
from ..progress import progress_bar
from ..result import SimulationResult
from ..scenarios import FLOWS, Scenario, builtin_scenarios, load_scenario
from ..simulation import simulate
from ..storage import save
from ..theory.bound import signal_bound
from ..viz import log_to_rerun, plot_run
from ..viz.rerun import flush_recording
from ..viz.rerun_layout import blueprint_layout
from .args import bounds, json_safe, nonneg_int, one_line, port, pos_float, real
from .sinks import open_recording

__all__ = ["summarize", "add_run_parsers", "DEFAULT_MAX_ROWS"]

DEFAULT_MAX_ROWS = 1_000_000


def summarize(result: SimulationResult, window: tuple[float, float]) -> dict[str, Any]:
    """Run statistics over the steady-state window: :func:`neurospike.arc.figures` (the record
    ``summary()``, ``theory.empirical`` and the sweep table share) with the command line's
    breakdowns (per neuron, pair and state) beside it."""
    sp = result.spikes
    neuron = np.asarray(sp.neuron, int)
    t0, t1 = float(window[0]), float(window[1])
    fig = figures(result, t0, t1)
    t1c = fig.window_end
    ub = ultimate_bound(result, (t0, t1c)) if t1c > t0 else np.array([math.nan])
    out = fig.as_dict()
    out.update({
        "spikes_neuron1": int(np.sum(neuron == 1)),
        "spikes_neuron2": int(np.sum(neuron == 2)),
        "t_final": float(result.t_final),
        "window": [t0, t1],
        "ultimate_bound_per_state": [float(v) for v in ub],
        "spikes_per_pair": [int(np.sum(np.asarray(sp.pair) == k)) for k in range(len(result.pairs))],
        "regime_detail": result.regime.reason,
        "flow": result.flow,
        "final_state": [float(v) for v in np.asarray(result.final_state, float).reshape(-1)],
    })
    return out


def _fmt_num(v: float, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:.6g}{unit}"


def _print_summary(console: Console, name: str, summary: dict, extra_rows: Sequence[tuple[str, str]] = ()) -> None:
    t0, t1 = summary["window"]
    tab = Table(title=f"neurospike run: {name}", show_header=True, header_style="bold")
    tab.add_column("quantity")
    tab.add_column("value", justify="right")
    tab.add_row("termination", f"{summary['termination']} at t = {summary['t_end']:.6g} s (t_final {summary['t_final']:g} s)")
    tab.add_row("spikes", f"{summary['spikes']} (neuron 1: {summary['spikes_neuron1']}, neuron 2: {summary['spikes_neuron2']})")
    if len(summary["spikes_per_pair"]) > 1:
        tab.add_row("  per pair", ", ".join(str(c) for c in summary["spikes_per_pair"]))
    settled = summary["regime"] == "settled"
    if not settled:
        # A diverging or chattering run has no ultimate bound: say so before any figure.
        tab.add_row("[bold red]regime[/]", f"[bold red]{summary['regime'].upper()}[/]: {summary['regime_detail']}")
    label = "ultimate bound max|x|" if settled else "max|x| (no bound: not settled)"
    tab.add_row(f"{label}, t ∈ [{t0:g}, {t1:g}]", _fmt_num(summary["ultimate_bound"]))
    if len(summary["ultimate_bound_per_state"]) > 1:
        tab.add_row("  per state", ", ".join(_fmt_num(v) for v in summary["ultimate_bound_per_state"]))
    tab.add_row("min inter-spike time (overall)", _fmt_num(summary["min_isi"], " s"))
    tab.add_row(f"min inter-spike time, t ∈ [{t0:g}, {t1:g}]",
                _fmt_num(summary["min_isi_window"], " s") + f"  ({summary['spikes_window']} spikes)")
    per = ", ".join(f"{a:.4g}/{b:.4g}" for a, b in summary["spike_rate_per_neuron"])
    tab.add_row(f"spike rate, t ∈ [{t0:g}, {t1:g}]",
                _fmt_num(summary["spike_rate"], " /s") + (f"  (neuron 1/2 per pair: {per})" if per else ""))
    if summary.get("flow"):
        tab.add_row("flow method", summary["flow"])
    for k, v in extra_rows:
        tab.add_row(k, v)
    console.print(tab)


def _load(spec: str, *, t_final: float | None = None, max_jumps: int | None = None,
          samples_per_flow: int | None = None, flow: str | None = None) -> Scenario:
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
    if flow is not None:
        changes["flow"] = flow
    return sc.replace(**changes) if changes else sc


def _simulate(scenario: Scenario, *, progress: bool, console: Console | None = None, **options: Any
              ) -> SimulationResult:
    """Run the scenario, with a progress bar if asked; ``options`` go to ``ns.simulate``."""
    if not progress:
        return scenario.simulate(**options)
    t_final = float(scenario.t_final)
    with progress_bar(f"simulating {scenario.name}", t_final, unit="s", console=console) as bar:
        return scenario.simulate(progress=lambda t, total, spikes: bar.update(min(t, t_final), spikes=spikes),
                                 **options)


def _rrd_default(spec: str, scenario: Scenario) -> str:
    p = Path(spec)
    base = p.stem if p.suffix.lower() == ".toml" or p.exists() else scenario.name
    return f"{base}.rrd"


# Exit status of ``neurospike run``, for scripts (2, as everywhere, for bad input).
RUN_OK, RUN_DIVERGED, RUN_INTERRUPTED = 0, 4, 130
# Terminations that say the state grew out of bounds: the run diverged.
_DIVERGED = ("DIVERGED", "STATE_BOUND", "NON_FINITE")


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[list]:
    """Ctrl-C noted, not raised, while the files are written: a second Ctrl-C must not leave a
    half-written file. Yields the list of signals received."""
    got: list = []
    try:
        old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    except ValueError:  # not the main thread: nothing to defer
        yield got
        return
    try:
        yield got
    finally:
        signal.signal(signal.SIGINT, old)


def _cmd_run(args: argparse.Namespace) -> int:
    """Exit status: 0 the run ended (t_final or max_jumps), 4 it diverged (``DIVERGED``,
    ``STATE_BOUND``, ``NON_FINITE``), 130 Ctrl-C stopped it (every file written up to the stop)."""
    out_console = Console(highlight=False, soft_wrap=False)
    err_console = Console(stderr=True)
    sc = _load(args.scenario, t_final=args.t_final, max_jumps=args.max_jumps, samples_per_flow=args.samples_per_flow,
               flow=args.flow)
    viewer = args.spawn or args.connect is not None or args.serve
    out = args.out
    if out is None and not viewer:
        out = _rrd_default(args.scenario, sc)
    if args.plot is not None:
        _check_writable(args.plot, "--plot")
    if args.save is not None:
        _check_writable(args.save, "--save")
    if sc.flow != "auto":
        # A method that refuses the plant says so before a recording is opened: a run to the
        # first instant builds the same flow (its decomposition is kept for the run).
        simulate(sc.plant, list(sc.pairs), 1e-9 * sc.t_final, sc.x0(), **{**sc.simulate_kwargs(), "record_events": False})
    layout = blueprint_layout(sc.plant, sc.pairs, t_final=sc.t_final, zoom=sc.steady_state, timeline=args.timeline,
                              signals=sc.disturbance is not None or sc.noise is not None)
    rec, notes = open_recording(sc.name, out=out, spawn=args.spawn, connect=args.connect, serve=args.serve,
                                layout=layout, grpc_port=args.grpc_port, web_port=args.web_port,
                                open_browser=args.browser)
    stats: dict = {}
    show_progress = (not args.no_progress) and err_console.is_terminal
    options: dict[str, Any] = {"stop_diverged": not args.no_stop_diverged}
    interrupted = False
    try:
        try:
            if viewer:  # live streaming only matters for a viewer; a file is written after the run (same content)
                rerun_options = {"max_rows": args.max_rows or None, "stats": stats, "timeline": args.timeline}
                if sc.steady_state != (0.5 * sc.t_final, sc.t_final):
                    rerun_options["zoom"] = sc.steady_state
                with warnings.catch_warnings():  # a viewer that goes away is reported below, in one line
                    warnings.filterwarnings("ignore", "the Rerun viewer went away", RuntimeWarning)
                    result = _simulate(sc, progress=show_progress, console=err_console, recording=rec,
                                       samples_per_flow=sc.samples_per_flow, rerun_options=rerun_options, **options)
            else:
                result = _simulate(sc, progress=show_progress, console=err_console, **options)
        except KeyboardInterrupt as stop:  # the run up to the stop: written out below like a whole one
            if not hasattr(stop, "result"):
                raise
            result, interrupted = stop.result, True
        with _sigint_deferred() as late:
            if not viewer:
                log_to_rerun(result, rec, samples_per_flow=sc.samples_per_flow, zoom=sc.steady_state,
                             max_rows=args.max_rows or None, stats=stats, timeline=args.timeline)
            viewer_lost = flush_recording(rec) or stats.get("viewer_lost")
            if args.save is not None:
                save(result, args.save)
            if args.plot is not None:
                plot_run(result, args.plot, zoom=sc.steady_state)
        interrupted = interrupted or bool(late)
    except RuntimeError as e:  # a file sink failed
        raise CliError(f"Rerun: {one_line(e)}") from None
    if viewer_lost:  # the run went on without it: say so, once
        print(f"neurospike: the Rerun viewer went away during the run ({viewer_lost}); the run completed"
              + (f" and {out} is complete" if out is not None else ""), file=sys.stderr, flush=True)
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
        summary["plot"] = str(args.plot)
        notes.append(f"figure: {args.plot}")
    if args.save is not None:
        summary["saved"] = str(args.save)
        notes.append(f"run: {args.save} (ns.load)")
    if args.json:
        print(json.dumps(json_safe(summary), indent=2))
    else:
        _print_summary(out_console, sc.name, summary, _theorem_rows(sc) + [("output", n) for n in notes])
    if args.serve and not interrupted:
        web = next(n for n in notes if n.startswith("web viewer"))

        def _stop(*_):
            raise KeyboardInterrupt

        # The handler is in place before the line that tells a caller it may stop the server.
        old_term = signal.signal(signal.SIGTERM, _stop)
        try:
            err_console.print(f"Serving the recording, {web} -- press Ctrl-C to stop", highlight=False, soft_wrap=True)
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
        finally:
            signal.signal(signal.SIGTERM, old_term)
    try:
        rec.disconnect()
    except RuntimeError as e:
        if not viewer_lost:
            raise CliError(f"Rerun: {one_line(e)}") from None
    if interrupted:
        print(f"neurospike run: interrupted at t = {result.t_end:.6g} s after {len(result.spikes)} spikes; "
              "the files written hold the run up to there", file=sys.stderr, flush=True)
        return RUN_INTERRUPTED
    if result.termination.name in _DIVERGED:
        print(f"neurospike run: the run diverged ({result.termination.name} at t = {result.t_end:.6g} s)"
              + ("" if args.no_stop_diverged else "; --no-stop-diverged runs it on"), file=sys.stderr, flush=True)
        return RUN_DIVERGED
    return RUN_OK


def _check_writable(path: str, opt: str) -> None:
    """The directory of ``path`` exists (checked before any long work)."""
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise CliError(f"{opt}: directory {str(parent)!r} does not exist")


def _cmd_plot(args: argparse.Namespace) -> int:
    scs = [_load(s, t_final=args.t_final, max_jumps=args.max_jumps) for s in args.scenario]
    out = args.output or f"{'_'.join(sc.name for sc in scs)}.png"
    _check_writable(out, "-o")
    results = [_simulate(sc, progress=False) for sc in scs]
    zoom = tuple(args.zoom) if args.zoom else scs[0].steady_state
    if not zoom[1] > zoom[0]:
        raise CliError(f"--zoom: need T0 < T1, got {zoom[0]:g} {zoom[1]:g}")
    labels = [sc.name for sc in scs] if len(scs) > 1 else None
    plot_run(results if len(results) > 1 else results[0], out, zoom=zoom, labels=labels)
    print(out)
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    tab = Table(title="built-in scenarios")
    tab.add_column("name")
    tab.add_column("description")
    for k, v in builtin_scenarios().items():
        tab.add_row(k, v)
    Console(highlight=False).print(tab)
    return 0


def _theorem_rows(sc: Scenario) -> list[tuple[str, str]]:
    """Theorem 1's figures beside the run's, for scalar plants it applies to (else nothing)."""
    x0 = sc.x0()
    if sc.plant.nstates != 1 or x0.size != 1:
        return []
    try:
        g = theory.guarantee_for(sc.plant, sc.pairs, x0=float(abs(x0[0])))
    except InvalidInputError as e:  # NotApplicableError: outside the theorem
        return [("Theorem 1", one_line(e))]
    verdict = "conditions hold" if g.holds else "conditions fail: " + ", ".join(
        c.name for c in g.conditions if not c.holds)
    return [("Theorem 1 (rho = %.3g)" % g.rho, verdict),
            ("guaranteed ultimate bound 2 alpha", _fmt_num(g.ultimate_bound)),
            ("guaranteed dwell time tau", _fmt_num(g.tau, " s")),
            ("guaranteed region |x(0)| <=", _fmt_num(g.region))]


# Exit status of ``neurospike guarantee``, for scripts (2, as for every command, is bad input).
GUARANTEED, VIOLATED, NOT_GUARANTEED, NOT_CHECKED = 0, 1, 3, 4
STATUS_WORDS = {GUARANTEED: "guaranteed", VIOLATED: "violated", NOT_GUARANTEED: "nothing guaranteed",
                NOT_CHECKED: "not checked"}


def _cmd_guarantee(args: argparse.Namespace) -> int:
    """Theorem 1 and the analogue-equivalent bound for a scenario, beside the figures of its run.

    Exit status: 0 when at least one guarantee applies to the run and the run is proved to
    satisfy every one that applies; 1 when the run violates one; 3 when nothing is guaranteed;
    4 when nothing is violated but a guarantee that applies could not be checked on this run
    (it ends before the settling time); 2, as everywhere, for bad input.
    """
    sc = _load(args.scenario)
    x0 = sc.x0()
    disturbance, noise = _signal_bounds(sc, args.disturbance_bound, args.noise_bound)
    try:
        report = theory.guarantee_for(sc.plant, sc.pairs, x0=float(abs(x0[0])) if x0.size == 1 else None)
        theorem_error = None
    except InvalidInputError as e:  # theory.NotApplicableError: not a scalar plant
        report, theorem_error = None, one_line(e)
    run = sc.simulate(record_events=True)
    # The run's own figures beside the guaranteed ones: a guarantee is only worth what it
    # predicts about runs like this one.
    emp = theory.empirical(run, steady_from=sc.steady_state[0]) if report is not None else None
    bound = theory.practical_bound(sc.plant, list(sc.pairs), x0, sc.initial_potentials,
                                   disturbance=disturbance, disturbance_matrix=sc.disturbance_matrix, noise=noise)
    check = bound.check(run) if bound.covered else None

    verdicts = []
    theorem_cert: theory.Certificate | None = None
    if report is not None and report.holds:
        cert = theory.certify(run, report)
        assert isinstance(cert, theory.Certificate)  # a Guarantee gives a Certificate
        theorem_cert = cert
    # Theorem 1 speaks only of undisturbed runs from zero potentials inside its region: its
    # verdict counts only when every hypothesis holds for this run.
    theorem_applies = theorem_cert is not None and theorem_cert.preconditions_hold
    if theorem_cert is not None and theorem_applies:
        verdicts.append(GUARANTEED if theorem_cert.ok else VIOLATED)
    if check is not None:
        verdicts.append({"guaranteed": GUARANTEED, "violated": VIOLATED, "not checked": NOT_CHECKED}[check.status])
    if not verdicts:
        status = NOT_GUARANTEED
    elif VIOLATED in verdicts:
        status = VIOLATED
    elif NOT_CHECKED in verdicts:
        status = NOT_CHECKED
    else:
        status = GUARANTEED

    if args.json:
        out: dict[str, Any] = {
            "theorem1": dataclasses.asdict(report) if report is not None else {"not_applicable": theorem_error},
            "theorem1_applies_to_run": theorem_applies,
            "empirical": dataclasses.asdict(emp) if emp is not None else None,
            "practical_bound": {
                "covered": bound.covered, "reason": bound.reason, "hurwitz": bound.hurwitz,
                "ultimate_inf": bound.ultimate_inf, "ultimate": bound.ultimate.tolist(),
                "rigorous": bound.rigorous, "certified_error": bound.certified_error,
                "disturbance_bound": bound.disturbance_bound.tolist(), "noise_bound": bound.noise_bound.tolist(),
                "settling_time": bound.settling_time, "norm": bound.norm, "method": bound.method},
            "practical_check": None if check is None else {
                "ok": check.ok, "status": check.status, "tightness": check.tightness, "points": check.points,
                "max_transient_ratio": check.max_transient_ratio, "ultimate_checked": check.ultimate_checked},
            "status": STATUS_WORDS[status],
        }
        print(json.dumps(json_safe(out), indent=2, default=str))
        return status
    if report is not None:
        print(theory.format_guarantee(report, empirical=emp))
        if theorem_cert is not None and not theorem_applies:
            failed = [c.name for c in theorem_cert.preconditions if not c.holds]
            print(f"  (Theorem 1 is not checked against this run: its hypotheses fail for it: {', '.join(failed)})")
    else:
        print(f"Theorem 1: not applicable ({theorem_error})")
    print()
    print(bound)
    if check is not None:
        print(check)
    print()
    print({GUARANTEED: "guaranteed: the run satisfies every guarantee that applies",
           VIOLATED: "VIOLATED: the run breaks a guarantee that applies",
           NOT_GUARANTEED: "nothing is guaranteed for this scenario",
           NOT_CHECKED: "not checked: nothing is violated, but the run is too short to check every guarantee "
                        "that applies (it ends before the settling time)"}[status])
    return status


def _signal_bounds(sc: Scenario, v: list[float] | None, w: list[float] | None) -> tuple[Any, Any]:
    """(disturbance, noise) for the practical bound: the scenario's signals, or the bounds given on
    the command line, which must hold for the scenario's own signals (checked before the run)."""
    E = sc.disturbance_matrix if sc.disturbance_matrix is not None else sc.plant.B
    out = []
    for given, signal, channels, opt, name in ((v, sc.disturbance, E.shape[1], "--disturbance-bound", "disturbance"),
                                               (w, sc.noise, sc.plant.noutputs, "--noise-bound", "noise")):
        if given is None:
            out.append(signal)
            continue
        try:
            limit = signal_bound(given, channels, name)
        except ValueError as e:
            raise CliError(f"{opt}: {one_line(e)}") from None
        if signal is not None:
            sup = signal_bound(signal, channels, name, t_end=float(sc.t_final))
            if np.any(sup > limit):
                raise CliError(f"{opt}: the scenario's {name} reaches {sup.tolist()}, above the bound {limit.tolist()}")
        out.append(limit)
    return out[0], out[1]


def add_run_parsers(sub: Any) -> None:
    """Add ``run``, ``plot``, ``list`` and ``guarantee`` to an argparse subparsers object."""
    r = sub.add_parser("run", help="simulate a scenario and log it to Rerun (an .rrd file by default)",
                       description="Simulate SCENARIO, log states, outputs, potentials and spikes to Rerun and print a "
                                   "summary. Without --spawn/--connect/--serve the recording is written to "
                                   "SCENARIO.rrd (basename of the TOML file or the built-in name).",
                       epilog="exit status: 0 the run ended (t_final or max_jumps); 4 it diverged (DIVERGED, "
                              "STATE_BOUND or NON_FINITE); 130 Ctrl-C stopped it, every file (.rrd, --save, --plot) "
                              "written up to the last spike; 2 bad input")
    r.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML file")
    r.add_argument("--out", "-o", metavar="FILE.rrd", help="write the recording to this .rrd file "
                   "(default SCENARIO.rrd unless a viewer sink is chosen)")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--spawn", action="store_true", help="stream to a newly spawned native Rerun viewer")
    g.add_argument("--connect", nargs="?", const="", metavar="URL",
                   help="stream to a running viewer/server (default rerun+http://127.0.0.1:9876/proxy)")
    g.add_argument("--serve", action="store_true", help="serve a web viewer on localhost (blocks until Ctrl-C)")
    r.add_argument("--grpc-port", type=port, default=9876, help="gRPC port for --spawn/--serve (default 9876)")
    r.add_argument("--web-port", type=port, default=9090, help="HTTP port of the web viewer for --serve (default 9090)")
    r.add_argument("--browser", action="store_true", help="with --serve: open the web viewer in a browser")
    r.add_argument("--timeline", choices=("time", "jump", "row"), default="time",
                   help="timeline the recording opens on (default time; jump: one step per spike)")
    r.add_argument("--plot", metavar="FIG.png", help="also save a paper-style figure")
    r.add_argument("--save", metavar="RUN.npz", help="also save the whole run (neurospike.load reads it back exactly)")
    r.add_argument("--samples-per-flow", type=nonneg_int, metavar="N",
                   help="samples strictly inside every flow interval for Rerun (default from the scenario, 16; "
                        "0 = jump sides only)")
    r.add_argument("--max-rows", type=nonneg_int, metavar="N", default=DEFAULT_MAX_ROWS,
                   help=f"row budget of every Rerun series (default {DEFAULT_MAX_ROWS}; 0 = unlimited): past half "
                        "of it only the jump sides are logged, at the budget logging stops")
    r.add_argument("--t-final", type=pos_float, metavar="T", help="override the final time")
    r.add_argument("--max-jumps", type=nonneg_int, metavar="N", help="override the maximum number of jumps")
    r.add_argument("--flow", choices=FLOWS, help="how flows between events are computed (default from the scenario, "
                                                 "'auto'); every method is exact, and one that cannot be on this plant "
                                                 "is refused with the reason")
    r.add_argument("--no-stop-diverged", action="store_true",
                   help="run on a run whose state provably outgrows what its kicks can pull back (by default it "
                        "stops there with DIVERGED: see ns.simulate's stop_diverged)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)

    pl = sub.add_parser("plot", help="simulate scenarios and save a paper-style figure (x and u, steady-state zoom)",
                        description="Simulate one or more scenarios and draw x(t) and the spiking input u(t) with a "
                                    "zoom on the steady state; several scenarios are overlaid (e.g. 'paper paper-noisy' "
                                    "for the paper's figure 2).")
    pl.add_argument("scenario", metavar="SCENARIO", nargs="+", help="built-in scenario names or TOML files")
    pl.add_argument("-o", "--output", metavar="FIG.png", help="output file (default <names>.png)")
    pl.add_argument("--zoom", nargs=2, type=real, metavar=("T0", "T1"),
                    help="zoom window (default: the first scenario's steady-state window)")
    pl.add_argument("--t-final", type=pos_float, metavar="T", help="override the final time")
    pl.add_argument("--max-jumps", type=nonneg_int, metavar="N", help="override the maximum number of jumps")
    pl.set_defaults(func=_cmd_plot)

    ls = sub.add_parser("list", help="list the built-in scenarios", description="List the built-in scenarios.")
    ls.set_defaults(func=_cmd_list)

    gu = sub.add_parser("guarantee", help="theoretical guarantees for a scenario (ultimate bound, dwell time)",
                        description="Print the guarantees for SCENARIO: the paper's Theorem 1 (scalar plants) "
                                    "and the global bound of the analogue-equivalent loop (any plant), each "
                                    "checked against the scenario's run.",
                        epilog="exit status: 0 guaranteed (a guarantee applies and the run is proved to satisfy all "
                               "that apply); 1 violated; 2 bad input; 3 nothing guaranteed; 4 not checked (the run "
                               "ends before the settling time)")
    gu.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML file")
    gu.add_argument("--json", action="store_true", help="print as JSON")
    gu.add_argument("--disturbance-bound", type=bounds, metavar="V[,V...]",
                    help="guarantee for every disturbance at most V in absolute value (one value, or one per channel; "
                         "through the scenario's disturbance matrix, else B) instead of the scenario's own signal's sup")
    gu.add_argument("--noise-bound", type=bounds, metavar="W[,W...]",
                    help="guarantee for every measurement noise at most W in absolute value (one value, or one per "
                         "output) instead of the scenario's own noise's sup")
    gu.set_defaults(func=_cmd_guarantee)
