r"""The largest threshold whose certified ultimate bound meets the budget, without bisection.

At a gain multiplier ``s`` and leak ``mu`` (both fixed), the practical bound of every state is
affine in the common threshold ``delta`` (:mod:`neurospike.theory.bound`, item 4): the
threshold terms (``z_inf`` and ``R``) are linear in ``delta``, while the disturbance and noise
terms are L1 norms of ``A_cl = A - s B K C`` against ``E`` and ``B K``, which depend on neither
``delta`` nor ``mu``. So

    ``U_i(delta) = delta U1_i(s, mu) + S_i(s)``

with ``U1`` the bound per unit threshold (signals off) and ``S`` the signals' share, and the
largest ``delta`` with ``max_i U_i <= b`` is ``min_i (b - S_i) / U1_i``: exact, from two bounds
(one per candidate, one per gain multiplier), and none at all when there are no signals.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from ..theory.bound import PracticalBound, practical_bound
from .problem import Problem, pairs_of

__all__ = ["Thresholds", "largest_threshold", "certified"]

# The search's bounds are computed in floating point (rigorous=False: the Arb enclosure costs
# ten times more on lightly damped loops) to this L1 accuracy; the design's own bound, at the
# end, is the rigorous one. A margin below the exact threshold absorbs the difference.
SEARCH_RTOL = 1e-4
MARGIN = 1e-5
# Loops damped less than this (spectral abscissa over the largest |eigenvalue|) are not
# searched: their bound per unit threshold grows without limit and their L1 norms cost most.
MIN_DAMPING = 0.02


class Thresholds:
    """The threshold of every candidate ``(s, mu)`` of one problem, with the bounds cached."""

    def __init__(self, p: Problem) -> None:
        self.p = p
        self._signal_share: dict[float, np.ndarray] = {}
        self._threshold: dict[tuple[float, float], float] = {}
        self.bounds = 0  # practical bounds computed: the search's cost

    def unit(self, scale: float, leak: float, signals: bool = False) -> np.ndarray:
        """Per-state ultimate bound at threshold 1 (with the signals' sups when ``signals``)."""
        p = self.p
        self.bounds += 1
        b = practical_bound(p.plant, pairs_of(p, scale, leak, 1.0), rtol=SEARCH_RTOL, rigorous=False,
                            disturbance=p.vbar if signals and p.vbar is not None else None,
                            disturbance_matrix=p.disturbance_matrix if signals and p.vbar is not None else None,
                            noise=p.wbar if signals else None)
        return b.ultimate if b.covered else np.full(p.plant.nstates, math.inf)

    def eigenvalues(self, scale: float) -> np.ndarray:
        """Eigenvalues of the analogue closed loop ``A - s B K C``."""
        p = self.p
        A_cl = p.plant.A - scale * sum((g * np.outer(p.plant.B[:, i], p.plant.C[o]) for i, o, g in p.links),
                                       np.zeros_like(p.plant.A))
        return np.linalg.eigvals(A_cl)

    def decay(self, scale: float) -> float:
        """The closed loop's decay rate, minus its spectral abscissa (<= 0: not Hurwitz)."""
        return float(-np.max(self.eigenvalues(scale).real))

    def damped(self, scale: float) -> bool:
        """``A - s B K C`` is Hurwitz with a damping margin of at least :data:`MIN_DAMPING`."""
        lam = self.eigenvalues(scale)
        return bool(np.max(lam.real) < -MIN_DAMPING * max(float(np.max(np.abs(lam))), 1e-300))

    def signal_share(self, scale: float) -> np.ndarray:
        """``S(s)``: the signals' part of the bound (zeros without signals)."""
        if not self.p.signals:
            return np.zeros(self.p.plant.nstates)
        if scale not in self._signal_share:
            self._signal_share[scale] = np.maximum(self.unit(scale, 0.0, True) - self.unit(scale, 0.0), 0.0)
        return self._signal_share[scale]

    def threshold(self, scale: float, leak: float) -> float:
        """The largest certified threshold at ``(scale, leak)`` (NaN: the budget cannot be met)."""
        key = (scale, leak)
        if key not in self._threshold and not self.damped(scale):
            self._threshold[key] = math.nan
        if key not in self._threshold:
            S = self.signal_share(scale)  # first: when the signals alone exceed the budget, no U1 is needed
            U1 = self.unit(scale, leak) if np.all(S < self.p.ultimate_bound) else np.full_like(S, math.inf)
            self._threshold[key] = (largest_threshold(U1, S, self.p.ultimate_bound)
                                    if np.all(np.isfinite(U1)) else math.nan)
        return self._threshold[key]


def largest_threshold(U1: np.ndarray, S: np.ndarray, b: float) -> float:
    """``min_i (b - S_i) / U1_i`` (module docstring), shaved by a relative margin; NaN when some
    state's signal share alone reaches the bound."""
    if np.any(S >= b):
        return math.nan
    pos = U1 > 0
    if not np.any(pos):
        return math.nan
    return float(np.min((b - S[pos]) / U1[pos])) * (1 - MARGIN)


def certified(p: Problem, scale: float, leak: float, threshold: float,
              initial_state: Optional[np.ndarray]) -> tuple[float, PracticalBound]:
    """(threshold, rigorous bound): the bound of the design, with its signals and initial state;
    the threshold is lowered (by the same affine law) until the rigorous bound meets the budget."""
    b = p.ultimate_bound
    sig: dict[str, Any] = dict(disturbance=p.vbar, disturbance_matrix=p.disturbance_matrix if p.vbar is not None else None,
               noise=p.wbar)
    bound = practical_bound(p.plant, pairs_of(p, scale, leak, threshold), initial_state, **sig)
    for _ in range(4):
        if not bound.covered or bound.ultimate_inf <= b:
            break
        S = practical_bound(p.plant, pairs_of(p, scale, leak, threshold / 2), **sig).ultimate
        U1 = np.maximum(2 * (bound.ultimate - S) / threshold, 0.0)  # the affine law through two thresholds
        shrunk = largest_threshold(U1, np.maximum(2 * S - bound.ultimate, 0.0), b)
        threshold = min(shrunk, threshold * (1 - MARGIN)) if math.isfinite(shrunk) else threshold / 2
        bound = practical_bound(p.plant, pairs_of(p, scale, leak, threshold), initial_state, **sig)
    return threshold, bound
