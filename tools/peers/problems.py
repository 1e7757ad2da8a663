"""The benchmark problems and the closed loop in the form every peer integrates.

The closed loop is the paper's hybrid system (a linear plant driven by pairs of leaky
integrate-and-fire neurons, see the README):

    x'        = A x                                   (flow)
    xi_{k,1}' = -mu_{k,1} xi_{k,1} + max(0,  y_{o_k}),   y = C x
    xi_{k,2}' = -mu_{k,2} xi_{k,2} + max(0, -y_{o_k})
    xi_{k,1} >= delta_{k,1}:  x+ = x - B[:, i_k] alpha_{k,1},  xi_{k,1}+ = 0   (jump)
    xi_{k,2} >= delta_{k,2}:  x+ = x + B[:, i_k] alpha_{k,2},  xi_{k,2}+ = 0
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np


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


def pair(alpha, mu, delta, output=0, input=0) -> dict:
    def two(v):
        return (float(v), float(v)) if np.isscalar(v) else (float(v[0]), float(v[1]))

    return {"alpha": two(alpha), "mu": two(mu), "delta": two(delta), "output": int(output), "input": int(input)}


def _arr(a) -> np.ndarray:
    return np.array(a, dtype=float)


def _from_gallery(key: str, title: str, build, n_compare: int, n_compare_quick: int) -> Problem:
    """A plant of ``tools/plants.py`` (its one definition) as a benchmark problem."""
    import plants  # tools/ is on sys.path: the drivers put it there

    plant, npairs, x0, t_final = build(plants)
    return Problem(key=key, title=title, A=_arr(plant.A), B=_arr(plant.B), C=_arr(plant.C),
                   pairs=tuple(pair(p.alpha, p.mu, p.delta, output=p.output, input=p.input) for p in npairs),
                   x0=_arr(x0), t_final=float(t_final), n_compare=n_compare, n_compare_quick=n_compare_quick)


PROBLEMS: tuple[Problem, ...] = (
    # (1) The paper's numerical example (Section V): x' = x + u, alpha = mu = 0.5, Delta = 0.1.
    Problem(
        key="scalar",
        title="(1) scalar, paper example",
        A=_arr([[1.0]]),
        B=_arr([[1.0]]),
        C=_arr([[1.0]]),
        pairs=(pair(0.5, 0.5, 0.1),),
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
        pairs=(pair(0.01, 0.05, 0.02),),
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
            pair((0.02, 0.024), (0.2, 0.3), (0.002, 0.0024), output=0, input=0),
            pair((0.03, 0.02), (0.1, 0.2), (0.0016, 0.002), output=1, input=1),
        ),
        x0=_arr([1.0, -0.5, 0.5, 1.0]),
        t_final=100.0,
        n_compare=300,
        n_compare_quick=200,
    ),
    # (4) A published plant: the unstable batch reactor of the event-triggered-control
    # literature (tools/plants.py), two pairs realising an LQR gain.
    _from_gallery("batch_reactor", "(4) batch reactor, 4 states, 2 pairs", lambda plants: plants.batch_reactor(),
                  n_compare=150, n_compare_quick=100),
)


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


class ClosedLoop:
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
