"""The report of a peer comparison: markdown table, work-precision figure, target checks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .comparison import Row, fmt_time
from .problems import PROBLEMS

TOOL_ORDER = ("neurospike", "heyoka", "RK45", "DOP853", "LSODA", "Euler", "RK4")
COLOURS = {"neurospike": "black", "heyoka": "tab:brown", "RK45": "tab:blue", "DOP853": "tab:orange",
           "LSODA": "tab:green", "Euler": "tab:red", "RK4": "tab:purple"}
MARKERS = {"neurospike": "*", "heyoka": "P", "RK45": "o", "DOP853": "s", "LSODA": "^", "Euler": "v", "RK4": "D"}
ERROR_FLOOR = 1e-16  # errors below this (exact agreement) are drawn on it


METHOD_NOTE = (
    "Time per spike: median wall time of one simulation of the horizon (several repetitions, all tools "
    "in one process, neurospike timed before and after the peers) divided by the reference spikes in it; "
    "every tool's model (neurospike's Plant and NeuronPairs, the peers' matrices) is built once per "
    "problem, outside the timed calls (heyoka's: compiling its integrator, once per tolerance). "
    "Error: max |t - t_ref| over the spikes paired with the mpmath reference (40 digits); a spike pairs "
    "with a reference spike of the same (pair, neuron) closer than half the gap to its neighbours; "
    "unpaired ones are missed/extra. solve_ivp: terminal threshold and output-sign events, restart after "
    "each event, atol = 1e-2 rtol. heyoka: the same events and restarts, one compiled Taylor integrator "
    "per tolerance, the sign pattern of max(0, y) as runtime parameters. Euler/RK4: clock-driven, spike "
    "on the grid when the potential is >= its threshold, max(0, y) at every stage, computed vectorised with plain numpy (the per-step Python loop "
    "gives the same grid values). Brian2 is not included: its last release for Python "
    "3.11 (2.9.0) does not import with numpy 2, and it would add only another clock-driven scheme."
)


def markdown_table(rows: list[Row], refs: dict, skipped: dict, header: str = "") -> str:
    lines = [header, ""] if header else []
    for problem in PROBLEMS:
        ref = refs[problem.key]
        lines.append(f"**{problem.title}** — {len(ref.spikes)} reference spikes on [0, {ref.horizon:.4g}]")
        lines.append("")
        lines.append("| tool | setting | time / spike (median) | max spike-time error | missed | extra | sequence |")
        lines.append("|---|---|---:|---:|---:|---:|:---:|")
        for r in rows:
            if r.problem != problem.key:
                continue
            err = "—" if math.isnan(r.cmp.max_error) else f"{r.cmp.max_error:.1e}"
            lines.append(f"| {r.tool} | {r.label or '—'} | {fmt_time(r.per_spike)} | {err} | {r.cmp.missed} | "
                         f"{r.cmp.extra} | {'yes' if r.cmp.sequence_ok else 'no'} |")
        if skipped.get(problem.key):
            lines.append("")
            lines.append(f"Skipped (more than the step budget): {', '.join(skipped[problem.key])}.")
        lines.append("")
    return "\n".join(lines)


def save_figure(rows: list[Row], refs: dict, path: Path, note: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(1, len(PROBLEMS), figsize=(5.2 * len(PROBLEMS), 4.8), constrained_layout=True)
    for ax, problem in zip(np.atleast_1d(axes), PROBLEMS):
        for tool in TOOL_ORDER:
            rs = [r for r in rows if r.problem == problem.key and r.tool == tool]
            if not rs:
                continue
            for r in rs:
                err = r.cmp.max_error if not math.isnan(r.cmp.max_error) else np.nan
                err = max(err, ERROR_FLOOR)
                filled = r.cmp.sequence_ok
                ax.loglog(r.per_spike, err, linestyle="none", marker=MARKERS[tool],
                          markersize=14 if tool == "neurospike" else 7,
                          markerfacecolor=COLOURS[tool] if filled else "none", markeredgecolor=COLOURS[tool])
            # The curve joins the settings in parameter order (coarse to fine).
            ok = sorted((r for r in rs if r.cmp.sequence_ok), key=lambda r: -r.param)
            if len(ok) > 1:
                ax.loglog([r.per_spike for r in ok], [max(r.cmp.max_error, ERROR_FLOOR) for r in ok],
                          color=COLOURS[tool], linewidth=0.8, alpha=0.6)
        ref = refs[problem.key]
        ax.set_title(f"{problem.title}\n{len(ref.spikes)} spikes on [0, {ref.horizon:.3g}]")
        ax.set_xlabel("wall time per spike [s] (median)")
        ax.set_ylabel("max spike-time error [s]")
        ax.grid(True, which="major", alpha=0.4)
    handles = [Line2D([], [], linestyle="none", marker=MARKERS[t], color=COLOURS[t], label=t,
                      markersize=10 if t == "neurospike" else 7) for t in TOOL_ORDER
               if any(r.tool == t for r in rows)]
    handles.append(Line2D([], [], linestyle="none", marker="o", markerfacecolor="none", markeredgecolor="grey",
                          label="hollow: spikes missed/extra"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9)
    fig.suptitle("neurospike vs. heyoka, solve_ivp and fixed-step loops: spike-time error vs. cost" + note, fontsize=11)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def check_targets(rows: list[Row]) -> list[tuple[bool, str]]:
    """The benchmark's targets (against DOP853 at rtol 1e-10, and no dominating peer), one PASS/FAIL line each."""
    lines = []
    for problem in PROBLEMS:
        rs = [r for r in rows if r.problem == problem.key]
        ns_rows = [r for r in rs if r.tool == "neurospike"]
        if not ns_rows:
            continue
        ns_row = ns_rows[0]
        ns_err = max(ns_row.cmp.max_error, ERROR_FLOOR) if ns_row.cmp.sequence_ok else math.inf
        dop = [r for r in rs if r.tool == "DOP853" and math.isclose(r.param, 1e-10, rel_tol=1e-6)]
        if dop:
            d = dop[0]
            d_err = d.cmp.max_error if d.cmp.sequence_ok else math.inf
            speed = d.per_spike / ns_row.per_spike
            acc = d_err / ns_err
            ok = speed >= 1000 and acc >= 100
            lines.append((ok, f"{problem.key}: neurospike {speed:.0f}x less time per spike than DOP853 rtol=1e-10 "
                              f"(target >= 1000x), error {acc:.1e}x smaller (target >= 100x)"))
        dominating = [r for r in rs if r.tool != "neurospike" and r.cmp.sequence_ok
                      and r.per_spike < ns_row.per_spike and r.cmp.max_error < ns_err]
        lines.append((not dominating and ns_row.cmp.sequence_ok,
                      f"{problem.key}: no peer setting both faster and more accurate than neurospike"
                      + (f" (violated by {', '.join(r.tool + ' ' + r.label for r in dominating)})" if dominating
                         else "")))
    return lines
