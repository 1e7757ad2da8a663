"""Independent high-precision reference for every LTI plant (block mpmath oracle).

A third oracle, independent of neurospike and of the other oracles' flows:
independent flows, shared event rules (reference_events.py: input parsing,
the firing rule, the certification tree, the root, the walk).  It simulates
the hybrid closed loop of reference_modal.py (plant x' = A x, outputs
y = C x, K neuron pairs, no disturbance or noise) for any A: Jordan blocks
(the double integrator, nilpotent chains, repeated complex pairs) and
clusters of close eigenvalues included.  There is no time grid: the flow is
evaluated in closed form, so stiff plants cost no more than soft ones.

How it works
------------
* Blocks.  The complex Schur form A = Q R Q^H is computed with
  ``mpmath.schur`` at dps + 20 digits and reordered by Givens swaps so that
  each cluster of eigenvalues (single linkage: |lambda_i - lambda_j| <=
  ``cluster``, default 0.1 / max(1, t_final - t_start)) is contiguous; Sylvester
  equations, solved by substitution in the triangular blocks, decouple the
  clusters: A = V blockdiag(D_g) V^-1 with D_g upper triangular and V = Q Y,
  Y unit block upper triangular.  The residual and cond(V) are checked
  (ValueError when the clusters cannot be decoupled to the working precision).
  An exact Jordan block becomes one cluster: its computed eigenvalues differ by
  about 10^-(dps+20)/m, far below ``cluster``.
* Closed-form flow of a block (Putzer).  With the eigenvalues lambda_1..m of
  D_g (its diagonal), centre c = their mean and z_k = lambda_k - c,
      e^{D_g s} = e^{c s} sum_j r_{j+1}(s) P_j,   P_j = prod_{k<=j} (D_g - lambda_k I),
  where r_{j+1}(s) is the divided difference of z -> e^{z s} at z_1..z_{j+1}
  (Opitz: the first row of e^{Z s} for the bidiagonal Z with diagonal z and
  ones above it).  For a Jordan block z = 0 and r_{j+1} = s^j / j!: the
  closed forms t^k e^{lambda t}.  r and its derivatives (first row of
  Z^i e^{Z s}) are evaluated by their Taylor series, whose terms are bounded by
  s^j/j! (rho s)^l / l!, rho = max |z_k|, so the series is truncated below
  10^-(dps+8) of that scale.
* Potentials.  The driven potential is xi(s) = e^{-mu s} xi0 +
  sigma int_0^s e^{-mu (s - u)} y(u) du; for a block whose eigenvalues are
  farther than ``cluster`` from -mu the integral is
  (D_g + mu)^-1 (e^{D_g s} - e^{-mu s}) z_g (a triangular solve); a block
  resonant with the leak is integrated as the block [[-mu, sigma W_g], [0, D_g]]
  (upper triangular, one more eigenvalue in the cluster), so resonance and near
  resonance need no special case.  Every event function is then
  f(s) = Re sum_t beta_t e^{c_t s} r_{j_t}(s) over the blocks t.
* Rigorous bounds.  By the Hermite-Genocchi formula, for s >= 0,
      |d^i/ds^i r_{j+1}(s)| <= (1/j!) sum_k C(j,k) i!/(i-k)! rho^(i-k) s^(j-k) e^{s max Re z},
  so on a step [a, b]
      sup |f^(m)| <= sum_t |beta_t| sum_i C(m,i) |c_t|^(m-i) Q_{j,i}(b) max(e^{kappa_t a}, e^{kappa_t b}),
  kappa_t = Re c_t + max Re z.  These bounds feed the certification tree
  (1)-(3) of reference_events.py, walked adaptively as in reference_modal.py;
  for diagonalisable blocks of size one they are reference_modal.py's bounds.

Public functions: :func:`reference_spikes`, :func:`reference_simulate` (with
``timepts``: the closed-form state and potentials at given times), with the
signatures of reference_modal.py plus ``cluster``.
"""

from math import comb, factorial

import mpmath
from mpmath import mp, mpc, mpf

import reference_events as ev
from reference_events import TH as _TH
from reference_events import Y as _Y

__all__ = ["reference_spikes", "reference_simulate"]


# ------------------------------------------------------------- decomposition
def _clusters(lam, gap):
    """Cluster label of each eigenvalue (single linkage at distance gap)."""
    n = len(lam)
    label = list(range(n))

    def find(i):
        while label[i] != i:
            i = label[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if abs(lam[i] - lam[j]) <= gap:
                label[find(j)] = find(i)
    roots = []
    out = []
    for i in range(n):
        r = find(i)
        if r not in roots:
            roots.append(r)
        out.append(roots.index(r))
    return out


def _swap(R, Q, k):
    """Exchange the diagonal entries k, k+1 of the Schur form R (A = Q R Q^H)."""
    n = len(R)
    a, b, c = R[k][k], R[k][k + 1], R[k + 1][k + 1]
    v1, v2 = b, c - a  # eigenvector of [[a, b], [0, c]] for c
    nv = mpmath.sqrt(abs(v1) ** 2 + abs(v2) ** 2)
    g11, g21 = v1 / nv, v2 / nv
    g12, g22 = -mpmath.conj(g21), mpmath.conj(g11)
    for M in (R, Q):  # columns: M <- M G
        for i in range(n):
            x, y = M[i][k], M[i][k + 1]
            M[i][k], M[i][k + 1] = x * g11 + y * g21, x * g12 + y * g22
    for j in range(n):  # rows: R <- G^H R
        x, y = R[k][j], R[k + 1][j]
        R[k][j] = mpmath.conj(g11) * x + mpmath.conj(g21) * y
        R[k + 1][j] = mpmath.conj(g12) * x + mpmath.conj(g22) * y
    R[k + 1][k] = mpc(0)


def _tri_solve(U, lam, rhs):
    """x with (U - lam I) x = rhs, U upper triangular."""
    m = len(U)
    x = [mpc(0)] * m
    for i in range(m - 1, -1, -1):
        acc = rhs[i] - mpmath.fsum(U[i][k] * x[k] for k in range(i + 1, m))
        x[i] = acc / (U[i][i] - lam)
    return x


def _blocks(A, dps, gap):
    """(V, V^-1, [(start, end)], D) with A = V blockdiag(D[g0:g1, g0:g1]) V^-1.

    Computed with 20 guard digits and checked; ValueError if the clusters
    cannot be decoupled to the working precision.
    """
    n = len(A)
    with mp.workdps(dps + 20):
        M = mpmath.matrix(A)
        try:
            Qm, Rm = mpmath.schur(M)
        except Exception as exc:  # mpmath raises RuntimeError/ZeroDivisionError
            raise ValueError(f"reference_block: Schur decomposition failed ({exc})")
        R = [[mpc(Rm[i, j]) if j >= i else mpc(0) for j in range(n)] for i in range(n)]
        Q = [[mpc(Qm[i, j]) for j in range(n)] for i in range(n)]
        labels = _clusters([R[i][i] for i in range(n)], gap)
        # bubble each cluster into place, in order of first appearance
        for pos in range(n):
            want = min(labels[pos:])
            k = labels.index(want, pos)
            while k > pos:
                _swap(R, Q, k - 1)
                labels[k - 1], labels[k] = labels[k], labels[k - 1]
                k -= 1
        spans = []
        for i in range(n):
            if i == 0 or labels[i] != labels[i - 1]:
                spans.append([i, i + 1])
            else:
                spans[-1][1] = i + 1
        # Y: unit block upper triangular with R Y = Y D, D = blockdiag(R_gg)
        Y = [[mpc(1) if i == j else mpc(0) for j in range(n)] for i in range(n)]
        for jb, (j0, j1) in enumerate(spans):
            for ib in range(jb - 1, -1, -1):
                i0, i1 = spans[ib]
                Rii = [row[i0:i1] for row in R[i0:i1]]
                for c in range(j0, j1):
                    rhs = []
                    for r in range(i0, i1):
                        acc = -mpmath.fsum(R[r][k] * Y[k][c] for k in range(i1, j1))
                        acc += mpmath.fsum(Y[r][c2] * R[c2][c] for c2 in range(j0, c))
                        rhs.append(acc)
                    col = _tri_solve(Rii, R[c][c], rhs)
                    for r in range(i0, i1):
                        Y[r][c] = col[r - i0]
        D = [[R[i][j] if any(s0 <= i < s1 and s0 <= j < s1 for s0, s1 in spans) else mpc(0)
              for j in range(n)] for i in range(n)]
        Vm = mpmath.matrix(Q) * mpmath.matrix(Y)
        Vim = ev.checked_inverse(M, Vm, mpmath.matrix(D), dps, "reference_block",
                                 "clusters too close to decouple; raise cluster or dps")
        out = ([[mpc(Vm[i, j]) for j in range(n)] for i in range(n)],
               [[mpc(Vim[i, j]) for j in range(n)] for i in range(n)],
               [tuple(sp) for sp in spans], D)
    V, Vi, spans, D = out
    return ([[+a for a in r] for r in V], [[+a for a in r] for r in Vi], spans,
            [[+a for a in r] for r in D])


class _Block:
    """e^{T s} = e^{c s} sum_j r_{j+1}(s) P_j for an upper triangular T."""

    def __init__(self, T):
        m = len(T)
        if all(a.imag == 0 for row in T for a in row):  # real arithmetic is cheaper
            T = [[mpf(a.real) for a in row] for row in T]
        lam = [T[i][i] for i in range(m)]
        self.m = m
        self.c = mpmath.fsum(lam) / m
        self.z = [a - self.c for a in lam]
        self.rho = max(abs(a) for a in self.z)
        self.kappa = self.c.real + max(a.real for a in self.z)
        self.cpow = [self.c ** i for i in range(4)]
        P = [[[mpf(1) if i == j else mpf(0) for j in range(m)] for i in range(m)]]
        for k in range(m - 1):
            S = [[T[i][j] - (lam[k] if i == j else 0) for j in range(m)] for i in range(m)]
            P.append([[mpmath.fsum(P[-1][i][l] * S[l][j] for l in range(m)) for j in range(m)]
                      for i in range(m)])
        self.P = P
        self._cache = {}

    def rows(self, s, imax):
        """(e^{c s}, [first row of Z^i e^{Z s} for i = 0..imax])."""
        key = (s, imax)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        if len(self._cache) > 32:
            self._cache.clear()
        m, z = self.m, self.z
        if m == 1:  # a mode or a leak: e^{c s} alone
            out = (mpmath.exp(self.c * s), [[mpf(1)]] + [[mpf(0)]] * imax)
            self._cache[key] = out
            return out
        row = [mpf(0)] * m
        v = [mpf(1)] + [mpf(0)] * (m - 1)
        x = self.rho * abs(s)
        target = mpf(10) ** (-(mp.dps + 8))
        k = 0
        tail = mpf(1)
        while True:
            row = [a + b for a, b in zip(row, v)]
            k += 1
            if k >= m:
                # next excess power over the last index: tail <= x^l / l! (geometric past 2x)
                l = k - (m - 1)
                tail = tail * x / l if l > 0 else tail
                if x == 0 or (l > 2 * x and tail < target):
                    break
            v = [(v[j] * z[j] + (v[j - 1] if j else 0)) * s / k for j in range(m)]
        rows = [row]
        for _ in range(imax):
            r = rows[-1]
            rows.append([r[j] * z[j] + (r[j - 1] if j else 0) for j in range(m)])
        out = (mpmath.exp(self.c * s), rows)
        self._cache[key] = out
        return out

    def qpoly(self, j, m):
        """[(power, coefficient)]: sum_i C(m,i) |c|^(m-i) Q_{j,i}(b) as a polynomial in b."""
        key = ("q", j, m)
        hit = self._cache.get(key)
        if hit is None:
            ac = abs(self.c)
            terms = {}
            for i in range(m + 1):
                w = comb(m, i) * ac ** (m - i) / factorial(j)
                for k in range(min(i, j) + 1):
                    co = (w * comb(j, k) * factorial(i)
                          / factorial(i - k) * self.rho ** (i - k))
                    terms[j - k] = terms.get(j - k, 0) + co
            hit = self._cache[key] = [(p, co) for p, co in terms.items() if co]
        return hit


def _row_solve(U, lam, w):
    """u with u (U - lam I) = w, U upper triangular."""
    m = len(U)
    u = [mpc(0)] * m
    for j in range(m):
        u[j] = (w[j] - mpmath.fsum(u[i] * U[i][j] for i in range(j))) / (U[j][j] - lam)
    return u


def _dot(a, b):
    return mpmath.fsum(x * y for x, y in zip(a, b))


def _term(bi, j, a, b, scale=1):
    """(block, j, beta = scale a.b, magnitude scale |a|.|b| of its rounding)."""
    return (bi, j, scale * _dot(a, b), abs(scale) * mpmath.fsum(abs(x * y) for x, y in zip(a, b)))


def _rowmat(r, M):
    return [mpmath.fsum(r[i] * M[i][j] for i in range(len(r))) for j in range(len(M[0]))]


class _Func:
    """Event function f(s) = Re sum_t beta_t e^{c_t s} r_{j_t}(s) - c; a term is
    (block t, j_t, beta_t, the magnitude that the rounding of beta_t scales with)."""

    __slots__ = ("kind", "tag", "c", "terms")

    def __init__(self, kind, tag, c, terms):
        self.kind, self.tag, self.c = kind, tag, c
        self.terms = [t for t in terms if t[2] != 0 or t[3] != 0]


class _Sim(ev.CoordinateLoop):
    name = "reference_block"

    def __init__(self, problem, dps, cluster):
        self.problem = pb = problem
        self.n, self.K, self.pairs, self.watched = pb.n, pb.K, pb.pairs, pb.watched
        n = self.n
        self.tol = mpf(10) ** (-(dps - 10))
        self.eps = mpf(10) ** (-(dps - 6))  # rounding margin of evaluated sums
        self.margin = 1 + mpf(10) ** (-(dps - 12))  # relative margin of the bounds
        span = pb.t_final - pb.t_start
        gap = mpf(cluster) if cluster is not None else mpf("0.1") / max(1, span)
        self.V, self.Vi, self.spans, D = _blocks(pb.A, dps, gap)
        self.blocks = [_Block([row[g0:g1] for row in D[g0:g1]]) for g0, g1 in self.spans]
        G = len(self.blocks)
        W = [_rowmat(pb.C[o], self.V) for o in range(pb.p)]
        self.W = [[W[o][g0:g1] for g0, g1 in self.spans] for o in range(pb.p)]
        self.Bm = [[mpmath.fsum(self.Vi[j][i] * pb.B[i][col] for i in range(n)) for j in range(n)]
                   for col in range(pb.m)]
        # outputs: rows W_og P_j of each block
        self.yrows = {o: [[_rowmat(self.W[o][g], P) for P in self.blocks[g].P] for g in range(G)]
                      for o in self.watched}
        self.i_zero = len(self.blocks)
        self.blocks.append(_Block([[mpc(0)]]))
        self.i_mu, self.res, self.urows = {}, {}, {}
        for pr in self.pairs:
            for mu in pr["mu"]:
                if mu in self.i_mu:
                    continue
                self.i_mu[mu] = len(self.blocks)
                self.blocks.append(_Block([[mpc(-mu)]]))
                near = [g for g, (g0, g1) in enumerate(self.spans)
                        if min(abs(D[i][i] + mu) for i in range(g0, g1)) <= gap]
                if len(near) > 1:
                    raise ValueError(f"reference_block: the leak -mu = {mpmath.nstr(-mu, 8)} "
                                     f"is within {mpmath.nstr(gap, 3)} of two clusters")
                self.res[mu] = near[0] if near else None
                for o in self.watched:  # u_og = W_og (D_g + mu)^-1, times P_j
                    for g, blk in enumerate(self.blocks[:G]):
                        if g != self.res[mu]:
                            g0, g1 = self.spans[g]
                            T = [row[g0:g1] for row in D[g0:g1]]
                            u = _row_solve(T, -mu, self.W[o][g])
                            self.urows[(o, mu, g)] = [_rowmat(u, P) for P in blk.P]
        self.D = D
        self.aug = {}
        worst = max(b.rho for b in self.blocks[:G]) * span
        if worst > 4:
            raise ValueError(f"reference_block: a cluster is too wide for its series over "
                             f"the run (rho (t_final - t_start) = {mpmath.nstr(worst, 3)}); "
                             f"lower cluster")
        self.stats = dict(steps=0, halvings=0, extremum_checks=0, sign_switches=0,
                          pieces=0, evaluations=0)

    def _aug_block(self, g, mu, o, s):
        """Index of the block [[-mu, s W_og], [0, D_g]] of a leak resonant with cluster g."""
        key = (g, mu, o, s)
        if key not in self.aug:
            g0, g1 = self.spans[g]
            m = g1 - g0
            T = [[mpc(-mu)] + [s * a for a in self.W[o][g]]]
            T += [[mpc(0)] + self.D[i][g0:g1] for i in range(g0, g1)]
            if max(abs(T[i][i] - T[0][0]) for i in range(m + 1)) * (
                    self.problem.t_final - self.problem.t_start) > 4:
                raise ValueError("reference_block: a resonant cluster is too wide; lower cluster")
            self.aug[key] = len(self.blocks)
            self.blocks.append(_Block(T))
        return self.aug[key]

    # ------------------------------------------------------------ block tools
    def _zg(self, z, g):
        g0, g1 = self.spans[g]
        return z[g0:g1]

    def state(self, z):
        return [mpmath.fsum(self.V[i][j] * z[j] for j in range(self.n)).real
                for i in range(self.n)]

    def _val(self, F, m, s):
        """(f^(m)(s), bound of its rounding error)."""
        self.stats["evaluations"] += 1
        acc = mpc(0)
        mag = mpf(0)
        for bi, j, beta, bmag in F.terms:
            blk = self.blocks[bi]
            ecs, rows = blk.rows(s, m)
            cp = blk.cpow
            if len(cp) <= m:
                cp = blk.cpow = [blk.c ** i for i in range(m + 1)]
            d = mpmath.fsum(comb(m, i) * cp[m - i] * rows[i][j]
                            for i in range(m + 1)) if m else rows[0][j]
            g = ecs * d
            acc += beta * g
            mag += bmag * abs(g)
        return acc.real, self.eps * mag

    def _bound(self, F, m, b, emax):
        """sup over the step [a, b] of |f^(m)| (emax[t] = max e^{kappa_t s} at a and b)."""
        acc = mpf(0)
        for bi, j, beta, bmag in F.terms:
            q = mpmath.fsum(co * b ** p for p, co in self.blocks[bi].qpoly(j, m))
            acc += (abs(beta) + self.eps * bmag) * q * emax[bi]
        return acc * self.margin

    # ---------------------------------------------------------- the flow piece
    def _yterms(self, o, z, scale):
        return [_term(g, j, r, self._zg(z, g), scale)
                for g, rows in enumerate(self.yrows[o]) for j, r in enumerate(rows)]

    def piece(self, z, xi, sigma):
        """Event functions of the flow from (z, xi) with output signs sigma."""
        sig = dict(zip(self.watched, sigma))
        funcs = []
        for kk, pr in enumerate(self.pairs):
            o = pr["output"]
            for l in (1, 2):
                mu, d = pr["mu"][l - 1], pr["delta"][l - 1]
                x0 = xi[2 * kk + l - 1]
                terms = [(self.i_zero, 0, mpc(-d), abs(d))]
                s = sig[o]
                if s == (1 if l == 1 else -1):  # driven: integrates s y_o = |y_o|
                    rest, rmag = mpc(x0), abs(x0)
                    for g in range(len(self.spans)):
                        if g == self.res[mu]:
                            continue
                        zg = self._zg(z, g)
                        rows = self.urows[(o, mu, g)]
                        terms += [_term(g, j, r, zg, s) for j, r in enumerate(rows)]
                        _, _, b0, m0 = _term(g, 0, rows[0], zg, s)
                        rest, rmag = rest - b0, rmag + m0
                    gr = self.res[mu]
                    if gr is None:
                        terms.append((self.i_mu[mu], 0, rest, rmag))
                    else:
                        bi = self._aug_block(gr, mu, o, s)
                        w = [rest] + list(self._zg(z, gr))
                        terms += [_term(bi, j, P[0], w) for j, P in enumerate(self.blocks[bi].P)]
                else:
                    terms.append((self.i_mu[mu], 0, mpc(x0), abs(x0)))
                funcs.append(_Func(_TH, (kk, l), d, terms))
        for o in self.watched:
            funcs.append(_Func(_Y, o, mpf(0), self._yterms(o, z, -sig[o])))
        return funcs

    def signs(self, z):
        """Sign of each watched output just after the current instant."""
        out = []
        for o in self.watched:
            F = _Func(_Y, o, mpf(0), self._yterms(o, z, 1))
            derivs = ((v, e / self.eps) for v, e in (self._val(F, m, mpf(0))
                                                      for m in range(self.n + 1)))
            out.append(ev.sign_after(derivs, self.tol))
        return tuple(out)

    def walk(self, funcs, S):
        """First event of the piece in [0, S]: its offset s, or None."""
        L0 = min(S, 1 / (max(abs(b.c) + b.rho for b in self.blocks) + 1))
        return ev.walk(lambda a, b: ev.first_event(_Step(self, a, b), funcs, a, b,
                                                   self.tol, self.stats),
                       S, L0, self.stats, "reference_block")

    def advance(self, z, funcs, s):
        """State (z, xi) at offset s of the piece."""
        zs = []
        for g, blk in enumerate(self.blocks[:len(self.spans)]):
            zg = self._zg(z, g)
            ecs, rows = blk.rows(s, 0)
            acc = [mpc(0)] * blk.m
            for j, P in enumerate(blk.P):
                Pz = [_dot(P[i], zg) for i in range(blk.m)]
                acc = [a + rows[0][j] * b for a, b in zip(acc, Pz)]
            zs += [ecs * a for a in acc]
        xi = [self._val(F, 0, s)[0] + F.c for F in funcs if F.kind == _TH]
        return zs, xi


class _Step(ev.StepRoots):
    """The flow of one piece on the step [a, b], as reference_events.first_event reads it."""

    def __init__(self, sim, a, b):
        self.sim, self.b = sim, b
        self.emax = [max(mpmath.exp(blk.kappa * a), mpmath.exp(blk.kappa * b))
                     for blk in sim.blocks]

    def val(self, F, m, s):
        return self.sim._val(F, m, s)

    def bound(self, F, m):
        return self.sim._bound(F, m, self.b, self.emax)


def reference_simulate(A, B, C, pairs, x0, t_final, *, xi0=None, max_spikes=None,
                       dps=40, t_start=0, timepts=(), cluster=None):
    """Reference simulation of any LTI plant with mpmath (no grid).

    Parameters are those of :func:`reference_spikes`; ``t_start`` starts the
    run at that time (x0 and xi0 are the state there); ``timepts`` are times
    in [t_start, t_final] at which the closed-form flow is sampled.

    Returns a dict with ``spikes`` (list of dicts with keys time, pair, neuron,
    input, state_before, state_after, potentials_before, potentials_after; all
    numbers mpf), ``t_end``, ``final_state``, ``final_potentials``,
    ``blocks`` (the eigenvalues of each cluster, mpc), ``stats`` (counts of
    walk steps, step halvings, interior-extremum checks, flow pieces, sign
    switches and event-function evaluations) and ``samples``: (t, state,
    K x 2 potentials) at each of the sorted ``timepts`` up to t_end, the
    values after the jumps at a jump instant.

    Raises ValueError when the clusters cannot be decoupled to the working
    precision (raise ``cluster`` or dps) or a cluster is too wide for the run.
    """
    if dps < 30:
        raise ValueError("dps must be >= 30")
    with mp.workdps(dps):
        pb = ev.Problem(A, B, C, pairs, x0, t_final, xi0, max_spikes, t_start)
        sim = _Sim(pb, dps, cluster)
        spikes = sim.run(timepts)
        return dict(spikes=spikes, t_end=sim.final_time,
                    final_state=sim.state(sim.final_z),
                    final_potentials=ev.potentials(sim.final_xi, sim.K),
                    blocks=[[sim.D[i][i] for i in range(g0, g1)] for g0, g1 in sim.spans],
                    stats=sim.stats, samples=sim.samples)


def reference_spikes(A, B, C, pairs, x0, t_final, *, xi0=None, max_spikes=None,
                     dps=40, cluster=None):
    """Every spike in [0, t_final] as a list of (t: mpf, pair: int, neuron: int).

    A (any real square matrix), B, C: nested lists / arrays of floats.  pairs:
    list of dicts {"alpha": (a1, a2), "mu": (m1, m2), "delta": (d1, d2),
    "output": o, "input": i} (scalars allowed for both neurons).  x0: initial
    state; xi0: K x 2 initial potentials (default zeros).  max_spikes stops
    after that many spikes.  dps: decimal digits of the computation (>= 30).
    cluster: eigenvalues closer than this share a block (default
    0.1 / max(1, t_final)).
    """
    res = reference_simulate(A, B, C, pairs, x0, t_final, xi0=xi0,
                             max_spikes=max_spikes, dps=dps, cluster=cluster)
    return [(s["time"], s["pair"], s["neuron"]) for s in res["spikes"]]
