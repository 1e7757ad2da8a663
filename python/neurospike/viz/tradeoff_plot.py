"""The spike-budget trade-off: ultimate bound against spikes per second, on log axes.

:func:`plot_tradeoff` draws the table of :func:`neurospike.tradeoff` (matplotlib, Agg; no
pyplot global state): the least simulated rate found per bound and the certified rate bound
beside it, with reference designs (e.g. the paper's) marked.
"""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np

from ..errors import InvalidInputError

__all__ = ["plot_tradeoff"]


def plot_tradeoff(table: Any, path: str | os.PathLike | None = None, *,
                  marks: Sequence[tuple[str, float, float]] = (), title: str | None = None,
                  figsize: tuple[float, float] = (6.4, 4.2), dpi: int = 120) -> Any:
    """Draw bound vs spike rate from a :func:`neurospike.tradeoff` table.

    Parameters
    ----------
    table : pandas.DataFrame
        Columns ``certified_bound``, ``spike_rate``, ``spike_rate_bound`` and ``feasible``
        (:func:`neurospike.tradeoff`).
    path : path, optional
        Write the figure there (PNG, SVG, ... by suffix).
    marks : sequence of (label, bound, rate)
        Other designs to mark, e.g. ``("paper", 0.9375, 2.1)``: a certified bound and a
        simulated rate.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If the table has no feasible row or lacks a column.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    for col in ("certified_bound", "spike_rate", "spike_rate_bound", "feasible"):
        if col not in table.columns:
            raise InvalidInputError(f"the table has no column {col!r}: give the table of neurospike.tradeoff")
    ok = table[table["feasible"].astype(bool)].sort_values("certified_bound")
    if ok.empty:
        raise InvalidInputError("the table has no feasible bound to draw")
    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    b = ok["certified_bound"].to_numpy(dtype=float)
    sim = ok["spike_rate"].to_numpy(dtype=float)
    cert = ok["spike_rate_bound"].to_numpy(dtype=float)
    # a rate of 0 (no spike in the window) cannot sit on a log axis: drawn at the axis floor
    positive = np.concatenate([sim[sim > 0], cert[np.isfinite(cert) & (cert > 0)]] +
                              [np.array([r for _, _, r in marks if r > 0], dtype=float)])
    floor = 0.5 * positive.min() if positive.size else 1e-3
    ax.plot(b, np.where(sim > 0, sim, floor), "o-", color="C0", label="least rate found (simulated)")
    ax.plot(b, cert, "s--", color="C1", label="certified rate bound (dwell times)")
    for k, (label, mb, mr) in enumerate(marks):
        ax.plot([mb], [max(mr, floor)], marker="*", markersize=14, linestyle="none", color=f"C{k + 2}",
                label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("certified ultimate bound  limsup |x|∞")
    ax.set_ylabel("spikes per second (steady state)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    if title:
        ax.set_title(title)
    if path is not None:
        fig.savefig(os.fspath(path), dpi=dpi)
    return fig
