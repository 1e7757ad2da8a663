"""Independent high-precision reference for diagonalisable plants (modal mpmath oracle).

A second oracle, independent of neurospike, with a flow independent of
``reference.py``'s: independent flows, shared event rules (reference_events.py:
input parsing, the firing rule, the certification tree and the root).  It does
not use numpy.  It simulates the same hybrid closed loop
(plant x' = A x, outputs y = C x, K neuron pairs with leaky potentials and
threshold jumps), without disturbance or noise signals, for plants whose A is
diagonalisable.  Its cost does not depend on the stiffness of A: there is no
time grid, the flow is evaluated in closed form.

How it works
------------
* Modes.  A = V diag(lambda) V^-1 is computed once with ``mpmath.eig`` at
  dps + 20 digits; the residual ||A V - V diag(lambda)|| and the condition
  number ||V|| ||V^-1|| are checked (ValueError for a defective or
  ill-conditioned A).  The state is kept in modal coordinates z = V^-1 x
  (complex); a kick -/+ alpha B[:, i] is the kick -/+ alpha V^-1 B[:, i].
* Closed-form flow.  Between events z_j(s) = z_j e^{lambda_j s}, so a watched
  output is y_o(s) = sum_j c_j e^{lambda_j s}, c_j = (C V)_oj z_j.  With the
  sign sigma_o of y_o fixed, the driven potential (neuron 1 if sigma_o = +1,
  neuron 2 if -1) is
      xi(s) = e^{-mu s} (xi0 - sum_j d_j) + sum_j d_j e^{lambda_j s},
      d_j = sigma_o c_j / (lambda_j + mu),
  (a resonant mode, lambda_j + mu = 0 to working precision, contributes
  sigma_o c_j s e^{-mu s} instead; a nearly resonant one, whose cancellation
  would cost more than a quarter of the digits, is rejected with ValueError),
  and an undriven one is xi0 e^{-mu s}.  Every event function -- a potential
  minus its threshold, or -sigma_o y_o for a sign change -- is therefore an
  exponential sum f(s) = Re sum_t a_t s^{k_t} e^{b_t s}, k_t in {0, 1}.
* Event detection that cannot miss events.  The piece [t_k, t_final] is walked
  with an adaptive step: a step [a, b] that cannot be certified is halved, a
  certified step without event doubles the next one (a geometric walk, which
  resolves the e^{-1e6 s} transients just after a kick in a few dozen steps;
  the number of steps grows like the logarithm of the eigenvalue spread).
  On [a, b] the bound
      sup |f^(m)| <= B_m = sum_t |a_t| |b_t^m s^k|' max(e^{Re b_t a}, e^{Re b_t b})
  (|b_t|^m for k = 0, |b_t|^m b + m |b_t|^{m-1} for k = 1) is rigorous, and the
  step is certified, as in reference.py, when one of
      (1) f(a) < 0 and |f(a)| > L B_1       -> f < 0 on the whole step,
      (2) |f'(a)| > L B_2                   -> f strictly monotone,
      (3) |f''(a)| > L B_3                  -> at most one interior extremum,
                                               located (root of f') and its
                                               value checked (tangential
                                               approaches to a threshold)
  holds (each with a margin for the rounding of the left-hand side).  The
  first zero in a certified step is unique in a monotone bracket and is found
  by safeguarded Newton/bisection to full precision.
* Jumps, simultaneity, signs: as in reference.py.  At an event instant every
  neuron whose potential is at/above its threshold (within 10^-(dps-10))
  fires, in pair order, neuron 1 before 2; x+ = x -/+ B[:, input] alpha,
  potential reset to 0.  The signs of the watched outputs are then recomputed
  from the post-jump state by the first non-zero time derivative
  y^(m)(0) = sum_j c_j lambda_j^m ("the sign just after the instant").

Public functions: :func:`reference_spikes` (spike list) and
:func:`reference_simulate` (spikes with states and potentials around each
jump, plus the final state), with the signatures of reference.py minus the
signals E, v, w and the grid factor hfac.
"""

import mpmath
from mpmath import mp, mpc, mpf

import reference_events as ev
from reference_events import TH as _TH
from reference_events import Y as _Y

__all__ = ["reference_spikes", "reference_simulate"]


def _modes(A, dps):
    """(lambda, V, V^-1) of A as lists of mpc at the current precision.

    The decomposition is computed with 20 guard digits and checked; a
    defective or ill-conditioned A raises ValueError.
    """
    n = len(A)
    with mp.workdps(dps + 20):
        M = mpmath.matrix(A)
        try:
            E, ER = mpmath.eig(M)
        except Exception as exc:  # mpmath raises RuntimeError/ZeroDivisionError
            raise ValueError(f"reference_modal: eigen-decomposition failed ({exc})")
        lam = [mpc(e) for e in E]
        V = mpmath.matrix(n, n)
        for j in range(n):  # unit columns, so that cond(V) means something
            nrm = mpmath.sqrt(mpmath.fsum(abs(ER[i, j]) ** 2 for i in range(n)))
            if nrm == 0:
                raise ValueError("reference_modal: A is defective (zero eigenvector)")
            for i in range(n):
                V[i, j] = mpc(ER[i, j]) / nrm
        Vi = ev.checked_inverse(M, V, mpmath.diag(lam), dps, "reference_modal",
                                "A is defective or ill-conditioned for diagonalisation; "
                                "raise dps or use reference.py")
        I = mpmath.eye(n)
        if mpmath.mnorm(Vi * V - I, 1) > mpf(10) ** (-(dps + 5)):
            raise ValueError("reference_modal: inaccurate inverse of the eigenvector matrix")
        out = ([mpc(a) for a in lam],
               [[mpc(V[i, j]) for j in range(n)] for i in range(n)],
               [[mpc(Vi[i, j]) for j in range(n)] for i in range(n)])
    # round to the working precision
    return ([+a for a in out[0]], [[+a for a in r] for r in out[1]],
            [[+a for a in r] for r in out[2]])


class _Func:
    """Event function f(s) = Re sum_t a_t s^{k_t} e^{b_t s} (b_t from a table)."""

    __slots__ = ("kind", "tag", "c", "coef", "idx", "k", "acoef")

    def __init__(self, kind, tag, c, terms):
        self.kind, self.tag, self.c = kind, tag, c
        terms = [t for t in terms if t[0] != 0]
        self.coef = [t[0] for t in terms]
        self.idx = [t[1] for t in terms]
        self.k = [t[2] for t in terms]
        self.acoef = [abs(a) for a in self.coef]


class _Sim(ev.CoordinateLoop):
    name = "reference_modal"

    def __init__(self, problem, dps):
        self.problem = pb = problem
        self.A, self.B, self.C = pb.A, pb.B, pb.C
        self.n, self.m, self.p, self.K = pb.n, pb.m, pb.p, pb.K
        self.pairs, self.watched = pb.pairs, pb.watched
        n = self.n
        self.tol = mpf(10) ** (-(dps - 10))
        self.eps = mpf(10) ** (-(dps - 6))  # rounding margin of evaluated sums
        self.margin = 1 + mpf(10) ** (-(dps - 12))  # relative margin of the bounds

        lam, V, Vi = _modes(self.A, dps)
        self.lam, self.V, self.Vi = lam, V, Vi
        # outputs and kicks in modal coordinates
        self.W = [[mpmath.fsum(self.C[o][i] * V[i][j] for i in range(n))
                   for j in range(n)] for o in range(self.p)]
        self.Bm = [[mpmath.fsum(Vi[j][i] * self.B[i][col] for i in range(n))
                    for j in range(n)] for col in range(self.m)]
        # table of exponents: the modes, 0 (thresholds), -mu of every neuron
        self.expo = list(lam) + [mpc(0)]
        self.i_zero = n
        self.i_mu = {}
        for pr in self.pairs:
            for mu in pr["mu"]:
                if mu not in self.i_mu:
                    self.i_mu[mu] = len(self.expo)
                    self.expo.append(mpc(-mu))
        self.apow = [[abs(b) ** m for m in range(4)] for b in self.expo]
        self.pow = [[b ** m for m in range(4)] for b in self.expo]
        # resonance lambda_j + mu = 0: the s e^{-mu s} form, or rejection
        self.resonant = {}
        res_tol = mpf(10) ** (-(dps - 10))
        near_tol = mpf(10) ** (-(dps // 4))
        for mu in self.i_mu:
            for j, lj in enumerate(lam):
                gap = abs(lj + mu)
                scale = max(mpf(1), abs(mu), abs(lj))
                if gap <= res_tol * scale:
                    self.resonant[(mu, j)] = True
                elif gap < near_tol * scale:
                    raise ValueError(
                        f"reference_modal: eigenvalue {mpmath.nstr(lj, 8)} is nearly "
                        f"resonant with a leak -mu = {mpmath.nstr(-mu, 8)} "
                        f"(|lambda + mu| = {mpmath.nstr(gap, 3)}); raise dps")
        self._excache = {}
        self.stats = dict(steps=0, halvings=0, extremum_checks=0, sign_switches=0,
                          pieces=0, evaluations=0)

    # ------------------------------------------------------------ modal tools
    def state(self, z):
        return [mpmath.fsum(self.V[i][j] * z[j] for j in range(self.n)).real
                for i in range(self.n)]

    def _ex(self, s):
        """e^{b s} for every exponent of the table (small cache)."""
        e = self._excache.get(s)
        if e is None:
            if len(self._excache) > 16:
                self._excache.clear()
            e = self._excache[s] = [mpmath.exp(b * s) for b in self.expo]
        return e

    def _val(self, F, m, s, ex):
        """(f^(m)(s), bound of its rounding error)."""
        self.stats["evaluations"] += 1
        acc = mpc(0)
        mag = mpf(0)
        pw = self.pow
        for a, i, k in zip(F.coef, F.idx, F.k):
            if k == 0:
                g = pw[i][m]
            else:
                g = pw[i][m] * s + (m * pw[i][m - 1] if m else 0)
            term = a * g * ex[i]
            acc += term
            mag += abs(term)
        return acc.real, self.eps * mag

    def _bound(self, F, m, b, mx):
        """sup over [a, b] of |f^(m)| (mx[i] = max(|e^{b_i a}|, |e^{b_i b}|))."""
        acc = mpf(0)
        ap = self.apow
        for aa, i, k in zip(F.acoef, F.idx, F.k):
            if k == 0:
                g = ap[i][m]
            else:
                g = ap[i][m] * b + (m * ap[i][m - 1] if m else 0)
            acc += aa * g * mx[i]
        return acc * self.margin

    # ---------------------------------------------------------- the flow piece
    def piece(self, z, xi, sigma):
        """Event functions of the flow from (z, xi) with output signs sigma."""
        sig = dict(zip(self.watched, sigma))
        funcs = []
        n = self.n
        for kk, pr in enumerate(self.pairs):
            o = pr["output"]
            for l in (1, 2):
                mu, d = pr["mu"][l - 1], pr["delta"][l - 1]
                imu = self.i_mu[mu]
                x0 = xi[2 * kk + l - 1]
                terms = [(mpc(-d), self.i_zero, 0)]
                s = sig[o]
                if s == (1 if l == 1 else -1):  # driven: integrates s y_o = |y_o|
                    rest = mpc(x0)
                    for j in range(n):
                        cj = s * self.W[o][j] * z[j]
                        if (mu, j) in self.resonant:
                            terms.append((cj, imu, 1))
                        else:
                            dj = cj / (self.lam[j] + mu)
                            terms.append((dj, j, 0))
                            rest -= dj
                    terms.append((rest, imu, 0))
                else:
                    terms.append((mpc(x0), imu, 0))
                funcs.append(_Func(_TH, (kk, l), d, terms))
        for o in self.watched:
            s = sig[o]
            terms = [(-s * self.W[o][j] * z[j], j, 0) for j in range(n)]
            funcs.append(_Func(_Y, o, mpf(0), terms))
        return funcs

    def signs(self, z):
        """Sign of each watched output just after the current instant."""
        sigma = []
        for o in self.watched:
            c = [self.W[o][j] * z[j] for j in range(self.n)]
            sigma.append(ev.sign_after(self._derivatives(c), self.tol))
        return tuple(sigma)

    def _derivatives(self, c):
        """(y^(m)(0), scale) for m = 0 .. n of y(s) = Re sum_j c_j e^{lambda_j s}."""
        lp = [mpc(1)] * self.n
        for _ in range(self.n + 1):
            terms = [cj * p for cj, p in zip(c, lp)]
            yield mpmath.fsum(terms).real, mpmath.fsum(abs(t) for t in terms)
            lp = [p * lj for p, lj in zip(lp, self.lam)]

    # -------------------------------------------------------- event detection
    def walk(self, funcs, S):
        """First event of the piece in [0, S]: its offset s, or None."""
        L0 = min(S, 1 / (max(abs(b) for b in self.expo) + 1))
        return ev.walk(lambda a, b: ev.first_event(_Step(self, a, b), funcs, a, b,
                                                   self.tol, self.stats),
                       S, L0, self.stats, "reference_modal")

    def advance(self, z, funcs, s):
        """State (z, xi) at offset s of the piece."""
        ez = [mpmath.exp(lj * s) for lj in self.lam]
        ex = self._ex(s)
        zs = [zj * e for zj, e in zip(z, ez)]
        xi = [self._val(F, 0, s, ex)[0] + F.c for F in funcs if F.kind == _TH]
        return zs, xi


class _Step(ev.StepRoots):
    """The flow of one piece on the step [a, b], as reference_events.first_event reads it."""

    def __init__(self, sim, a, b):
        self.sim = sim
        ea, eb = sim._ex(a), sim._ex(b)
        self.b = b
        self.mx = [max(abs(u), abs(v)) for u, v in zip(ea, eb)]

    def val(self, F, m, s):
        return self.sim._val(F, m, s, self.sim._ex(s))

    def bound(self, F, m):
        return self.sim._bound(F, m, self.b, self.mx)


def reference_simulate(A, B, C, pairs, x0, t_final, *, xi0=None, max_spikes=None,
                       dps=40, t_start=0, timepts=()):
    """Reference simulation of a diagonalisable plant with mpmath (no grid).

    Parameters are those of :func:`reference_spikes`; ``t_start`` starts the
    run at that time (x0 and xi0 are the state there); ``timepts`` are times
    in [t_start, t_final] at which the closed-form flow is sampled.

    Returns a dict with ``spikes`` (list of dicts with keys time, pair, neuron,
    input, state_before, state_after, potentials_before, potentials_after; all
    numbers mpf), ``t_end``, ``final_state``, ``final_potentials``,
    ``eigenvalues`` (mpc) and ``stats`` (counts of walk steps, step halvings,
    interior-extremum checks, flow pieces, sign switches of the watched
    outputs and event-function evaluations), and ``samples``: (t, state,
    K x 2 potentials) at each of the sorted ``timepts`` up to t_end, the
    values after the jumps at a jump instant.

    Raises ValueError for a defective or ill-conditioned A, or a mode nearly
    (but not exactly) resonant with a leak (lambda_j + mu tiny).
    """
    if dps < 30:
        raise ValueError("dps must be >= 30")
    with mp.workdps(dps):
        pb = ev.Problem(A, B, C, pairs, x0, t_final, xi0, max_spikes, t_start)
        sim = _Sim(pb, dps)
        spikes = sim.run(timepts)
        return dict(spikes=spikes, t_end=sim.final_time,
                    final_state=sim.state(sim.final_z),
                    final_potentials=ev.potentials(sim.final_xi, sim.K),
                    eigenvalues=list(sim.lam), stats=sim.stats, samples=sim.samples)


def reference_spikes(A, B, C, pairs, x0, t_final, *, xi0=None, max_spikes=None,
                     dps=40):
    """Every spike in [0, t_final] as a list of (t: mpf, pair: int, neuron: int).

    A (diagonalisable), B, C: nested lists / arrays of floats.  pairs: list of
    dicts {"alpha": (a1, a2), "mu": (m1, m2), "delta": (d1, d2), "output": o,
    "input": i} (scalars allowed for both neurons).  x0: initial state; xi0:
    K x 2 initial potentials (default zeros).  max_spikes stops after that
    many spikes.  dps: decimal digits of the computation (>= 30).
    """
    res = reference_simulate(A, B, C, pairs, x0, t_final, xi0=xi0,
                             max_spikes=max_spikes, dps=dps)
    return [(s["time"], s["pair"], s["neuron"]) for s in res["spikes"]]
