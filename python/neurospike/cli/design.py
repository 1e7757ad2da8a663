"""``neurospike design``: the least spike rate for a certified ultimate bound, for a scenario.

    neurospike design SCENARIO --ultimate-bound B [--gain pairs|lqr] [--t-final T] [--rounds N]
                               [--json]
    neurospike design SCENARIO --bounds B1,B2,... [--plot FIG.png] [--json]

The scenario gives the plant, the initial state, the horizon and its signals (whose sups the
certificate takes); the search starts from the gains ``alpha / delta`` of its pairs
(``--gain pairs``, the default) or from an LQR state feedback (``--gain lqr``). Exit status: 0
designed (with ``--bounds``: at least one bound met), 2 bad input, 3 no design meets the bound
(every bound, with ``--bounds``).
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from ..budget import rate_design, tradeoff
from ..errors import CliError, InfeasibleDesignError
from ..scenarios import Scenario, load_scenario
from ..theory import practical_bound
from .args import json_safe, one_line, pos_float, pos_int

__all__ = ["add_design_parser", "EXIT_INFEASIBLE"]

EXIT_INFEASIBLE = 3


def _bounds(s: str) -> list[float]:
    try:
        values = [float(v) for v in s.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {s!r}") from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected positive finite numbers, got {s!r}")
    return values


def add_design_parser(sub: Any) -> argparse.ArgumentParser:
    """Add the ``design`` subcommand (sets ``func``)."""
    d = sub.add_parser(
        "design", help="the least spike rate whose certified ultimate bound meets a budget",
        description="Design neuron pairs for SCENARIO's plant with the least steady-state spike rate found whose "
                    "certified ultimate bound (the analogue-equivalent bound, with the scenario's signals) is at most "
                    "the given bound: the threshold exactly from the bound, the gain multiplier and the leak searched "
                    "on the batch engine (neurospike.rate_design). With --bounds, the trade-off table.",
        epilog="exit status: 0 designed (--bounds: at least one bound met); 2 bad input; 3 no design meets the bound "
               "(--bounds: none does)")
    d.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML file")
    g = d.add_mutually_exclusive_group(required=True)
    g.add_argument("--ultimate-bound", type=pos_float, metavar="B", help="the budget for the certified ultimate bound (the largest state magnitude, eventually)")
    g.add_argument("--bounds", type=_bounds, metavar="B1,B2,...", help="several budgets: the trade-off table")
    d.add_argument("--gain", choices=("pairs", "lqr"), default="pairs",
                   help="base gain whose multiplier is searched: the scenario's pairs' alpha/delta (default) or "
                        "control.lqr(A, B, I, I) (needs every state measured)")
    d.add_argument("--t-final", type=pos_float, metavar="T",
                   help="horizon of the runs (default: the scenario's); the rate is counted over its second half")
    d.add_argument("--rounds", type=pos_int, default=3, metavar="N", help="search rounds (default 3)")
    d.add_argument("--plot", metavar="FIG.png", help="with --bounds: draw bound against spikes per second")
    d.add_argument("--json", action="store_true", help="print as JSON")
    d.set_defaults(func=_cmd_design)
    return d


def _pairs_gain(sc: Scenario) -> np.ndarray:
    """The output gain ``K[input, output]`` of the scenario's pairs (``alpha / delta``, the mean of
    a pair's two neurons: what its analogue equivalent feeds back)."""
    K = np.zeros((sc.plant.ninputs, sc.plant.noutputs))
    for p in sc.pairs:
        K[p.input, p.output] += 0.5 * (p.alpha[0] / p.delta[0] + p.alpha[1] / p.delta[1])
    return K


def _options(sc: Scenario, args: argparse.Namespace) -> dict[str, Any]:
    T = float(args.t_final) if args.t_final is not None else float(sc.t_final)
    return dict(gain=None if args.gain == "lqr" else _pairs_gain(sc), initial_state=sc.x0(),
                disturbance=sc.disturbance, disturbance_matrix=sc.disturbance_matrix, noise=sc.noise,
                t_final=T, rounds=int(args.rounds))


def _scenario_figures(sc: Scenario, t_final: float) -> tuple[float, float]:
    """(certified bound, simulated rate over ``[t_final / 2, t_final]``, the design's window) of
    the scenario's own pairs: the reference."""
    b = practical_bound(sc.plant, list(sc.pairs), sc.x0(), sc.initial_potentials, disturbance=sc.disturbance,
                        disturbance_matrix=sc.disturbance_matrix, noise=sc.noise)
    run = sc.replace(t_final=t_final, steady_state_start=None, steady_state_end=None).simulate(record_events=True)
    return b.ultimate_inf, float(run.summary(window_start=t_final / 2)["spike_rate"])


def _cmd_design(args: argparse.Namespace) -> int:
    sc = load_scenario(args.scenario)
    if args.plot and args.bounds is None:
        raise CliError("--plot needs --bounds (a trade-off curve)")
    opts = _options(sc, args)
    console = Console(highlight=False, soft_wrap=False)
    if args.bounds is None:
        try:
            d = rate_design(sc.plant, args.ultimate_bound, **opts)
        except InfeasibleDesignError as e:
            print(f"neurospike design: no design: {one_line(e)}")
            return EXIT_INFEASIBLE
        ref_bound, ref_rate = _scenario_figures(sc, opts["t_final"])
        out = {"scenario": sc.name, "ultimate_bound": d.ultimate_bound, "certified_bound": d.bound.ultimate_inf,
               "spike_rate": d.spike_rate, "spikes_window": d.spikes_window, "window": list(d.window),
               "spike_rate_bound": d.rate_bound.total, "spike_rate_bound_window": d.rate_bound.total_window,
               "gain_scale": d.gain_scale, "leak": d.leak, "threshold": d.threshold,
               "pairs": [dict(alpha=p.alpha[0], mu=p.mu[0], delta=p.delta[0], output=p.output, input=p.input)
                         for p in d.pairs],
               "scenario_certified_bound": ref_bound, "scenario_spike_rate": ref_rate, "elapsed_s": d.elapsed}
        if args.json:
            print(json.dumps(json_safe(out), indent=2))
            return 0
        tab = Table(title=f"neurospike design: {sc.name}, ultimate bound <= {d.ultimate_bound:g}", header_style="bold")
        tab.add_column("quantity")
        tab.add_column("value", justify="right")
        tab.add_row("certified ultimate bound", f"{d.bound.ultimate_inf:.6g}")
        tab.add_row(f"spike rate, t ∈ [{d.window[0]:g}, {d.window[1]:g}]",
                    f"{d.spike_rate:.6g} /s  ({d.spikes_window} spikes)")
        tab.add_row("spike rate bound", f"<= {d.rate_bound.total:.6g} /s eventually (certified), "
                                        f"<= {d.rate_bound.total_window:.6g} /s in the window (computed)")
        tab.add_row("gain multiplier, leak, threshold", f"{d.gain_scale:.4g}, {d.leak:.4g}, {d.threshold:.6g}")
        for k, p in enumerate(d.pairs):
            tab.add_row(f"  pair {k} (output {p.output} -> input {p.input})",
                        f"alpha {p.alpha[0]:.6g}, mu {p.mu[0]:.6g}, delta {p.delta[0]:.6g}")
        tab.add_row("the scenario's own pairs", f"bound {ref_bound:.6g}, rate {ref_rate:.6g} /s")
        tab.add_row("search", f"{len(d.candidates)} candidates, {d.batches} batches, {d.elapsed:.3g} s")
        console.print(tab)
        return 0
    df = tradeoff(sc.plant, args.bounds, **opts)
    feasible = bool(df["feasible"].any())
    if args.plot and feasible:
        from ..viz import plot_tradeoff

        ref_bound, ref_rate = _scenario_figures(sc, opts["t_final"])
        plot_tradeoff(df, args.plot, marks=[(f"{sc.name}'s pairs", ref_bound, ref_rate)] if math.isfinite(ref_bound)
                      else (), title=f"spike budget: {sc.name}")
    if args.json:
        print(json.dumps(json_safe(df.to_dict(orient="records")), indent=2))
    else:
        tab = Table(title=f"neurospike design: {sc.name}, least spike rate per ultimate bound", header_style="bold")
        for c in ("bound", "certified", "spike rate /s", "certified rate /s", "spikes", "gain x", "leak", "threshold"):
            tab.add_column(c, justify="right")
        for _, r in df.iterrows():
            if not r["feasible"]:
                tab.add_row(f"{r['ultimate_bound']:g}", "infeasible", "—", "—", "—", "—", "—", "—")
                continue
            tab.add_row(f"{r['ultimate_bound']:g}", f"{r['certified_bound']:.6g}", f"{r['spike_rate']:.4g}",
                        f"{r['spike_rate_bound']:.4g}", str(r["spikes_window"]), f"{r['gain_scale']:.4g}",
                        f"{r['leak']:.4g}", f"{r['threshold']:.4g}")
        console.print(tab)
    return 0 if feasible else EXIT_INFEASIBLE
