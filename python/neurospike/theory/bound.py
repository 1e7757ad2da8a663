r"""A global practical-stability bound for any plant and any pairs, with disturbance and noise.

Built on the analogue equivalent (:mod:`neurospike.theory.analog`, items 1-3 there):
``eta' = A_cl eta + G_xi xi + E r + E_d v - B K w`` with ``0 <= xi <= Delta``,
``r_k = -d_k |yt_k|`` (zero for symmetric pairs), a disturbance ``|v_c| <= V_c`` and noise
``|w_o| <= W_o``. These derivations are the project's own.

4. *Peak-to-peak bound.* For each row r of ``(x, y)`` with impulse response
   ``D_r delta(t) + h_r(t)``, ``h = C_out e^{A_cl t} B_in``:
   ``|r(t)| <= |z_r(t)| + R_r + Gamma_r Yt + sum_c ||h_{r,v_c}||_1 V_c + sum_o ||h_{r,w_o}||_1 W_o``,
   where ``z_r(t) = C_r e^{A_cl t}(eta_0 - eta_inf) + z_r(inf)`` is the exact response to
   ``eta_0`` and the constant Delta/2, ``R_r = sum_j Delta_j/2 (|D_rj| + ||h_rj||_1)`` bounds the
   response to ``xi - Delta/2``, and ``Gamma_{rl} = |d_l| ||h_{r, r_l}||_1``, ``Yt_l >= sup |yt_l|``.
   Each convolution from t = 0 is at most the L1 norm times the input's sup, so the signal terms
   hold for all t and not only in the limit.
5. *Asymmetric pairs: L1 small gain.* ``|yt_k| <= |y_k| + W_{o_k}``, so on the y rows
   ``Yt <= a + W + Gamma_y Yt``. If the spectral radius of ``Gamma_y >= 0`` is < 1 (proved by a
   vector ``p > 0`` with ``Gamma_y p < p``), ``(I - Gamma_y)^{-1} = sum Gamma_y^i >= 0`` and
   ``sup_{[0,T]} |yt| <= (I - Gamma_y)^{-1} (a + W)`` for every T (truncation; the loop is
   non-Zeno by 6). With limsup in place of sup this gives the ultimate bound; restarting the
   estimate every S time units gives a decaying transient bound.
6. *Dwell time.* ``xi_{kl}' <= -mu_{kl} xi_{kl} + Yt_k``, so a neuron needs at least
   ``tau = -ln(1 - mu Delta / Yt)/mu`` (``Delta / Yt`` if mu = 0; infinite if ``mu Delta >= Yt``)
   to charge from reset to threshold: consecutive spikes *of one neuron* are at least tau apart.

What is proved, and how it is computed
--------------------------------------
For every initial state and initial potentials (those at or above threshold fire at t = 0 and
the bound starts after them), if ``A_cl`` is Hurwitz and (asymmetric pairs) the small-gain test
passes: the transient bound for all t >= 0, the ultimate bound as a limsup, the per-neuron
dwell times. The **ultimate bound** is computed in Arb ball arithmetic (python-flint): the
loop's matrices from the exact doubles of the inputs, the L1 norms by
:func:`neurospike.theory.l1_modal.l1_enclosure`, ``eta_inf`` by a ball solve, the small-gain
test and ``(I - Gamma)^{-1}`` likewise; the double printed is rounded outwards, and
``certified_error`` encloses how far it lies above the bound from exact L1 norms
(``rigorous=True``). When Arb cannot isolate the eigenvalues of a decoupled block of ``A_cl``
(a repeated one within it), the same integrals of its floating-point modes are taken, or if it
is defective or ill-conditioned :mod:`neurospike.theory.l1`'s march, and the result says so (``rigorous=False``, "computed, with an error estimate"). The transient bound,
the uniform bound, the settling time and the dwell times are computed in floating point (from the
rigorous constants, a Lyapunov matrix and the free response mode by mode, :mod:`neurospike.theory.free`),
with rounding errors far below the 1e-9 relative tolerance of the checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from ..errors import InvalidInputError
from ..plant import as_plant
from ..signals import PiecewiseLinear
from .analog import AnalogEquivalent, analog_equivalent
from .arc_check import BoundCheck, check_run
from .free import envelope, free_response
from .l1 import dual_norms, l1_norms, lyapunov_certificate, p_norms
from . import l1_modal as lm

__all__ = ["PracticalBound", "practical_bound", "signal_bound"]

# Above this ||A_cl|| / beta the Arb enclosure is faster than the march (measured: equal near 50).
STIFF = 50.0


def signal_bound(signal, channels: int, name: str, t_end: float | None = None) -> np.ndarray:
    """Per-channel bound on ``|signal|``: from numbers (a scalar is broadcast) or a PiecewiseLinear.

    A piecewise-linear signal's sup is at a breakpoint (or at 0 / ``t_end``, when given: then
    only ``[0, t_end]`` counts).
    """
    if signal is None:
        return np.zeros(channels)
    if isinstance(signal, PiecewiseLinear):
        ts = signal.times
        if t_end is not None:
            ts = np.concatenate([[0.0, float(t_end)], ts[(ts >= 0) & (ts <= t_end)]])
        vals = np.abs(signal(ts)).max(axis=0)
        if signal.after == "zero" and t_end is None:
            vals = np.maximum(vals, 0.0)
    else:
        try:
            vals = np.asarray(signal, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidInputError(f"{name} must be numbers or a neurospike.PiecewiseLinear") from None
        if not np.all(np.isfinite(vals)) or np.any(vals < 0):
            raise InvalidInputError(f"{name} must be finite and >= 0, got {vals.tolist()}")
    if vals.size == 1:
        vals = np.repeat(vals, channels)
    if vals.size != channels:
        raise InvalidInputError(f"{name} needs {channels} channel(s), got {vals.size}")
    return vals.astype(float)


def _first_below(ok, t_hi: float) -> float:
    """The least t in [0, t_hi] with ok(t) (ok monotone, true at t_hi) to 1e-9 relative; t_hi if inf."""
    if not math.isfinite(t_hi) or ok(0.0):
        return 0.0 if ok(0.0) else t_hi
    lo, hi = 0.0, t_hi
    while hi - lo > 1e-9 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def _dwell_below(mu: float, delta: float, Y: float) -> float:
    """A double <= the dwell time of item 6, in Arb: tau grows with mu Delta / Y, and Y is an upper
    bound already (the certified rate bounds are 1 / tau, :mod:`neurospike.theory.rate`)."""
    fl = lm._flint()
    arb = fl.arb
    if not Y > 0:
        return math.inf
    with lm.precision(128):
        r = arb(mu) * arb(delta) / arb(Y)
        if r.lower() >= 1:
            return math.inf
        r_lo = arb(max(lm.lower(r), 0.0))  # tau(r) >= tau(r_lo)
        tau = arb(delta) / arb(Y) if mu == 0 else -(-r_lo).log1p() / arb(mu)
        return max(lm.lower(tau), 0.0)


def _dwell(mu: float, delta: float, Y: float) -> float:
    """Least time for a potential to charge 0 -> delta with xi' <= -mu xi + Y (module doc, 6)."""
    if not Y > 0:
        return math.inf
    r = mu * delta / Y
    if r >= 1:
        return math.inf
    return delta / Y if mu == 0 else -math.log1p(-r) / mu


@dataclass(frozen=True, eq=False)
class PracticalBound:
    """Global practical-stability bound from the analogue equivalent (module docstring).

    Attributes
    ----------
    covered : bool
        True when the bounds below are proved; ``reason`` says why not otherwise.
    hurwitz : bool
        ``A_cl`` is Hurwitz.
    spectral_abscissa : float
        Largest real part of the eigenvalues of ``A_cl``.
    small_gain : float
        Spectral radius of Gamma (0 for symmetric pairs); must be < 1.
    norm : str
        ``ultimate_inf`` bounds ``limsup |x|_inf = limsup max_i |x_i|``; ``ultimate`` is per state.
    ultimate, ultimate_output : ndarray (n,), (m,)
        ``limsup |x_i|`` and ``limsup |y_k|`` (``y = C x``, without the noise) bounds.
    rigorous : bool
        The ultimate bound is a rigorous enclosure (Arb); else computed in floating point.
    certified_error : float
        The ultimate bound is at most this much above the one from exact L1 norms (an
        enclosure when ``rigorous``, an estimate otherwise).
    disturbance_bound, noise_bound : ndarray
        The sups of ``|v_c|`` and ``|w_o|`` the bound was computed for (zeros: none).
    uniform : ndarray (n,) or None
        ``|x_i(t, j)| <= uniform[i]`` for all (t, j) after the firings at t = 0 (needs the
        initial state).
    decay_rate : float
        beta: the transient part decays at least like ``e^{-beta t}``.
    dwell_time, dwell_time_ultimate : ndarray (m, 2)
        Least gap between consecutive spikes of one neuron: for all t (needs the initial state)
        and eventually.
    settling_time : float
        After it, ``transient(t)_i <= ultimate_i + settle_rtol * ultimate_inf`` (needs the
        initial state).
    initial_firings : int
        Potentials at or above threshold at t = 0: they fire at once, and the bound holds
        from the state after them.
    """

    covered: bool
    reason: str
    hurwitz: bool
    spectral_abscissa: float
    small_gain: float
    norm: str
    method: str
    ultimate: np.ndarray
    ultimate_output: np.ndarray
    ultimate_inf: float
    rigorous: bool
    certified_error: float
    disturbance_bound: np.ndarray
    disturbance_matrix: Optional[np.ndarray]
    noise_bound: np.ndarray
    uniform: Optional[np.ndarray]
    decay_rate: float
    dwell_time: Optional[np.ndarray]
    dwell_time_ultimate: Optional[np.ndarray]
    settling_time: float
    settle_rtol: float
    initial_state: Optional[np.ndarray]
    initial_potentials: Optional[np.ndarray]
    initial_firings: int
    analog: AnalogEquivalent = field(repr=False)
    _parts: Optional[dict] = field(default=None, repr=False)

    def transient(self, t) -> np.ndarray:
        """Bound on ``|x_i(t, j)|`` at times ``t`` (any j past the firings at t = 0), shape (n, T)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = self.analog.A_cl.shape[0]
        if not self.covered:
            return np.full((n, t.size), math.inf)
        if self.initial_state is None:
            raise InvalidInputError("transient() needs the initial state: practical_bound(..., initial_state=x0)")
        q = self._parts
        assert q is not None  # set whenever the bound is covered with an initial state
        z = q["z_inf"][:n, None] + q["free"](t)
        return np.abs(z) + q["const"][:, None] + q["step"](t)

    def dwell_time_after(self, t0: float) -> np.ndarray:
        """Least gap (m, 2) between consecutive spikes of one neuron fired at t >= t0: item 6 with
        ``sup_{t >= t0} |yt_k| <= a_k + W_k + K_k e^{-beta t0} + (Gamma Y0)_k`` (needs the initial state)."""
        if self.initial_state is None or self._parts is None:
            raise InvalidInputError("dwell_time_after() needs the initial state: practical_bound(..., initial_state=x0)")
        return self._parts["dwell_after"](float(t0))

    def check(self, result, *, steady_from: float | None = None, spacing: float | None = None) -> BoundCheck:
        """Check a run of the same loop against this bound on its whole arc (see :func:`check_run`).

        The run's own initial state, potentials and signals are used: a new bound is computed
        if they differ from this one's, or if the run's signals exceed the sups assumed here (a
        run without a signal is within every bound on it).

        Raises
        ------
        ValueError
            If the run is of another plant or other pairs, or has no event log.
        """
        if tuple(result.pairs) != tuple(self.analog.pairs) or not all(
                np.array_equal(getattr(result.plant, k), getattr(self.analog.plant, k)) for k in "ABC"):
            raise InvalidInputError("the run is of another plant or other pairs than this bound")
        b = self
        p = self.analog.plant
        E = result.disturbance_matrix if result.disturbance is not None else None
        if result.disturbance is not None and E is None:
            E = p.B
        vrun = signal_bound(result.disturbance, 0 if E is None else E.shape[1], "disturbance", result.t_end)
        wrun = signal_bound(result.noise, p.noutputs, "noise", result.t_end)
        same_E = E is None or (
            E is not None and self.disturbance_matrix is not None and np.array_equal(E, self.disturbance_matrix)
            and bool(np.all(vrun <= self.disturbance_bound)))
        if (self.initial_state is None or not np.array_equal(result.initial_state, self.initial_state)
                or self.initial_potentials is None
                or not np.array_equal(result.initial_potentials, self.initial_potentials)
                or not same_E or not np.all(wrun <= self.noise_bound)):
            b = practical_bound(p, self.analog.pairs, result.initial_state, result.initial_potentials,
                                disturbance=vrun if E is not None else None, disturbance_matrix=E,
                                noise=wrun if result.noise is not None else None)
        return check_run(b, result, steady_from=steady_from, spacing=spacing)

    def __str__(self) -> str:
        if not self.covered:
            return f"practical bound: not covered ({self.reason})"
        lines = [f"practical bound ({self.method})",
                 f"  A_cl Hurwitz, spectral abscissa {self.spectral_abscissa:.4g}, decay rate >= {self.decay_rate:.4g}"]
        if self.small_gain > 0:
            lines.append(f"  asymmetric pairs: L1 small gain rho(Gamma) = {self.small_gain:.4g} < 1")
        if np.any(self.disturbance_bound) or np.any(self.noise_bound):
            lines.append("  for |v| <= " + ", ".join(f"{v:.4g}" for v in self.disturbance_bound)
                         + "; |w| <= " + ", ".join(f"{w:.4g}" for w in self.noise_bound))
        err = (f"rigorous enclosure, at most {self.certified_error:.2g} above the exact-L1 bound" if self.rigorous
               else f"computed in floating point, with an error estimate {self.certified_error:.2g}")
        lines.append(f"  ultimate bound limsup |x|_inf <= {self.ultimate_inf:.6g} ({err}); per state "
                     + ", ".join(f"{u:.4g}" for u in self.ultimate))
        if self.uniform is not None and self.dwell_time is not None:
            lines.append("  for all t: |x_i| <= " + ", ".join(f"{u:.4g}" for u in self.uniform)
                         + f"; within {self.settle_rtol:g} |x|_inf of ultimate after t = {self.settling_time:.4g}"
                         + " (computed)")
            lines.append("  dwell time per neuron (all t): " + ", ".join(f"{d:.4g}" for d in self.dwell_time.ravel()))
        if self.dwell_time_ultimate is not None:
            lines.append("  dwell time per neuron (eventually): "
                         + ", ".join(f"{d:.4g}" for d in self.dwell_time_ultimate.ravel()))
        return "\n".join(lines)


def _initial(eq: AnalogEquivalent, initial_state, initial_potentials):
    """(x0, xi0) as given, and (x, xi) after the firings at t = 0 (in pair order, as the engine)."""
    if initial_state is None:
        return None, None, None, None, 0
    n, m = eq.A_cl.shape[0], len(eq.pairs)
    x0 = np.asarray(initial_state, dtype=float).reshape(-1)
    if x0.shape != (n,) or not np.all(np.isfinite(x0)):
        raise InvalidInputError(f"initial_state must be {n} finite numbers, got {initial_state!r}")
    xi0 = np.zeros((m, 2)) if initial_potentials is None else np.asarray(initial_potentials, dtype=float).reshape(m, 2)
    if not np.all(np.isfinite(xi0) & (xi0 >= 0)):
        raise InvalidInputError(f"initial_potentials must be finite and >= 0, got {xi0.tolist()}")
    x, xi, fired = x0.copy(), xi0.copy(), 0
    B = eq.plant.B
    for k, p in enumerate(eq.pairs):
        for l in (0, 1):
            if xi[k, l] >= p.delta[l]:
                x = x + (-p.alpha[0] if l == 0 else p.alpha[1]) * B[:, p.input]
                xi[k, l] = 0.0
                fired += 1
    return x0, xi0, x, xi, fired


def _not_covered(eq, reason, abscissa, hurwitz, rho, x0, xi0, vbar, E, wbar, fired) -> PracticalBound:
    n, m = eq.A_cl.shape[0], len(eq.pairs)
    inf = np.full(n, math.inf)
    return PracticalBound(covered=False, reason=reason, hurwitz=hurwitz, spectral_abscissa=abscissa, small_gain=rho,
                          norm="inf", method="none", ultimate=inf, ultimate_output=np.full(m, math.inf),
                          ultimate_inf=math.inf, rigorous=False, certified_error=math.nan, disturbance_bound=vbar,
                          disturbance_matrix=E, noise_bound=wbar, uniform=None if x0 is None else inf,
                          decay_rate=0.0, dwell_time=None, dwell_time_ultimate=np.zeros((m, 2)),
                          settling_time=math.inf, settle_rtol=0.0, initial_state=x0, initial_potentials=xi0,
                          initial_firings=fired, analog=eq)


def _arb_loop(eq: AnalogEquivalent, E: np.ndarray):
    """The loop's matrices in Arb from the exact doubles of plant and pairs (analog, item 2)."""
    fl = lm._flint()
    arb = fl.arb
    p, pairs = eq.plant, eq.pairs
    A, B, C = lm.to_arb_mat(p.A), lm.to_arb_mat(p.B), lm.to_arb_mat(p.C)
    n, m = p.nstates, len(pairs)
    K = fl.arb_mat(p.ninputs, p.noutputs)
    F, M = fl.arb_mat(n, 2 * m), fl.arb_mat(n, 2 * m)
    for k, pr in enumerate(pairs):
        g = [arb(pr.alpha[l]) / arb(pr.delta[l]) for l in (0, 1)]
        K[pr.input, pr.output] += (g[0] + g[1]) / 2
        for r in range(n):
            b = B[r, pr.input]
            F[r, 2 * k], F[r, 2 * k + 1] = g[0] * b, -g[1] * b
            M[r, 2 * k], M[r, 2 * k + 1] = g[0] * arb(pr.mu[0]) * b, -g[1] * arb(pr.mu[1]) * b
    A_cl = A - B * K * C
    G = A_cl * F + M
    Cy = lm.to_arb_mat(eq.C_y)
    cols = [G, lm.to_arb_mat(eq.E)] + ([lm.to_arb_mat(E)] if E.shape[1] else []) + [B * K]
    Bin = fl.arb_mat([[c[r, j] for c in cols for j in range(c.ncols())] for r in range(n)])
    Cout = fl.arb_mat([[arb(1) if i == j else arb(0) for j in range(n)] for i in range(n)]
                      + [[Cy[i, j] for j in range(n)] for i in range(m)])
    D = Cout * F
    return A_cl, G, Bin, Cout, D


def _ultimate(eq, l1lo, l1hi, arbs, vbar, wbar, nq):
    """Ultimate bounds (hi, lo) in Arb from L1 brackets: module doc items 4-5. None if small gain fails."""
    fl = lm._flint()
    arb, arb_mat = fl.arb, fl.arb_mat
    A_cl, G, Bin, Cout, D = arbs
    n, m = eq.A_cl.shape[0], len(eq.pairs)
    rows = n + m
    half = arb_mat([[arb(d) / 2] for d in eq.delta])
    eta_inf = -A_cl.solve(G * half)
    z_inf = Cout * eta_inf + D * half
    dabs = [abs(arb(s)) for s in eq.sector]
    W = [arb(wbar[p.output]) for p in eq.pairs]
    out = []
    for L1, side in ((l1hi, upper_side), (l1lo, lower_side)):
        a, V = [], [[arb(0)] * m for _ in range(rows)]
        for r in range(rows):
            acc = side(abs(z_inf[r, 0]))
            for j in range(2 * m):
                acc += (side(abs(D[r, j])) + arb(L1[r, j])) * half[j, 0]
            for c in range(nq):
                acc += arb(L1[r, 3 * m + c]) * arb(vbar[c])
            for o in range(eq.plant.noutputs):
                acc += arb(L1[r, 3 * m + nq + o]) * arb(wbar[o])
            a.append(acc)
            for l in range(m):
                V[r][l] = arb(L1[r, 2 * m + l]) * dabs[l]
        Yt = [a[n + k] + W[k] for k in range(m)]
        rho = 0.0
        if not eq.symmetric:
            Gam = np.array([[_pick(V[n + k][l], side) for l in range(m)] for k in range(m)])
            rho = float(np.max(np.abs(np.linalg.eigvals(Gam))))
            if side is upper_side:
                if rho >= 1 or not _perron_ok(Gam):
                    return None, rho
            I_G = arb_mat([[arb(float(k == l)) - arb(Gam[k, l]) for l in range(m)] for k in range(m)])
            sol = I_G.solve(arb_mat([[side(y)] for y in Yt]))
            Yt = [side(sol[k, 0]) for k in range(m)]
        U = [a[r] + sum((V[r][l] * Yt[l] for l in range(m)), arb(0)) for r in range(rows)]
        out.append((U, a, V, Yt, rho))
    return out, out[0][4]


def upper_side(x):
    """The upper endpoint of a ball, as an exact ball (for the bound from above)."""
    return x.upper()


def lower_side(x):
    """The lower endpoint (>= 0 for the nonnegative quantities here) as an exact ball."""
    return x.lower().max(lm._flint().arb(0))


def _pick(x, side) -> float:
    return lm.upper(x) if side is upper_side else max(lm.lower(x), 0.0)


def _perron_ok(Gam: np.ndarray) -> bool:
    """rho(Gam) < 1 for Gam >= 0, proved: p = (I - Gam)^{-1} 1 > 0 with Gam p < p in Arb."""
    fl = lm._flint()
    m = Gam.shape[0]
    try:
        pv = np.linalg.solve(np.eye(m) - Gam, np.ones(m))
    except np.linalg.LinAlgError:
        return False
    if not np.all(pv > 0):
        return False
    for k in range(m):
        s = sum((fl.arb(Gam[k, l]) * fl.arb(pv[l]) for l in range(m)), fl.arb(0))
        if not s < fl.arb(pv[k]):
            return False
    return True


def practical_bound(plant, pairs, initial_state=None, initial_potentials=None, *, disturbance=None,
                    disturbance_matrix=None, noise=None, rtol: float = 1e-6, settle_rtol: float = 0.01,
                    rigorous: bool = True) -> PracticalBound:
    """Global practical-stability bounds of the spiking loop from its analogue equivalent.

    Parameters
    ----------
    plant : Plant or control model
    pairs : NeuronPair or sequence of NeuronPair
    initial_state : array_like (n,), optional
        Enables the transient bound, the uniform bound, the settling time and the dwell time
        for all t.
    initial_potentials : array_like (m, 2), optional
        Default zero. Potentials at or above threshold fire at t = 0 (as in the engine); the
        bounds start from the state after those firings.
    disturbance : float, array_like (channels,) or PiecewiseLinear, optional
        Bound on ``|v_c(t)|`` for the plant ``x' = A x + E v``, or the signal itself (its sup).
    disturbance_matrix : array_like (n, channels), optional
        E; defaults to B (as in :func:`neurospike.simulate`).
    noise : float, array_like (noutputs,) or PiecewiseLinear, optional
        Bound on ``|w_o(t)|`` for the measured ``y + w`` the neurons integrate, or the signal.
    rtol : float
        Relative accuracy of the L1 norms.
    settle_rtol : float
        ``settling_time`` is when the transient bound of every state is within
        ``settle_rtol * ultimate_inf`` of its ultimate bound.
    rigorous : bool
        Compute the L1 norms in Arb (default). False takes the floating-point march where it
        is faster (a design loop's inner evaluations): unless ``||A_cl|| > STIFF * beta``.

    Returns
    -------
    PracticalBound
        ``covered=False`` with the reason when A_cl is not Hurwitz or the asymmetric pairs fail
        the small-gain test.

    Raises
    ------
    ValueError
        On shapes, negative or non-finite bounds, or a disturbance matrix without a disturbance.

    Examples
    --------
    >>> import neurospike as ns
    >>> b = ns.theory.practical_bound(ns.Plant([[1.0]], [[1.0]], [[1.0]]),
    ...                               ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), initial_state=[20.0])
    >>> round(b.ultimate_inf, 6), b.covered, b.rigorous
    (0.9375, True, True)
    """
    plant = as_plant(plant)
    eq = analog_equivalent(plant, pairs)
    n, m = eq.A_cl.shape[0], len(eq.pairs)
    if disturbance is None:
        if disturbance_matrix is not None:
            raise InvalidInputError("disturbance_matrix given without a disturbance")
        E = np.zeros((n, 0))
    else:
        E = plant.B if disturbance_matrix is None else np.asarray(disturbance_matrix, dtype=float)
        if E.ndim == 1 and E.size == n:
            E = E.reshape(-1, 1)
        if E.ndim != 2 or E.shape[0] != n or not np.all(np.isfinite(E)):
            raise InvalidInputError(f"disturbance_matrix must be a finite matrix with {n} rows, got shape {E.shape}")
    vbar = signal_bound(disturbance, E.shape[1], "disturbance")
    wbar = signal_bound(noise, plant.noutputs, "noise")
    Eout = E if disturbance is not None else None
    x0, xi0, xs, xis, fired = _initial(eq, initial_state, initial_potentials)
    A = eq.A_cl
    abscissa = float(np.max(np.linalg.eigvals(A).real))
    args = (x0, xi0, vbar, Eout, wbar, fired)
    lyap = lyapunov_certificate(A)
    if lyap is None:
        why = (f"A_cl = A - B K C is not Hurwitz (spectral abscissa {abscissa:.6g})" if abscissa >= 0 else
               "A_cl is too close to instability for a Lyapunov matrix")
        return _not_covered(eq, why, abscissa, abscissa < 0, 0.0, *args)
    P, beta = lyap
    with lm.precision(128):
        arbs = _arb_loop(eq, E)
        # the march takes ~||A_cl|| / beta steps, the enclosure's cost does not grow with it
        stiff = float(np.linalg.norm(A, 2)) > STIFF * beta
        enc = lm.l1_enclosure(arbs[0], arbs[3], arbs[2], rtol=rtol, float_modes=True) if rigorous or stiff else None
        if enc is not None:
            lo, hi = enc.lo, enc.hi
        else:
            N = plant.B @ eq.K
            Cout = np.vstack([np.eye(n), eq.C_y])
            lo, hi = l1_norms(A, Cout, np.hstack([eq.G_xi, eq.E, E, N]), rtol=rtol, lyapunov=lyap)
        res, rho = _ultimate(eq, lo, hi, arbs, vbar, wbar, E.shape[1])
    if res is None:
        return _not_covered(eq, f"asymmetric pairs: the L1 small-gain test fails (rho(Gamma) = {rho:.4g} >= 1)",
                            abscissa, True, rho, *args)
    (U_a, a_a, V_a, Yt_a, _), (U_l, _, _, _, _) = res
    U = np.array([lm.upper(u) for u in U_a])
    U_lo = np.array([max(lm.lower(u), 0.0) for u in U_l])
    a_inf = np.array([lm.upper(x) for x in a_a])
    V = np.array([[lm.upper(v) for v in row] for row in V_a])
    Yt = np.array([lm.upper(y) for y in Yt_a])
    fl = lm._flint()
    err = max(lm.upper(fl.arb(float(u)) - fl.arb(float(v))) for u, v in zip(U[:n], U_lo[:n]))  # exact: doubles
    half = eq.delta / 2
    eta_inf = -np.linalg.solve(A, eq.G_xi @ half)
    Cout = np.vstack([np.eye(n), eq.C_y])
    z_inf = Cout @ eta_inf + np.vstack([eq.F, eq.C_y @ eq.F]) @ half
    mu = np.array([p.mu for p in eq.pairs], dtype=float)
    dl = eq.delta.reshape(m, 2)
    dwell_ult = np.array([[_dwell_below(mu[k, l], dl[k, l], Yt[k]) for l in (0, 1)] for k in range(m)])
    proved = enc is not None and enc.rigorous
    method = ("L1 peak-to-peak gain of the analogue equivalent (impulse-response integrals "
              + ("enclosed in Arb" if proved else "from a floating-point march" if enc is None
                 else "of floating-point modes") + ")")
    if not eq.symmetric:
        method += " + L1 small gain for the asymmetric part"
    if np.any(vbar) or np.any(wbar):
        method += " + disturbance and noise gains"
    common = dict(covered=True, reason="", hurwitz=True, spectral_abscissa=abscissa, small_gain=rho, norm="inf",
                  method=method, ultimate=U[:n], ultimate_output=U[n:], ultimate_inf=float(U[:n].max()),
                  rigorous=proved, certified_error=float(err), disturbance_bound=vbar,
                  disturbance_matrix=Eout, noise_bound=wbar, decay_rate=beta,
                  dwell_time_ultimate=dwell_ult, settle_rtol=settle_rtol, analog=eq, initial_firings=fired)
    if x0 is None:
        return PracticalBound(uniform=None, dwell_time=None, settling_time=math.inf, initial_state=None,
                              initial_potentials=None, **common)
    W = np.array([wbar[p.output] for p in eq.pairs])
    w0 = eq.eta(xs, xis) - eta_inf
    Kenv = dual_norms(Cout, np.linalg.inv(P)) * float(np.sqrt(max(w0 @ P @ w0, 0.0)))  # |C_r e^{At} w0| <= K_r e^{-bt}
    env = envelope(enc, Cout, w0, Kenv, beta)  # sup_{s >= t} |C_r e^{A s} w0| <= env(t)_r
    Minv = np.eye(m) if eq.symmetric else np.maximum(np.linalg.inv(np.eye(m) - V[n:]), 0.0)
    Y0 = Minv @ (a_inf[n:] + W + env(0.0)[n:])
    uniform = a_inf[:n] + env(0.0)[:n] + V[:n] @ Y0
    target = U[:n] + settle_rtol * U[:n].max()  # relative to |x|_inf: a state may have U_i ~ 0
    if eq.symmetric:  # no r: the transient part is the exact free response, decaying like e^{-beta t}
        steps_x, S = np.zeros((1, n)), math.inf
        with np.errstate(divide="ignore"):
            settle = float(np.max(np.maximum(np.log(Kenv[:n] / (target - U[:n])), 0.0))) / beta
        settle = _first_below(lambda t: bool(np.all(env(t)[:n] <= target - U[:n])), settle)
    else:
        steps_x, S, settle = _restart_steps(eq, P, beta, a_inf, a_inf[n:] + W, env, V, Y0, target, n)
    dwell = np.array([[_dwell(mu[k, l], dl[k, l], Y0[k]) for l in (0, 1)] for k in range(m)])

    def dwell_after(t0):
        Y = np.minimum(Y0, a_inf[n:] + W + env(t0)[n:] + V[n:] @ Y0)
        return np.array([[_dwell(mu[k, l], dl[k, l], Y[k]) for l in (0, 1)] for k in range(m)])

    def step(t):
        idx = np.minimum(np.floor(np.asarray(t) / S).astype(np.int64), len(steps_x) - 1)
        return steps_x[idx].T

    free = free_response(enc, A, w0)
    parts = {"z_inf": z_inf, "const": a_inf[:n] - np.abs(z_inf[:n]), "w0": w0, "step": step, "free": free,
             "P": P, "Kenv": Kenv, "steps": steps_x, "S": S, "dwell_after": dwell_after}
    return PracticalBound(uniform=uniform, dwell_time=dwell, settling_time=settle, initial_state=x0,
                          initial_potentials=xi0, _parts=parts, **common)


def _restart_steps(eq, P, beta, a_inf, a_y, env, V, Y0, target, n, max_restarts: int = 4000):
    """Decaying bound on the r-response of the x rows: ``steps[k]`` holds for t >= k S (module doc, 5).

    With ``Y_k >= sup_{t >= kS} |yt|``: ``Y_k <= A_k + Gamma Y_{k-1} + sum_{j<k-1} T q^{k-1-j} Y_j``
    (split the convolution at the restart points; ``T q^i`` bounds the kernel's tail beyond iS,
    ``q = e^{-beta S}``). A long S makes the tails small but restarts rarely; the S with the
    earliest settling time is kept.
    """
    m = len(eq.pairs)
    Tc = (dual_norms(np.vstack([np.eye(n), eq.C_y]), np.linalg.inv(P))[:, None]
          * p_norms(eq.E, P)[None, :] * np.abs(eq.sector) / beta)
    Gam, Ty = V[n:], Tc[n:]
    best = None
    for q in (0.5, 0.2, 0.1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6):
        S = -math.log(q) / beta
        Ys, acc = [Y0], np.zeros(m)
        steps = [V[:n] @ Y0]
        settle = 0.0 if np.all(a_inf[:n] + env(0.0)[:n] + steps[0] <= target) else math.inf
        for k in range(1, max_restarts):
            ek = env(k * S)
            Ak = a_y + ek[n:]
            Yk = np.minimum(Ys[-1], Ak + Gam @ Ys[-1] + Ty @ acc)
            steps.append(np.minimum(steps[-1], V[:n] @ Ys[-1] + Tc[:n] @ acc))
            acc = q * (acc + Ys[-1])
            Ys.append(Yk)
            if settle == math.inf and np.all(a_inf[:n] + ek[:n] + steps[-1] <= target):
                settle = k * S
            # Converged: later restarts would only lower the bound by rounding-level amounts, and
            # the last step stays valid for all later t.
            if np.allclose(Yk, Ys[-2], rtol=1e-10, atol=0) and ek.max() < 1e-10 * a_inf.max():
                break
        if best is None or settle < best[2]:
            best = (np.array(steps), S, settle)
    return best
