r"""Rigorous L1 norms of impulse responses, in ball arithmetic, through the eigendecomposition.

``l1_enclosure(A, C, B)`` encloses every ``int_0^inf |(C e^{At} B)_ij| dt`` for a Hurwitz A given
as an exact :class:`flint.arb_mat`, with Arb's ball arithmetic (python-flint) throughout, so that
the interval it returns contains the exact integral: no floating-point step is trusted.

Method. Arb encloses the eigenvalues ``lambda_k`` and a matrix of right eigenvectors R
(``acb_mat.eig``, which fails unless every eigenvalue is isolated); then ``C e^{At} B = sum_k
(C R)_{ik} (R^{-1} B)_{kj} e^{lambda_k t}`` exactly, every factor a ball. Each entry is a real
sum of exponentials ``f``, integrated in closed form (``F = sum a_k e^{lambda_k t} / lambda_k``)
on every piece where its sign is proved constant: there ``int |f| = |F(e) - F(s)|``. A piece is
proved sign-definite when 0 lies outside the centred form ``f(m) + f'(m) [-r, r] + f''([s, e]) [0, r^2/2]``
(``r = w/2``), or when ``f'`` excludes 0 on it and ``f(s)``, ``f(e)`` have one strict sign. The pieces come from
the zeros of f located in floating point (they only guide the partition; a wrong guess costs
tightness, never validity), plus a geometric grid, bisected where the proof fails. A piece
still undecided after ``max_depth`` halvings gets ``|F(e) - F(s)|`` below and ``w sup |f|``
above. The tail after T is ``sum_k |a_k| e^{Re lambda_k T} / |Re lambda_k|``, mode by mode, so
a fast mode's tail vanishes at its own rate: cost and tightness do not depend on stiffness.

Decoupled blocks. When A is block diagonal up to a permutation (its off-block entries exactly
zero, as in loops that do not interact), ``e^{At}`` is too, and ``C e^{At} B = sum_S C[:, S]
e^{A_S t} B[S, :]``. Each block is enclosed on its own, so that an eigenvalue repeated *across*
blocks (identical loops) does not stop Arb from isolating the eigenvalues of each. An entry fed
by one block is then that block's norm exactly; one fed by several is bracketed by the triangle
inequality: ``sum_S hi_S`` above, ``max_S (lo_S - sum_{S' != S} hi_S')`` below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Optional

import numpy as np

__all__ = ["L1Enclosure", "l1_enclosure", "precision", "to_arb_mat", "upper", "lower"]


def _flint() -> Any:
    import flint  # python-flint: imported where the rigorous bound is computed

    return flint


class precision:
    """``with precision(bits):`` Arb's working precision for a block, restored after it."""

    def __init__(self, bits: int = 128) -> None:
        self.bits = bits

    def __enter__(self) -> "precision":
        fl = _flint()
        self.old = fl.ctx.prec
        fl.ctx.prec = max(self.bits, self.old)
        return self

    def __exit__(self, *exc: object) -> None:
        _flint().ctx.prec = self.old


def to_arb_mat(M) -> Any:
    """An exact :class:`flint.arb_mat` of a float matrix (every double is exact in Arb)."""
    fl = _flint()
    M = np.atleast_2d(np.asarray(M, dtype=float))
    return fl.arb_mat([[float(v) for v in row] for row in M]) if M.size else fl.arb_mat(M.shape[0], M.shape[1])


def upper(x) -> float:
    """A double >= every point of the real ball x."""
    v = float(x.upper())
    return float(np.nextafter(v, math.inf)) if math.isfinite(v) else (math.inf if not x.is_finite() else v)


def lower(x) -> float:
    """A double <= every point of the real ball x."""
    v = float(x.lower())
    return float(np.nextafter(v, -math.inf)) if math.isfinite(v) else -math.inf


@dataclass(frozen=True, eq=False)
class L1Enclosure:
    """``lo <= int_0^inf |(C e^{At} B)_ij| dt <= hi`` (doubles rounded outwards), and the modal form.

    ``coef[i][j]`` is the list of ball coefficients ``a_k`` of entry (i, j), ``eig`` the ball
    eigenvalues; ``pieces`` counts the pieces proved, ``horizon`` is where the tail starts.
    ``rigorous`` is False when the modes are floating-point ones (``float_modes``): then the
    integrals are exact for those modes, which are computed, not proved.
    """

    lo: np.ndarray
    hi: np.ndarray
    eig: list
    right: Any
    left: Any
    pieces: int
    horizon: float
    rigorous: bool = True


def _eig(A) -> Optional[tuple]:
    fl = _flint()
    M = fl.acb_mat(A)
    for algorithm in (None, "rump"):
        try:
            lam, R = M.eig(right=True, algorithm=algorithm)
            L = R.inv()
        except (ValueError, ZeroDivisionError):
            continue
        if all(l.real.upper() < 0 for l in lam) and all(l.is_finite() for l in lam):
            return lam, R, L
        return None
    return None


def _cfloat(M) -> np.ndarray:
    return np.array([[complex(x.mid()) for x in row] for row in M.tolist()], dtype=complex).reshape(M.nrows(), M.ncols())


def _float_zeros(lam: np.ndarray, a: np.ndarray, T: float) -> tuple[list, np.ndarray]:
    """Approximate sign changes of every entry (p, q) of sum_k a_k e^{lam_k t} on [0, T]."""
    pieces: list[np.ndarray] = [np.geomspace(max(1e-4 / np.abs(lam).max(), T * 1e-12), T, 200), np.zeros(1)]
    for lk in lam:
        h, Tk = 0.3 / abs(lk), min(T, 40.0 / abs(lk.real))
        pieces.append(np.linspace(0.0, Tk, int(min(max(Tk / h, 2), 5000)) + 1))
    t = np.unique(np.concatenate(pieces))
    p, q, n = a.shape
    flat = a.reshape(p * q, n)
    f = (flat @ np.exp(np.outer(lam, t))).real          # (pq, T)
    e, i = np.nonzero(f[:, :-1] * f[:, 1:] < 0)
    lo, hi = t[i], t[i + 1]
    flo = f[e, i]
    for _ in range(60):  # bisection, all brackets at once
        mid = 0.5 * (lo + hi)
        fm = np.einsum("bk,bk->b", flat[e], np.exp(np.outer(mid, np.ones(n)) * lam[None, :])).real
        left = fm * flo <= 0
        hi, lo = np.where(left, mid, hi), np.where(left, lo, mid)
        flo = np.where(left, flo, fm)
    zeros = 0.5 * (lo + hi)
    dt = np.abs(f).mean(axis=1) if t.size else np.zeros(p * q)
    return sorted(set(zeros.tolist())), dt


def l1_enclosure(A, C, B, *, rtol: float = 1e-6, max_pieces: int = 4000, max_depth: int = 40,
                 prec: int = 128, float_modes: bool = False) -> Optional[L1Enclosure]:
    """Enclose the L1 norms of the entries of ``C e^{At} B`` (Hurwitz A), or None.

    Parameters
    ----------
    A, C, B : flint.arb_mat
        Exact (or ball) matrices, (n, n), (p, n), (n, q).
    rtol : float
        The tail is cut when it is below ``rtol`` times each entry's norm (with floors for
        entries that are structurally zero).
    max_pieces : int
        Pieces proved in all; past it the tail starts where the proof stopped (still valid).

    prec : int
        Working precision in bits: the eigenvector balls are inverted, and at 53 bits their
        radii grow past the accuracy asked for.
    float_modes : bool
        Where Arb cannot isolate the eigenvalues of a block, integrate the same closed forms
        with floating-point eigenpairs of it, if it is diagonalisable with ``cond(V) <= 1e8``
        and a residual below ``1e-12`` relative (``rigorous=False``): a repeated eigenvalue
        then costs no more than isolated ones, stiff or not.

    Returns
    -------
    L1Enclosure or None
        None when Arb cannot isolate every eigenvalue of a decoupled block (a repeated or nearly
        repeated one within it) or cannot prove them all in the open left half-plane.
    """
    blocks = _blocks(A)
    if len(blocks) > 1:
        return _enclose_blocks(A, C, B, blocks, rtol=rtol, max_pieces=max_pieces, max_depth=max_depth, prec=prec,
                               float_modes=float_modes)
    for bits in (prec, 2 * prec):  # wide balls stall the proofs: once more at twice the precision
        with precision(bits):
            out = _enclose(_flint(), A, C, B, rtol, max_pieces, max_depth)
            if out is None and float_modes:
                got = _float_eig(A)
                if got is not None:
                    out = _enclose(_flint(), A, C, B, rtol, max_pieces, max_depth, got)
                    out = out if out is None else replace(out, rigorous=False)
        if out is None or out.pieces < max_pieces:
            break
    return out


def _float_eig(A, max_cond: float = 1e8) -> Optional[tuple]:
    """Floating-point eigenpairs of A's midpoint as exact balls, for a diagonalisable A whose
    eigenvalues Arb cannot isolate (``float_modes``); None if ill-conditioned or inaccurate."""
    fl = _flint()
    M = np.array([[float(A[i, j].mid()) for j in range(A.ncols())] for i in range(A.nrows())])
    lam, R = np.linalg.eig(M)
    if not (np.all(lam.real < 0) and np.linalg.cond(R) <= max_cond):
        return None
    if np.linalg.norm(M @ R - R * lam) > 1e-12 * np.linalg.norm(M, 2) * np.linalg.norm(R, 2):
        return None

    def ball(z: complex) -> Any:
        return fl.acb(float(z.real), float(z.imag))

    Rb = fl.acb_mat([[ball(z) for z in row] for row in R])
    try:
        return [ball(z) for z in lam], Rb, Rb.inv()
    except (ValueError, ZeroDivisionError):
        return None


def _blocks(A) -> list[list[int]]:
    """The index sets of A's decoupled blocks: connected components of the graph joining i and j
    when ``A[i, j]`` or ``A[j, i]`` is not exactly zero (a zero ball is an exact zero)."""
    n = A.nrows()
    root = list(range(n))

    def find(i: int) -> int:
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if not (A[i, j].is_zero() and A[j, i].is_zero()):
                root[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values())


def _enclose_blocks(A, C, B, blocks, **kw) -> Optional[L1Enclosure]:
    """The enclosure of a block-diagonal A (up to a permutation), block by block (module docstring)."""
    fl = _flint()
    arb, arb_mat, acb_mat = fl.arb, fl.arb_mat, fl.acb_mat
    n, p, q = A.nrows(), C.nrows(), B.ncols()
    parts = []
    for S in blocks:
        sub = (arb_mat([[A[i, j] for j in S] for i in S]), arb_mat([[C[i, j] for j in S] for i in range(p)]),
               arb_mat([[B[i, j] for j in range(q)] for i in S]))
        enc = l1_enclosure(*sub, **kw)
        if enc is None:
            return None
        parts.append(enc)
    lo, hi = np.zeros((p, q)), np.zeros((p, q))
    with precision(kw["prec"]):
        for i in range(p):
            for j in range(q):
                his = [arb(e.hi[i, j]) for e in parts]
                total = sum(his, arb(0))
                hi[i, j] = upper(total)
                # |sum_S h_S| >= |h_S| - sum of the others' |h_S'|, for every S
                lo[i, j] = max([0.0] + [lower(arb(e.lo[i, j]) - (total - h)) for e, h in zip(parts, his)])
        right, left = acb_mat(n, n), acb_mat(n, n)
        eig: list = []
        for S, e in zip(blocks, parts):
            c0 = len(eig)
            for a, ia in enumerate(S):
                for b in range(len(S)):
                    right[ia, c0 + b] = e.right[a, b]
                    left[c0 + b, ia] = e.left[b, a]
            eig.extend(e.eig)
    return L1Enclosure(lo=lo, hi=hi, eig=eig, right=right, left=left, pieces=sum(e.pieces for e in parts),
                       horizon=max(e.horizon for e in parts), rigorous=all(e.rigorous for e in parts))


def _enclose(fl, A, C, B, rtol, max_pieces, max_depth, got=None):
    acb, arb, acb_mat = fl.acb, fl.arb, fl.acb_mat
    got = _eig(A) if got is None else got
    if got is None:
        return None
    lam, R, L = got
    n = len(lam)
    CR, LB = acb_mat(C) * R, L * acb_mat(B)
    p, q = CR.nrows(), LB.ncols()
    lam_f = np.array([complex(v.mid()) for v in lam])
    a = _cfloat(CR)[:, None, :] * _cfloat(LB).T[None, :, :]     # (p, q, n)
    sig = np.abs(lam_f.real)
    absa = np.abs(a)

    def tail_f(T):
        return (absa * (np.exp(-sig * T) / sig)).sum(axis=2)

    T = 16.0 / sig.min()
    for _ in range(12):
        zeros, mean_abs = _float_zeros(lam_f, a, T)
        est = (mean_abs * T).reshape(p, q)  # rough scale of each entry, only to choose T
        scale = np.maximum(np.maximum(est, 1e-3 * est.max(axis=1, keepdims=True)), 1e-9 * max(est.max(), 1e-300))
        if np.all(tail_f(T) <= 0.1 * rtol * scale):
            break
        T *= 1.6
    geo = np.geomspace(min(0.05 / np.abs(lam_f).max(), T / 2), T, 48)
    brk = set(geo.tolist()) | {0.0, T}
    for z in zeros:
        eps = 1e-9 * max(z, 1.0 / np.abs(lam_f).max())
        if z - eps > 0:
            brk.update((z - eps, z + eps))
    brk_s = sorted(b for b in brk if b <= T)

    # Row (i, j) of `coef` holds entry (i, j)'s coefficients a_k: every evaluation below is one
    # matrix-vector product in Arb, all entries at once.
    coef = acb_mat([[CR[i, k] * LB[k, j] for k in range(n)] for i in range(p) for j in range(q)])
    cache: dict = {}

    def col(vals):
        v = acb_mat(n, 1)
        for k in range(n):
            v[k, 0] = vals[k]
        return coef * v

    def at(t):  # f and F at an exact point t, as (pq, 1) columns
        if t not in cache:
            e = [(lam[k] * acb(t)).exp() for k in range(n)]
            cache[t] = (col(e), col([e[k] / lam[k] for k in range(n)]))
        return cache[t]

    def on(s, e):  # f on [s, e] and f' on it, by second-order centred forms about the midpoint
        ball = arb(s).union(arb(e))
        m = 0.5 * (s + e)
        em = [(lam[k] * acb(m)).exp() for k in range(n)]
        fm = col(em)
        f1 = col([lam[k] * em[k] for k in range(n)])
        f2 = col([lam[k] * lam[k] * (lam[k] * acb(ball)).exp() for k in range(n)])
        r = max(e - m, m - s) * (1 + 2.0**-50)  # |t - m| <= r on [s, e]
        # Point values carry only rounding, so the modes' cancellation (an entry near zero made
        # of large terms) costs nothing there; only f'' is taken over the ball.
        return fm + f1 * acb(arb(0, r)) + f2 * acb(arb(r * r / 4, r * r / 4)), f1 + f2 * acb(arb(0, r))

    lo = [[arb(0) for _ in range(q)] for _ in range(p)]
    hi = [[arb(0) for _ in range(q)] for _ in range(p)]
    everyone = [(i, j) for i in range(p) for j in range(q)]
    count, reached = 0, T
    stack = [(brk_s[k], brk_s[k + 1], everyone, 0) for k in range(len(brk_s) - 2, -1, -1)]
    while stack:
        s, e, entries, depth = stack.pop()
        if count >= max_pieces:
            reached = s
            break
        count += 1
        fs, Fs = at(s)
        fe, Fe = at(e)
        cent, dfb = on(s, e)
        I = Fe - Fs
        undecided = []
        for (i, j) in entries:
            Iij = I[i * q + j, 0].real
            ok = not cent[i * q + j, 0].real.contains(0)
            if not ok and not dfb[i * q + j, 0].real.contains(0):
                a_, b_ = fs[i * q + j, 0].real, fe[i * q + j, 0].real
                ok = (a_ > 0 and b_ > 0) or (a_ < 0 and b_ < 0)
            if ok:
                v = abs(Iij)
                lo[i][j] += v
                hi[i][j] += v
            elif (depth >= max_depth or e - s <= 4e-16 * max(e, 1e-300)
                  or upper(abs(cent[i * q + j, 0].real)) * T <= 0.1 * rtol * scale[i, j]):
                # Undecided but small: w sup |f| spends at most its share w / T of 0.1 rtol.
                lo[i][j] += arb(max(lower(abs(Iij)), 0.0))
                hi[i][j] += abs(cent[i * q + j, 0].real) * (arb(e) - arb(s))
            else:
                undecided.append((i, j))
        if undecided:
            m = 0.5 * (s + e)
            if s < m < e:
                stack.append((m, e, undecided, depth + 1))
                stack.append((s, m, undecided, depth + 1))
            else:
                for (i, j) in undecided:
                    hi[i][j] += abs(cent[i * q + j, 0].real) * (arb(e) - arb(s))
    # Tail from `reached` on, mode by mode, for the pieces not processed too.
    Tr = arb(reached)
    decay = [(lam[k].real * Tr).exp() / (-lam[k].real) for k in range(n)]
    lo_f, hi_f = np.empty((p, q)), np.empty((p, q))
    for i in range(p):
        for j in range(q):
            tail = arb(0)
            for k in range(n):
                tail += abs(CR[i, k]) * abs(LB[k, j]) * decay[k]
            lo_f[i, j] = max(lower(lo[i][j]), 0.0)
            hi_f[i, j] = upper(hi[i][j] + tail)
    return L1Enclosure(lo=lo_f, hi=hi_f, eig=lam, right=R, left=L, pieces=count, horizon=float(reached))
