"""``neurospike sweep``: parameter sweeps and Monte Carlo runs from a TOML file.

    neurospike sweep SWEEP.toml [--workers N] [--scheduler ADDRESS | --local-cluster N] [--chunk-size N]
                                [--out results.parquet|results.csv] [--plot map.png --x delta --y alpha
                                --metric ultimate_bound] [--rho R] [--spike-rates] [--no-progress] [--json]

SWEEP.toml is described in :mod:`neurospike.sweep.file`. Without ``--out`` the table is written
to ``SWEEP.parquet`` (the TOML's base name, in the current directory). User errors print one
line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Sequence

import numpy as np
from rich.console import Console
from rich.table import Table

from ..errors import CliError, InvalidInputError
from ..progress import progress_bar
from ..sweep import load_sweep, local_client, sweep
from ..viz import plot_sweep_map
from .args import EXIT_USAGE, Parser, nonneg_int, one_line, pos_int, unit_float

__all__ = ["add_sweep_parser", "run_sweep", "main"]


# ----------------------------------------------------------------------------------------------- command
def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse subparsers object (sets ``func=run_sweep``)."""
    sp = subparsers.add_parser(
        "sweep", help="parameter sweep / Monte Carlo runs from a SWEEP.toml, to parquet or CSV, with a heat map",
        description="Run every row of the [grid] (Cartesian product) or [[rows]] of SWEEP.toml on the C++ batch "
                    "runner (threads, or Dask workers), write one row of metrics per run and optionally a heat map "
                    "of one metric over two swept parameters with the Theorem 1 region.")
    sp.add_argument("sweep_file", metavar="SWEEP.toml", help="sweep description ([base] + [grid] or [[rows]])")
    sp.add_argument("--workers", type=nonneg_int, metavar="N",
                    help="C++ threads (default: all cores; with Dask: threads per chunk, default 1)")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="ADDRESS", help="run the chunks on this Dask scheduler (tcp://host:8786)")
    g.add_argument("--local-cluster", type=pos_int, metavar="N", help="run the chunks on a local Dask cluster of N "
                   "worker processes (one thread each)")
    sp.add_argument("--chunk-size", type=pos_int, metavar="N", help="runs per batch call / Dask task")
    sp.add_argument("--out", "-o", metavar="FILE", help="results table: .parquet or .csv (default SWEEP.parquet)")
    sp.add_argument("--plot", metavar="MAP.png", help="also draw a heat map of --metric over --x and --y")
    sp.add_argument("--x", metavar="NAME", help="swept parameter on the horizontal axis (default: [plot].x or the "
                    "first grid name)")
    sp.add_argument("--y", metavar="NAME", help="swept parameter on the vertical axis (default: [plot].y or the "
                    "second grid name)")
    sp.add_argument("--metric", metavar="NAME", help="column to colour by (default: [plot].metric or ultimate_bound)")
    sp.add_argument("--rho", type=unit_float, metavar="R", help="rho of the Theorem 1 columns and the dashed line "
                    "of the map (default: best rho per row; the map's line: 0.5)")
    sp.add_argument("--spike-rates", action="store_true", help="also tabulate the steady-state spike rates "
                    "(spikes_window, spike_rate, pair{k}.spike_rate1/2; the engine keeps every row's spikes)")
    sp.add_argument("--json", action="store_true", help="print the summary as JSON")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.set_defaults(func=run_sweep)
    return sp


def _output_path(args, spec) -> Path:
    out = Path(args.out) if args.out else Path(f"{spec.name}.parquet")
    if out.suffix.lower() not in (".parquet", ".csv"):
        raise CliError(f"--out: expected a .parquet or .csv file, got {str(out)!r}")
    if not out.resolve().parent.is_dir():
        raise CliError(f"--out: directory {str(out.resolve().parent)!r} does not exist")
    return out


def _plot_axes(args, spec) -> tuple[str, str, str]:
    names = list(spec.grid) if isinstance(spec.grid, Mapping) else list(spec.grid[0])
    x = args.x or spec.plot.get("x") or (names[0] if names else None)
    y = args.y or spec.plot.get("y") or (names[1] if len(names) > 1 else None)
    metric = args.metric or spec.plot.get("metric") or "ultimate_bound"
    if x is None or y is None:
        raise CliError("--plot needs two swept parameters: give --x and --y (the grid has only "
                         f"{', '.join(names) or 'no names'})")
    for opt, v in (("--x", x), ("--y", y)):
        if v not in names:
            raise CliError(f"{opt}: {v!r} is not swept (swept: {', '.join(names)})")
    if x == y:
        raise CliError("--x and --y must differ")
    return x, y, metric


def run_sweep(args) -> int:
    """Run ``neurospike sweep`` for parsed arguments; returns the exit status (2 on user errors)."""
    prog = "neurospike sweep"
    try:
        return _run(args)
    except (InvalidInputError, OSError, ImportError) as e:  # else an internal error: neurospike.cli.main says so
        if os.environ.get("NEUROSPIKE_DEBUG"):
            raise
        msg = e.strerror if isinstance(e, OSError) and e.strerror else e
        extra = f": {e.filename}" if isinstance(e, OSError) and getattr(e, "filename", None) else ""
        print(f"{prog}: error: {one_line(msg)}{extra}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    spec = load_sweep(args.sweep_file)
    out = _output_path(args, spec)
    plot_axes = None
    if args.plot:
        if not Path(args.plot).resolve().parent.is_dir():
            raise CliError(f"--plot: directory {str(Path(args.plot).resolve().parent)!r} does not exist")
        plot_axes = _plot_axes(args, spec)
    if out.suffix.lower() == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise CliError("--out: writing parquet needs pyarrow (pip install pyarrow), or use a .csv file") from None
    opts = spec.options
    rho = args.rho if args.rho is not None else opts.get("rho")
    workers = args.workers if args.workers is not None else opts.get("workers")
    chunk = args.chunk_size if args.chunk_size is not None else opts.get("chunk_size")
    client = None
    owned = False
    where = f"{workers or os.cpu_count()} thread(s)"
    if args.scheduler:
        client, owned = args.scheduler, False
        where = f"Dask scheduler {args.scheduler}"
    elif args.local_cluster:
        client = local_client(n_workers=args.local_cluster)
        owned = True
        where = f"local Dask cluster of {args.local_cluster} worker(s)"
    err = Console(stderr=True)
    show = (not args.no_progress) and err.is_terminal
    bar = progress_bar(f"sweep {spec.name}", None, unit="rows", console=err) if show else None
    stream = out.suffix.lower() == ".parquet"  # rows go to the file chunk by chunk: bounded memory
    try:
        res = sweep(spec.base, spec.grid, workers=workers, client=client, chunk_size=chunk,
                    progress=(lambda done, total: bar.update(done, total=total)) if bar is not None else False,
                    window_start=opts.get("window_start"), rho=rho, out=out if stream else None,
                    spike_rates=args.spike_rates)
    except KeyboardInterrupt as stop:  # the finished rows are written below, then exit 130
        if not hasattr(stop, "result"):
            raise
        res = stop.result
    finally:
        if bar is not None:
            bar.close()
        if owned and client is not None:
            client.close()
    if stream:
        # the runs alone, not the set-up (TOML, grid, Dask cluster): what runs/s should count
        elapsed, interrupted = res.run_elapsed, res.interrupted
        import pandas as pd

        needed = ["termination", "ultimate_bound", "theorem_holds", "error", "diverged"]
        if plot_axes is not None:
            needed += [c for c in plot_axes if c not in needed]
        try:
            df = pd.read_parquet(out, columns=needed)
        except (KeyError, ValueError) as e:  # pyarrow: a --x/--y/--metric column that is not there
            raise CliError(f"--metric/--x/--y: {one_line(e)}") from None
    else:
        df = res
        elapsed, interrupted = df.attrs["run_elapsed"], df.attrs["interrupted"]
        _write(df, out)
    fig_path = None
    if plot_axes is not None:
        x, y, metric = plot_axes
        if metric not in df.columns:
            raise CliError(f"--metric: no column {metric!r} (columns: {', '.join(map(str, df.columns))})")
        df.attrs["theory_params"] = res.theory_params if stream else df.attrs["theory_params"]
        plot_sweep_map(df, x, y, metric, args.plot, rho=rho if rho is not None else 0.5)
        fig_path = str(args.plot)
    summary = _summary(df, spec, elapsed, where, out, fig_path)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=True, default=str))
    else:
        _print_summary(summary)
    if interrupted:
        print("neurospike sweep: interrupted: " + ("every finished row is in the file" if stream else
                                                  "unfinished runs are marked INTERRUPTED"), file=sys.stderr)
        return 130
    return 0


def _write(df, out: Path) -> None:
    plain = df.copy()
    plain.attrs = {k: v for k, v in df.attrs.items() if k in ("theory_params", "elapsed", "interrupted")}
    if out.suffix.lower() == ".parquet":
        plain.to_parquet(out, index=False)
    else:
        plain.to_csv(out, index=False)


def _summary(df, spec, elapsed: float, where: str, out: Path, fig: str | None) -> dict:
    term = df["termination"].astype(object).value_counts().to_dict()
    ub = df["ultimate_bound"].to_numpy(dtype=float)
    ok = np.isfinite(ub)
    th = df["theorem_holds"]
    return {
        "sweep": spec.name,
        "runs": int(len(df)),
        "elapsed_s": elapsed,  # the runs, not the set-up
        "runs_per_s": len(df) / elapsed if elapsed > 0 else math.inf,
        "where": where,
        "termination": {str(k): int(v) for k, v in term.items()},
        "errors": int((~df["error"].isna()).sum()),
        "diverged": int(df["diverged"].fillna(False).sum()),
        "theorem_holds": int(th.fillna(False).sum()),
        "theorem_applies": int((~th.isna()).sum()),
        "ultimate_bound_min": float(ub[ok].min()) if ok.any() else math.nan,
        "ultimate_bound_max": float(ub[ok].max()) if ok.any() else math.nan,
        "results": str(out),
        "plot": fig,
    }


def _print_summary(s: dict) -> None:
    tab = Table(title=f"neurospike sweep: {s['sweep']}", show_header=True, header_style="bold")
    tab.add_column("quantity")
    tab.add_column("value", justify="right")
    tab.add_row("runs", f"{s['runs']} in {s['elapsed_s']:.3g} s ({s['runs_per_s']:.4g} runs/s) on {s['where']}")
    tab.add_row("termination", ", ".join(f"{k}: {v}" for k, v in sorted(s["termination"].items())))
    tab.add_row("errors", str(s["errors"]))
    tab.add_row("diverged", str(s["diverged"]))
    if s["theorem_applies"]:
        tab.add_row("Theorem 1 holds", f"{s['theorem_holds']} of {s['theorem_applies']} runs")
    tab.add_row("ultimate bound (range)", f"{s['ultimate_bound_min']:.4g} … {s['ultimate_bound_max']:.4g}")
    tab.add_row("results", s["results"])
    if s["plot"]:
        tab.add_row("heat map", s["plot"])
    Console(highlight=False, soft_wrap=False).print(tab)


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point of the sweep command alone (``main(["SWEEP.toml", ...])``)."""
    parser = Parser(prog="neurospike", description="neurospike sweep")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    add_sweep_parser(sub)
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] != "sweep":
        argv = ["sweep", *argv]
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0) if not isinstance(e.code, str) else EXIT_USAGE
    return run_sweep(args)
