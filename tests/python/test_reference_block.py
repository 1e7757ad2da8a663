"""Tests of the block mpmath oracle (tests/python/reference_block.py).

The block oracle evaluates the flow of any plant in closed form from a reordered Schur form
(Jordan blocks and clusters of close eigenvalues kept together). It is checked at high
precision against closed forms (the double integrator and a nilpotent chain, t^k e^{lambda t};
a repeated complex pair; a leak resonant with a Jordan block), against the grid oracle
reference.py on soft defective plants, against the modal oracle on diagonalisable ones, and on
a stiff defective plant against a propagation with mpmath.expm. Independent flows, shared
event rules (reference_events.py). None of these tests need neurospike.
"""

import os
import sys

import mpmath
import pytest
from mpmath import mp, mpf

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference_block  # noqa: E402
from reference import reference_simulate as grid_simulate  # noqa: E402
from reference_block import reference_simulate as block_simulate  # noqa: E402
from reference_modal import reference_simulate as modal_simulate  # noqa: E402
from test_reference_modal import STIFF_PAIR, STIFF_X0, _agree, _expm_check, stiff_plant  # noqa: E402

TIGHT = mpf(10) ** -30  # block oracle vs closed forms


def pair(alpha, mu, delta, output=0, input=0):
    return dict(alpha=alpha, mu=mu, delta=delta, output=output, input=input)


def _g(k, mu, t):
    """int_0^t tau^k / k! e^{-mu (t - tau)} d tau (mu > 0): the potential's kernel."""
    if mu == 0:
        return t ** (k + 1) / mpmath.factorial(k + 1)
    partial = mpmath.fsum((-mu * t) ** i / mpmath.factorial(i) for i in range(k + 1))
    return (-1) ** (k + 1) / mu ** (k + 1) * (mpmath.exp(-mu * t) - partial)


def _nilpotent_chain_spikes(A, B, C, pr, x0, count):
    """Spike times of neuron 1 driven by y = C x of a nilpotent A (A^n = 0), in closed form:
    x(t) = sum_k A^k x0 t^k / k!, xi(t) = sum_k (C A^k x0) g_k(t); each spike found by
    Newton from the oracle's own time, restarting from the closed-form state after it."""
    n = len(A)
    Am, Bm, Cm = mpmath.matrix(A), mpmath.matrix(B), mpmath.matrix(C)
    mu, delta, alpha = mpf(pr["mu"]), mpf(pr["delta"]), mpf(pr["alpha"])
    x = mpmath.matrix([mpf(a) for a in x0])
    out = []
    for guess in count:
        moments = []
        v = x
        for _ in range(n):
            moments.append((Cm * v)[0])
            v = Am * v
        xi = lambda t: mpmath.fsum(c * _g(k, mu, t) for k, c in enumerate(moments)) - delta
        t1 = mpmath.findroot(xi, guess)
        xt = mpmath.matrix(n, 1)
        v, fact = x, mpf(1)
        for k in range(n):
            xt += v * t1 ** k / fact
            v = Am * v
            fact *= k + 1
        out.append((t1, xt))
        x = xt - alpha * Bm
    return out


@pytest.mark.parametrize("mu", [0.5, 0.0])
def test_double_integrator_closed_form(mu):
    # y = p + v t while v drops by alpha at each spike; mu = 0 is a leak resonant with the
    # Jordan block at 0 (a block of three equal eigenvalues)
    A, B, C = [[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]]
    pr = pair(0.1, mu, 0.2)
    res = block_simulate(A, B, C, [pr], [1.0, 0.5], 3.0, max_spikes=6, dps=50)
    spikes = res["spikes"]
    assert len(spikes) == 6 and all(s["neuron"] == 1 for s in spikes)
    with mp.workdps(50):
        gaps = [s["time"] - (spikes[i - 1]["time"] if i else 0) for i, s in enumerate(spikes)]
        expected = _nilpotent_chain_spikes(A, B, C, pr, [1.0, 0.5], gaps)
        _same_chain(spikes, expected)


def _same_chain(spikes, expected):
    t = mpf(0)
    for s, (dt, xt) in zip(spikes, expected):
        t += dt
        assert abs(s["time"] - t) < TIGHT
        assert max(abs(a - b) for a, b in zip(s["state_before"], xt)) < TIGHT


def test_nilpotent_chain_of_three():
    # a triple integrator (one Jordan block of size 3 at 0): t^2 terms in the flow
    A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
    B, C = [[0.0], [0.0], [1.0]], [[1.0, 0.0, 0.0]]
    pr = pair(0.05, 0.5, 0.1)
    x0 = [1.0, 0.3, 0.2]
    res = block_simulate(A, B, C, [pr], x0, 2.0, max_spikes=5, dps=50)
    spikes = res["spikes"]
    assert len(spikes) == 5 and all(s["neuron"] == 1 for s in spikes)
    assert [len(b) for b in res["blocks"]] == [3]
    with mp.workdps(50):
        gaps = [s["time"] - (spikes[i - 1]["time"] if i else 0) for i, s in enumerate(spikes)]
        expected = _nilpotent_chain_spikes(A, B, C, pr, x0, gaps)
        _same_chain(spikes, expected)


def test_repeated_complex_pair_closed_form():
    # A = [[J, I], [0, J]], J = [[-a, w], [-w, -a]]: eigenvalues -a +/- i w, each twice, in
    # one Jordan block; e^{At} = [[E, t E], [0, E]] with E = e^{-a t} rotation(w t)
    a, w = -mpf(-0.1), mpf(1)  # the float entries, exactly
    A = [[-0.1, 1.0, 1.0, 0.0], [-1.0, -0.1, 0.0, 1.0], [0.0, 0.0, -0.1, 1.0], [0.0, 0.0, -1.0, -0.1]]
    B, C = [[0.0], [0.0], [0.0], [1.0]], [[1.0, 0.0, 0.0, 0.0]]
    x0 = [0.2, 0.0, 1.0, 0.0]
    pr = pair(0.05, 0.0, 0.1)  # no leak: xi1 is the integral of y while y > 0
    res = block_simulate(A, B, C, [pr], x0, 1.0, max_spikes=1, dps=50)
    assert [len(b) for b in res["blocks"]] == [2, 2]  # the pair +i and -i, twice each

    with mp.workdps(50):
        def y(t):  # first row of e^{At} x0
            e = mpmath.exp(-a * t)
            c, s = mpmath.cos(w * t), mpmath.sin(w * t)
            return e * (c * mpf(x0[0]) + s * mpf(x0[1])) + t * e * (c * mpf(x0[2]) + s * mpf(x0[3]))
        t1 = mpmath.findroot(lambda t: mpmath.quad(y, [0, t]) - mpf(0.1), res["spikes"][0]["time"])
        s = res["spikes"][0]
        assert (s["pair"], s["neuron"]) == (0, 1)
        assert abs(s["time"] - t1) < TIGHT


def test_leak_resonant_with_a_jordan_block():
    # A = [[-mu, 1], [0, -mu]]: y = e^{-mu t} (p + v t) and xi1 = e^{-mu t} (p t + v t^2 / 2)
    mu = mpf("0.5")
    res = block_simulate([[-0.5, 1.0], [0.0, -0.5]], [[0.0], [1.0]], [[1.0, 0.0]],
                         [pair(0.1, 0.5, 0.3)], [1.0, 0.5], 5.0, max_spikes=1, dps=50)
    with mp.workdps(50):
        t1 = mpmath.findroot(lambda t: mpmath.exp(-mu * t) * (t + t * t / 4) - mpf(0.3), 0.5)
        assert abs(res["spikes"][0]["time"] - t1) < TIGHT


# --------------------------------------------------------------------------
# the other oracles
# --------------------------------------------------------------------------
GRID_CASES = {
    # Jordan block at -1: both neurons and sign switches
    "jordan": dict(A=[[-1.0, 1.0], [0.0, -1.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0]],
                   pairs=[pair((0.3, 0.2), (0.5, 0.2), (0.05, 0.06))], x0=[1.0, -2.0],
                   t_final=6.0, min_spikes=12),
    # double integrator in a PD-like loop, damped complex Jordan pair
    "double_integrator": dict(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], C=[[1.0, 1.0]],
                              pairs=[pair(0.3, 0.5, 0.1)], x0=[1.0, 0.5], t_final=6.0,
                              min_spikes=10),
    "complex_jordan": dict(A=[[-0.1, 1.0, 1.0, 0.0], [-1.0, -0.1, 0.0, 1.0],
                              [0.0, 0.0, -0.1, 1.0], [0.0, 0.0, -1.0, -0.1]],
                           B=[[0.0], [0.0], [0.0], [1.0]], C=[[1.0, 0.0, 0.5, 0.0]],
                           pairs=[pair((0.2, 0.2), (0.5, 0.3), (0.1, 0.1))],
                           x0=[0.5, 0.0, 1.0, 0.0], t_final=3.0, min_spikes=8),
    # a cluster: eigenvalues -1 and -1 - 3e-4, cond(V) about 7e3
    "cluster": dict(A=[[-1.0, 1.0], [0.0, -1.0 - 3e-4]], B=[[0.0], [1.0]], C=[[1.0, 0.0]],
                    pairs=[pair(0.2, 0.5, 0.04)], x0=[2.0, 1.0], t_final=3.0, min_spikes=10),
}


@pytest.mark.parametrize("name", list(GRID_CASES))
def test_cross_validation_with_grid_reference(name):
    cs = GRID_CASES[name]
    args = (cs["A"], cs["B"], cs["C"], cs["pairs"], cs["x0"], cs["t_final"])
    ref = grid_simulate(*args)
    blk = block_simulate(*args)
    _agree(ref, blk, cs["min_spikes"])
    assert blk["stats"]["sign_switches"] == ref["stats"]["sign_switches"]


def test_clusters_split_or_kept_agree_with_the_modal_oracle():
    # the same diagonalisable plant with its close pair in one block (default) and in two
    # (cluster below the separation): two representations of one flow, and the modal oracle.
    # Split, the modes' coefficients are cond(V) = 7e3 times the flow and cancel, so the
    # bounds are that much looser: 220 walk steps per spike against 3 for the cluster block.
    cs = GRID_CASES["cluster"]
    args = (cs["A"], cs["B"], cs["C"], cs["pairs"], cs["x0"], cs["t_final"])
    kept = block_simulate(*args, max_spikes=3)
    split = block_simulate(*args, max_spikes=3, cluster=1e-6)
    assert [len(b) for b in kept["blocks"]] == [2] and [len(b) for b in split["blocks"]] == [1, 1]
    _agree(modal_simulate(*args, max_spikes=3), kept, 3)
    _agree(split, kept, 3)
    assert kept["stats"]["steps"] * 20 < split["stats"]["steps"]


def test_stiff_double_integrator_against_expm():
    # the double integrator behind an actuator pole at -1e6 (reference.py would need ~1e7
    # grid steps): spike by spike against mpmath.expm and a linear solve
    A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1e6]]
    B, C = [[0.0], [0.0], [1e6]], [[1.0, 1.0, 0.0]]
    pr = pair(0.1, 0.5, 0.005)
    res = block_simulate(A, B, C, [pr], [1.0, 0.0, 0.0], 1.0, max_spikes=8)
    assert len(res["spikes"]) == 8 and all(s["neuron"] == 1 for s in res["spikes"])
    assert res["stats"]["sign_switches"] == 0
    assert res["stats"]["steps"] < 400  # the geometric walk: no grid at the fast scale
    assert _expm_check(A, B, C, pr, [1.0, 0.0, 0.0], res["spikes"]) < TIGHT


def test_stiff_diagonalisable_plant_agrees_with_the_modal_oracle():
    # eigenvalues 1, -1, -1e3, -1e6: every block of size one, the modal oracle's flow from a
    # Schur form instead of eigenvectors, and as cheap
    A, B, C = stiff_plant([1.0, -1.0, -1e3, -1e6])
    mod = modal_simulate(A, B, C, STIFF_PAIR, STIFF_X0, 3.0, max_spikes=12)
    blk = block_simulate(A, B, C, STIFF_PAIR, STIFF_X0, 3.0, max_spikes=12)
    assert [len(b) for b in blk["blocks"]] == [1, 1, 1, 1]
    _agree(mod, blk, 12)
    assert blk["stats"]["steps"] <= 2 * mod["stats"]["steps"]


def test_samples_follow_the_closed_form():
    # between spikes, x(t) = e^{A (t - t_k)} x_k+ for the double integrator: x_k+ + A x_k+ (t - t_k)
    A, B, C = [[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 1.0]]
    times = [0.0, 0.05, 0.3, 0.77, 1.5, 2.0]
    res = block_simulate(A, B, C, [pair(0.3, 0.5, 0.1)], [1.0, 0.5], 2.0, timepts=times)
    spikes = res["spikes"]
    assert len(res["samples"]) == len(times) and len(spikes) >= 5
    with mp.workdps(40):
        for t, x, _ in res["samples"]:
            before = [s for s in spikes if s["time"] <= t]
            tk, xk = (before[-1]["time"], before[-1]["state_after"]) if before else (0, [1.0, 0.5])
            expected = [xk[0] + xk[1] * (t - tk), xk[1]]
            assert max(abs(a - b) for a, b in zip(x, expected)) < TIGHT


def test_too_wide_a_cluster_is_rejected():
    with pytest.raises(ValueError, match="too wide"):
        block_simulate([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [1.0]], [[1.0, 1.0]],
                       [pair(0.1, 0.5, 0.1)], [1.0, 1.0], 10.0, cluster=2.0)


def test_independent_of_neurospike_numpy_and_the_other_flows():
    with open(reference_block.__file__) as fh:
        imports = {ln.split()[1] for ln in fh if ln.startswith(("import ", "from "))}
    assert imports <= {"mpmath", "math", "reference_events"}, imports
