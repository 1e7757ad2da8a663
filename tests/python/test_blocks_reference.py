"""The engine's block-diagonal decomposition (``neurospike_cpp.block_decomposition``) against
mpmath at 50 digits, on the float matrices themselves: the decomposition must reproduce A to
rounding, its blocks' eigenvalues must be those of the float A to the ulp where they are well
conditioned, and the flow it implies, X diag(e^{A_i t}) X^-1, must be e^{A t} of the float A
(both exponentials in mpmath, so that only the decomposition is tested)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import need_module

mp = need_module("mpmath").mp
neurospike_cpp = need_module("neurospike_cpp")
EPS = np.finfo(float).eps
DPS = 50


def _decompose(A: np.ndarray) -> dict:
    if not hasattr(neurospike_cpp, "block_decomposition"):
        pytest.fail("neurospike_cpp has no block_decomposition: rebuild the engine")
    d = neurospike_cpp.block_decomposition(np.asarray(A, dtype=float))
    assert d["info"] == "success", d["message"]
    return d


def _mpm(M: np.ndarray):
    return mp.matrix([[mp.mpf(float(v)) for v in row] for row in np.atleast_2d(M)])


def _norm1(M) -> float:
    return float(max(sum(abs(M[i, j]) for i in range(M.rows)) for j in range(M.cols)))


def _double_integrator(pole: float) -> np.ndarray:
    return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -pole]])


def _spring_chain_actuator() -> np.ndarray:
    K = np.array([[2.0, -1.0], [-1.0, 1.0]])
    A = np.zeros((5, 5))
    A[:2, 2:4] = np.eye(2)
    A[2:4, :2] = -K
    A[2:4, 2:4] = -0.02 * K
    A[2, 4] = 1.0
    A[4, 4] = -1e6
    return A


def _beam(modes: int) -> np.ndarray:
    A = np.zeros((2 * modes, 2 * modes))
    for i in range(modes):
        w = float(i + 1) ** 2
        A[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = [[0.0, w], [-w, -0.01 * w]]
    return A


def _rotated(A: np.ndarray, seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).standard_normal(A.shape))
    q = q * np.sign(np.diag(r))
    return q @ A @ q.T


def _stiff(seed: int) -> np.ndarray:
    lam = np.array([1.0, -1.0, -3.0, -1e3, -1e5, -1e6])
    return _rotated(np.diag(lam) + np.triu(np.random.default_rng(seed).integers(-3, 4, (6, 6)), 1), seed)


PLANTS = {
    "double integrator + actuator -1e3": _double_integrator(1e3),
    "double integrator + actuator -1e4": _rotated(_double_integrator(1e4), 1),
    "double integrator + actuator -1e6": _rotated(_double_integrator(1e6), 2),
    "eigenvalues -1, -1 - 3e-4": _rotated(np.array([[-1.0, 1.0, 2.0], [0.0, -1.0 - 3e-4, 1.0], [0.0, 0.0, -1e4]]), 3),
    "spring chain + actuator -1e6": _spring_chain_actuator(),
    "flexible beam, 8 modes": _rotated(_beam(8), 4),
    "stiff, spread 1e6": _stiff(5),
    "repeated complex pairs": _rotated(np.kron(np.eye(2), [[-0.1, 2.0], [-2.0, -0.1]]), 6),
    "defective complex pair": _rotated(np.block([[np.array([[-0.1, 2.0], [-2.0, -0.1]]), np.eye(2)],
                                                 [np.zeros((2, 2)), np.array([[-0.1, 2.0], [-2.0, -0.1]])]]), 7),
    "nilpotent 4x4": _rotated(np.eye(4, k=1), 8),
}


@pytest.mark.parametrize("name", list(PLANTS))
def test_decomposition_reproduces_the_float_matrix(name: str) -> None:
    A = PLANTS[name]
    n = A.shape[0]
    d = _decompose(A)
    with mp.workdps(DPS):
        Am, X, Y = _mpm(A), _mpm(d["X"]), _mpm(d["Xinv"])
        D = mp.zeros(n, n)
        for b in d["blocks"]:
            o, s = b["offset"], b["size"]
            for i in range(s):
                for j in range(s):
                    D[o + i, o + j] = mp.mpf(float(b["matrix"][i, j]))
        r = _norm1(Am * X - X * D)
        assert r <= 64 * n * EPS * _norm1(Am) * _norm1(X), name
        assert _norm1(Y * X - mp.eye(n)) <= 64 * n * EPS * d["condition"], name


@pytest.mark.parametrize("name", list(PLANTS))
def test_the_blocks_flow_is_the_exponential_of_the_float_matrix(name: str) -> None:
    A = PLANTS[name]
    n = A.shape[0]
    d = _decompose(A)
    slow = max(max(b["rate"] for b in d["blocks"] if b["rate"] < 1e2), 1.0)
    with mp.workdps(DPS):
        Am, X, Y = _mpm(A), _mpm(d["X"]), _mpm(d["Xinv"])
        for t in (0.5 / slow, 2.0 / slow):
            exact = mp.expm(Am * t)
            E = mp.zeros(n, n)
            for b in d["blocks"]:
                o, s = b["offset"], b["size"]
                Eb = mp.expm(_mpm(b["matrix"]) * t)
                for i in range(s):
                    for j in range(s):
                        E[o + i, o + j] = Eb[i, j]
            err = _norm1(X * E * Y - exact) / _norm1(exact)
            # A state moved by the blocks is off by the rounding of the basis, a few ulps of
            # its condition, not by eps ||A|| t (which is 1e-10 at t = 1 on the stiff plants).
            assert err <= 16 * n * EPS * d["condition"], (name, t, err)


@pytest.mark.parametrize("name", ["spring chain + actuator -1e6", "flexible beam, 8 modes", "stiff, spread 1e6"])
def test_well_conditioned_eigenvalues_to_the_ulp(name: str) -> None:
    A = PLANTS[name]
    d = _decompose(A)
    with mp.workdps(DPS):
        exact = [complex(v) for v in mp.eig(_mpm(A), left=False, right=False)]
    got = [complex(v) for b in d["blocks"] for v in b["eigenvalues"]]
    assert all(b["kind"] != "cluster" for b in d["blocks"]), name
    for e in exact:
        k = int(np.argmin([abs(g - e) for g in got]))
        # Relative to the eigenvalue itself, not to ||A|| = 1e6 (a pair's block adds the
        # rounding of its 2x2 eigenvalue formula).
        assert abs(got[k] - e) <= 8 * EPS * abs(e), (name, e, got[k])
        got.pop(k)


@pytest.mark.parametrize(
    ("name", "slow_cluster"),
    [("double integrator + actuator -1e3", 2), ("double integrator + actuator -1e6", 2),
     ("eigenvalues -1, -1 - 3e-4", 2), ("defective complex pair", 4), ("nilpotent 4x4", 4)],
)
def test_jordan_blocks_and_close_eigenvalues_stay_together(name: str, slow_cluster: int) -> None:
    d = _decompose(PLANTS[name])
    first = d["blocks"][0]
    assert first["kind"] == "cluster" and first["size"] == slow_cluster, d["blocks"]
    assert all(b["size"] == 1 and b["kind"] == "real" for b in d["blocks"][1:]), d["blocks"]
    # The cluster's trace is the sum of the float A's eigenvalues in it (mpmath), to rounding.
    with mp.workdps(DPS):
        lam = sorted((complex(v) for v in mp.eig(_mpm(PLANTS[name]), left=False, right=False)), key=abs)
    scale = float(np.abs(first["matrix"]).max())
    assert abs(np.trace(first["matrix"]) - sum(lam[:slow_cluster]).real) <= 16 * EPS * max(scale, 1.0)
