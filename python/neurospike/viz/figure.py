"""Paper-style figures (matplotlib, Agg; no pyplot global state).

:func:`plot_run` draws the state x and the spiking input u over time (stems at
the spike times with their signed amplitude), with a zoom on the steady state,
as in figure 2 of the paper.  Several results can be overlaid (the paper shows
the nominal run in blue and the asymmetric / noisy run in red).
"""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np

from ..arc import hybrid_arc, ultimate_bound
from ..arc_sampling import SamplingOptions, sample_arc
from ..errors import InvalidInputError
from .figure_large import MAX_LINES, draw_large_plant

__all__ = ["plot_run"]

# paper: nominal run blue, noisy/asymmetric run red
RUN_COLORS = ("#1f5fbf", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b")
# pairs of one run (spikes): far from the state blue and from each other
PAIR_COLORS = ("#1f5fbf", "#ff7f0e", "#9467bd", "#8c564b", "#17becf", "#bcbd22")
_MAX_PLOT_ROWS = 400_000
_ENVELOPE_SPIKES = 100_000  # above this many spikes x and u are drawn as min/max envelopes
_ENVELOPE_BINS = 2000


def _as_results(result) -> list:
    if isinstance(result, (list, tuple)):
        return list(result)
    return [result]


def _arc_for_plot(res, samples_per_flow: int | None):
    n_spikes = len(res.spikes)
    if samples_per_flow is None:
        # smooth curves for normal runs, but keep huge runs plottable (about _MAX_PLOT_ROWS points)
        samples_per_flow = int(np.clip(_MAX_PLOT_ROWS // max(n_spikes, 1) - 2, 0, 24))
    huge = n_spikes >= _MAX_PLOT_ROWS // 4
    return sample_arc(res, signal_breaks=not huge,
                      sampling=SamplingOptions(samples_per_flow=samples_per_flow,
                                               max_spacing=float("inf") if huge else None))


def _envelope(t: np.ndarray, v: np.ndarray, a: float, b: float, bins: int = _ENVELOPE_BINS):
    """Bin centres and per-bin min / max of v(t) over [a, b] (NaN for empty bins)."""
    edges = np.linspace(a, b, bins + 1)
    sel = (t >= a) & (t <= b)
    idx = np.clip(np.searchsorted(edges, t[sel], side="right") - 1, 0, bins - 1)
    lo = np.full(bins, np.inf)
    hi = np.full(bins, -np.inf)
    np.minimum.at(lo, idx, v[sel])
    np.maximum.at(hi, idx, v[sel])
    empty = ~np.isfinite(lo)
    lo[empty], hi[empty] = np.nan, np.nan
    return 0.5 * (edges[:-1] + edges[1:]), lo, hi


def plot_run(
    result,
    path: str | os.PathLike | None = None,
    zoom: tuple[float, float] | None = None,
    *,
    labels: Sequence[str] | None = None,
    colors: Sequence[str] | None = None,
    title: str | None = None,
    samples_per_flow: int | None = None,
    show_bound: bool = True,
    states: Sequence[int] | None = None,
    figsize: tuple[float, float] | None = None,
    dpi: int = 150,
):
    """Figure like the paper's figure 2: x(t) and u(t) with a zoom panel on ``zoom = (t0, t1)``.

    ``result``: a :class:`~neurospike.SimulationResult` or a list of them (overlaid,
    blue, red, ...). ``zoom`` defaults to the second half of the (first) run.
    If ``path`` is given the figure is saved there (format from the extension).
    Returns the :class:`matplotlib.figure.Figure`.

    A plant with more than :data:`~neurospike.viz.figure_large.MAX_LINES` states gets the figure
    of a large plant instead (:mod:`neurospike.viz.figure_large`): its outputs, the norm
    ``max_i |x_i|`` with the few ``states`` (indices) asked for, and the spikes of each neuron
    pair on a row of their own. Lines are named after the plant's state and output names.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    results = _as_results(result)
    if not results:
        raise InvalidInputError("plot_run: no result to plot")
    if labels is not None and len(labels) != len(results):
        raise InvalidInputError(f"plot_run: {len(labels)} labels for {len(results)} results")
    colors = list(colors) if colors is not None else list(RUN_COLORS)
    t_end = max(float(r.t_end) for r in results)
    if zoom is None:
        zoom = (0.5 * float(results[0].t_final), t_end)
    z0, z1 = float(zoom[0]), float(zoom[1])
    if not z1 > z0:
        raise InvalidInputError(f"plot_run: zoom window must satisfy t0 < t1, got ({z0}, {z1})")
    zoom_note = ""
    if z0 >= t_end:  # the run stopped before the window: zoom on its second half instead
        z0, z1 = 0.5 * t_end, t_end
        zoom_note = "early end"
    z1 = min(z1, t_end) if t_end > z0 else z1

    if max(r.plant.nstates for r in results) > MAX_LINES:
        fig = Figure(figsize=figsize or (11.0, 7.5), dpi=dpi, layout="constrained")
        FigureCanvasAgg(fig)
        draw_large_plant(fig, results, (z0, z1), t_end, colors=colors, labels=labels, states=states,
                         samples_per_flow=samples_per_flow, show_bound=show_bound)
        return _finish(fig, results, title, path, dpi)
    fig = Figure(figsize=figsize or (11.0, 6.0), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, 2, width_ratios=[2.0, 1.0], height_ratios=[1.4, 1.0])
    ax_x = fig.add_subplot(gs[0, 0])
    ax_xz = fig.add_subplot(gs[0, 1])
    ax_u = fig.add_subplot(gs[1, 0], sharex=ax_x)
    ax_uz = fig.add_subplot(gs[1, 1], sharex=ax_xz)

    bounds_txt = []
    bound_max = 0.0
    umax = 0.0
    xz_lo, xz_hi = np.inf, -np.inf
    for ir, res in enumerate(results):
        col = colors[ir % len(colors)]
        lab = labels[ir] if labels is not None else (None if len(results) == 1 else f"run {ir + 1}")
        sp = res.spikes
        ts = np.asarray(sp.time, float)
        u = np.asarray(sp.input, float)
        huge = len(ts) > _ENVELOPE_SPIKES
        styles = ["-", "--", ":", "-."]
        if not huge:
            arc = _arc_for_plot(res, samples_per_flow)
            arc_t, arc_x = arc.time, arc.states
        else:  # hybrid arc only (both jump sides), drawn as a min/max envelope per pixel column
            sides = hybrid_arc(res)
            arc_t, arc_x = sides.time, sides.states
        n = arc_x.shape[0]
        names = res.plant.state_labels
        for i in (range(n) if states is None else [int(i) for i in states]):
            ls = styles[i % len(styles)]
            name = "x" if n == 1 and names[0] == "x0" else names[i]
            full_lab = (f"{lab}: {name}" if lab else name) if (n > 1 or lab) else None
            for ax, (a, b) in ((ax_x, (0.0, t_end)), (ax_xz, (z0, z1))):
                lab_i = full_lab if ax is ax_x else None
                if huge:
                    c, lo, hi = _envelope(arc_t, arc_x[i], a, b)
                    ax.fill_between(c, lo, hi, facecolor=col, edgecolor=col, alpha=0.7 if i == 0 else 0.4, lw=0.8,
                                    step="mid", label=lab_i)
                else:
                    ax.plot(arc_t, arc_x[i], ls, color=col, lw=1.2, label=lab_i)
        inz = (arc_t >= z0) & (arc_t <= z1)
        if inz.any():
            xz_lo = min(xz_lo, float(arc_x[:, inz].min()))
            xz_hi = max(xz_hi, float(arc_x[:, inz].max()))

        if len(ts):
            umax = max(umax, float(np.abs(u).max()))
            for ax, (a, b) in ((ax_u, (0.0, t_end)), (ax_uz, (z0, z1))):
                lab_u = lab if (ax is ax_u and lab) else "_nolegend_"
                if huge:  # per pixel column: the most negative and most positive spike
                    c, lo, hi = _envelope(ts, u, a, b)
                    ok = np.isfinite(lo)
                    ax.vlines(c[ok], np.minimum(lo[ok], 0.0), np.maximum(hi[ok], 0.0), color=col, lw=0.8, label=lab_u)
                elif len(results) == 1 and 1 < len(res.pairs) <= MAX_LINES:
                    # several pairs, one run: each pair in a colour of its own (several may kick one input)
                    pair = np.asarray(sp.pair)
                    inputs = res.plant.input_labels
                    for k, pk in enumerate(res.pairs):
                        sel = pair == k
                        pc = PAIR_COLORS[k % len(PAIR_COLORS)]
                        ax.vlines(ts[sel], 0.0, u[sel], color=pc, lw=1.0, alpha=0.9)
                        ax.plot(ts[sel], u[sel], "o", color=pc, ms=3.0,
                                label=f"pair {k} → {inputs[int(pk.input)]}" if ax is ax_u else "_nolegend_")
                else:
                    ax.vlines(ts, 0.0, u, color=col, lw=1.0, alpha=0.9)
                    ax.plot(ts, u, "o", color=col, ms=3.0, label=lab_u)

        if show_bound:
            ub = ultimate_bound(res, (z0, z1))
            if np.all(np.isfinite(ub)):
                b = float(np.max(ub))
                bound_max = max(bound_max, b)
                for s in (1, -1):
                    ax_xz.axhline(s * b, color=col, lw=0.8, ls="--", alpha=0.8)
                bounds_txt.append((col, f"max|x| = {b:.3g}" + (f" ({lab})" if lab else "")))

    # axes cosmetics
    for ax in (ax_x, ax_u, ax_xz, ax_uz):
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color="0.3", lw=0.6)
    ax_x.set_xlim(0.0, t_end)
    ax_xz.set_xlim(z0, z1)
    if np.isfinite(xz_lo):
        xz_lo, xz_hi = min(xz_lo, -bound_max), max(xz_hi, bound_max)
        pad = 0.15 * max(xz_hi - xz_lo, 1e-12)
        ax_xz.set_ylim(xz_lo - pad, xz_hi + pad)
    if umax > 0:
        for ax in (ax_u, ax_uz):
            ax.set_ylim(-1.25 * umax, 1.25 * umax)
    for ax in (ax_x, ax_u):
        ax.axvspan(z0, z1, color="0.85", alpha=0.35, lw=0)
    ax_x.set_ylabel("state x")
    ax_u.set_ylabel("input u")
    ax_u.set_xlabel("t [s]")
    ax_uz.set_xlabel("t [s]")
    ax_x.set_title("state x(t)")
    ax_u.set_title("spiking input u(t)")
    settled = all(r.regime.settled for r in results if r.recorded)
    what = ("last half" if zoom_note else "steady state") if settled else "end, not settled"
    ax_xz.set_title(f"zoom: {what} t ∈ [{z0:.4g}, {z1:.4g}]")
    ax_uz.set_title("zoom: input")
    for i, (col, txt) in enumerate(bounds_txt):
        ax_xz.text(0.02, 0.97 - 0.09 * i, txt, transform=ax_xz.transAxes, va="top", ha="left", color=col,
                   fontsize=8, bbox=dict(facecolor="white", alpha=0.7, lw=0, pad=1.5))
    if ax_x.get_legend_handles_labels()[1]:
        ax_x.legend(loc="upper right", fontsize=8)
    if len(ax_u.get_legend_handles_labels()[1]) > 1:
        ax_u.legend(loc="upper right", fontsize=7, ncol=2)
    return _finish(fig, results, title, path, dpi)


def _finish(fig, results: list, title: str | None, path, dpi: int):
    """The title (the default says when a run did not settle) and the file."""
    if title is None:
        title = _default_title(results[0]) if len(results) == 1 else ""
        unsettled = [str(r.regime).split(":")[0] for r in results if r.recorded and not r.regime.settled]
        if unsettled:
            title = (title + " — " if title else "") + ", ".join(sorted(set(unsettled))).upper()
    if title:
        fig.suptitle(title, fontsize=10)
    if path is not None:
        fig.savefig(os.fspath(path), dpi=dpi)
    return fig


def _fmt(v: Any) -> str:
    a, b = v
    return f"{a:g}" if a == b else f"({a:g}, {b:g})"


def _default_title(res) -> str:
    try:
        if len(res.pairs) == 1:
            p = res.pairs[0]
            return f"α = {_fmt(p.alpha)}, μ = {_fmt(p.mu)}, Δ = {_fmt(p.delta)}, {len(res.spikes)} spikes"
        return f"{len(res.pairs)} neuron pairs, {len(res.spikes)} spikes"
    except Exception:  # pragma: no cover - cosmetic only
        return ""
