"""Event rules shared by the mpmath oracles (reference.py, reference_modal.py,
reference_block.py): independent flows, shared event rules.

Each oracle computes the flow of the closed loop its own way (a grid of
mpmath.expm steps, closed-form modes, closed-form Schur blocks); what an
event *is* and how one is found without missing it is specified once, here:

* Input parsing: the plant (A, B, C), the neuron pairs, the initial state and
  potentials, the time span (:func:`parse_problem`).
* The firing rule (:func:`firing`, :func:`kick_sign`, :func:`spike_record`):
  at an event instant every neuron whose potential is at/above its threshold
  (within 10^-(dps-10)) fires, in pair order, neuron 1 before 2;
  x+ = x -/+ B[:, input] alpha (neuron 1 subtracts), potential reset to 0.
* The sign of a watched output just after an instant (:func:`sign_after`):
  the sign of its first time derivative that is not zero to working precision.
* The certification tree of a step (:func:`first_event`): every event function
  f (potential minus threshold, or -sigma_o y_o for a sign change) is either
  shown free of events on [a, b] or its first zero there is located inside a
  monotone bracket, from f(a), f'(a), f''(a), f'(b), f(b) and rigorous bounds
  B_m >= sup |f^(m)| on the step:
      (1) f(a) < 0 and |f(a)| > L B_1       -> f < 0 on the whole step,
      (2) |f'(a)| > L B_2                   -> f strictly monotone,
      (3) |f''(a)| > L B_3                  -> f' monotone, so at most one
                                               interior extremum, located and
                                               its value checked (tangential
                                               approaches to a threshold);
  otherwise the step is reported uncertified and the oracle splits it.
* The root (:func:`root`): safeguarded Newton/bisection in a sign-changing
  bracket, to full precision.
* For the grid-free oracles, the adaptive walk over a flow piece
  (:func:`walk`) and the loop of jumps and pieces (:func:`run_pieces`).

Because these rules are shared, agreement between two oracles checks their
flows, not these rules; the rules are checked against closed forms in
test_reference.py and test_reference_modal.py.
"""

import mpmath
from mpmath import mp, mpf

TH = 0  # event function kind: potential reaches its threshold
Y = 1  # event function kind: watched measured output changes sign
UNCERTIFIED = object()  # first_event could not certify the step: split it


# ------------------------------------------------------------- input parsing
def to_mpf(a):
    """An exact mpf of a float, int, string or mpf."""
    if isinstance(a, (str, mpmath.mpf, int)):
        return mpf(a)
    return mpf(float(a))


def matrix(X, name):
    """Nested list of mpf of a rectangular matrix (rows; a vector is a column)."""
    rows = [list(r) if hasattr(r, "__iter__") else [r] for r in X]
    out = [[to_mpf(a) for a in r] for r in rows]
    if not out or any(len(r) != len(out[0]) for r in out):
        raise ValueError(f"{name} must be a non-empty rectangular matrix")
    return out


def pair2(val):
    """(neuron 1, neuron 2) values of a neuron parameter (a scalar is both)."""
    if hasattr(val, "__iter__") and not isinstance(val, str):
        vals = list(val)
        if len(vals) != 2:
            raise ValueError("neuron parameters must be scalars or 2-tuples")
        return to_mpf(vals[0]), to_mpf(vals[1])
    return to_mpf(val), to_mpf(val)


class Problem:
    """A parsed closed loop: plant, pairs, initial values and time span (mpf).

    Attributes A, B, C (nested lists), n, m, p, pairs (dicts of alpha, mu,
    delta as 2-tuples, output, input), K, watched (sorted watched outputs),
    x0, xi0 (flat, 2K: pair k's neurons at 2k, 2k+1), t_start, t_final,
    max_spikes.
    """

    def __init__(self, A, B, C, pairs, x0, t_final, xi0=None, max_spikes=None, t_start=0):
        self.A = matrix(A, "A")
        self.B = matrix(B, "B")
        self.C = matrix(C, "C")
        n = len(self.A)
        if len(self.A[0]) != n or len(self.B) != n or len(self.C[0]) != n:
            raise ValueError("inconsistent plant dimensions")
        self.n, self.m, self.p = n, len(self.B[0]), len(self.C)
        self.pairs = []
        for pr in pairs:
            self.pairs.append(dict(alpha=pair2(pr["alpha"]), mu=pair2(pr["mu"]),
                                   delta=pair2(pr["delta"]),
                                   output=int(pr.get("output", 0)),
                                   input=int(pr.get("input", 0))))
        self.K = len(self.pairs)
        for pr in self.pairs:
            if not (0 <= pr["output"] < self.p and 0 <= pr["input"] < self.m):
                raise ValueError("pair output/input index out of range")
        self.watched = sorted({pr["output"] for pr in self.pairs})
        self.x0 = [to_mpf(a) for a in x0]
        if len(self.x0) != n:
            raise ValueError("x0 has the wrong length")
        if xi0 is None:
            self.xi0 = [mpf(0)] * (2 * self.K)
        else:
            self.xi0 = [to_mpf(a) for row in xi0 for a in row]
            if len(self.xi0) != 2 * self.K:
                raise ValueError("xi0 must be K x 2")
        self.t_final = to_mpf(t_final)
        self.t_start = to_mpf(t_start)
        if self.t_final < self.t_start:
            raise ValueError("t_final must be >= t_start")
        self.max_spikes = max_spikes


def checked_inverse(M, V, D, dps, name, what):
    """V^-1 of a basis with M = V D V^-1, refused (ValueError naming ``what``, the
    oracle's reason) unless cond(V) <= 10^((dps-10)/3) and the relative residual
    ||M V - V D|| / (max(||M||, 1) ||V||) <= 10^-(dps+5): the acceptance rule of the
    decompositions behind the grid-free flows."""
    try:
        Vi = mpmath.inverse(V)
    except ZeroDivisionError:
        raise ValueError(f"{name}: {what} (singular basis)")
    cond = mpmath.mnorm(V, 1) * mpmath.mnorm(Vi, 1)
    if not mpmath.isfinite(cond) or cond > mpf(10) ** ((dps - 10) // 3):
        raise ValueError(f"{name}: {what} (cond(V) = {mpmath.nstr(cond, 3)} at dps={dps})")
    res = mpmath.mnorm(M * V - V * D, 1) / (max(mpmath.mnorm(M, 1), mpf(1)) * mpmath.mnorm(V, 1))
    if res > mpf(10) ** (-(dps + 5)):
        raise ValueError(f"{name}: inaccurate decomposition (relative residual "
                         f"{mpmath.nstr(res, 3)})")
    return Vi


# ----------------------------------------------------------- the firing rule
def firing(pairs, xi, tol):
    """(k, l) of every neuron at/above its threshold, in firing order."""
    out = []
    for k, pr in enumerate(pairs):
        for l in (1, 2):
            d = pr["delta"][l - 1]
            if xi[2 * k + l - 1] - d >= -tol * max(1, abs(d)):
                out.append((k, l))
    return out


def kick_sign(l):
    """Neuron 1 of a pair pushes its input down, neuron 2 up."""
    return -1 if l == 1 else 1


def potentials(xi, K):
    """K x 2 nested list of a flat potential vector."""
    return [[xi[2 * k], xi[2 * k + 1]] for k in range(K)]


def spike_record(t, k, l, u, state_before, state_after, pots_before, pots_after):
    return dict(time=t, pair=k, neuron=l, input=u, state_before=state_before,
                state_after=state_after, potentials_before=pots_before,
                potentials_after=pots_after)


def sign_after(derivatives, tol):
    """Sign just after an instant from (value, scale) of y, y', y'', ...: the
    first one that is not zero to working precision (+1 if all are)."""
    for val, scale in derivatives:
        if abs(val) > tol * scale and val != 0:
            return 1 if val > 0 else -1
    return 1


# ------------------------------------------------------- root and certifying
def root(f, df, lo, hi):
    """Unique root of f on [lo, hi] (monotone there, sign change)."""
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
    fx, dfx = f(x), df(x)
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
        fx, dfx = f(x), df(x)
        if fx < 0:
            lo = x
        elif fx > 0:
            hi = x
        else:
            return x
    return x


def first_event(step, funcs, a, b, tol, stats):
    """First event in [a, b] (its time), None, or UNCERTIFIED.

    ``step`` is the oracle's view of its flow on this step: ``val(F, m, s)``
    gives (f^(m)(s), a bound of its rounding error) with f(s) = value - F.c
    for m = 0, ``bound(F, m)`` a rigorous bound of sup |f^(m)| on [a, b]
    (with its margins), and ``root(F, m, lo, hi)`` the zero of f^(m) in a
    sign-changing monotone bracket. ``F.kind`` is TH or Y, ``F.c`` the
    threshold (0 for an output).
    """
    L = b - a
    best = None
    for F in funcs:
        th = F.kind == TH
        f0, e0 = step.val(F, 0, a)
        B1 = step.bound(F, 1)
        if f0 < 0 and -f0 > L * B1 + e0:
            continue  # (1): f stays negative on the whole step
        ftol = tol * max(1, abs(F.c))
        if th and f0 >= -ftol:
            best = a  # potential at its threshold at the step start
            continue
        if not th and f0 + L * B1 + e0 <= ftol:
            continue  # output within tol of zero at most: no sign change
        cand = None
        d1, e1 = step.val(F, 1, a)
        B2 = step.bound(F, 2)
        if abs(d1) > L * B2 + e1:
            # (2): f strictly monotone on the step
            if d1 > 0:
                cand = _reach_increasing(step, F, a, b, ftol)
        else:
            d2, e2 = step.val(F, 2, a)
            B3 = step.bound(F, 3)
            if not abs(d2) > L * B3 + e2:
                return UNCERTIFIED
            # (3): f' strictly monotone, at most one interior extremum
            d1L = step.val(F, 1, b)[0]
            if d2 > 0:  # convex
                if d1L > 0:
                    lo = a
                    if d1 < 0:  # minimum inside, f decreasing before it
                        lo = step.root(F, 1, a, b)
                    cand = _reach_increasing(step, F, lo, b, ftol)
            else:  # concave
                if d1 > 0:
                    if d1L >= 0:
                        cand = _reach_increasing(step, F, a, b, ftol)
                    else:  # maximum inside: the tangential case
                        stats["extremum_checks"] += 1
                        smax = step.root(F, 1, a, b)
                        fmax = step.val(F, 0, smax)[0]
                        if fmax >= 0 and (th or fmax > ftol):
                            cand = step.root(F, 0, a, smax)
                        elif th and fmax >= -ftol:
                            cand = smax  # touching the threshold fires
        if cand is not None and (best is None or cand < best):
            best = cand
    return best


def _reach_increasing(step, F, lo, b, tol):
    """f increasing on [lo, b]: the time it reaches 0 (an output: tol), if it does."""
    fL = step.val(F, 0, b)[0]
    if F.kind == TH:
        if fL >= 0:
            return step.root(F, 0, lo, b)
        if fL >= -tol:
            return b
        return None
    if fL > tol:
        return step.root(F, 0, lo, b)
    return None


# ------------------------------------------- the walk of the grid-free oracles
def walk(check, S, L, stats, name):
    """First event offset in [0, S] of a flow piece, or None.

    ``check(a, b)`` is first_event on [a, b]. A step that cannot be certified
    is halved; a certified one without event doubles the next (a geometric
    walk: the e^{-1e6 s} transients just after a kick take a few dozen steps,
    and their number grows like the logarithm of the stiffness).
    """
    a = mpf(0)
    floor = S * mpf(2) ** -400 if S > 0 else mpf(0)
    halved = False
    while a < S:
        b = min(a + L, S)
        stats["steps"] += 1
        ev = check(a, b)
        if ev is UNCERTIFIED:
            stats["halvings"] += 1
            L = (b - a) / 2
            halved = True
            if L <= floor:
                raise RuntimeError(f"{name}: cannot certify a flow step at s={a}")
            continue
        if ev is not None:
            return ev
        # grow geometrically, but not right after a halving (it would fail again)
        L = (b - a) if halved else 2 * (b - a)
        halved = False
        a = b
    return None


class StepRoots:
    """The root of a step view from its own ``val``: Newton on f^(m) with f^(m+1)."""

    def root(self, F, m, lo, hi):
        return root(lambda s: self.val(F, m, s)[0], lambda s: self.val(F, m + 1, s)[0], lo, hi)


class CoordinateLoop:
    """The event loop and the jumps of an oracle whose state is z = Vi x, x = Re V z.

    A subclass sets problem, pairs, K, n, tol, V, Vi, Bm (the kick columns Vi B[:, i]),
    stats and a ``name``, and provides state, signs, piece, walk and advance
    (see :func:`run_pieces`).
    """

    def run(self, timepts=()):
        n, x0 = self.n, self.problem.x0
        self.z0 = [mpmath.fsum(self.Vi[j][i] * x0[i] for i in range(n)) for j in range(n)]
        spikes, self.final_time, self.final_z, self.final_xi, self.samples = \
            run_pieces(self, self.name, timepts)
        return spikes

    def jumps(self, t, z, xi, spikes):
        """Apply every jump enabled at this instant (:func:`firing`)."""
        for k, l in firing(self.pairs, xi, self.tol):
            pr = self.pairs[k]
            x_before, p_before = self.state(z), potentials(xi, self.K)
            u = kick_sign(l) * pr["alpha"][l - 1]
            kick = self.Bm[pr["input"]]
            for j in range(self.n):
                z[j] = z[j] + u * kick[j]
            xi[2 * k + l - 1] = mpf(0)
            spikes.append(spike_record(t, k, l, u, x_before, self.state(z), p_before,
                                       potentials(xi, self.K)))


def run_pieces(sim, name, timepts=()):
    """The event loop of a grid-free oracle: jumps at the current instant,
    then one flow piece to the next event, until t_final or max_spikes.

    ``sim`` provides: problem (a Problem), the initial modal state z and
    potentials xi, jumps(t, z, xi, spikes), signs(z), piece(z, xi, sigma) ->
    funcs, walk(funcs, S) -> offset or None, advance(z, funcs, s) -> (z, xi),
    state(z) -> x, and stats. Returns (spikes, t_end, z, xi, samples) where
    samples holds (t, x, K x 2 potentials) at each of ``timepts`` (sorted,
    within [t_start, t_final]) up to t_end; at a jump instant the values
    after it.
    """
    pb = sim.problem
    z, xi = sim.z0, list(pb.xi0)
    t, tf = pb.t_start, pb.t_final
    todo = sorted(to_mpf(a) for a in timepts)
    if todo and (todo[0] < t or todo[-1] > tf):
        raise ValueError("timepts must lie in [t_start, t_final]")
    samples = []
    spikes = []
    stalls = 0
    sigma_prev = None
    while True:
        nspk = len(spikes)
        sim.jumps(t, z, xi, spikes)
        if pb.max_spikes is not None and len(spikes) >= pb.max_spikes:
            del spikes[pb.max_spikes:]
            break
        if t >= tf:
            break
        sigma = sim.signs(z)
        if sigma_prev is not None and sigma != sigma_prev:
            sim.stats["sign_switches"] += 1
        sigma_prev = sigma
        sim.stats["pieces"] += 1
        funcs = sim.piece(z, xi, sigma)
        s = sim.walk(funcs, tf - t)
        if s is None:
            s = tf - t
        elif s == 0 and len(spikes) == nspk:
            stalls += 1
            if stalls > 5:
                raise RuntimeError(f"{name}: no progress at t={t}")
        else:
            stalls = 0
        while todo and todo[0] < t + s:  # samples inside this piece
            zs, xis = sim.advance(z, funcs, todo[0] - t)
            samples.append((todo.pop(0), sim.state(zs), potentials(xis, pb.K)))
        z, xi = sim.advance(z, funcs, s)
        t = min(t + s, tf)
    for tau in todo:  # at the end of the run (after its jumps)
        if tau <= t:
            samples.append((tau, sim.state(z), potentials(xi, pb.K)))
    return spikes, t, z, xi, samples
