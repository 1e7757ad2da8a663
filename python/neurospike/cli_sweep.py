"""``neurospike sweep``: parameter sweeps and Monte Carlo runs from a TOML file.

    neurospike sweep SWEEP.toml [--workers N] [--scheduler ADDRESS | --local-cluster N] [--chunk-size N]
                                [--out results.parquet|results.csv] [--plot map.png --x delta --y alpha
                                --metric ultimate_bound] [--rho R] [--no-progress] [--json]

SWEEP.toml::

    # the base run: a scenario table (the keys of a scenario TOML, see neurospike.scenarios) ...
    [base]
    t_final = 20.0
    initial_state = [20.0]
    [base.plant]
    A = 1.0
    B = 1.0
    C = 1.0
    [[base.pairs]]
    alpha = 0.5
    mu = 0.5
    delta = 0.1
    # [base.noise]                 random signals stay re-seedable by a 'seed' grid entry
    # random = { step = 0.01, amplitude = 0.1 }
    # ... or a reference:  base = "paper"   or   base = "scenario.toml" (relative to this file)

    [grid]                          # full Cartesian product (the last name varies fastest)
    delta = [0.05, 0.1, 0.2]                              # a list, or a single number
    alpha = { start = 0.1, stop = 2.0, num = 8, log = true }   # linspace / geomspace
    seed = { start = 0, stop = 10 }                       # range: stop excluded, step 1 by default

    # ... or one run per row (Monte Carlo) instead of [grid]:
    # [[rows]]
    # seed = 1
    # x0 = 20.0

    [sweep]                         # optional; command-line flags win
    workers = 2                     # C++ threads (default: all cores)
    chunk_size = 1000
    window_start = 10.0             # default: the base's steady_state_start, else t_final / 2
    rho = 0.5                       # rho of the Theorem 1 columns (default: best rho per row)
    max_jumps = 1000000             # default 10**6 unless the base sets it
    state_bound = 1e150             # default 1e150 unless the base sets it

    [plot]                          # optional defaults of --x, --y, --metric
    x = "delta"
    y = "alpha"
    metric = "ultimate_bound"

Grid names: see :mod:`neurospike.sweep`. Without ``--out`` the table is written to
``SWEEP.parquet`` (the TOML's base name, in the current directory). User errors print one line on
stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Mapping, Sequence

from .cli import _nonneg_int  # shared argparse type; cli imports this module only lazily

import numpy as np

__all__ = ["add_sweep_parser", "run_sweep", "load_sweep", "SweepSpec", "main"]

EXIT_USAGE = 2
_TOP_KEYS = {"base", "grid", "rows", "sweep", "plot"}
_SWEEP_KEYS = {"workers", "chunk_size", "window_start", "rho", "max_jumps", "state_bound"}
_PLOT_KEYS = {"x", "y", "metric"}
_RANGE_KEYS = {"start", "stop", "num", "log", "step"}


class SweepFileError(ValueError):
    """A sweep TOML file could not be read (one-line message)."""


class SweepSpec:
    """A parsed SWEEP.toml: ``base`` (SweepBase), ``grid`` (mapping or list of dicts), ``options``, ``plot``."""

    def __init__(self, name: str, base, grid, options: dict, plot: dict):
        self.name = name
        self.base = base
        self.grid = grid
        self.options = options
        self.plot = plot


# ----------------------------------------------------------------------------------------------- loading
def _typename(v: Any) -> str:
    return {dict: "table", list: "array", str: "string", bool: "boolean", int: "integer", float: "float"}.get(
        type(v), type(v).__name__)


def _check_keys(t: Any, allowed: set[str], where: str) -> None:
    if not isinstance(t, Mapping):
        raise SweepFileError(f"{where}: expected a table, got {_typename(t)}")
    unknown = sorted(set(t) - allowed)
    if unknown:
        raise SweepFileError(f"{where}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                             f"(allowed: {', '.join(sorted(allowed))})")


def _num(v: Any, where: str, *, integer: bool = False, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SweepFileError(f"{where}: expected a number, got {_typename(v)} {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise SweepFileError(f"{where}: must be finite, got {v!r}")
    if integer and not x.is_integer():
        raise SweepFileError(f"{where}: expected an integer, got {v!r}")
    if positive and not x > 0:
        raise SweepFileError(f"{where}: must be > 0, got {v!r}")
    return x


def _grid_values(v: Any, where: str) -> list:
    if isinstance(v, list):
        if not v:
            raise SweepFileError(f"{where}: empty list")
        for i, x in enumerate(v):
            _num(x, f"{where}[{i}]")
        return list(v)
    if isinstance(v, Mapping):
        _check_keys(v, _RANGE_KEYS, where)
        if "start" not in v or "stop" not in v:
            raise SweepFileError(f"{where}: a range needs 'start' and 'stop' (and 'num' [+ 'log'] or 'step')")
        start, stop = _num(v["start"], f"{where}.start"), _num(v["stop"], f"{where}.stop")
        if "num" in v:
            if "step" in v:
                raise SweepFileError(f"{where}: give 'num' or 'step', not both")
            num = int(_num(v["num"], f"{where}.num", integer=True, positive=True))
            log = v.get("log", False)
            if not isinstance(log, bool):
                raise SweepFileError(f"{where}.log: expected true or false, got {log!r}")
            if log:
                if not (start > 0 and stop > 0):
                    raise SweepFileError(f"{where}: a log range needs start > 0 and stop > 0")
                return np.geomspace(start, stop, num).tolist()
            return np.linspace(start, stop, num).tolist()
        if "log" in v:
            raise SweepFileError(f"{where}: 'log' needs 'num'")
        step = _num(v.get("step", 1), f"{where}.step")
        if step == 0:
            raise SweepFileError(f"{where}.step: must not be 0")
        if all(isinstance(v.get(k, 1), int) for k in ("start", "stop", "step")):
            vals = list(range(int(start), int(stop), int(step)))
        else:
            count = math.ceil((stop - start) / step - 1e-9)
            vals = (start + step * np.arange(max(count, 0))).tolist()
        if not vals:
            raise SweepFileError(f"{where}: the range [{v['start']}, {v['stop']}) with step {step:g} is empty")
        return vals
    _num(v, where)
    return [v]


def _random_spec(table: Any, where: str):
    """The random-signal dict of a [base.noise] / [base.disturbance] table, or None."""
    if isinstance(table, Mapping) and isinstance(table.get("random"), Mapping):
        return dict(table["random"])
    return None


def load_sweep(path: str | os.PathLike) -> SweepSpec:
    """Parse SWEEP.toml (raises :class:`SweepFileError` / ``ScenarioError``, both ``ValueError``)."""
    from .scenarios import ScenarioError, load_scenario, scenario_from_dict
    from .sweep import SweepBase

    p = Path(path)
    if not p.exists():
        raise SweepFileError(f"{path}: no such file")
    if p.is_dir():
        raise SweepFileError(f"{path}: is a directory, expected a TOML file")
    try:
        with open(p, "rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise SweepFileError(f"{path}: invalid TOML: {str(e).splitlines()[0]}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SweepFileError(f"{path}: cannot read file: {e}") from None
    try:
        return _spec_from_dict(doc, p, load_scenario, scenario_from_dict, SweepBase)
    except (SweepFileError, ScenarioError) as e:
        raise SweepFileError(f"{path}: {e}") from None


def _spec_from_dict(doc, p: Path, load_scenario, scenario_from_dict, SweepBase) -> SweepSpec:
    _check_keys(doc, _TOP_KEYS, "top level")
    if "base" not in doc:
        raise SweepFileError("missing [base] (a scenario table, or base = \"name or file.toml\")")
    raw = doc["base"]
    if isinstance(raw, str):
        ref = Path(raw)
        if not ref.is_absolute() and (p.parent / ref).exists():
            ref = p.parent / ref
        scenario = load_scenario(str(ref) if ref.exists() else raw)
        raw_table: Mapping = {}
        if ref.exists():
            with open(ref, "rb") as f:
                try:
                    raw_table = tomllib.load(f)
                except tomllib.TOMLDecodeError:  # pragma: no cover - load_scenario reported it already
                    raw_table = {}
    elif isinstance(raw, Mapping):
        scenario = scenario_from_dict(raw, name=p.stem)
        raw_table = raw
    else:
        raise SweepFileError(f"base: expected a table or a scenario name / file, got {_typename(raw)}")

    opts = doc.get("sweep", {})
    _check_keys(opts, _SWEEP_KEYS, "[sweep]")
    options: dict[str, Any] = {}
    for k in ("workers", "chunk_size"):
        if k in opts:
            options[k] = int(_num(opts[k], f"[sweep].{k}", integer=True, positive=(k == "chunk_size")))
            if options[k] < 0:
                raise SweepFileError(f"[sweep].{k}: must be >= 0")
    for k in ("window_start", "rho"):
        if k in opts:
            options[k] = _num(opts[k], f"[sweep].{k}")
    max_jumps = 10**6
    state_bound = 1e150
    if "max_jumps" in raw_table:
        max_jumps = int(scenario.max_jumps)
    if "state_bound" in raw_table:
        state_bound = float(scenario.state_bound)
    if "max_jumps" in opts:
        max_jumps = int(_num(opts["max_jumps"], "[sweep].max_jumps", integer=True))
    if "state_bound" in opts:
        state_bound = _num(opts["state_bound"], "[sweep].state_bound", positive=True)
    noise = _random_spec(raw_table.get("noise"), "[base.noise]") or scenario.noise
    dist = _random_spec(raw_table.get("disturbance"), "[base.disturbance]") or scenario.disturbance
    try:
        base = SweepBase.from_scenario(scenario, max_jumps=max_jumps, state_bound=state_bound, noise=noise,
                                       disturbance=dist)
    except ValueError as e:
        raise SweepFileError(f"[base]: {e}") from None

    if ("grid" in doc) == ("rows" in doc):
        raise SweepFileError("give exactly one of [grid] (Cartesian product) and [[rows]] (one run per row)")
    if "grid" in doc:
        g = doc["grid"]
        if not isinstance(g, Mapping):
            raise SweepFileError(f"[grid]: expected a table, got {_typename(g)}")
        if not g:
            raise SweepFileError("[grid]: empty, no runs to make")
        grid: Any = {k: _grid_values(v, f"[grid].{k}") for k, v in g.items()}
    else:
        rows = doc["rows"]
        if not isinstance(rows, list) or not rows:
            raise SweepFileError("[[rows]]: expected at least one [[rows]] table")
        grid = []
        for i, r in enumerate(rows):
            if not isinstance(r, Mapping):
                raise SweepFileError(f"rows[{i}]: expected a table, got {_typename(r)}")
            for k, v in r.items():
                _num(v, f"rows[{i}].{k}")
            grid.append(dict(r))
    plot = doc.get("plot", {})
    _check_keys(plot, _PLOT_KEYS, "[plot]")
    for k, v in plot.items():
        if not isinstance(v, str):
            raise SweepFileError(f"[plot].{k}: expected a string, got {_typename(v)}")
    return SweepSpec(p.stem, base, grid, options, dict(plot))


# ----------------------------------------------------------------------------------------------- command
def _pos_int(s: str) -> int:
    v = _nonneg_int(s)
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {s!r}")
    return v


def _unit_float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {s!r}") from None
    if not 0 < v < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {s!r}")
    return v


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse subparsers object (sets ``func=run_sweep``)."""
    sp = subparsers.add_parser(
        "sweep", help="parameter sweep / Monte Carlo runs from a SWEEP.toml, to parquet or CSV, with a heat map",
        description="Run every row of the [grid] (Cartesian product) or [[rows]] of SWEEP.toml on the C++ batch "
                    "runner (threads, or Dask workers), write one row of metrics per run and optionally a heat map "
                    "of one metric over two swept parameters with the Theorem 1 region.")
    sp.add_argument("sweep_file", metavar="SWEEP.toml", help="sweep description ([base] + [grid] or [[rows]])")
    sp.add_argument("--workers", type=_nonneg_int, metavar="N",
                    help="C++ threads (default: all cores; with Dask: threads per chunk, default 1)")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="ADDRESS", help="run the chunks on this Dask scheduler (tcp://host:8786)")
    g.add_argument("--local-cluster", type=_pos_int, metavar="N", help="run the chunks on a local Dask cluster of N "
                   "worker processes (one thread each)")
    sp.add_argument("--chunk-size", type=_pos_int, metavar="N", help="runs per batch call / Dask task")
    sp.add_argument("--out", "-o", metavar="FILE", help="results table: .parquet or .csv (default SWEEP.parquet)")
    sp.add_argument("--plot", metavar="MAP.png", help="also draw a heat map of --metric over --x and --y")
    sp.add_argument("--x", metavar="NAME", help="swept parameter on the horizontal axis (default: [plot].x or the "
                    "first grid name)")
    sp.add_argument("--y", metavar="NAME", help="swept parameter on the vertical axis (default: [plot].y or the "
                    "second grid name)")
    sp.add_argument("--metric", metavar="NAME", help="column to colour by (default: [plot].metric or ultimate_bound)")
    sp.add_argument("--rho", type=_unit_float, metavar="R", help="rho of the Theorem 1 columns and the dashed line "
                    "of the map (default: best rho per row; the map's line: 0.5)")
    sp.add_argument("--json", action="store_true", help="print the summary as JSON")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.set_defaults(func=run_sweep)
    return sp


def _one_line(msg: Any) -> str:
    return " ".join(str(msg).split())


class _UserError(Exception):
    pass


def _output_path(args, spec) -> Path:
    out = Path(args.out) if args.out else Path(f"{spec.name}.parquet")
    if out.suffix.lower() not in (".parquet", ".csv"):
        raise _UserError(f"--out: expected a .parquet or .csv file, got {str(out)!r}")
    if not out.resolve().parent.is_dir():
        raise _UserError(f"--out: directory {str(out.resolve().parent)!r} does not exist")
    return out


def _plot_axes(args, spec) -> tuple[str, str, str]:
    names = list(spec.grid) if isinstance(spec.grid, Mapping) else list(spec.grid[0])
    x = args.x or spec.plot.get("x") or (names[0] if names else None)
    y = args.y or spec.plot.get("y") or (names[1] if len(names) > 1 else None)
    metric = args.metric or spec.plot.get("metric") or "ultimate_bound"
    if x is None or y is None:
        raise _UserError("--plot needs two swept parameters: give --x and --y (the grid has only "
                         f"{', '.join(names) or 'no names'})")
    for opt, v in (("--x", x), ("--y", y)):
        if v not in names:
            raise _UserError(f"{opt}: {v!r} is not swept (swept: {', '.join(names)})")
    if x == y:
        raise _UserError("--x and --y must differ")
    return x, y, metric


def run_sweep(args) -> int:
    """Run ``neurospike sweep`` for parsed arguments; returns the exit status (2 on user errors)."""
    prog = "neurospike sweep"
    try:
        return _run(args)
    except (_UserError, ValueError, TypeError, OSError, ImportError) as e:
        if os.environ.get("NEUROSPIKE_DEBUG"):
            raise
        msg = e.strerror if isinstance(e, OSError) and e.strerror else e
        extra = f": {e.filename}" if isinstance(e, OSError) and getattr(e, "filename", None) else ""
        print(f"{prog}: error: {_one_line(msg)}{extra}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def _run(args) -> int:
    from rich.console import Console

    from .sweep import sweep

    spec = load_sweep(args.sweep_file)
    out = _output_path(args, spec)
    plot_axes = None
    if args.plot:
        if not Path(args.plot).resolve().parent.is_dir():
            raise _UserError(f"--plot: directory {str(Path(args.plot).resolve().parent)!r} does not exist")
        plot_axes = _plot_axes(args, spec)
    if out.suffix.lower() == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise _UserError("--out: writing parquet needs pyarrow (pip install pyarrow), or use a .csv file") from None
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
        from .sweep import local_client

        client = local_client(n_workers=args.local_cluster)
        owned = True
        where = f"local Dask cluster of {args.local_cluster} worker(s)"
    err = Console(stderr=True)
    show = (not args.no_progress) and err.is_terminal
    bar_cb, bar = None, None
    if show:
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        bar = Progress(TextColumn(f"[bold]sweep[/bold] {spec.name}"), BarColumn(), MofNCompleteColumn(),
                       TextColumn("runs"), TimeElapsedColumn(), TimeRemainingColumn(), console=err, transient=True)
        task = bar.add_task("sweep", total=None)
        bar.start()

        def bar_cb(done, total):
            bar.update(task, completed=done, total=total)
    t0 = time.perf_counter()
    try:
        df = sweep(spec.base, spec.grid, workers=workers, client=client, chunk_size=chunk, progress=bar_cb or False,
                   window_start=opts.get("window_start"), rho=rho)
    finally:
        if bar is not None:
            bar.stop()
        if owned:
            client.close()
    elapsed = time.perf_counter() - t0
    _write(df, out)
    fig_path = None
    if plot_axes is not None:
        from .sweep_plot import plot_sweep_map

        x, y, metric = plot_axes
        if metric not in df.columns:
            raise _UserError(f"--metric: no column {metric!r} (columns: {', '.join(map(str, df.columns))})")
        plot_sweep_map(df, x, y, metric, args.plot, rho=rho if rho is not None else 0.5)
        fig_path = str(args.plot)
    summary = _summary(df, spec, elapsed, where, out, fig_path)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=True, default=str))
    else:
        _print_summary(summary)
    if df.attrs.get("interrupted"):
        print("neurospike sweep: interrupted: unfinished runs are marked INTERRUPTED", file=sys.stderr)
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
        "elapsed_s": elapsed,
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
    from rich.console import Console
    from rich.table import Table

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
    """Stand-alone entry point: ``python -m neurospike.cli_sweep SWEEP.toml ...``."""
    from .cli import _Parser

    parser = _Parser(prog="neurospike", description="neurospike sweep")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    add_sweep_parser(sub)
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] != "sweep":
        argv = ["sweep", *argv]
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0) if not isinstance(e.code, str) else EXIT_USAGE
    return run_sweep(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
