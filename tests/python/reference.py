"""Independent high-precision reference simulator (mpmath oracle).

This module does not import neurospike and does not use numpy in its core.
It simulates the hybrid closed loop of the paper (plant x' = A x + E v(t),
measured output y = C x + w(t), K neuron pairs with leaky potentials and
threshold jumps) with ``mp.dps`` decimal digits (default 40).

How it works
------------
* Flow.  Between two events the closed loop is linear once the sign of every
  watched measured output is fixed: for sigma_o = +1 the first neuron of a pair
  watching output o integrates y_o and the second one only leaks; for
  sigma_o = -1 the other way round.  Piecewise-linear signals are made part of
  the state (the signal value and its slope are state components, the slope is
  reset at every breakpoint), so one augmented matrix M(sigma) describes the
  whole flow and the exact flow is z(t0 + s) = expm(M s) z(t0).
* Stepping.  Each flow piece is walked on a grid of step h with
  ||M||_inf h <= 1/4.  The step matrix expm(M h) is computed once per sign
  pattern with ``mpmath.expm`` and applied by matrix-vector products.  Partial
  steps (up to an event, a breakpoint or t_final) use the exponential series
  evaluated at full precision (its truncation is chosen below 10^-(dps+8)).
* Event detection that cannot miss events.  Every event function is affine
  in the state, f(s) = r.z(s) - c (potential minus threshold, or -sigma_o y_o
  for a sign change of a watched output).  On a step of length L a rigorous
  bound of its derivatives is available,
      |f^(j)(s)| <= |r M^j| . expm(|M| L) |z(t_k)|       (element-wise | |),
  because |expm(M s)| <= expm(|M| s) element-wise.  With B_j that bound, the
  step is *certified* when one of the following holds
      (1) f(0) < 0 and |f(0)| > L B_1       -> f < 0 on the whole step,
      (2) |f'(0)| > L B_2                   -> f strictly monotone,
      (3) |f''(0)| > L B_3                  -> f' monotone, so f has at most
                                               one interior extremum, which is
                                               located (root of f') and whose
                                               value is checked (tangential
                                               approaches to a threshold).
  Otherwise the step is halved (recursively).  In each certified case the
  first zero of f in the step, if any, is unique inside a monotone bracket and
  is found by safeguarded Newton/bisection on the exponential series to full
  precision.  Hence no threshold crossing, no grazing and no output sign
  change can be skipped, whatever the grid.
* Jumps.  At an event instant every neuron whose potential is at/above its
  threshold (within 10^-(dps-10)) fires, in pair order, neuron 1 before 2;
  x+ = x -/+ B[:, input] alpha, potential reset to 0.  Then the signs of the
  watched outputs are recomputed from the post-jump state, using the first
  non-zero time derivative ("the sign just after the instant").

Public functions: :func:`reference_spikes` (spike list) and
:func:`reference_simulate` (spikes with states and potentials around each
jump, plus the final state).
"""

import math

import mpmath
from mpmath import mp, mpf

__all__ = ["reference_spikes", "reference_simulate"]

_TH = 0  # event function kind: potential reaches its threshold
_Y = 1  # event function kind: watched measured output changes sign


def _mpf(a):
    if isinstance(a, (str, mpmath.mpf)):
        return mpf(a)
    if isinstance(a, int):
        return mpf(a)
    return mpf(float(a))


def _matrix(X, name):
    rows = [list(r) if hasattr(r, "__iter__") else [r] for r in X]
    out = [[_mpf(a) for a in r] for r in rows]
    if not out or any(len(r) != len(out[0]) for r in out):
        raise ValueError(f"{name} must be a non-empty rectangular matrix")
    return out


def _pair2(val):
    if hasattr(val, "__iter__") and not isinstance(val, str):
        vals = list(val)
        if len(vals) != 2:
            raise ValueError("neuron parameters must be scalars or 2-tuples")
        return _mpf(vals[0]), _mpf(vals[1])
    return _mpf(val), _mpf(val)


def _fdot(a, b):
    return mpmath.fdot(a, b)


def _matvec(M, z):
    return [mpmath.fdot(row, z) for row in M]


def _fmatvec(M, z):
    return [math.fsum(a * b for a, b in zip(row, z)) for row in M]


def _rowmat(r, M):
    n = len(M)
    return [mpmath.fdot([r[i] for i in range(n)], [M[i][j] for i in range(n)])
            for j in range(len(M[0]))]


_PWL_CACHE = {}
_PATTERN_CACHE = {}


def _fkey(X):
    """Hashable exact key of nested numeric data."""
    if isinstance(X, mpmath.mpf):
        return X._mpf_
    if isinstance(X, str):
        return X
    if hasattr(X, "__iter__"):
        return tuple(_fkey(a) for a in X)
    return float(X)


def _pwl(spec):
    key = (_fkey(spec[0]), _fkey(spec[1]), spec[2], mp.prec)
    sig = _PWL_CACHE.get(key)
    if sig is None:
        if len(_PWL_CACHE) > 64:
            _PWL_CACHE.clear()
        sig = _PWL_CACHE[key] = _PWL(spec)
    return sig


class _PWL:
    """Piecewise-linear signal; right-continuous values and right slopes."""

    def __init__(self, spec):
        times, values, after = spec
        self.t = [_mpf(a) for a in times]
        vals = []
        for row in values:
            if hasattr(row, "__iter__"):
                vals.append([_mpf(a) for a in row])
            else:
                vals.append([_mpf(row)])
        if len(vals) != len(self.t) or not self.t:
            raise ValueError("signal: values must have one row per breakpoint")
        if any(b <= a for a, b in zip(self.t, self.t[1:])):
            raise ValueError("signal: times must be strictly increasing")
        if after not in ("hold", "zero"):
            raise ValueError("signal: after must be 'hold' or 'zero'")
        self.v = vals
        self.after = after
        self.nch = len(vals[0])

    def right(self, t):
        """(values, slopes) on the segment starting at t (right limits)."""
        T, V = self.t, self.v
        zero = [mpf(0)] * self.nch
        if t < T[0]:
            return list(V[0]), list(zero)
        if t >= T[-1]:
            if self.after == "hold":
                return list(V[-1]), list(zero)
            return list(zero), list(zero)
        lo, hi = 0, len(T) - 1  # T[lo] <= t < T[hi]
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if T[mid] <= t:
                lo = mid
            else:
                hi = mid
        dt = T[hi] - T[lo]
        slopes = [(b - a) / dt for a, b in zip(V[lo], V[hi])]
        vals = [a + s * (t - T[lo]) for a, s in zip(V[lo], slopes)]
        return vals, slopes


class _Pattern:
    """Everything that depends on the sign pattern of the watched outputs."""


class _Sim:
    def __init__(self, A, B, C, pairs, x0, t_final, xi0, max_spikes, E, v, w,
                 hfac, t_start=0):
        self.A = _matrix(A, "A")
        self.B = _matrix(B, "B")
        self.C = _matrix(C, "C")
        n = len(self.A)
        if len(self.A[0]) != n or len(self.B) != n or len(self.C[0]) != n:
            raise ValueError("inconsistent plant dimensions")
        self.n, self.m, self.p = n, len(self.B[0]), len(self.C)
        self.pairs = []
        for pr in pairs:
            self.pairs.append(dict(alpha=_pair2(pr["alpha"]), mu=_pair2(pr["mu"]),
                                   delta=_pair2(pr["delta"]),
                                   output=int(pr.get("output", 0)),
                                   input=int(pr.get("input", 0))))
        self.K = len(self.pairs)
        for pr in self.pairs:
            if not (0 <= pr["output"] < self.p and 0 <= pr["input"] < self.m):
                raise ValueError("pair output/input index out of range")
        self.watched = sorted({pr["output"] for pr in self.pairs})
        self.x0 = [_mpf(a) for a in x0]
        if len(self.x0) != n:
            raise ValueError("x0 has the wrong length")
        if xi0 is None:
            self.xi0 = [mpf(0)] * (2 * self.K)
        else:
            self.xi0 = [_mpf(a) for row in xi0 for a in row]
            if len(self.xi0) != 2 * self.K:
                raise ValueError("xi0 must be K x 2")
        self.t_final = _mpf(t_final)
        self.t_start = _mpf(t_start)
        if self.t_final < self.t_start:
            raise ValueError("t_final must be >= t_start")
        self.max_spikes = max_spikes
        self.v = _pwl(v) if v is not None else None
        self.w = _pwl(w) if w is not None else None
        if self.v is not None:
            self.E = _matrix(E, "E") if E is not None else self.B
            if len(self.E) != n or len(self.E[0]) != self.v.nch:
                raise ValueError("disturbance matrix / signal channel mismatch")
        if self.w is not None and self.w.nch not in (1, self.p):
            raise ValueError("noise must have one channel per output (or one, broadcast)")
        # layout of the augmented state z
        self.i_xi = n
        off = n + 2 * self.K
        self.q = self.v.nch if self.v is not None else 0
        self.i_vv, self.i_vs = off, off + self.q
        off += 2 * self.q
        self.pw = self.p if self.w is not None else 0
        self.i_ww, self.i_ws = off, off + self.pw
        off += 2 * self.pw
        self.N = off
        self.hfac = hfac
        bps = {}
        for sig in (self.v, self.w):
            if sig is not None:
                bps.update((float(a), a) for a in sig.t)  # exact: floats in
        self.breakpoints = [bps[k] for k in sorted(bps)]
        self.tol = mpf(10) ** (-(mp.dps - 10))
        # the sign-pattern data depend only on the model: share them between runs
        key = (_fkey(self.A), _fkey(self.B), _fkey(self.C),
               _fkey(self.E) if self.v is not None else None,
               self.q, self.pw, _fkey([[pr[k] for k in ("alpha", "mu", "delta")]
                                       + [pr["output"], pr["input"]] for pr in self.pairs]),
               float(hfac), mp.prec)
        if len(_PATTERN_CACHE) > 64:
            _PATTERN_CACHE.clear()
        self.patterns = _PATTERN_CACHE.setdefault(key, {})
        self.stats = dict(steps=0, bisections=0, extremum_checks=0,
                          sign_switches=0, pieces=0)

    # ----------------------------------------------------------------- model
    def _ix(self, k, l):
        return self.i_xi + 2 * k + (l - 1)

    def _yrow(self, o):
        r = [mpf(0)] * self.N
        for j in range(self.n):
            r[j] = self.C[o][j]
        if self.pw:
            r[self.i_ww + o] = mpf(1)
        return r

    def _pattern(self, sigma):
        pat = self.patterns.get(sigma)
        if pat is not None:
            return pat
        n, N = self.n, self.N
        M = [[mpf(0)] * N for _ in range(N)]
        for i in range(n):
            for j in range(n):
                M[i][j] = self.A[i][j]
            for c in range(self.q):
                M[i][self.i_vv + c] = self.E[i][c]
        for c in range(self.q):
            M[self.i_vv + c][self.i_vs + c] = mpf(1)
        for c in range(self.pw):
            M[self.i_ww + c][self.i_ws + c] = mpf(1)
        sig = dict(zip(self.watched, sigma))
        for k, pr in enumerate(self.pairs):
            yr = self._yrow(pr["output"])
            for l in (1, 2):
                i = self._ix(k, l)
                M[i][i] = -pr["mu"][l - 1]
                # neuron 1 integrates max(0, y), neuron 2 max(0, -y)
                s = sig[pr["output"]]
                gain = 1 if l == 1 else -1
                if s == gain:
                    for j in range(N):
                        if yr[j]:
                            M[i][j] += gain * yr[j]
        pat = _Pattern()
        pat.sigma = sigma
        pat.M = M
        nrm = max(math.fsum(abs(float(a)) for a in row) for row in M)
        pat.norm = nrm
        h = self.hfac / nrm if nrm > 0 else 1.0
        pat.h = mpf(min(h, 1.0))
        pat.Phi = [list(r) for r in mpmath.expm(mpmath.matrix(M) * pat.h).tolist()]
        pat.Psi = self._abs_expm(M, float(pat.h))
        # event functions: rows r, r M, r M^2 (mpf) and |r M^j| (float) bounds
        funcs = []
        for k, pr in enumerate(self.pairs):
            for l in (1, 2):
                r = [mpf(0)] * N
                r[self._ix(k, l)] = mpf(1)
                funcs.append(self._func(_TH, (k, l), r, pr["delta"][l - 1], M))
        for o, s in zip(self.watched, sigma):
            r = [-s * a for a in self._yrow(o)]
            funcs.append(self._func(_Y, o, r, mpf(0), M))
        pat.funcs = funcs
        # rows y_o M^j for the sign "just after the instant"
        pat.yrows = {}
        for o in self.watched:
            rows = [self._yrow(o)]
            for _ in range(N + 1):
                rows.append(_rowmat(rows[-1], M))
            pat.yrows[o] = [(r, [abs(float(a)) for a in r]) for r in rows]
        self.patterns[sigma] = pat
        return pat

    @staticmethod
    def _abs_expm(M, h):
        """Upper bound of expm(|M| h) (float, element-wise), by its series."""
        N = len(M)
        P = [[abs(float(a)) * h for a in row] for row in M]
        S = [[1.0 if i == j else 0.0 for j in range(N)] for i in range(N)]
        T = [row[:] for row in S]
        for i in range(1, 60):
            T = [[math.fsum(T[a][c] * P[c][b] for c in range(N)) / i
                  for b in range(N)] for a in range(N)]
            S = [[S[a][b] + T[a][b] for b in range(N)] for a in range(N)]
            if max(max(r) for r in T) < 1e-20:
                break
        # relative and absolute safety margins cover rounding and truncation
        return [[a * (1 + 1e-9) + 1e-18 for a in row] for row in S]

    def _func(self, kind, tag, r, c, M):
        rM = _rowmat(r, M)
        rM2 = _rowmat(rM, M)
        rM3 = _rowmat(rM2, M)
        return dict(kind=kind, tag=tag, r=r, c=c, rM=rM, rM2=rM2,
                    a1=[abs(float(a)) for a in rM],
                    a2=[abs(float(a)) for a in rM2],
                    a3=[abs(float(a)) for a in rM3],
                    nz=[j for j, a in enumerate(r) if a])

    def _signals_at(self, t, z):
        """Reset the signal states to the exact right values at time t."""
        if self.v is not None:
            vals, slopes = self.v.right(t)
            for c in range(self.q):
                z[self.i_vv + c] = vals[c]
                z[self.i_vs + c] = slopes[c]
        if self.w is not None:
            vals, slopes = self.w.right(t)
            for c in range(self.pw):
                k = c if self.w.nch > 1 else 0  # one channel: same noise on every output
                z[self.i_ww + c] = vals[k]
                z[self.i_ws + c] = slopes[k]

    def _signs(self, z, any_pat):
        """Sign of each watched output just after the current instant."""
        sigma = []
        za = [abs(float(a)) for a in z]
        for o in self.watched:
            s = 1
            for r, ra in any_pat.yrows[o]:
                val = _fdot(r, z)
                scale = math.fsum(a * b for a, b in zip(ra, za))
                if abs(val) > self.tol * scale and val != 0:
                    s = 1 if val > 0 else -1
                    break
            sigma.append(s)
        return tuple(sigma)

    # ------------------------------------------------------- exact flow tools
    def _depth(self, pat, L):
        x = pat.norm * float(L)
        target = 10.0 ** (-(mp.dps + 8))
        term, i = 1.0, 0
        while True:
            i += 1
            term *= x / i
            if term * math.exp(x) < target or i > 400:
                return i + 1

    def _krylov(self, pat, z, L):
        D = self._depth(pat, L)
        us = [z]
        for _ in range(D + 2):
            us.append(_matvec(pat.M, us[-1]))
        return us

    @staticmethod
    def _series_state(us, s, D=None):
        """z(s) = sum_i u_i s^i / i!  (Horner form)."""
        D = len(us) - 3 if D is None else D
        acc = list(us[D])
        for i in range(D - 1, -1, -1):
            f = s / (i + 1)
            acc = [a + f * b for a, b in zip(us[i], acc)]
        return acc

    @staticmethod
    def _coeffs(us, r, order):
        """Taylor coefficients of f^(order)(s) = sum_i b_i s^i."""
        D = len(us) - 3
        a = [_fdot(r, u) for u in us[order:order + D + 1]]
        fact = mpf(1)
        out = []
        for i, ai in enumerate(a):
            if i:
                fact *= i
            out.append(ai / fact)
        return out

    @staticmethod
    def _poly(b, s):
        acc = mpf(0)
        for c in reversed(b):
            acc = acc * s + c
        return acc

    def _root(self, b, db, c, lo, hi):
        """Unique root of sum b_i s^i - c on [lo, hi] (monotone, sign change)."""
        f = lambda s: self._poly(b, s) - c
        flo, fhi = f(lo), f(hi)
        if flo == 0:
            return lo
        if fhi == 0:
            return hi
        if (flo > 0) == (fhi > 0):
            # bracket only broken by rounding: endpoint with the smaller |f|
            return lo if abs(flo) < abs(fhi) else hi
        if flo > 0:
            lo, hi = hi, lo  # orient: f(lo) < 0 < f(hi)
        xtol = abs(hi - lo) * mpf(10) ** (-(mp.dps - 2))
        x = (lo + hi) / 2
        dxold = abs(hi - lo)
        dx = dxold
        fx = f(x)
        dfx = self._poly(db, x)
        for _ in range(400):
            if (((x - hi) * dfx - fx) * ((x - lo) * dfx - fx) > 0
                    or abs(2 * fx) > abs(dxold * dfx)):
                dxold = dx
                dx = (hi - lo) / 2
                x = lo + dx
            else:
                dxold = dx
                dx = fx / dfx
                x = x - dx
            if abs(dx) < xtol:
                return x
            fx = f(x)
            dfx = self._poly(db, x)
            if fx < 0:
                lo = x
            elif fx > 0:
                hi = x
            else:
                return x
        return x

    # ------------------------------------------------------- event detection
    def _analyze(self, pat, za, zb, L, depth=0):
        """First event in [0, L] of the flow from za (zb = z(L)).

        Returns (s, z(s)) or None.  Every event function is certified on the
        step (see the module docstring) or the step is halved.
        """
        az = [abs(float(a)) for a in za]
        wb = _fmatvec(pat.Psi, az)  # bounds |z(s)| element-wise on the step
        Lf = float(L)
        best = None
        kry = []  # Krylov vectors at za, computed on demand

        def krylov():
            if not kry:
                kry.append(self._krylov(pat, za, L))
            return kry[0]

        for F in pat.funcs:
            r, c, th = F["r"], F["c"], F["kind"] == _TH
            f0 = _fdot([r[j] for j in F["nz"]], [za[j] for j in F["nz"]]) - c
            B1 = math.fsum(a * b for a, b in zip(F["a1"], wb))
            if f0 < 0 and -float(f0) > Lf * B1 * (1 + 1e-9) + 1e-300:
                continue  # (1): f stays negative on the whole step
            tol = self.tol * max(1, abs(c))
            if th and f0 >= -tol:
                # potential at its threshold at the grid point itself (touch
                # exactly at the end of the previous step)
                best = mpf(0)
                continue
            if not th and B1 == 0.0 and abs(f0) <= tol:
                continue  # output identically zero on this step
            cand = None
            d1 = _fdot(F["rM"], za)
            B2 = math.fsum(a * b for a, b in zip(F["a2"], wb))
            if abs(float(d1)) > Lf * B2 * (1 + 1e-9) + 1e-300:
                # (2): f strictly monotone on the step
                if d1 > 0:
                    cand = self._reach_increasing(F, krylov, zb, mpf(0), L, tol)
            else:
                d2 = _fdot(F["rM2"], za)
                B3 = math.fsum(a * b for a, b in zip(F["a3"], wb))
                if not abs(float(d2)) > Lf * B3 * (1 + 1e-9) + 1e-300:
                    return self._bisect_step(pat, za, zb, L, depth, krylov)
                # (3): f' strictly monotone, at most one interior extremum
                d1L = _fdot(F["rM"], zb)
                if d2 > 0:  # convex
                    if d1L > 0:
                        lo = mpf(0)
                        if d1 < 0:  # minimum inside, f decreasing before it
                            us = krylov()
                            lo = self._root(self._coeffs(us, r, 1),
                                            self._coeffs(us, r, 2), 0, mpf(0), L)
                        cand = self._reach_increasing(F, krylov, zb, lo, L, tol)
                else:  # concave
                    if d1 > 0:
                        if d1L >= 0:
                            cand = self._reach_increasing(F, krylov, zb, mpf(0),
                                                          L, tol)
                        else:  # maximum inside: the tangential case
                            self.stats["extremum_checks"] += 1
                            us = krylov()
                            db = self._coeffs(us, r, 1)
                            smax = self._root(db, self._coeffs(us, r, 2), 0,
                                              mpf(0), L)
                            b = self._coeffs(us, r, 0)
                            fmax = self._poly(b, smax) - c
                            if fmax >= 0 and (th or fmax > tol):
                                cand = self._root(b, db, c, mpf(0), smax)
                            elif th and fmax >= -tol:
                                cand = smax  # touching the threshold fires
            if cand is not None and (best is None or cand < best):
                best = cand
        if best is None:
            return None
        if best == 0:
            return best, list(za)
        if best == L:
            return best, list(zb)
        return best, self._series_state(krylov(), best)

    def _reach_increasing(self, F, krylov, zb, lo, L, tol):
        """f increasing on [lo, L]: the time it reaches 0, if it does."""
        r, c = F["r"], F["c"]
        fL = _fdot(r, zb) - c
        if F["kind"] == _TH:
            if fL >= 0:
                us = krylov()
                return self._root(self._coeffs(us, r, 0), self._coeffs(us, r, 1),
                                  c, lo, L)
            if fL >= -tol:
                return L
            return None
        if fL > tol:
            us = krylov()
            return self._root(self._coeffs(us, r, 0), self._coeffs(us, r, 1),
                              c, lo, L)
        return None

    def _bisect_step(self, pat, za, zb, L, depth, krylov):
        if depth > 60:
            raise RuntimeError("reference: cannot certify a flow step")
        self.stats["bisections"] += 1
        half = L / 2
        zm = self._series_state(krylov(), half)
        ev = self._analyze(pat, za, zm, half, depth + 1)
        if ev is not None:
            return ev
        ev = self._analyze(pat, zm, zb, L - half, depth + 1)
        if ev is not None:
            return half + ev[0], ev[1]
        return None

    # ------------------------------------------------------------- main loop
    def run(self):
        n, K = self.n, self.K
        z = [mpf(0)] * self.N
        z[:n] = list(self.x0)
        z[self.i_xi:self.i_xi + 2 * K] = list(self.xi0)
        t = self.t_start
        spikes = []
        any_pat = self._pattern(tuple(1 for _ in self.watched))
        tf = self.t_final
        maxs = self.max_spikes
        stalls = 0
        ibp = 0  # index of the next signal breakpoint
        pat = any_pat
        while True:
            # exact signal values/slopes on the segment starting at t
            self._signals_at(t, z)
            nspk = len(spikes)
            self._jumps(t, z, spikes)
            if maxs is not None and len(spikes) >= maxs:
                del spikes[maxs:]
                break
            if t >= tf:
                break
            sigma = self._signs(z, any_pat)
            if self.stats["pieces"] and sigma != pat.sigma:
                self.stats["sign_switches"] += 1
            self.stats["pieces"] += 1
            pat = self._pattern(sigma)
            bps = self.breakpoints
            while ibp < len(bps) and bps[ibp] <= t:
                ibp += 1
            t_end = min(tf, bps[ibp]) if ibp < len(bps) else tf
            # walk the flow piece [t, t_end] on the grid
            tk, zk = t, z
            event = None
            while True:
                L = min(pat.h, t_end - tk)
                if L == pat.h:
                    zb = _matvec(pat.Phi, zk)
                else:
                    zb = self._series_state(self._krylov(pat, zk, L), L)
                self.stats["steps"] += 1
                ev = self._analyze(pat, zk, zb, L)
                if ev is not None:
                    event = (tk + ev[0], ev[1])
                    break
                tk = tk + L
                zk = zb
                if tk >= t_end:
                    break
            if event is not None:
                tnew, z = event
                if tnew == t and len(spikes) == nspk:
                    stalls += 1
                    if stalls > 5:
                        raise RuntimeError(f"reference: no progress at t={t}")
                else:
                    stalls = 0
                t = min(tnew, tf)
            else:
                t, z = t_end, zk
        self.final_time = t
        self.final_z = z
        return spikes

    def _jumps(self, t, z, spikes):
        """Apply every jump enabled at this instant (pair order, 1 before 2)."""
        n = self.n
        firing = []
        for k, pr in enumerate(self.pairs):
            for l in (1, 2):
                d = pr["delta"][l - 1]
                if z[self._ix(k, l)] - d >= -self.tol * max(1, abs(d)):
                    firing.append((k, l))
        for k, l in firing:
            pr = self.pairs[k]
            before = list(z)
            a = pr["alpha"][l - 1]
            col = pr["input"]
            sgn = -1 if l == 1 else 1
            for i in range(n):
                z[i] = z[i] + sgn * a * self.B[i][col]
            z[self._ix(k, l)] = mpf(0)
            spikes.append(dict(
                time=t, pair=k, neuron=l, input=sgn * a,
                state_before=before[:n], state_after=list(z[:n]),
                potentials_before=self._pots(before),
                potentials_after=self._pots(z)))

    def _pots(self, z):
        return [[z[self._ix(k, 1)], z[self._ix(k, 2)]] for k in range(self.K)]


def reference_simulate(A, B, C, pairs, x0, t_final, *, xi0=None, max_spikes=None,
                       E=None, v=None, w=None, dps=40, hfac=0.25, t_start=0):
    """Reference simulation with mpmath.

    Parameters are those of :func:`reference_spikes`; ``hfac`` sets the grid
    step h = hfac / ||M||_inf (results must not depend on it); ``t_start``
    starts the run at that time (x0 and xi0 are the state there; signals
    keep their absolute time), e.g. to restart from a recorded jump.

    Returns a dict with ``spikes`` (list of dicts with keys time, pair, neuron,
    input, state_before, state_after, potentials_before, potentials_after; all
    numbers mpf), ``t_end``, ``final_state``, ``final_potentials`` and
    ``stats`` (counts of grid steps, step bisections, interior-extremum checks,
    flow pieces and sign switches of the watched outputs).
    """
    if dps < 30:
        raise ValueError("dps must be >= 30")
    with mp.workdps(dps):
        sim = _Sim(A, B, C, pairs, x0, t_final, xi0, max_spikes, E, v, w, hfac,
                   t_start)
        spikes = sim.run()
        return dict(spikes=spikes, t_end=sim.final_time,
                    final_state=sim.final_z[:sim.n],
                    final_potentials=sim._pots(sim.final_z), stats=sim.stats)


def reference_spikes(A, B, C, pairs, x0, t_final, *, xi0=None, max_spikes=None,
                     E=None, v=None, w=None, dps=40, hfac=0.25):
    """Every spike in [0, t_final] as a list of (t: mpf, pair: int, neuron: int).

    A, B, C: nested lists / arrays of floats.  pairs: list of dicts
    {"alpha": (a1, a2), "mu": (m1, m2), "delta": (d1, d2), "output": o,
    "input": i} (scalars allowed for both neurons).  x0: initial state;
    xi0: K x 2 initial potentials (default zeros).  v, w: None or
    (times, values, after) piecewise-linear disturbance (through E, default
    B) and measurement noise (one channel per output, or one channel for all
    outputs, as the engine broadcasts it); values[i] is the value
    at times[i], held before times[0], and after the last breakpoint held
    (after="hold") or zero (after="zero").  max_spikes stops after that many
    spikes.  dps: decimal digits of the computation (>= 30).
    """
    res = reference_simulate(A, B, C, pairs, x0, t_final, xi0=xi0,
                             max_spikes=max_spikes, E=E, v=v, w=w, dps=dps,
                             hfac=hfac)
    return [(s["time"], s["pair"], s["neuron"]) for s in res["spikes"]]
