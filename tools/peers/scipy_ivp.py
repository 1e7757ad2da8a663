"""Peer: scipy.integrate.solve_ivp with terminal events, restarted after each event."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from .problems import ClosedLoop, Spikes


def simulate_solve_ivp(A, B, C, pairs, x0, t_end, *, method="DOP853", rtol=1e-8, atol=None, xi0=None,
                       max_restarts=10**6, loop: "ClosedLoop | None" = None) -> Spikes:
    """Event-driven simulation with scipy's solve_ivp: one call per flow interval.

    Terminal events: one per neuron (threshold crossing upwards) and one per watched output
    (sign switch away from its current side).  After each event the integrator is restarted
    from the event state; at a threshold event all neurons at their threshold fire in pair
    order and the jumps are applied before the restart.
    """
    loop = loop or ClosedLoop(A, B, C, pairs)
    n = loop.n
    if atol is None:
        atol = 1e-2 * rtol
    z = loop.initial(x0, xi0)
    spikes: list = []
    t = 0.0
    at_threshold = z[n:] >= loop.delta
    if at_threshold.any():
        loop.fire(0.0, z, at_threshold, spikes)
    positive = loop.sign_pattern(z)

    def threshold_event(j):
        def g(t, z):
            return z[n + j] - loop.delta[j]

        g.terminal = True
        g.direction = 1.0
        return g

    thresholds = [threshold_event(j) for j in range(2 * loop.K)]

    def sign_event(o, direction):
        row = loop.C[o]

        def g(t, z):
            return row @ z[:n]

        g.terminal = True
        g.direction = direction
        return g

    fire_tol = rtol * loop.delta

    def jac(L):
        return {"jac": lambda t, z: L} if method in ("LSODA", "Radau", "BDF") else {}

    for _ in range(max_restarts):
        if t >= t_end:
            break
        L = loop.L(positive)
        signs = [sign_event(o, -1.0 if positive[o] else 1.0) for o in loop.watched]
        sol = solve_ivp(lambda t, z, L=L: L @ z, (t, t_end), z, method=method, rtol=rtol, atol=atol,
                        events=thresholds + signs, dense_output=True, **jac(L))
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp({method}) failed at t={t}: {sol.message}")
        t = float(sol.t[-1])
        z = sol.y[:, -1].copy()
        hit = np.array([len(te) > 0 for te in sol.t_events])
        hit_threshold = hit[: 2 * loop.K]
        hit_sign = hit[2 * loop.K :]
        unseen = (z[n:] >= loop.delta) & ~hit_threshold
        if unseen.any():
            # The last step ran past a sign switch, where the flow of this sign pattern is no
            # longer the true one, and a potential that crossed its threshold before the switch
            # dipped below it again at the step's end, so solve_ivp saw no crossing.  Locate it
            # on the dense output (with scipy's own root-finder settings).
            tc, zc, hitc = _first_crossing(sol, n, loop.delta, unseen)
            if tc < t:
                t, z, hit_threshold = tc, zc, hitc
                hit_sign[:] = False
        if sol.status == 0 and not hit_threshold.any():
            break
        if hit_threshold.any():
            firing = hit_threshold | (z[n:] >= loop.delta - fire_tol)
            loop.fire(t, z, firing, spikes)
            positive = loop.sign_pattern(z)
        elif hit_sign.any():
            pos = list(positive)
            for i, o in enumerate(loop.watched):
                if hit_sign[i]:
                    pos[o] = not pos[o]
            positive = tuple(pos)
    else:
        raise RuntimeError(f"solve_ivp({method}, rtol={rtol}): more than {max_restarts} restarts")
    return Spikes.from_list(spikes)


def _first_crossing(sol, n: int, delta: np.ndarray, candidates: np.ndarray):
    """Earliest threshold crossing of the candidate neurons on solve_ivp's dense output:
    (t, z, neurons crossing then)."""
    from scipy.optimize import brentq

    eps = np.finfo(float).eps
    best_t, best_j = math.inf, []
    for j in np.flatnonzero(candidates):
        g = sol.y[n + j] - delta[j]
        i = int(np.flatnonzero(g >= 0)[0])
        if i == 0:
            tc = float(sol.t[0])
        else:
            tc = brentq(lambda s: sol.sol(s)[n + j] - delta[j], sol.t[i - 1], sol.t[i], xtol=4 * eps, rtol=4 * eps)
        if tc < best_t:
            best_t, best_j = tc, [j]
        elif tc == best_t:
            best_j.append(j)
    z = sol.sol(best_t).copy()
    hit = np.zeros(len(delta), dtype=bool)
    hit[best_j] = True
    return best_t, z, hit
