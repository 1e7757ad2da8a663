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

Independent flows, shared event rules: the input parsing, the firing rule,
the sign rule, the certification tree (1)-(3) and the root are specified once
in reference_events.py and shared with the grid-free oracles
(reference_modal.py, reference_block.py); the flow (the grid, expm steps,
Krylov series and the bounds B_j) is this module's own.

Public functions: :func:`reference_spikes` (spike list) and
:func:`reference_simulate` (spikes with states and potentials around each
jump, plus the final state).
"""

import math

import mpmath
from mpmath import mp, mpf

import reference_events as ev
from reference_events import TH as _TH
from reference_events import Y as _Y
from reference_events import to_mpf as _mpf

__all__ = ["reference_spikes", "reference_simulate"]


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


class _Func:
    """An event function r.z - c with its rows r M^j (mpf) and |r M^j| (float)."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


class _Pattern:
    """Everything that depends on the sign pattern of the watched outputs."""


class _Sim:
    def __init__(self, A, B, C, pairs, x0, t_final, xi0, max_spikes, E, v, w,
                 hfac, t_start=0):
        pb = ev.Problem(A, B, C, pairs, x0, t_final, xi0, max_spikes, t_start)
        self.A, self.B, self.C = pb.A, pb.B, pb.C
        self.n, self.m, self.p, self.K = pb.n, pb.m, pb.p, pb.K
        n = self.n
        self.pairs, self.watched = pb.pairs, pb.watched
        self.x0, self.xi0 = pb.x0, pb.xi0
        self.t_final, self.t_start, self.max_spikes = pb.t_final, pb.t_start, pb.max_spikes
        self.v = _pwl(v) if v is not None else None
        self.w = _pwl(w) if w is not None else None
        if self.v is not None:
            self.E = ev.matrix(E, "E") if E is not None else self.B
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
        return _Func(kind=kind, tag=tag, r=r, c=c, rows=(r, rM, rM2),
                     abs_rows=([abs(float(a)) for a in rM], [abs(float(a)) for a in rM2],
                               [abs(float(a)) for a in rM3]),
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
        za = [abs(float(a)) for a in z]
        return tuple(ev.sign_after(((_fdot(r, z), math.fsum(a * b for a, b in zip(ra, za)))
                                    for r, ra in any_pat.yrows[o]), self.tol)
                     for o in self.watched)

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

    # ------------------------------------------------------- event detection
    def _analyze(self, pat, za, zb, L, depth=0):
        """First event in [0, L] of the flow from za (zb = z(L)).

        Returns (s, z(s)) or None.  Every event function is certified on the
        step (reference_events.first_event) or the step is halved.
        """
        step = _GridStep(self, pat, za, zb, L)
        best = ev.first_event(step, pat.funcs, mpf(0), L, self.tol, self.stats)
        if best is ev.UNCERTIFIED:
            return self._bisect_step(pat, za, zb, L, depth, step.krylov)
        if best is None:
            return None
        if best == 0:
            return best, list(za)
        if best == L:
            return best, list(zb)
        return best, self._series_state(step.krylov(), best)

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
        """Apply every jump enabled at this instant (reference_events.firing)."""
        n = self.n
        xi = z[self.i_xi:self.i_xi + 2 * self.K]
        for k, l in ev.firing(self.pairs, xi, self.tol):
            pr = self.pairs[k]
            before = list(z)
            u = ev.kick_sign(l) * pr["alpha"][l - 1]
            col = pr["input"]
            for i in range(n):
                z[i] = z[i] + u * self.B[i][col]
            z[self._ix(k, l)] = mpf(0)
            spikes.append(ev.spike_record(t, k, l, u, before[:n], list(z[:n]),
                                          self._pots(before), self._pots(z)))

    def _pots(self, z):
        return [[z[self._ix(k, 1)], z[self._ix(k, 2)]] for k in range(self.K)]


class _GridStep:
    """One grid step [0, L] of a flow piece, as reference_events.first_event reads
    it: values at the ends from the states, inside from the Krylov series, and
    the float bounds |r M^j| expm(|M| L) |z| with their margins."""

    def __init__(self, sim, pat, za, zb, L):
        self.sim, self.za, self.zb, self.L = sim, za, zb, L
        self.wb = _fmatvec(pat.Psi, [abs(float(a)) for a in za])  # bounds |z(s)|
        self.pat = pat
        self._kry = None
        self._coef = {}

    def krylov(self):
        if self._kry is None:
            self._kry = self.sim._krylov(self.pat, self.za, self.L)
        return self._kry

    def val(self, F, m, s):
        c = F.c if m == 0 else 0
        if s == 0:
            if m == 0:  # the event function's sparsity: most rows are one potential
                return _fdot([F.r[j] for j in F.nz], [self.za[j] for j in F.nz]) - c, 0
            return _fdot(F.rows[m], self.za), 0
        if s == self.L and m < 2:
            return _fdot(F.rows[m], self.zb) - c, 0
        return self.sim._poly(self._coeffs(F, m), s) - c, 0

    def _coeffs(self, F, m):
        key = (id(F), m)
        b = self._coef.get(key)
        if b is None:
            b = self._coef[key] = self.sim._coeffs(self.krylov(), F.r, m)
        return b

    def bound(self, F, m):
        B = math.fsum(a * b for a, b in zip(F.abs_rows[m - 1], self.wb))
        return mpf(B * (1 + 1e-9) + 1e-300)

    def root(self, F, m, lo, hi):
        c = F.c if m == 0 else 0
        b, db = self._coeffs(F, m), self._coeffs(F, m + 1)
        poly = self.sim._poly
        return ev.root(lambda s: poly(b, s) - c, lambda s: poly(db, s), lo, hi)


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
