r"""Upper bounds on the spike rate, from the dwell times of the practical bound.

A minimum time between consecutive spikes of one neuron is a maximum rate. With the dwell
time ``tau_kl`` of :class:`~neurospike.theory.PracticalBound` (item 6 of
:mod:`neurospike.theory.bound`: a potential needs at least ``tau`` to charge from its reset to
its threshold while ``|yt| <= Y``):

* **eventually** (``dwell_time_ultimate``, from the ultimate bound on ``|yt|``): the long-run
  rate of neuron ``(k, l)``, ``limsup_{T -> inf} N_kl(t, t + T) / T``, is at most
  ``1 / tau_kl``. This holds for every initial state (the ultimate bound is global) and is
  the *certified steady-state rate*: with a rigorous bound (``bound.rigorous``) tau is a lower
  bound computed in Arb from the enclosed sup of ``|yt|``, and ``1 / tau`` and the sum over
  neurons are rounded upwards.
* **over a window** ``[t0, t1]`` of length ``L`` (needs the initial state:
  :meth:`~neurospike.theory.PracticalBound.dwell_time_after` ``(t0)``, from the transient
  bound on ``|yt|`` after ``t0``): neuron ``(k, l)`` fires at most ``floor(L / tau) + 1`` times
  in it, the first possibly at ``t0`` (its potential may have charged before). This bounds the
  window rate of :func:`neurospike.arc.spike_rates`, which a run's ``summary()["spike_rate"]``
  reports, for every run from that initial state. The transient bound it uses is computed in
  floating point (:mod:`neurospike.theory.bound`), so this one is computed, not certified.

A neuron whose leak outweighs what it can integrate (``mu Delta >= Y``) has an infinite dwell
time: rate 0 eventually, at most one spike in a window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import InvalidInputError
from .bound import PracticalBound

__all__ = ["RateBound", "rate_bound"]


@dataclass(frozen=True, eq=False)
class RateBound:
    """Upper bounds on spikes per second (module docstring).

    Attributes
    ----------
    per_neuron : ndarray (m, 2)
        ``1 / dwell_time_ultimate`` rounded up: bound on each neuron's long-run rate (inf when
        the bound is not covered); certified when the practical bound is rigorous.
    total : float
        Their sum, rounded up: bound on the loop's long-run rate.
    window : (float, float) or None
        The window of the finite-window bounds below (None: not asked, or no initial state).
    per_neuron_window : ndarray (m, 2) or None
        ``(floor(L / tau) + 1) / L`` with ``tau`` the dwell time after ``window[0]`` (computed
        from the transient bound, in floating point).
    total_window : float
        Their sum (NaN without a window).
    """

    per_neuron: np.ndarray
    total: float
    window: Optional[tuple[float, float]]
    per_neuron_window: Optional[np.ndarray]
    total_window: float

    def __str__(self) -> str:
        s = f"spike rate: at most {self.total:.6g} /s eventually"
        if self.window is not None:
            s += f", {self.total_window:.6g} /s over t in [{self.window[0]:g}, {self.window[1]:g}] (computed)"
        return s


def _window_rate(tau: np.ndarray, length: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        count = np.where(np.isfinite(tau) & (tau > 0), np.floor(length / tau) + 1.0, 1.0)
    count = np.where(tau > 0, count, math.inf)
    return count / length


def rate_bound(bound: PracticalBound, window: tuple[float, float] | None = None) -> RateBound:
    """The spike-rate bounds of a practical bound (module docstring).

    Parameters
    ----------
    bound : PracticalBound
        From :func:`neurospike.theory.practical_bound` (with ``initial_state`` for a window).
    window : (float, float), optional
        ``(t0, t1)``, ``t1 > t0 >= 0``: also bound the rate over this window, e.g. a run's
        steady-state window (``summary()["window_start"]``, ``["window_end"]``).

    Raises
    ------
    ValueError
        For a bad window, or a window without the bound's initial state.

    Examples
    --------
    >>> import neurospike as ns
    >>> b = ns.theory.practical_bound(ns.Plant([[1.0]], [[1.0]], [[1.0]]),
    ...                               ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), initial_state=[20.0])
    >>> r = ns.theory.rate_bound(b, (10.0, 20.0))
    >>> round(r.total, 3), r.total_window >= 2.1
    (18.245, True)
    """
    m = len(bound.analog.pairs)
    if not bound.covered or bound.dwell_time_ultimate is None:
        inf = np.full((m, 2), math.inf)
        return RateBound(per_neuron=inf, total=math.inf, window=None if window is None else
                         (float(window[0]), float(window[1])), per_neuron_window=None if window is None else inf,
                         total_window=math.nan if window is None else math.inf)
    with np.errstate(divide="ignore"):
        per = np.nextafter(1.0 / np.asarray(bound.dwell_time_ultimate, dtype=float), math.inf)
    per = np.where(np.asarray(bound.dwell_time_ultimate) == math.inf, 0.0, per)  # 1 / inf is exact
    total = math.nextafter(math.fsum(per.ravel()), math.inf) if np.any(per) else 0.0
    if window is None:
        return RateBound(per_neuron=per, total=total, window=None, per_neuron_window=None, total_window=math.nan)
    t0, t1 = (float(w) for w in window)
    if not (math.isfinite(t0) and math.isfinite(t1) and 0 <= t0 < t1):
        raise InvalidInputError(f"window must be (t0, t1) with 0 <= t0 < t1, got {window!r}")
    if bound.initial_state is None:
        raise InvalidInputError("a window's rate bound needs the initial state: practical_bound(..., initial_state=x0)")
    per_w = _window_rate(bound.dwell_time_after(t0), t1 - t0)
    return RateBound(per_neuron=per, total=total, window=(t0, t1), per_neuron_window=per_w,
                     total_window=float(per_w.sum()))
