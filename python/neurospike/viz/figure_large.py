"""The figure of a large plant (more states than lines one can tell apart): what a reader needs
of it, readable at any n.

Three rows, each with its steady-state zoom on the right, as in the paper-style figure:

* the outputs y (each one, named, up to :data:`MAX_LINES`; past that their norm ``max_i |y_i|``);
* the states: their norm ``max_i |x_i|`` (the quantity the ultimate bound bounds, drawn dashed in
  the zoom) and the few states asked for with ``states=``;
* the spikes, one row per neuron pair (a raster: neuron 1 red, neuron 2 green), so that several
  pairs kicking one input stay apart.

Every legend holds at most :data:`MAX_LINES` entries, so the layout never collapses.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..arc import ultimate_bound
from ..arc_sampling import SamplingOptions, sample_arc
from ..errors import InvalidInputError

__all__ = ["MAX_LINES", "draw_large_plant"]

MAX_LINES = 6  # lines a legend (and a reader) can tell apart in one panel
_MAX_VALUES = 4_000_000  # sampled values (rows x (states + outputs)) a figure may hold: bounded memory at any n
_BINS = 2000  # above this many rows a line is drawn as its min/max band per bin (one per pixel column)
NEURON_COLORS = {1: "#d62728", 2: "#2ca02c"}  # as everywhere: neuron 1 red (negative kicks), neuron 2 green


def _rows(res, samples_per_flow: int | None):
    n, p = res.plant.nstates, res.plant.noutputs
    budget = max(1000, _MAX_VALUES // (n + p))
    if samples_per_flow is None:
        samples_per_flow = int(np.clip(budget // max(len(res.spikes), 1) - 2, 0, 24))
    return sample_arc(res, signal_breaks=False, sampling=SamplingOptions(samples_per_flow=samples_per_flow))


def _line(ax, t: np.ndarray, v: np.ndarray, window: tuple[float, float], *, label: str | None = None, **style):
    """``v(t)`` over ``window``: the line, or its min/max band per bin when it has more rows than pixels."""
    sel = (t >= window[0]) & (t <= window[1])
    if sel.sum() <= 4 * _BINS:
        ax.plot(t[sel], v[sel], label=label, **style)
        return
    edges = np.linspace(window[0], window[1], _BINS + 1)
    idx = np.clip(np.searchsorted(edges, t[sel], side="right") - 1, 0, _BINS - 1)
    lo, hi = np.full(_BINS, np.inf), np.full(_BINS, -np.inf)
    np.minimum.at(lo, idx, v[sel])
    np.maximum.at(hi, idx, v[sel])
    ok = np.isfinite(lo)
    c = 0.5 * (edges[:-1] + edges[1:])
    ax.fill_between(c[ok], lo[ok], hi[ok], step="mid", label=label, facecolor=style.get("color"),
                    edgecolor=style.get("color"), lw=0.6, alpha=0.6)


def draw_large_plant(fig, results: Sequence[Any], window: tuple[float, float], t_end: float, *, colors: Sequence[str],
                     labels: Sequence[str] | None, states: Sequence[int] | None, samples_per_flow: int | None,
                     show_bound: bool) -> list:
    """Draw the three rows of a large plant's figure into ``fig``; returns the axes (left column, then zoom)."""
    from matplotlib.ticker import MaxNLocator

    z0, z1 = window
    if states is not None and len(states) > MAX_LINES - 1:
        raise InvalidInputError(f"plot_run: at most {MAX_LINES - 1} states beside their norm, got {len(states)}")
    gs = fig.add_gridspec(3, 2, width_ratios=[2.0, 1.0], height_ratios=[1.0, 1.0, 1.1])
    ax_y = fig.add_subplot(gs[0, 0])
    ax_x = fig.add_subplot(gs[1, 0], sharex=ax_y)
    ax_s = fig.add_subplot(gs[2, 0], sharex=ax_y)
    ax_yz = fig.add_subplot(gs[0, 1])
    ax_xz = fig.add_subplot(gs[1, 1], sharex=ax_yz)
    ax_sz = fig.add_subplot(gs[2, 1], sharex=ax_yz)
    chosen = list(states or [])
    several = len(results) > 1
    bound_max = 0.0
    kmax = max(len(r.pairs) for r in results)
    for ir, res in enumerate(results):
        col = colors[ir % len(colors)]
        run = (labels[ir] if labels is not None else f"run {ir + 1}") if several else None
        plant = res.plant
        bad = [i for i in chosen if not 0 <= int(i) < plant.nstates]
        if bad:
            raise InvalidInputError(f"plot_run: states {bad} out of range for a plant with {plant.nstates} states")
        rows = _rows(res, samples_per_flow)
        t = rows.time
        for ax, w in ((ax_y, (0.0, t_end)), (ax_yz, (z0, z1))):
            lab = (lambda s: s if ax is ax_y else None)
            if plant.noutputs <= MAX_LINES:
                for i, name in enumerate(plant.output_labels):
                    c = col if several else f"C{i % 10}"
                    _line(ax, t, rows.outputs[i], w, label=lab(f"{run}: {name}" if run else name), color=c, lw=1.0,
                          ls=("-", "--", ":", "-.")[i % 4] if several else "-")
            else:
                _line(ax, t, np.abs(rows.outputs).max(axis=0), w, color=col, lw=1.0,
                      label=lab(f"{run}: max |y_i|" if run else f"max_i |y_i| ({plant.noutputs} outputs)"))
            norm_label = f"max_i |x_i| ({plant.nstates} states)"
            _line(ax_x if ax is ax_y else ax_xz, t, np.abs(rows.states).max(axis=0), w, color=col if several else "0.15",
                  lw=1.2, label=lab(f"{run}: max |x_i|" if run else norm_label))
            for q, i in enumerate(chosen):
                c = col if several else f"C{q % 10}"
                _line(ax_x if ax is ax_y else ax_xz, t, rows.states[int(i)], w, color=c, lw=0.9,
                      ls=("--", ":", "-.")[q % 3] if several else "-",
                      label=lab(f"{run}: {plant.state_labels[int(i)]}" if run else plant.state_labels[int(i)]))
        sp = res.spikes
        k = np.asarray(sp.pair, float) + (0.25 * (ir - (len(results) - 1) / 2) / max(len(results), 1) if several else 0.0)
        size = float(np.clip(300.0 / max(kmax, 1), 2.0, 10.0))
        for ax in (ax_s, ax_sz):
            if several:
                ax.plot(sp.time, k, "|", color=col, ms=size, mew=0.8, label=run if ax is ax_s else None)
            else:
                for nrn in (1, 2):
                    sel = np.asarray(sp.neuron) == nrn
                    ax.plot(np.asarray(sp.time)[sel], k[sel], "|", color=NEURON_COLORS[nrn], ms=size, mew=0.8,
                            label=(f"neuron {nrn} ({'−' if nrn == 1 else '+'}α)") if ax is ax_s else None)
        if show_bound:
            ub = ultimate_bound(res, (z0, z1))
            if np.all(np.isfinite(ub)):
                b = float(np.max(ub))
                bound_max = max(bound_max, b)
                bcol = col if several else "0.15"  # the colour of the norm it bounds
                ax_xz.axhline(b, color=bcol, lw=0.8, ls="--", alpha=0.8)
                ax_xz.text(0.02, 0.96 - 0.1 * ir, f"max|x| = {b:.3g}" + (f" ({run})" if run else ""),
                           transform=ax_xz.transAxes, va="top", ha="left", color=bcol, fontsize=8,
                           bbox=dict(facecolor="white", alpha=0.7, lw=0, pad=1.5))
    for ax in (ax_y, ax_x, ax_s, ax_yz, ax_xz, ax_sz):
        ax.grid(True, alpha=0.3)
    for ax in (ax_y, ax_x, ax_yz, ax_xz):
        ax.axhline(0.0, color="0.3", lw=0.6)
    for ax in (ax_y, ax_x, ax_s):
        ax.axvspan(z0, z1, color="0.85", alpha=0.35, lw=0)
    ax_y.set_xlim(0.0, t_end)
    ax_yz.set_xlim(z0, z1)
    if bound_max > 0:
        lo, hi = ax_xz.get_ylim()
        ax_xz.set_ylim(min(lo, 0.0), max(hi, 1.15 * bound_max))
    for ax in (ax_s, ax_sz):
        ax.set_ylim(-0.6, kmax - 0.4)
        if kmax <= 12:
            ax.set_yticks(range(kmax))
        else:
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax_y.set_title("outputs y(t)")
    ax_x.set_title("states x(t)")
    ax_s.set_title(f"spikes per neuron pair ({kmax} pairs)")
    ax_yz.set_title(f"zoom t ∈ [{z0:.4g}, {z1:.4g}]")
    ax_y.set_ylabel("output y")
    ax_x.set_ylabel("state x")
    ax_s.set_ylabel("pair")
    ax_s.set_xlabel("t [s]")
    ax_sz.set_xlabel("t [s]")
    for ax in (ax_y, ax_x):
        if ax.get_legend_handles_labels()[1]:
            ax.legend(loc="upper right", fontsize=7, ncol=2 if len(ax.get_legend_handles_labels()[1]) > 3 else 1)
    if ax_s.get_legend_handles_labels()[1]:  # above the raster, beside its title: inside it would hide the top pairs
        ax_s.set_title(ax_s.get_title(), loc="left")
        ax_s.set_title("")
        ax_s.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=7, ncol=3, frameon=False,
                    borderaxespad=0.1)
    return [ax_y, ax_x, ax_s, ax_yz, ax_xz, ax_sz]
