#!/usr/bin/env python3
"""Work-precision benchmark of neurospike against the tools a user would otherwise pick.

Issue 7.  The closed loop is the paper's hybrid system (a linear plant driven by
pairs of leaky integrate-and-fire neurons, see the README):

    x'        = A x                                   (flow)
    xi_{k,1}' = -mu_{k,1} xi_{k,1} + max(0,  y_{o_k}),   y = C x
    xi_{k,2}' = -mu_{k,2} xi_{k,2} + max(0, -y_{o_k})
    xi_{k,1} >= delta_{k,1}:  x+ = x - B[:, i_k] alpha_{k,1},  xi_{k,1}+ = 0   (jump)
    xi_{k,2} >= delta_{k,2}:  x+ = x + B[:, i_k] alpha_{k,2},  xi_{k,2}+ = 0

Every tool simulates the same problems over the same horizon (the first few hundred
spikes); its spike times are compared with an mpmath reference computed at run time
(``tests/python/reference.py``, 40 significant digits).  Tools:

* ``neurospike``   -- ``ns.simulate``.
* ``solve_ivp``    -- scipy.integrate.solve_ivp with RK45, DOP853 and LSODA, written as
  a careful user would: terminal events for every threshold (direction +1) and for
  every watched output's sign switch, a restart after each event, jumps applied
  between calls.  Between sign switches the right-hand side is the smooth linear
  field of the current sign pattern (max(0, y) replaced by y or 0), so no step ever
  integrates across the kink of max(0, y); the sign events only look for a crossing
  away from the current side, so a restart exactly on y = 0 does not re-trigger.
  Neurons at their threshold (within the integrator's tolerance rtol*delta) at an
  event instant fire together, in pair order (the contract's simultaneity rule).
* ``Euler`` / ``RK4`` -- clock-driven fixed-step loops, the classic spiking-network
  scheme: one step of the full state (plant and potentials, max(0, y) evaluated at
  every stage), then a neuron whose potential is >= its threshold at the grid point
  spikes there, the jumps are applied and the potential reset.  A per-step Python
  loop is what a user writes (``fixed_step_loop``, kept as the definition and used
  to validate); the timed version (``fixed_step``) computes the very same grid values
  vectorised with plain numpy: while the sign pattern of y is the same at every
  stage, one step is a fixed matrix M, so a run of steps is the column
  [M z, M^2 z, ...] built by doubling, and the first grid point where a stage changes
  sign or a potential reaches its threshold is found with one vectorised search; that
  step is then taken the ordinary way (with max()).  Same grid values as the loop up to
  rounding, some 50-100x faster at small dt (the full run measures and prints both).

Brian2 (the clock-driven spiking simulator on PyPI) is not included: its last release
for this Python (2.9.0 for 3.11; 2.10+ needs Python >= 3.12) does not import with the
installed numpy 2 (``numpy.ndarray.ptp`` is gone), so it cannot run side by side with
neurospike in one process here.  Where it runs it would express the loop only as a
clock-driven scheme (threshold tested on the grid) -- the same method as the Euler/RK4
loops above -- and only with the whole plant and all neurons in one NeuronGroup
(separate groups coupled by synapses or linked variables are integrated one after the
other within a step, which is a first-order splitting of the coupled flow).

Run ``python tools/bench_peers.py`` (full, < 10 min on 2 cores) or ``--quick`` (smoke
mode for CI, < 60 s, asserts correctness only).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

REPO = Path(__file__).resolve().parents[1]
REFERENCE_PATH = REPO / "tests" / "python" / "reference.py"
DEFAULT_FIGURE = REPO / "tools" / "out" / "work_precision.png"


# --------------------------------------------------------------------------- problems


@dataclasses.dataclass(frozen=True)
class Problem:
    """One closed loop: plant (A, B, C), neuron pairs, initial state and horizon."""

    key: str
    title: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    pairs: tuple  # dicts {"alpha": (a1, a2), "mu": (m1, m2), "delta": (d1, d2), "output", "input"}
    x0: np.ndarray
    t_final: float
    n_compare: int  # spikes compared with the reference in the full run
    n_compare_quick: int  # ... and in --quick

    @property
    def nstates(self) -> int:
        return self.A.shape[0]


def _pair(alpha, mu, delta, output=0, input=0) -> dict:
    def two(v):
        return (float(v), float(v)) if np.isscalar(v) else (float(v[0]), float(v[1]))

    return {"alpha": two(alpha), "mu": two(mu), "delta": two(delta), "output": int(output), "input": int(input)}


def _arr(a) -> np.ndarray:
    return np.array(a, dtype=float)


PROBLEMS: tuple[Problem, ...] = (
    # (1) The paper's numerical example (Section V): x' = x + u, alpha = mu = 0.5, Delta = 0.1.
    Problem(
        key="scalar",
        title="(1) scalar, paper example",
        A=_arr([[1.0]]),
        B=_arr([[1.0]]),
        C=_arr([[1.0]]),
        pairs=(_pair(0.5, 0.5, 0.1),),
        x0=_arr([20.0]),
        t_final=20.0,
        n_compare=300,
        n_compare_quick=200,
    ),
    # (2) Unstable oscillator (eigenvalues 0.1 +- 1i), one pair; y = x1 + x2 changes sign
    # during flows.  With u ~ -(alpha/delta) y the averaged loop is stable (gain > 0.2), so
    # the state settles into a spiking limit cycle of ultimate size ~ alpha.
    Problem(
        key="oscillator",
        title="(2) 2-state unstable oscillator",
        A=_arr([[0.1, 1.0], [-1.0, 0.1]]),
        B=_arr([[0.0], [1.0]]),
        C=_arr([[1.0, 1.0]]),
        pairs=(_pair(0.01, 0.05, 0.02),),
        x0=_arr([1.0, 0.0]),
        t_final=100.0,
        n_compare=300,
        n_compare_quick=200,
    ),
    # (3) 4-state MIMO plant: two coupled unstable oscillators, 2 inputs, 2 outputs, one
    # pair per channel, asymmetric neuron parameters.
    Problem(
        key="mimo",
        title="(3) 4-state MIMO, 2 pairs",
        A=_arr(
            [
                [0.05, 1.0, 0.0, 0.0],
                [-1.0, 0.05, 0.2, 0.0],
                [0.0, 0.0, 0.05, 1.5],
                [0.1, 0.0, -1.5, 0.05],
            ]
        ),
        B=_arr([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]),
        C=_arr([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.7]]),
        pairs=(
            _pair((0.02, 0.024), (0.2, 0.3), (0.002, 0.0024), output=0, input=0),
            _pair((0.03, 0.02), (0.1, 0.2), (0.0016, 0.002), output=1, input=1),
        ),
        x0=_arr([1.0, -0.5, 0.5, 1.0]),
        t_final=100.0,
        n_compare=300,
        n_compare_quick=200,
    ),
)


# --------------------------------------------------------------------------- spikes


@dataclasses.dataclass(frozen=True)
class Spikes:
    """A spike train: times, 0-based pair index, neuron (1 or 2)."""

    time: np.ndarray
    pair: np.ndarray
    neuron: np.ndarray

    def __len__(self) -> int:
        return len(self.time)

    @staticmethod
    def from_list(rows: Sequence[tuple]) -> "Spikes":
        if not rows:
            return Spikes(np.zeros(0), np.zeros(0, dtype=int), np.zeros(0, dtype=int))
        t, k, l = zip(*rows)
        return Spikes(np.array([float(v) for v in t]), np.array(k, dtype=int), np.array(l, dtype=int))

    def head(self, n: int) -> "Spikes":
        return Spikes(self.time[:n], self.pair[:n], self.neuron[:n])

    def until(self, t: float) -> "Spikes":
        m = self.time <= t
        return Spikes(self.time[m], self.pair[m], self.neuron[m])


class _Loop:
    """The closed loop in the form every peer needs: z = [x, xi_{0,1}, xi_{0,2}, xi_{1,1}, ...]."""

    def __init__(self, A, B, C, pairs):
        self.A, self.B, self.C = (np.asarray(M, dtype=float) for M in (A, B, C))
        self.n = self.A.shape[0]
        self.K = len(pairs)
        self.nz = self.n + 2 * self.K
        self.out = np.array([p["output"] for p in pairs], dtype=int)
        self.inp = np.array([p["input"] for p in pairs], dtype=int)
        self.mu = np.array([p["mu"] for p in pairs], dtype=float).ravel()  # neuron order k1, k2, ...
        self.delta = np.array([p["delta"] for p in pairs], dtype=float).ravel()
        alpha = np.array([p["alpha"] for p in pairs], dtype=float)
        # Column j of `kick` is the state jump of neuron j: -alpha1 B[:, i] or +alpha2 B[:, i].
        self.kick = np.zeros((self.n, 2 * self.K))
        for k in range(self.K):
            self.kick[:, 2 * k] = -alpha[k, 0] * self.B[:, self.inp[k]]
            self.kick[:, 2 * k + 1] = alpha[k, 1] * self.B[:, self.inp[k]]
        self.watched = np.unique(self.out)
        self._L_cache: dict = {}

    def initial(self, x0, xi0=None) -> np.ndarray:
        z = np.zeros(self.nz)
        z[: self.n] = np.asarray(x0, dtype=float)
        if xi0 is not None:
            z[self.n :] = np.asarray(xi0, dtype=float).ravel()
        return z

    def rhs(self, z: np.ndarray) -> np.ndarray:
        """The flow map with max(0, y), as written in the paper."""
        x = z[: self.n]
        y = self.C @ x
        yo = y[self.out]
        dz = np.empty(self.nz)
        dz[: self.n] = self.A @ x
        dz[self.n :: 2] = -self.mu[0::2] * z[self.n :: 2] + np.maximum(0.0, yo)
        dz[self.n + 1 :: 2] = -self.mu[1::2] * z[self.n + 1 :: 2] + np.maximum(0.0, -yo)
        return dz

    def L(self, positive: tuple) -> np.ndarray:
        """Linear flow matrix of one sign pattern (positive[o]: y_o > 0) -- max(0, y) resolved."""
        L = self._L_cache.get(positive)
        if L is None:
            n = self.n
            L = np.zeros((self.nz, self.nz))
            L[:n, :n] = self.A
            for k in range(self.K):
                L[n + 2 * k, n + 2 * k] = -self.mu[2 * k]
                L[n + 2 * k + 1, n + 2 * k + 1] = -self.mu[2 * k + 1]
                if positive[self.out[k]]:
                    L[n + 2 * k, :n] = self.C[self.out[k]]
                else:
                    L[n + 2 * k + 1, :n] = -self.C[self.out[k]]
            self._L_cache[positive] = L
        return L

    def sign_pattern(self, z: np.ndarray) -> tuple:
        """Side of zero of every output; y = 0 is resolved by the sign of y' (flow direction)."""
        x = z[: self.n]
        y = self.C @ x
        dy = self.C @ (self.A @ x)
        scale = np.abs(self.C) @ np.abs(x) + 1e-300
        pos = []
        for o in range(self.C.shape[0]):
            if abs(y[o]) > 1e-14 * scale[o]:
                pos.append(bool(y[o] > 0))
            else:
                pos.append(bool(dy[o] >= 0))
        return tuple(pos)

    def fire(self, t: float, z: np.ndarray, firing: np.ndarray, spikes: list) -> None:
        """Apply the jumps of the neurons in `firing` (bool per neuron) in pair order."""
        for j in np.flatnonzero(firing):
            z[: self.n] += self.kick[:, j]
            z[self.n + j] = 0.0
            spikes.append((t, j // 2, j % 2 + 1))


# --------------------------------------------------------------------------- peer: solve_ivp


def simulate_solve_ivp(A, B, C, pairs, x0, t_end, *, method="DOP853", rtol=1e-8, atol=None, xi0=None,
                       max_restarts=10**6, loop: "_Loop | None" = None) -> Spikes:
    """Event-driven simulation with scipy's solve_ivp: one call per flow interval.

    Terminal events: one per neuron (threshold crossing upwards) and one per watched output
    (sign switch away from its current side).  After each event the integrator is restarted
    from the event state; at a threshold event all neurons at their threshold fire in pair
    order and the jumps are applied before the restart.
    """
    loop = loop or _Loop(A, B, C, pairs)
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


# --------------------------------------------------------------------------- peer: fixed step


def _rk4_step(loop: _Loop, z: np.ndarray, h: float) -> np.ndarray:
    k1 = loop.rhs(z)
    k2 = loop.rhs(z + 0.5 * h * k1)
    k3 = loop.rhs(z + 0.5 * h * k2)
    k4 = loop.rhs(z + h * k3)
    return z + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _euler_step(loop: _Loop, z: np.ndarray, h: float) -> np.ndarray:
    return z + h * loop.rhs(z)


_STEPS = {"euler": _euler_step, "rk4": _rk4_step}


def fixed_step_loop(A, B, C, pairs, x0, t_end, *, scheme="rk4", dt=1e-3, xi0=None) -> Spikes:
    """The clock-driven loop exactly as a user writes it: one Python iteration per step."""
    loop = _Loop(A, B, C, pairs)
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
               loop: "_Loop | None" = None) -> Spikes:
    """Same grid values as `fixed_step_loop`, vectorised over runs of steps (see module doc)."""
    loop = loop or _Loop(A, B, C, pairs)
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


# --------------------------------------------------------------------------- neurospike


def neurospike_model(A, B, C, pairs) -> tuple:
    """The plant and pairs as neurospike objects (built once per problem, like the peers' _Loop)."""
    import neurospike as ns

    plant = ns.Plant(A, B, C)
    npairs = [ns.NeuronPair(p["alpha"], p["mu"], p["delta"], output=p["output"], input=p["input"]) for p in pairs]
    return plant, npairs


def simulate_neurospike(A, B, C, pairs, x0, t_end, *, xi0=None, model: tuple | None = None) -> Spikes:
    import neurospike as ns

    plant, npairs = model or neurospike_model(A, B, C, pairs)
    res = ns.simulate(plant, npairs, t_end, x0, initial_potentials=xi0)
    return Spikes(np.asarray(res.spikes.time, dtype=float), np.asarray(res.spikes.pair, dtype=int),
                  np.asarray(res.spikes.neuron, dtype=int))


# --------------------------------------------------------------------------- reference


def load_reference() -> Callable:
    if not REFERENCE_PATH.exists():
        raise FileNotFoundError(f"mpmath reference not found at {REFERENCE_PATH}")
    spec = importlib.util.spec_from_file_location("neurospike_reference", REFERENCE_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)
    spec.loader.exec_module(module)
    return module.reference_spikes


@dataclasses.dataclass(frozen=True)
class Reference:
    spikes: Spikes  # the compared spikes
    horizon: float  # every tool simulates [0, horizon]
    seconds: float  # time the reference took


def compute_reference(problem: Problem, n_compare: int, reference_spikes: Callable | None = None) -> Reference:
    """First `n_compare` true spikes; the horizon ends halfway to the next one."""
    if reference_spikes is None:
        reference_spikes = load_reference()
    t0 = time.perf_counter()
    rows = reference_spikes(problem.A, problem.B, problem.C, list(problem.pairs), problem.x0, problem.t_final,
                            max_spikes=n_compare + 1)
    seconds = time.perf_counter() - t0
    spikes = Spikes.from_list([(float(t), int(k), int(l)) for t, k, l in rows])
    if len(spikes) > n_compare:
        horizon = 0.5 * (spikes.time[n_compare - 1] + spikes.time[n_compare])
        spikes = spikes.head(n_compare)
    else:
        horizon = problem.t_final
    return Reference(spikes, float(horizon), seconds)


# --------------------------------------------------------------------------- comparison


@dataclasses.dataclass(frozen=True)
class Comparison:
    max_error: float  # max |t - t_ref| over matched spikes (nan if none matched)
    matched: int
    missed: int  # reference spikes without a partner
    extra: int  # tool spikes without a partner
    sequence_ok: bool  # identical (pair, neuron) sequence, nothing missed or extra


def compare(ref: Spikes, got: Spikes) -> Comparison:
    """Pair tool spikes with reference spikes, in time order.

    A tool spike is the partner of reference spike i when it has the same (pair, neuron)
    and lies closer to t_i than half the gap to the neighbouring reference spikes (so it
    cannot be taken for one of them).  Both trains are walked once; what is left unpaired
    counts as missed (reference) or extra (tool).
    """
    tr, tg = ref.time, got.time
    N, M = len(tr), len(tg)
    if N == 0:
        return Comparison(math.nan, 0, 0, M, M == 0)
    # Gaps to the neighbouring distinct instants (simultaneous spikes share one instant).
    instants = np.unique(tr)
    gaps = np.diff(instants)
    at = np.searchsorted(instants, tr)
    left = np.concatenate(([np.inf], gaps))[at]
    right = np.concatenate((gaps, [np.inf]))[at]
    window = 0.5 * np.minimum(left, right)
    i = j = matched = missed = extra = 0
    err = 0.0
    while i < N and j < M:
        d = tg[j] - tr[i]
        if abs(d) < window[i] and got.pair[j] == ref.pair[i] and got.neuron[j] == ref.neuron[i]:
            err = max(err, abs(d))
            matched += 1
            i += 1
            j += 1
        elif tg[j] < tr[i]:
            extra += 1
            j += 1
        else:
            missed += 1
            i += 1
    missed += N - i
    extra += M - j
    return Comparison(err if matched else math.nan, matched, missed, extra, missed == 0 and extra == 0)


# --------------------------------------------------------------------------- timing


def time_call(fn: Callable[[], Spikes], repeats: int, min_sample: float = 0.05) -> tuple[list, Spikes]:
    """Wall-time samples (seconds per call) of `repeats` samples; a sample of a fast call
    averages enough calls (timeit's autorange idea) to last at least `min_sample` seconds."""
    t0 = time.perf_counter()
    result = fn()
    first = time.perf_counter() - t0
    inner = 1 if first >= min_sample else int(min(10**5, math.ceil(min_sample / max(first, 1e-7))))
    samples = [first] if inner == 1 else []
    if first > 1.0:
        repeats = min(repeats, 3)  # long runs: three samples are enough for a median
    while len(samples) < repeats:
        t0 = time.perf_counter()
        for _ in range(inner):
            result = fn()
        samples.append((time.perf_counter() - t0) / inner)
    return samples, result


# --------------------------------------------------------------------------- settings


@dataclasses.dataclass(frozen=True)
class Setting:
    tool: str  # "neurospike", "RK45", "DOP853", "LSODA", "Euler", "RK4"
    label: str  # e.g. "rtol=1e-06"
    param: float  # rtol or dt (nan for neurospike)
    run: Callable[[Problem, float], Spikes]


def settings(quick: bool, horizon_by_problem: dict, step_budget: float) -> dict:
    """Tool settings per problem key."""
    rtols = [1e-6, 1e-10] if quick else [10.0**-e for e in range(3, 13)]
    dts = [1e-3, 1e-4] if quick else [10.0**-e for e in range(2, 7)]
    out = {}
    for problem in PROBLEMS:
        # Every tool's model (neurospike's Plant and NeuronPairs, the peers' matrices) is built
        # once per problem, outside the timed calls: a user defines the model once.
        model = neurospike_model(problem.A, problem.B, problem.C, problem.pairs)
        loop = _Loop(problem.A, problem.B, problem.C, problem.pairs)
        s = [Setting("neurospike", "", math.nan,
                     lambda p, T, m=model: simulate_neurospike(p.A, p.B, p.C, p.pairs, p.x0, T, model=m))]
        for method in ("RK45", "DOP853", "LSODA"):
            for rtol in rtols:
                s.append(Setting(method, f"rtol={rtol:.0e}", rtol,
                                 lambda p, T, m=method, r=rtol, lp=loop: simulate_solve_ivp(
                                     p.A, p.B, p.C, p.pairs, p.x0, T, method=m, rtol=r, loop=lp)))
        for scheme, name in (("euler", "Euler"), ("rk4", "RK4")):
            for dt in dts:
                if horizon_by_problem[problem.key] / dt > step_budget:
                    continue  # keeps the full run under 10 minutes; reported as skipped
                s.append(Setting(name, f"dt={dt:.0e}", dt,
                                 lambda p, T, sc=scheme, h=dt, lp=loop: fixed_step(p.A, p.B, p.C, p.pairs, p.x0, T,
                                                                                   scheme=sc, dt=h, loop=lp)))
        out[problem.key] = s
    return out


@dataclasses.dataclass(frozen=True)
class Row:
    problem: str
    tool: str
    label: str
    param: float
    seconds: float  # median wall time of one simulation of the horizon
    per_spike: float  # seconds / reference spikes in the horizon
    cmp: Comparison


# --------------------------------------------------------------------------- report


TOOL_ORDER = ("neurospike", "RK45", "DOP853", "LSODA", "Euler", "RK4")
COLOURS = {"neurospike": "black", "RK45": "tab:blue", "DOP853": "tab:orange", "LSODA": "tab:green",
           "Euler": "tab:red", "RK4": "tab:purple"}
MARKERS = {"neurospike": "*", "RK45": "o", "DOP853": "s", "LSODA": "^", "Euler": "v", "RK4": "D"}
ERROR_FLOOR = 1e-16  # errors below this (exact agreement) are drawn on it


def _fmt_time(s: float) -> str:
    if s < 1e-6:
        return f"{s * 1e9:.0f} ns"
    if s < 1e-3:
        return f"{s * 1e6:.1f} µs"
    if s < 1:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


METHOD_NOTE = (
    "Time per spike: median wall time of one simulation of the horizon (several repetitions, all tools "
    "in one process, neurospike timed before and after the peers) divided by the reference spikes in it; "
    "every tool's model (neurospike's Plant and NeuronPairs, the peers' matrices) is built once per "
    "problem, outside the timed calls. "
    "Error: max |t - t_ref| over the spikes paired with the mpmath reference (40 digits); a spike pairs "
    "with a reference spike of the same (pair, neuron) closer than half the gap to its neighbours; "
    "unpaired ones are missed/extra. solve_ivp: terminal threshold and output-sign events, restart after "
    "each event, atol = 1e-2 rtol. Euler/RK4: clock-driven, spike on the grid when the potential is >= its "
    "threshold, max(0, y) at every stage, computed vectorised with plain numpy (the per-step Python loop "
    "gives the same grid values). Brian2 is not included: its last release for Python "
    "3.11 (2.9.0) does not import with numpy 2, and it would add only another clock-driven scheme."
)


def markdown_table(rows: list[Row], refs: dict, skipped: dict, header: str = "") -> str:
    lines = [header, ""] if header else []
    for problem in PROBLEMS:
        ref = refs[problem.key]
        lines.append(f"**{problem.title}** — {len(ref.spikes)} reference spikes on [0, {ref.horizon:.4g}]")
        lines.append("")
        lines.append("| tool | setting | time / spike (median) | max spike-time error | missed | extra | sequence |")
        lines.append("|---|---|---:|---:|---:|---:|:---:|")
        for r in rows:
            if r.problem != problem.key:
                continue
            err = "—" if math.isnan(r.cmp.max_error) else f"{r.cmp.max_error:.1e}"
            lines.append(f"| {r.tool} | {r.label or '—'} | {_fmt_time(r.per_spike)} | {err} | {r.cmp.missed} | "
                         f"{r.cmp.extra} | {'yes' if r.cmp.sequence_ok else 'no'} |")
        if skipped.get(problem.key):
            lines.append("")
            lines.append(f"Skipped (more than the step budget): {', '.join(skipped[problem.key])}.")
        lines.append("")
    return "\n".join(lines)


def save_figure(rows: list[Row], refs: dict, path: Path, note: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(1, len(PROBLEMS), figsize=(5.2 * len(PROBLEMS), 4.8), constrained_layout=True)
    for ax, problem in zip(np.atleast_1d(axes), PROBLEMS):
        for tool in TOOL_ORDER:
            rs = [r for r in rows if r.problem == problem.key and r.tool == tool]
            if not rs:
                continue
            for r in rs:
                err = r.cmp.max_error if not math.isnan(r.cmp.max_error) else np.nan
                err = max(err, ERROR_FLOOR)
                filled = r.cmp.sequence_ok
                ax.loglog(r.per_spike, err, linestyle="none", marker=MARKERS[tool],
                          markersize=14 if tool == "neurospike" else 7,
                          markerfacecolor=COLOURS[tool] if filled else "none", markeredgecolor=COLOURS[tool])
            # The curve joins the settings in parameter order (coarse to fine).
            ok = sorted((r for r in rs if r.cmp.sequence_ok), key=lambda r: -r.param)
            if len(ok) > 1:
                ax.loglog([r.per_spike for r in ok], [max(r.cmp.max_error, ERROR_FLOOR) for r in ok],
                          color=COLOURS[tool], linewidth=0.8, alpha=0.6)
        ref = refs[problem.key]
        ax.set_title(f"{problem.title}\n{len(ref.spikes)} spikes on [0, {ref.horizon:.3g}]")
        ax.set_xlabel("wall time per spike [s] (median)")
        ax.set_ylabel("max spike-time error [s]")
        ax.grid(True, which="major", alpha=0.4)
    handles = [Line2D([], [], linestyle="none", marker=MARKERS[t], color=COLOURS[t], label=t,
                      markersize=10 if t == "neurospike" else 7) for t in TOOL_ORDER]
    handles.append(Line2D([], [], linestyle="none", marker="o", markerfacecolor="none", markeredgecolor="grey",
                          label="hollow: spikes missed/extra"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9)
    fig.suptitle("neurospike vs. solve_ivp and fixed-step loops: spike-time error vs. cost" + note, fontsize=11)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def check_targets(rows: list[Row]) -> list[tuple[bool, str]]:
    """The issue's targets, one PASS/FAIL line each."""
    lines = []
    for problem in PROBLEMS:
        rs = [r for r in rows if r.problem == problem.key]
        ns_rows = [r for r in rs if r.tool == "neurospike"]
        if not ns_rows:
            continue
        ns_row = ns_rows[0]
        ns_err = max(ns_row.cmp.max_error, ERROR_FLOOR) if ns_row.cmp.sequence_ok else math.inf
        dop = [r for r in rs if r.tool == "DOP853" and math.isclose(r.param, 1e-10, rel_tol=1e-6)]
        if dop:
            d = dop[0]
            d_err = d.cmp.max_error if d.cmp.sequence_ok else math.inf
            speed = d.per_spike / ns_row.per_spike
            acc = d_err / ns_err
            ok = speed >= 1000 and acc >= 100
            lines.append((ok, f"{problem.key}: neurospike {speed:.0f}x less time per spike than DOP853 rtol=1e-10 "
                              f"(target >= 1000x), error {acc:.1e}x smaller (target >= 100x)"))
        dominating = [r for r in rs if r.tool != "neurospike" and r.cmp.sequence_ok
                      and r.per_spike < ns_row.per_spike and r.cmp.max_error < ns_err]
        lines.append((not dominating and ns_row.cmp.sequence_ok,
                      f"{problem.key}: no peer setting both faster and more accurate than neurospike"
                      + (f" (violated by {', '.join(r.tool + ' ' + r.label for r in dominating)})" if dominating
                         else "")))
    return lines


# --------------------------------------------------------------------------- main


def _validate_fixed_step_vectorisation(problem: Problem, horizon: float) -> None:
    """The vectorised fixed-step loops give the per-step loop's spikes (same grid points)."""
    for scheme in ("euler", "rk4"):
        a = fixed_step_loop(problem.A, problem.B, problem.C, problem.pairs, problem.x0, horizon, scheme=scheme, dt=1e-3)
        b = fixed_step(problem.A, problem.B, problem.C, problem.pairs, problem.x0, horizon, scheme=scheme, dt=1e-3)
        assert len(a) == len(b) and np.array_equal(a.pair, b.pair) and np.array_equal(a.neuron, b.neuron) \
            and np.allclose(a.time, b.time, rtol=0, atol=1e-9), \
            f"{problem.key}/{scheme}: vectorised fixed-step loop differs from the per-step loop"


def _loop_cost_note() -> str:
    """Cost per step of the per-step Python loop vs. the vectorised one (scalar problem)."""
    p = PROBLEMS[0]
    T_loop, dt_loop, T_vec, dt_vec = 1.0, 1e-4, p.t_final, 1e-5
    out = []
    for scheme, name in (("euler", "Euler"), ("rk4", "RK4")):
        loop, _ = time_call(lambda: fixed_step_loop(p.A, p.B, p.C, p.pairs, p.x0, T_loop, scheme=scheme,
                                                    dt=dt_loop), 3)
        vec, _ = time_call(lambda: fixed_step(p.A, p.B, p.C, p.pairs, p.x0, T_vec, scheme=scheme, dt=dt_vec), 3)
        lp, vp = statistics.median(loop) / (T_loop / dt_loop), statistics.median(vec) / (T_vec / dt_vec)
        out.append(f"{name} {_fmt_time(lp)}/step as a per-step loop vs. {_fmt_time(vp)}/step vectorised "
                   f"({lp / vp:.0f}x)")
    return "Fixed-step cost (scalar problem, dt = 1e-5): " + "; ".join(out) + "."


def _call_overhead_note(rows: list) -> str:
    """neurospike's fixed cost per call, measured as a run over a horizon too short for a spike."""
    out = []
    for problem in PROBLEMS:
        model = neurospike_model(problem.A, problem.B, problem.C, problem.pairs)
        empty, got = time_call(lambda: simulate_neurospike(problem.A, problem.B, problem.C, problem.pairs, problem.x0,
                                                            1e-9, model=model), 5)
        assert len(got) == 0
        total = next(r.seconds for r in rows if r.problem == problem.key and r.tool == "neurospike")
        out.append(f"{problem.key} {_fmt_time(statistics.median(empty))} of {_fmt_time(total)}")
    return ("neurospike's fixed cost per call (a run too short for any spike: validation, the engine call, "
            "building the result), of the whole call: " + "; ".join(out) + ".")


def _insane(tool: str, param: float, got: Spikes, ref: Reference, K: int) -> str | None:
    """Why a peer's output is not a sane spike train for its setting, or None."""
    N = len(ref.spikes)
    t = got.time
    if len(t) and (np.any(np.diff(t) < 0) or t[0] < 0 or t[-1] > ref.horizon):
        return "spike times not sorted or outside the horizon"
    if np.any((got.pair < 0) | (got.pair >= K)) or np.any((got.neuron != 1) & (got.neuron != 2)):
        return "invalid (pair, neuron) labels"
    if not 0.5 * N <= len(got) <= 2 * N:
        return f"{len(got)} spikes where the reference has {N}"
    if tool in ("RK45", "DOP853", "LSODA") and param <= 1e-10:
        c = compare(ref.spikes, got)
        if not (c.sequence_ok and c.max_error <= 1e-6):
            return f"error {c.max_error:.1e}, missed {c.missed}, extra {c.extra} at rtol={param:g}"
    if tool in ("Euler", "RK4") and N and len(got):
        # A clock-driven spike lands on the first grid point at or after the crossing.
        err = got.time[0] - ref.spikes.time[0]
        same = got.pair[0] == ref.spikes.pair[0] and got.neuron[0] == ref.spikes.neuron[0]
        if N > 1 and ref.spikes.time[1] - ref.spikes.time[0] <= 2 * param:
            same = True  # the first two spikes may share a grid step and fire there in pair order
        if not (same and -1e-9 <= err <= 2 * param):
            return f"first spike off by {err:.1e} (or wrong neuron) at dt={param:g}"
    return None


def _row(problem: Problem, s: Setting, samples: list, got: Spikes, ref: Reference) -> Row:
    seconds = statistics.median(samples)
    cmp = compare(ref.spikes, got.until(ref.horizon))
    row = Row(problem.key, s.tool, s.label, s.param, seconds, seconds / len(ref.spikes), cmp)
    print(f"  {problem.key:10s} {s.tool:10s} {s.label:11s} {_fmt_time(row.per_spike):>10s}/spike  "
          f"err {cmp.max_error:9.2e}  missed {cmp.missed:3d} extra {cmp.extra:3d}  "
          f"seq {'ok' if cmp.sequence_ok else 'WRONG'}  ({len(samples)} samples)", flush=True)
    return row


def run(quick: bool, figure: Path | None, markdown: Path | None, repeats: int, step_budget: float,
        with_neurospike: bool = True) -> int:
    reference_spikes = load_reference()
    refs = {}
    for problem in PROBLEMS:
        n = problem.n_compare_quick if quick else problem.n_compare
        refs[problem.key] = compute_reference(problem, n, reference_spikes)
        r = refs[problem.key]
        print(f"reference {problem.key}: {len(r.spikes)} spikes on [0, {r.horizon:.6g}] in {r.seconds:.1f} s",
              flush=True)
    horizons = {k: r.horizon for k, r in refs.items()}
    if quick:
        for problem in PROBLEMS:
            _validate_fixed_step_vectorisation(problem, min(horizons[problem.key], 2.0))
    all_settings = settings(quick, horizons, step_budget)
    skipped = {}
    failures: list[str] = []
    rows: list[Row] = []
    for problem in PROBLEMS:
        ref = refs[problem.key]
        T = ref.horizon
        done = {(s.tool, s.label) for s in all_settings[problem.key]}
        skipped[problem.key] = [f"{n} dt={dt:.0e}" for n in ("Euler", "RK4")
                                for dt in ([1e-3, 1e-4] if quick else [10.0**-e for e in range(2, 7)])
                                if (n, f"dt={dt:.0e}") not in done]
        first_row = len(rows)
        ns_setting = all_settings[problem.key][0] if with_neurospike else None
        if ns_setting is not None:
            # neurospike is timed before and after the peers of the problem and the samples
            # pooled, so that a change of load on the shared machine hits both sides alike.
            ns_samples, ns_got = time_call(lambda: ns_setting.run(problem, T), repeats)
        for s in all_settings[problem.key][1:]:
            samples, got = time_call(lambda: s.run(problem, T), repeats)
            rows.append(_row(problem, s, samples, got, ref))
            why = _insane(s.tool, s.param, got.until(T), ref, len(problem.pairs))
            if why:
                failures.append(f"{s.tool} {s.label} on {problem.key}: {why}")
        if ns_setting is not None:
            more, _ = time_call(lambda: ns_setting.run(problem, T), repeats)
            rows.insert(first_row, _row(problem, ns_setting, ns_samples + more, ns_got, ref))
    loop_note = "" if quick else _loop_cost_note()
    if with_neurospike:
        loop_note = (loop_note + " " + _call_overhead_note(rows)).strip()
    print(loop_note)
    header = (f"Measured with `tools/bench_peers.py{' --quick' if quick else ''}` on {os.cpu_count()} cores "
              f"({time.strftime('%Y-%m-%d')}). " + METHOD_NOTE)
    table = markdown_table(rows, refs, skipped, header + (" " + loop_note if loop_note else ""))
    print()
    print(table)
    if with_neurospike:
        for r in rows:
            if r.tool == "neurospike" and not (r.cmp.sequence_ok and r.cmp.max_error <= 1e-12):
                failures.append(f"neurospike on {r.problem}: error {r.cmp.max_error:.2e}, missed {r.cmp.missed}, "
                                f"extra {r.cmp.extra} (--quick requires 1e-12; over long horizons the loop's "
                                f"sensitivity amplifies float64 rounding past that)")
    targets = check_targets(rows) if with_neurospike else []
    print()
    for ok, text in targets:
        print(("PASS " if ok else "FAIL ") + text + (" [--quick: short horizon, not asserted]" if quick else ""))
    if markdown is not None:
        markdown.parent.mkdir(parents=True, exist_ok=True)
        body = ["| check | |", "|---|---|"] + [f"| {t} | {'PASS' if ok else 'FAIL'} |" for ok, t in targets]
        markdown.write_text(table + "\n" + "\n".join(body) + "\n", encoding="utf-8")
        print(f"markdown table written to {markdown}")
    if figure is not None:
        save_figure(rows, refs, figure, " (--quick)" if quick else "")
        print(f"figure written to {figure}")
    if quick:
        for f in failures:
            print("CORRECTNESS FAILURE: " + f)
        return 1 if failures else 0
    for f in failures:
        print("note: " + f)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke mode (< 60 s): few spikes and settings; asserts correctness only")
    parser.add_argument("--figure", type=Path, default=DEFAULT_FIGURE, help="work-precision PNG (default %(default)s)")
    parser.add_argument("--no-figure", action="store_true", help="do not draw the figure")
    parser.add_argument("--markdown", type=Path, default=None, help="also write the markdown table to FILE")
    parser.add_argument("--repeats", type=int, default=None, help="timing samples per setting (median); default 5, "
                        "3 with --quick")
    parser.add_argument("--step-budget", type=float, default=2e7,
                        help="skip fixed-step settings needing more steps than this (default %(default)g)")
    parser.add_argument("--no-neurospike", action="store_true", help=argparse.SUPPRESS)  # peers only (development)
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 5)
    return run(args.quick, None if args.no_figure else args.figure, args.markdown, repeats, args.step_budget,
               with_neurospike=not args.no_neurospike)


if __name__ == "__main__":
    sys.exit(main())
