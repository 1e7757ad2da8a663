"""Peak-to-peak (L1) norms of an LTI system's impulse response, marched in floating point.

``l1_norms(A, C, B)`` brackets every entry of ``int_0^inf |C e^{At} B| dt`` from below and above:
closed-form integrals on the pieces where an entry keeps its sign by the test below, a chord plus
a bound on the second derivative elsewhere, and an exponential tail from a Lyapunov function.
The arithmetic (expm, the Lyapunov solve, the chained products) runs in plain floating point,
so the bracket is computed, with an error estimate, not proved: the rigorous enclosure is
:func:`neurospike.theory.l1_modal.l1_enclosure`, and :mod:`neurospike.theory.bound` falls back
to this march only where that one has no modal form to integrate (a defective block of A, or a
design loop's evaluation of a loop that is not stiff) and says so. Its step is ``0.5/||A||``,
so a stiff A costs many steps.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidInputError

__all__ = ["l1_norms", "lyapunov_certificate", "dual_norms", "p_norms"]


def lyapunov_certificate(A: np.ndarray):
    """P > 0 and beta > 0 with ||e^{At} z||_P <= e^{-beta t} ||z||_P, or None if A is not Hurwitz.

    P solves (A + c I)^T P + P (A + c I) = -I with c = -abscissa/2, so beta >= c; beta itself
    is read off the computed P (the generalised eigenvalue of -(A^T P + P A) against 2P), which
    makes the decay rate a property of the P actually used, not of the solver's accuracy.
    """
    import scipy.linalg as sla  # a fifth of a second to import: only where used

    abscissa = float(np.max(np.linalg.eigvals(A).real))
    if not abscissa < 0:
        return None
    n = A.shape[0]
    As = A - 0.5 * abscissa * np.eye(n)
    P = sla.solve_continuous_lyapunov(As.T, -np.eye(n))
    P = (P + P.T) / 2
    R = -(A.T @ P + P @ A)
    R = (R + R.T) / 2
    try:
        lam = sla.eigh(R, P, eigvals_only=True)
    except np.linalg.LinAlgError:
        return None
    if not (np.all(np.linalg.eigvalsh(P) > 0) and lam[0] > 0):
        return None
    return P, float(lam[0]) / 2


def dual_norms(W: np.ndarray, Pinv: np.ndarray) -> np.ndarray:
    """||w||_{P^{-1}} for every row w of W (..., p, n): the dual of the P-norm."""
    return np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", W, Pinv, W), 0.0))


def p_norms(Z: np.ndarray, P: np.ndarray) -> np.ndarray:
    """||z||_P for every column z of Z (..., n, q)."""
    return np.sqrt(np.maximum(np.einsum("...iq,ij,...jq->...q", Z, P, Z), 0.0))


def _steps(A: np.ndarray, h: float, count: int):
    """``e^{A k h}`` for k = 0..count, and ``int_0^h e^{As} ds`` (an augmented exponential)."""
    import scipy.linalg as sla  # a fifth of a second to import: only where used

    n = A.shape[0]
    Z = np.zeros((2 * n, 2 * n))
    Z[:n, :n], Z[:n, n:] = A * h, np.eye(n) * h
    EZ = sla.expm(Z)
    E = np.empty((count + 1, n, n))
    E[0] = np.eye(n)
    for k in range(1, count + 1):  # powers: one expm instead of one per step
        E[k] = E[k - 1] @ EZ[:n, :n]
    return E, EZ[:n, n:]


def _pieces(E, tau, C, CA2, B, PsiB, bound2):
    """Integrals of |h| on steps of length tau starting at e^{A t} = E (..., n, n).

    ``h = (C e^{At} B)_ij``; ``|h''| <= M2`` on a step (``bound2`` turns the rows of
    ``C A^2 e^{A t}`` into M2), so ``|h - h_lin| <= M2 s (tau - s) / 2`` with ``h_lin`` the chord.
    A step passes the sign test when the chord stays further than ``M2 tau^2 / 8`` from zero: then h
    keeps its sign and ``int |h| = |int h|`` exactly. Otherwise ``int |h_lin| +- M2 tau^3 / 12``
    brackets it. Returns (passed, |int h|, lower, upper), each (..., p, q).
    """
    H = C @ E @ B
    Ha, Hb = H[..., :-1, :, :], H[..., 1:, :, :]
    absI = np.abs(C @ E[..., :-1, :, :] @ PsiB)
    M2 = bound2(CA2 @ E[..., :-1, :, :])
    fa, fb = np.abs(Ha), np.abs(Hb)
    ok = (Ha * Hb > 0) & (np.minimum(fa, fb) > M2 * tau**2 / 8)
    same = Ha * Hb >= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        chord = np.where(same, tau * (fa + fb) / 2, tau * (fa**2 + fb**2) / (2 * (fa + fb)))
    chord = np.nan_to_num(chord)
    err = M2 * tau**3 / 12
    return ok, absI, np.maximum(absI, chord - err), np.maximum(absI, chord + err)


def l1_norms(A, C, B, *, rtol: float = 1e-6, lyapunov=None, max_steps: int = 400_000):
    """Bracket ``lo <= int_0^inf |(C e^{At} B)_ij| dt <= hi`` for Hurwitz A (floating point).

    The time axis is cut into steps of ``0.5/||A||``. On a step where ``h = (C e^{At} B)_ij``
    provably keeps its sign (its chord is further from zero than a bound on the chord error
    from ``|h''|``), ``int |h| = |int h|``, computed exactly from ``int_0^tau e^{As} ds``. Other
    steps are cut in 16; pieces still failing it get the chord's integral plus or minus the
    error bound (``M2 tau^3 / 12``). ``|h''|`` is bounded by the smaller of
    ``||c A^2 e^{At}||_2 ||b||_2 e^{||A|| tau}`` and the P-norm bound
    ``||c A^2 e^{At}||_{P^-1} ||b||_P``. The tail after the last step is bounded by
    ``||c_i||_{P^-1} ||e^{AT} b_j||_P / beta``; marching stops once it is below ``rtol``.

    Returns
    -------
    lo, hi : ndarray (p, q)
    """
    A, C, B = (np.asarray(M, dtype=float) for M in (A, C, B))
    lyap = lyapunov_certificate(A) if lyapunov is None else lyapunov
    if lyap is None:
        raise InvalidInputError("l1_norms needs a Hurwitz A")
    P, beta = lyap
    p, q = C.shape[0], B.shape[1]
    Pinv = np.linalg.inv(P)
    normA = max(float(np.linalg.norm(A, 2)), 1e-300)
    tau, nblk, nsub = 0.5 / normA, 64, 16
    Eb, Psi = _steps(A, tau, nblk)
    Es, Psi_s = _steps(A, tau / nsub, nsub)
    PsiB, PsisB, CA2 = Psi @ B, Psi_s @ B, C @ A @ A
    bP, b2 = p_norms(B, P), np.linalg.norm(B, axis=0)

    def bound2(W, h):  # sup |h''| on a step of length h, from the rows of C A^2 e^{A t}
        eu = np.linalg.norm(W, axis=-1)[..., None] * b2 * math.exp(normA * h)
        return np.minimum(eu, dual_norms(W, Pinv)[..., None] * bP)

    cD = dual_norms(C, Pinv)
    lo, hi = np.zeros((p, q)), np.zeros((p, q))
    E0 = np.eye(A.shape[0])
    done = 0
    while True:
        E = Eb @ E0                                   # (nblk+1, n, n): e^{A t_k}
        ok, absI, _, _ = _pieces(E, tau, C, CA2, B, PsiB, lambda W: bound2(W, tau))
        lo += np.where(ok, absI, 0.0).sum(axis=0)
        hi += np.where(ok, absI, 0.0).sum(axis=0)
        ks = np.nonzero(~ok.all(axis=(1, 2)))[0]
        if ks.size:  # refine the uncertain steps, all at once
            Ek = Es[None] @ E[ks][:, None]             # (nk, nsub+1, n, n)
            oks, absIs, los, his = _pieces(Ek, tau / nsub, C, CA2, B, PsisB, lambda W: bound2(W, tau / nsub))
            need = ~ok[ks][:, None]                     # (nk, 1, p, q)
            lo += np.where(need, np.where(oks, absIs, los), 0.0).sum(axis=(0, 1))
            hi += np.where(need, np.where(oks, absIs, his), 0.0).sum(axis=(0, 1))
        E0 = E[-1]
        done += nblk
        tail = cD[:, None] * p_norms(E0 @ B, P)[None, :] / beta
        # Relative to each entry, with floors for entries that are (structurally) zero.
        scale = np.maximum(np.maximum(lo, 1e-3 * lo.max(axis=1, keepdims=True)), 1e-9 * lo.max())
        if np.all(tail <= rtol * scale) or done >= max_steps or not np.all(np.isfinite(tail)):
            break
    return lo, hi + tail


# --------------------------------------------------------------------------- the bound
