"""Peer: clock-driven fixed-step loops (Euler, RK4), the classic spiking-network scheme.

One step of the full state (plant and potentials, max(0, y) evaluated at every stage), then a
neuron whose potential is >= its threshold at the grid point spikes there, the jumps are applied
and the potential reset. ``fixed_step_loop`` is the per-step Python loop a user writes (kept as
the definition and used to validate); ``fixed_step`` computes the very same grid values
vectorised: while the sign pattern of y is the same at every stage, one step is a fixed matrix
M, so a run of steps is the column [M z, M^2 z, ...] built by doubling, and the first grid point
where a stage changes sign or a potential reaches its threshold is found with one vectorised
search; that step is then taken the ordinary way (with max()).
"""

from __future__ import annotations

import math

import numpy as np

from .problems import ClosedLoop, Spikes


def _rk4_step(loop: ClosedLoop, z: np.ndarray, h: float) -> np.ndarray:
    k1 = loop.rhs(z)
    k2 = loop.rhs(z + 0.5 * h * k1)
    k3 = loop.rhs(z + 0.5 * h * k2)
    k4 = loop.rhs(z + h * k3)
    return z + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _euler_step(loop: ClosedLoop, z: np.ndarray, h: float) -> np.ndarray:
    return z + h * loop.rhs(z)


_STEPS = {"euler": _euler_step, "rk4": _rk4_step}


def fixed_step_loop(A, B, C, pairs, x0, t_end, *, scheme="rk4", dt=1e-3, xi0=None) -> Spikes:
    """The clock-driven loop exactly as a user writes it: one Python iteration per step."""
    loop = ClosedLoop(A, B, C, pairs)
    step = _STEPS[scheme]
    z = loop.initial(x0, xi0)
    spikes: list = []
    firing = z[loop.n :] >= loop.delta
    if firing.any():
        loop.fire(0.0, z, firing, spikes)
    for k in range(int(math.floor(t_end / dt + 1e-9))):
        z = step(loop, z, dt)
        firing = z[loop.n :] >= loop.delta
        if firing.any():
            loop.fire((k + 1) * dt, z, firing, spikes)
    return Spikes.from_list(spikes)


class _LinearStep:
    """One fixed step of a given sign pattern as matrices: grid map M and stage maps S_i."""

    def __init__(self, L: np.ndarray, scheme: str, h: float):
        I = np.eye(L.shape[0])
        if scheme == "euler":
            self.stages = [I]
            self.M = I + h * L
        else:
            S2 = I + 0.5 * h * L
            S3 = I + 0.5 * h * (L @ S2)
            S4 = I + h * (L @ S3)
            self.stages = [I, S2, S3, S4]
            self.M = I + (h / 6.0) * (L @ (I + 2.0 * S2 + 2.0 * S3 + S4))


def fixed_step(A, B, C, pairs, x0, t_end, *, scheme="rk4", dt=1e-3, xi0=None,
               loop: "ClosedLoop | None" = None) -> Spikes:
    """Same grid values as `fixed_step_loop`, vectorised over runs of steps (see module doc)."""
    loop = loop or ClosedLoop(A, B, C, pairs)
    n, nz = loop.n, loop.nz
    step = _STEPS[scheme]
    nsteps = int(math.floor(t_end / dt + 1e-9))
    z = loop.initial(x0, xi0)
    spikes: list = []
    firing = z[n:] >= loop.delta
    if firing.any():
        loop.fire(0.0, z, firing, spikes)
    Cw = loop.C[loop.watched]
    cache: dict = {}
    k = 0
    block = 64
    while k < nsteps:
        positive = tuple(bool(v >= 0) for v in loop.C @ z[:n])
        lin = cache.get(positive)
        if lin is None:
            lin = _LinearStep(loop.L(positive), scheme, dt)
            # Output rows seen at every stage, signed so that "consistent" means >= 0.
            sgn = np.where([positive[o] for o in loop.watched], 1.0, -1.0)
            lin.stage_out = np.vstack([(sgn[:, None] * Cw) @ S[:n] for S in lin.stages])
            cache[positive] = lin
        m = min(block, nsteps - k)
        Z = np.empty((m + 1, nz))
        Z[0] = z
        filled, P = 1, lin.M
        while filled < m + 1:  # Z[filled + i] = M^filled Z[i]
            cnt = min(filled, m + 1 - filled)
            Z[filled : filled + cnt] = Z[:cnt] @ P.T
            filled += cnt
            if filled < m + 1:
                P = P @ P
        # Step j (Z[j] -> Z[j+1]) is a step of this pattern iff every stage keeps its signs.
        bad = np.flatnonzero(((Z[:-1] @ lin.stage_out.T) < 0).any(axis=1))
        j_bad = int(bad[0]) if len(bad) else m
        crossed = np.flatnonzero((Z[1 : j_bad + 1, n:] >= loop.delta).any(axis=1))
        if len(crossed):
            j = int(crossed[0]) + 1
            k += j
            z = Z[j].copy()
            loop.fire(k * dt, z, z[n:] >= loop.delta, spikes)
            block = max(64, 2 * j)
        elif j_bad < m:
            # The step leaving Z[j_bad] changes sign inside: take it the ordinary way.
            k += j_bad + 1
            z = step(loop, Z[j_bad], dt)
            firing = z[n:] >= loop.delta
            if firing.any():
                loop.fire(k * dt, z, firing, spikes)
            block = max(64, 2 * j_bad)
        else:
            k += m
            z = Z[m].copy()
            block = min(2 * block, 1 << 22)
    return Spikes.from_list(spikes)


def validate_vectorisation(problem, horizon: float) -> None:
    """The vectorised fixed-step loops give the per-step loop's spikes (same grid points)."""
    for scheme in ("euler", "rk4"):
        a = fixed_step_loop(problem.A, problem.B, problem.C, problem.pairs, problem.x0, horizon, scheme=scheme, dt=1e-3)
        b = fixed_step(problem.A, problem.B, problem.C, problem.pairs, problem.x0, horizon, scheme=scheme, dt=1e-3)
        assert len(a) == len(b) and np.array_equal(a.pair, b.pair) and np.array_equal(a.neuron, b.neuron) \
            and np.allclose(a.time, b.time, rtol=0, atol=1e-9), \
            f"{problem.key}/{scheme}: vectorised fixed-step loop differs from the per-step loop"
