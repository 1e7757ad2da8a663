"""The free response of the analogue loop, ``e^{A_cl t} w0``, and a bound on its size from t on.

Both serve the practical bound's transient part (:mod:`neurospike.theory.bound`), which is
computed in floating point, not proved. Where Arb found the modes of ``A_cl``
(:func:`neurospike.theory.l1_modal.l1_enclosure`) both come from the modal form, so that a
fast mode neither sets a step nor, once decayed, a bound; otherwise the response is marched and
bounded through the Lyapunov matrix alone.
"""

from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from . import l1_modal as lm

__all__ = ["free_response", "envelope"]


def _march(A: np.ndarray, w0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``e^{A t} w0`` for many t >= 0, shape (T, n): powers of ``e^{A h}`` times a Taylor series.

    The fallback when A has no modal form: one expm and one matrix-vector product per step
    h = 0.5/||A||; the remainder ``r < h`` is summed to 24 terms (``||A r|| <= 0.5``).
    """
    import scipy.linalg as sla  # a fifth of a second to import: only where used

    h = 0.5 / max(float(np.linalg.norm(A, 2)), 1e-300)
    k = np.floor(t / h).astype(np.int64)
    r = t - k * h
    Phi = sla.expm(A * h)
    ws = np.empty((int(k.max(initial=0)) + 1, A.shape[0]))
    ws[0] = w0
    for i in range(1, ws.shape[0]):
        ws[i] = Phi @ ws[i - 1]
    term = ws[k]
    out = term.copy()
    for j in range(1, 25):
        term = (term @ A.T) * (r / j)[:, None]
        out += term
    return out


def free_response(enc: Optional[lm.L1Enclosure], A: np.ndarray, w0: np.ndarray) -> Callable:
    """t -> ``e^{A t} w0`` (n, T): from the modal form when Arb found one (any stiffness), else a march."""
    if enc is None:
        return lambda t: _march(A, w0, np.asarray(t, dtype=float)).T
    lam = np.array([complex(v.mid()) for v in enc.eig])
    R = lm._cfloat(enc.right)
    c = lm._cfloat(enc.left) @ w0

    def free(t):
        t = np.asarray(t, dtype=float)
        return (R @ (c[:, None] * np.exp(np.outer(lam, t)))).real

    return free


def envelope(enc: Optional[lm.L1Enclosure], Cout: np.ndarray, w0: np.ndarray, K: np.ndarray,
             beta: float) -> Callable[[float], np.ndarray]:
    """t -> a bound on ``sup_{s >= t} |(Cout e^{A s} w0)_r|`` for every row r.

    ``K e^{-beta t}`` from the Lyapunov matrix (``K_r = ||c_r||_{P^-1} ||w0||_P``), and with the
    modal form the smaller of it and ``sum_k |(Cout R)_rk (L w0)_k| e^{Re lambda_k t}``: each
    term decreases, so the sum bounds the sup over ``s >= t``; it follows every mode at its own
    rate, where the Lyapunov bound spreads the slowest mode's rate and the fast modes' size over
    every row (on a stiff loop a hundred times the state's real excursion).
    """
    if enc is None:
        return lambda t: K * math.exp(-beta * t)
    rate = np.array([complex(v.mid()).real for v in enc.eig])
    M = np.abs(Cout @ lm._cfloat(enc.right)) * np.abs(lm._cfloat(enc.left) @ w0)[None, :] * (1 + 1e-12)
    return lambda t: np.minimum(K * math.exp(-beta * t), M @ np.exp(rate * t))
