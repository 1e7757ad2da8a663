"""Checks of simulated runs against Theorem 1: certificates and measured figures."""

from __future__ import annotations

import math
from typing import Any, Optional, Tuple

import numpy as np

from ..arc import bound_is_exact, figures, jump_sides
from ..errors import InvalidInputError, NotApplicableError
from ..validation import finite_real
from .arc_check import BoundCheck
from .bound import PracticalBound
from .plants import scalar_abc, symmetric_params
from .records import Certificate, Condition, Empirical, Guarantee, fmt_value, leq

__all__ = ["certify", "empirical"]


# ---------------------------------------------------------------------------
# runs
# ---------------------------------------------------------------------------


def _require_event_log(result: Any, what: str) -> None:
    """Refuse runs whose spike log is missing or incomplete (it would certify vacuously)."""
    if getattr(result, "recorded", True) is False:
        raise InvalidInputError(
            f"{what} needs the event log of every spike; simulate with record_events=True"
        )
    metrics = getattr(result, "metrics", None)
    if metrics is not None and "spikes" in metrics:
        n_log = len(np.asarray(result.spikes.time).reshape(-1))
        if int(metrics["spikes"]) != n_log:
            raise InvalidInputError(
                f"{what}: the event log holds {n_log} spikes but the run had "
                f"{int(metrics['spikes'])}; cannot check an incomplete log"
            )


def has_signals(result: Any) -> bool:
    """True if the run had a disturbance or measurement noise."""
    return any(getattr(result, name, None) is not None for name in ("disturbance", "noise"))


def certify(
    result: Any,
    guarantee: Guarantee | PracticalBound,
    *,
    gamma: Optional[float] = None,
    tol: float = 1e-9,
) -> Certificate | BoundCheck:
    """Check a simulated run against a :class:`Guarantee`, point by point.

    Given a :class:`~neurospike.theory.PracticalBound` (from
    :func:`~neurospike.theory.practical_bound`, any plant and any pairs, with disturbance and
    noise) instead, the run is checked against that bound on its whole arc (exact samples of
    every flow interval and a proved bound on what lies between them), and a
    :class:`~neurospike.theory.BoundCheck` is returned (see ``PracticalBound.check``).

    State bound.  The bound :math:`\\gamma^j |x(0,0)| + 2|b|\\alpha` is
    checked at every point of the hybrid arc: the start ``(0, 0)``, both
    sides ``(t_k, k-1)`` and ``(t_k, k)`` of every jump, and the end point
    ``(t_end, N)``.  This is exact, not sampled.  On the flow interval
    ``[t_k, t_{k+1}] x {k}`` the scalar plant without disturbance gives
    ``x(t) = x(t_k) e^{a (t - t_k)}``, so ``|x|`` is monotone (nondecreasing
    for ``a > 0``) and its maximum over the interval is at an end point.
    The bound is constant in ``t`` for fixed ``j``, so the flow maxima are
    among the checked points.

    Dwell time.  The theorem's condition is :math:`j - i \\le (t-s)/\\tau + 1`
    for all ``(s, i), (t, j)`` in the domain.  The worst pairs put ``s`` at
    the end of interval ``i`` (``s = t_{i+1}``) and ``t`` at the start of
    interval ``j`` (``t = t_j``).  With ``p = i+1`` and ``q = j`` this reads
    ``t_q - t_p >= (q - p) tau`` for all jumps ``p < q``.  For ``q = p+1``
    that is ``t_{p+1} - t_p >= tau``, and summing consecutive gaps gives the
    rest.  So the condition holds iff every consecutive gap is at least
    ``tau``, which is what is checked, exactly.  The time from ``t = 0`` to
    the first spike is unconstrained (take ``i = 0``, ``j = 1``).

    Parameters
    ----------
    result : ns.SimulationResult
        A run of a scalar plant with one neuron pair.
    guarantee : Guarantee
        Typically ``guarantee_for(result.plant, result.pairs, x0=...)``.
    gamma : float, optional
        Rate for the state bound.  Defaults to ``guarantee.gamma`` (proved
        in this module).  Pass ``guarantee.gamma_paper`` to test the
        paper's printed bound.
    tol : float, default 1e-9
        Relative tolerance for event-location round-off.  A point fails if
        ``|x| > bound + tol*max(1, bound)``, and a gap fails if it is
        shorter than ``tau - tol*max(1, t_end)``.  Margins are reported
        without tolerance.

    Returns
    -------
    Certificate
        ``.ok`` says whether both checks pass, and ``.preconditions`` whether
        the theorem's hypotheses held for this run.  A run outside the
        region of attraction can fail the checks without contradicting the
        theorem: see ``.violates_theorem``.

    Raises
    ------
    NotApplicableError
        If the run's plant is not scalar.
    ValueError
        If the run has no complete event log (``record_events=False``).
        Checking only its start and end points would pass vacuously.
    """
    if isinstance(guarantee, PracticalBound):
        if gamma is not None:
            raise InvalidInputError("gamma applies to Theorem 1's Guarantee, not to a PracticalBound")
        return guarantee.check(result)
    g = guarantee
    gam = g.gamma if gamma is None else finite_real(gamma, "gamma")
    if gam < 0:
        raise InvalidInputError(f"gamma must be >= 0, got {gam!r}")
    tol = finite_real(tol, "tol")
    a, b, c = scalar_abc(result.plant)
    _require_event_log(result, "certify")
    times = np.asarray(result.spikes.time, dtype=float).reshape(-1)
    n = times.size
    t_end = float(result.t_end)

    # ---- state bound at every hybrid-arc point ----------------------------
    ts, jumps, states = jump_sides(result)
    xs = np.abs(states[0])
    x0 = float(xs[0])
    js = jumps.astype(float)
    kinds = np.concatenate(([0], np.tile([1, 2], n), [3]))  # start, before jump, after jump, end
    bounds = np.power(gam, js) * x0 + g.ultimate_bound
    with np.errstate(invalid="ignore"):
        margins = bounds - xs
    # a NaN state (non-finite run) is a violation
    margins = np.where(np.isnan(margins), -np.inf, margins)
    fail = margins < -tol * np.maximum(1.0, bounds)
    k = int(np.argmin(margins))
    names = ("start", "before jump", "after jump", "end")
    state_at = (float(ts[k]), int(js[k]), names[int(kinds[k])])
    state_margin = float(margins[k])

    # ---- dwell time on consecutive jumps ----------------------------------
    if n >= 2:
        gaps = np.diff(times)
        dmargins = gaps - g.tau
        dmargins = np.where(np.isnan(dmargins), -np.inf, dmargins)
        dfail = dmargins < -tol * max(1.0, abs(t_end))
        m = int(np.argmin(dmargins))
        dwell_margin = float(dmargins[m])
        dwell_at: Optional[Tuple[float, int]] = (float(times[m + 1]), m + 2)
        dwell_viol = int(np.count_nonzero(dfail))
    else:
        dwell_margin, dwell_at, dwell_viol = math.inf, None, 0

    # ---- preconditions ----------------------------------------------------
    # the guarantee's own "region" condition (if it was built with an x0) is
    # superseded by the check of the run's actual initial state below
    pfail = [cd for cd in g.failed if cd.name != "region"]
    pre = [
        Condition(
            name="theorem",
            holds=not pfail,
            value=float(len(pfail)),
            bound=0.0,
            margin=0.0 - len(pfail),
            relation="==",
            description="number of failed parameter conditions of the theorem"
            + (": " + ", ".join(cd.name for cd in pfail) if pfail else ""),
        ),
        Condition(
            name="region",
            holds=leq(x0, g.region),
            value=x0,
            bound=g.region,
            margin=g.region - x0,
            relation="<=",
            description=f"|x(0,0)| <= sigma*Psi (Psi = {fmt_value(g.psi)})",
        ),
    ]
    xi0 = np.asarray(getattr(result, "initial_potentials", np.zeros((1, 2))), dtype=float)
    xi0max = float(np.max(np.abs(xi0))) if xi0.size else 0.0
    pre.append(
        Condition(
            name="zero_potentials",
            holds=xi0max == 0.0,
            value=xi0max,
            bound=0.0,
            margin=0.0 - xi0max,
            relation="==",
            description="max |xi(0,0)| == 0",
        )
    )
    mismatch = math.inf
    try:
        alpha, mu, delta = symmetric_params(result.pairs)
        run = np.array([a, b, c, alpha, mu, delta])
        ref = np.array([g.a, g.b, g.c, g.alpha, g.mu, g.delta])
        mismatch = float(np.max(np.abs(run - ref) / np.maximum(np.abs(ref), 1e-300)))
    except (NotApplicableError, AttributeError, TypeError, ValueError):
        pass
    pre.append(
        Condition(
            name="parameters",
            holds=mismatch <= 1e-12,
            value=mismatch,
            bound=1e-12,
            margin=1e-12 - mismatch,
            relation="<=",
            description="run's (a, b, c, alpha, mu, delta) match the guarantee (max rel. diff.)",
        )
    )
    dist = has_signals(result)
    pre.append(
        Condition(
            name="no_disturbance",
            holds=not dist,
            value=float(dist),
            bound=0.0,
            margin=0.0 - float(dist),
            relation="==",
            description="no disturbance or noise recorded on the run",
        )
    )

    state_ok = not bool(np.any(fail))
    dwell_ok = dwell_viol == 0
    return Certificate(
        ok=state_ok and dwell_ok,
        state_ok=state_ok,
        dwell_ok=dwell_ok,
        state_margin=state_margin,
        state_at=state_at,
        state_violations=int(np.count_nonzero(fail)),
        dwell_margin=dwell_margin,
        dwell_at=dwell_at,
        dwell_violations=dwell_viol,
        n_points=int(xs.size),
        n_pairs=max(n - 1, 0),
        gamma=gam,
        preconditions=tuple(pre),
        termination=getattr(result, "termination", None),
        t_end=t_end,
    )


def empirical(result: Any, *, steady_from: Optional[float] = None) -> Empirical:
    """Measure the figures the paper reports on a simulated run.

    Parameters
    ----------
    result : ns.SimulationResult
    steady_from : float, optional
        Start of the steady-state window.  Defaults to the window of the run's metrics
        (``window_start``, itself ``t_final / 2`` unless set), as everywhere else.

    Returns
    -------
    Empirical
        The figures of :func:`neurospike.arc.figures` over ``[steady_from, t_end]`` (the record
        ``summary()``, the CLI and a sweep's table share: one value per name, NaN for "no
        data"). A run without an event log (``record_events=False``) has only the engine's
        window and the whole run's ``max_state``; its ``first_spike`` is NaN.  ``exact`` is True where
        ``|x|`` is monotone on every flow (a scalar plant without disturbance).
    """
    t0 = None if steady_from is None else finite_real(steady_from, "steady_from")
    fig = figures(result, t0)
    x_init = np.asarray(result.initial_state, dtype=float).reshape(-1)
    return Empirical(
        x0=float(np.max(np.abs(x_init))),
        max_state=fig.max_state,
        ultimate_bound=fig.ultimate_bound,
        steady_from=fig.window_start,
        min_isi=fig.min_isi,
        min_isi_window=fig.min_isi_window,
        first_spike=fig.first_spike,
        n_spikes=fig.spikes,
        t_end=fig.t_end,
        exact=bound_is_exact(result),
    )
