"""The spike-budget trade-off: per ultimate bound b, the least spike rate found, certified and
simulated (:func:`tradeoff`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InfeasibleDesignError, InvalidInputError
from .search import rate_design

__all__ = ["tradeoff", "COLUMNS"]

COLUMNS = ("ultimate_bound", "certified_bound", "spike_rate", "spike_rate_bound", "spike_rate_bound_window",
           "spikes_window", "gain_scale", "leak", "threshold", "feasible", "reason")


def tradeoff(plant: Any, bounds: Any, **options: Any) -> pd.DataFrame:
    """The least spike rate found for each ultimate bound: one :func:`rate_design` per bound.

    Parameters
    ----------
    plant : Plant or control model
    bounds : array_like of float
        The budgets b (each finite and > 0), in any order; the table keeps it.
    **options
        Keyword arguments of :func:`rate_design` (gain, initial_state, noise, t_final, ...),
        the same for every bound.

    Returns
    -------
    pandas.DataFrame
        One row per bound: ``ultimate_bound`` (b), ``certified_bound`` (the design's rigorous
        bound, <= b), ``spike_rate`` (simulated, spikes per second over the window),
        ``spike_rate_bound`` (certified, eventually) and ``spike_rate_bound_window`` (certified
        over the window), ``spikes_window``, the design's ``gain_scale``, ``leak`` and
        ``threshold``, ``feasible`` and, for an infeasible bound (NaN figures), the ``reason``.
        ``df.attrs["designs"]`` holds the :class:`RateDesign` of every feasible row.

    Raises
    ------
    ValueError
        For an empty list of bounds or a bound that is not finite and > 0 (before any design).

    Examples
    --------
    >>> import neurospike as ns
    >>> df = ns.tradeoff(ns.Plant([[1.0]], [[1.0]], [[1.0]]), [0.5, 2.0], initial_state=[20.0], t_final=20.0,
    ...                  scales=[1.0, 2.0], leaks=[0.0, 1.0], rounds=1)
    >>> list(df["feasible"]), bool((df["certified_bound"] <= df["ultimate_bound"]).all())
    ([True, True], True)
    """
    bs = np.ravel(np.asarray(bounds, dtype=float))
    if bs.size == 0 or not np.all(np.isfinite(bs) & (bs > 0)):
        raise InvalidInputError(f"bounds must be finite numbers > 0, got {np.ravel(bounds).tolist()}")
    rows, designs = [], {}
    for i, b in enumerate(bs):
        try:
            d = rate_design(plant, float(b), **options)
        except InfeasibleDesignError as e:
            rows.append(dict(ultimate_bound=float(b), certified_bound=math.nan, spike_rate=math.nan,
                             spike_rate_bound=math.nan, spike_rate_bound_window=math.nan, spikes_window=0,
                             gain_scale=math.nan, leak=math.nan, threshold=math.nan, feasible=False,
                             reason=" ".join(str(e).split())))
            continue
        designs[i] = d
        rows.append(dict(ultimate_bound=float(b), certified_bound=d.bound.ultimate_inf, spike_rate=d.spike_rate,
                         spike_rate_bound=d.rate_bound.total, spike_rate_bound_window=d.rate_bound.total_window,
                         spikes_window=d.spikes_window, gain_scale=d.gain_scale, leak=d.leak, threshold=d.threshold,
                         feasible=True, reason=""))
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    df.attrs["designs"] = designs
    return df
