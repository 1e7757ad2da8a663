"""Tests of the modal mpmath oracle (tests/python/reference_modal.py).

The modal oracle evaluates the flow of a diagonalisable plant in closed form
(no grid), so stiff plants cost no more than soft ones.  Its flow is
independent of reference.py's; the event rules are shared
(reference_events.py), so agreement checks the flows, and the rules are
checked against closed forms.  It is checked against
the grid oracle reference.py where that one is affordable, against closed
forms, and, on a stiff plant that reference.py cannot afford (eigenvalues
down to -1e6), against an independent propagation with mpmath.expm.  None of
these tests need neurospike.
"""

import math
import os
import random
import sys

import mpmath
import pytest
from mpmath import mp, mpf

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference_events  # noqa: E402
import reference_modal  # noqa: E402
from reference import reference_simulate  # noqa: E402
from reference_modal import reference_simulate as modal_simulate  # noqa: E402
from reference_modal import reference_spikes as modal_spikes  # noqa: E402
from test_reference import SCALAR_CASES, scalar_closed_form  # noqa: E402

DPS = 40
AGREE = mpf(10) ** -25  # modal oracle vs reference.py
TIGHT = mpf(10) ** -30  # modal oracle vs closed forms


def pair(alpha, mu, delta, output=0, input=0):
    return dict(alpha=alpha, mu=mu, delta=delta, output=output, input=input)


def _gauss_matrix(rng, rows, cols, scale=1.0):
    return [[round(rng.gauss(0, scale), 6) for _ in range(cols)] for _ in range(rows)]


def _orthogonal(n, rng):
    """Random orthogonal matrix (Gram-Schmidt of a Gaussian one), floats."""
    cols = []
    for _ in range(n):
        v = [rng.gauss(0, 1) for _ in range(n)]
        for u in cols:
            d = math.fsum(a * b for a, b in zip(u, v))
            v = [a - d * b for a, b in zip(v, u)]
        nv = math.sqrt(math.fsum(a * a for a in v))
        cols.append([a / nv for a in v])
    return [[cols[j][i] for j in range(n)] for i in range(n)]


def stiff_plant(eigs, seed=1):
    """A = Q diag(eigs) Q^T (random orthogonal Q), B random unit, C = B^T."""
    rng = random.Random(seed)
    n = len(eigs)
    Q = _orthogonal(n, rng)
    A = [[math.fsum(Q[i][k] * eigs[k] * Q[j][k] for k in range(n)) for j in range(n)]
         for i in range(n)]
    b = [rng.gauss(0, 1) for _ in range(n)]
    nb = math.sqrt(math.fsum(a * a for a in b))
    b = [a / nb for a in b]
    return A, [[a] for a in b], [b]


STIFF_PAIR = [pair(0.2, 0.5, 0.05)]
STIFF_X0 = [2.0] * 4


# --------------------------------------------------------------------------
# 1. cross-validation with reference.py on soft diagonalisable plants
# --------------------------------------------------------------------------
def _cases():
    rng = random.Random(7)
    A3 = _gauss_matrix(rng, 3, 3, 0.7)
    for i in range(3):
        A3[i][i] -= 1.0
    B3 = _gauss_matrix(rng, 3, 1)
    C3 = _gauss_matrix(rng, 1, 3)
    rng = random.Random(11)
    A4 = _gauss_matrix(rng, 4, 4, 0.6)
    for i in range(4):
        A4[i][i] -= 0.5
    B4 = _gauss_matrix(rng, 4, 2)
    C4 = [[B4[i][o] for i in range(4)] for o in range(2)]  # collocated outputs
    return {
        # damped oscillator (complex pair), both neurons, output sign changes
        "oscillator": dict(A=[[-0.1, 2.0], [-2.0, -0.1]], B=[[0.0], [1.0]],
                           C=[[1.0, 0.0]],
                           pairs=[pair((0.3, 0.2), (0.5, 0.2), (0.1, 0.15))],
                           x0=[1.0, 0.5], t_final=8.0, min_spikes=40, min_switches=5),
        # random stable 3-state plant (real eigenvalues)
        "random3": dict(A=A3, B=B3, C=C3,
                        pairs=[pair((0.25, 0.3), (0.4, 0.6), (0.08, 0.1))],
                        x0=[1.0, -0.5, 0.8], t_final=8.0, min_spikes=20, min_switches=1),
        # 4-state MIMO plant (two complex pairs), two pairs on two outputs/inputs
        "mimo4": dict(A=A4, B=B4, C=C4,
                      pairs=[pair((0.2, 0.25), (0.3, 0.5), (0.1, 0.12), 0, 0),
                             pair((0.3, 0.2), (0.6, 0.2), (0.09, 0.11), 1, 1)],
                      x0=[1.0, -1.0, 0.5, 0.3], t_final=6.0, min_spikes=25,
                      min_switches=10),
    }


CASES = _cases()


def _agree(ref, mod, n_min):
    rs = [(s["time"], s["pair"], s["neuron"]) for s in ref["spikes"]]
    ms = [(s["time"], s["pair"], s["neuron"]) for s in mod["spikes"]]
    assert len(ms) >= n_min
    assert [s[1:] for s in ms] == [s[1:] for s in rs]
    worst = max(abs(a[0] - b[0]) for a, b in zip(rs, ms))
    assert worst < AGREE, worst
    for sr, sm in zip(ref["spikes"], mod["spikes"]):
        for a, b in zip(sr["state_after"], sm["state_after"]):
            assert abs(a - b) < AGREE
        for pa, pb in zip(sr["potentials_before"], sm["potentials_before"]):
            assert abs(pa[0] - pb[0]) < AGREE and abs(pa[1] - pb[1]) < AGREE
    for a, b in zip(ref["final_state"], mod["final_state"]):
        assert abs(a - b) < AGREE
    return worst


@pytest.mark.parametrize("name", list(CASES))
def test_cross_validation_with_grid_reference(name):
    cs = CASES[name]
    args = (cs["A"], cs["B"], cs["C"], cs["pairs"], cs["x0"], cs["t_final"])
    ref = reference_simulate(*args)
    mod = modal_simulate(*args)
    _agree(ref, mod, cs["min_spikes"])
    # every neuron kind of the case fires, and the outputs do change sign
    kinds = {(s["pair"], s["neuron"]) for s in mod["spikes"]}
    assert kinds == {(k, l) for k in range(len(cs["pairs"])) for l in (1, 2)}
    assert mod["stats"]["sign_switches"] >= cs["min_switches"]
    assert mod["stats"]["sign_switches"] == ref["stats"]["sign_switches"]


# --------------------------------------------------------------------------
# 2. closed forms
# --------------------------------------------------------------------------
@pytest.mark.parametrize("a", [1.0, -0.5, 2.5])
def test_scalar_first_spike_without_leak(a):
    # mu = 0: xi1(t) = (c x0 / a)(e^{a t} - 1) = delta
    c, x0, delta = 1.5, 3.0, 0.4
    with mp.workdps(DPS):
        t1 = mpmath.log(1 + mpf(a) * mpf(delta) / (mpf(c) * mpf(x0))) / mpf(a)
    got = modal_spikes([[a]], [[1.0]], [[c]], [pair(0.5, 0.0, delta)], [x0], 5.0,
                       max_spikes=1)
    assert got[0][1:] == (0, 1)
    assert abs(got[0][0] - t1) < TIGHT


def test_resonant_mode_lambert_w():
    # a = -mu: xi1(t) = c x0 t e^{-mu t}; its first crossing of delta is
    # t = -W0(-mu delta / (c x0)) / mu
    mu, c, x0, delta = 0.5, 1.0, 1.0, 0.3  # max of xi1 is 1/(mu e) = 0.7358
    with mp.workdps(DPS):
        m = mpf(mu)
        t1 = -mpmath.lambertw(-m * mpf(delta) / (mpf(c) * mpf(x0))).real / m
    got = modal_spikes([[-mu]], [[1.0]], [[c]], [pair(0.1, mu, delta)], [x0], 5.0,
                       max_spikes=1)
    assert got[0][1:] == (0, 1)
    assert abs(got[0][0] - t1) < TIGHT


def test_resonant_tangential_touch_fires_at_the_maximum():
    # delta is the maximum c x0 / (mu e) of xi1 = c x0 t e^{-mu t}, reached at
    # t = 1/mu: the potential only touches its threshold and that fires
    mu = mpf("0.5")
    with mp.workdps(DPS):
        delta = 1 / (mu * mpmath.e)
    got = modal_spikes([[-0.5]], [[1.0]], [[1.0]], [pair(0.1, 0.5, delta)], [1.0], 5.0,
                       max_spikes=1)
    assert got[0][1:] == (0, 1)
    # a touch is located to half the digits of the root of xi1' (f - delta
    # is quadratic there); it must sit at the maximum to 1e-15
    assert abs(got[0][0] - 1 / mu) < mpf(10) ** -15


@pytest.mark.parametrize("name", list(SCALAR_CASES))
def test_scalar_closed_form_chain(name):
    cs = SCALAR_CASES[name]
    with mp.workdps(DPS):
        expected = scalar_closed_form(**cs)
    got = modal_spikes([[cs["a"]]], [[cs["b"]]], [[cs["c"]]],
                       [pair(cs["alpha"], cs["mu"], cs["delta"])],
                       [cs["x0"]], cs["t_final"], xi0=[cs["xi0"]],
                       max_spikes=cs["nmax"])
    assert len(expected) >= 10
    assert [(p, k) for _, p, k in got] == [(p, k) for _, p, k in expected]
    for (tg, _, _), (te, _, _) in zip(got, expected):
        assert abs(tg - te) < TIGHT * (1 + abs(te))


# --------------------------------------------------------------------------
# 3. stiff plants
# --------------------------------------------------------------------------
def _expm_check(A, B, C, pr, x0, spikes):
    """Spike by spike, with mpmath.expm and a linear solve (no eigenvectors):
    x_before(k+1) = e^{A dt} x_after(k), and the driven potential
    xi(dt) = xi_after e^{-mu dt} + C (A + mu I)^-1 (e^{A dt} - e^{-mu dt} I) x_after
    reaches delta at the spike (valid while y > 0: no sign switch)."""
    worst = mpf(0)
    with mp.workdps(DPS):
        Am = mpmath.matrix(A)
        n = Am.rows
        mu, delta = mpf(pr["mu"]), mpf(pr["delta"])
        Cm = mpmath.matrix(C)
        AmuI = Am + mu * mpmath.eye(n)
        t_prev, x_prev, xi_prev = mpf(0), mpmath.matrix([mpf(a) for a in x0]), mpf(0)
        for s in spikes:
            dt = s["time"] - t_prev
            Phi = mpmath.expm(Am * dt)
            x = Phi * x_prev
            for i in range(n):
                worst = max(worst, abs(x[i] - s["state_before"][i]))
            em = mpmath.exp(-mu * dt)
            xi = xi_prev * em + (Cm * mpmath.lu_solve(AmuI, (Phi - em * mpmath.eye(n)) * x_prev))[0]
            worst = max(worst, abs(xi - delta), abs(s["potentials_before"][0][0] - delta))
            t_prev, x_prev, xi_prev = s["time"], mpmath.matrix(s["state_after"]), mpf(0)
    return worst


def test_stiff_plant_1e6_spread():
    A, B, C = stiff_plant([1.0, -1.0, -1e3, -1e6])
    res = modal_simulate(A, B, C, STIFF_PAIR, STIFF_X0, 3.0, max_spikes=20)
    spikes = res["spikes"]
    assert len(spikes) == 20
    # the geometric walk: about 17 steps per spike (a grid at the -1e6 scale: 1e5)
    assert res["stats"]["steps"] < 30 * len(spikes)
    assert all((s["pair"], s["neuron"]) == (0, 1) for s in spikes)
    assert res["stats"]["sign_switches"] == 0
    # the fast mode really is there
    assert min(e.real for e in res["eigenvalues"]) < -0.99e6
    # independent propagation with expm (cost independent of the grid too)
    assert _expm_check(A, B, C, STIFF_PAIR[0], STIFF_X0, spikes) < TIGHT
    # more digits do not move the spikes
    res50 = modal_simulate(A, B, C, STIFF_PAIR, STIFF_X0, 3.0, max_spikes=20, dps=50)
    assert max(abs(a["time"] - b["time"]) for a, b in zip(spikes, res50["spikes"])) < TIGHT


def test_stiff_plant_full_run_with_sign_switches():
    # the whole run to t_final: the output changes sign near the end, and a
    # complex fast pair (-1e5 +/- 1e5 i) is as cheap as a real fast mode
    A, B, C = stiff_plant([1.0, -1.0, -1e3, -1e6])
    res = modal_simulate(A, B, C, STIFF_PAIR, STIFF_X0, 3.0)
    assert len(res["spikes"]) >= 20 and res["stats"]["sign_switches"] >= 1
    assert res["stats"]["steps"] < 30 * len(res["spikes"])
    assert res["t_end"] == 3
    rng = random.Random(3)
    Q = _orthogonal(4, rng)
    D = [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1e5, 1e5], [0, 0, -1e5, -1e5]]
    Ac = [[math.fsum(Q[i][k] * D[k][l] * Q[j][l] for k in range(4) for l in range(4))
           for j in range(4)] for i in range(4)]
    res = modal_simulate(Ac, B, C, STIFF_PAIR, STIFF_X0, 3.0, max_spikes=15)
    assert len(res["spikes"]) == 15
    assert _expm_check(Ac, B, C, STIFF_PAIR[0], STIFF_X0, res["spikes"]) < TIGHT


@pytest.mark.parametrize("eigs", [[1.0, -1.0, -10.0, -100.0], [1.0, -1.0, -30.0, -1e3]])
def test_stiff_plant_smaller_spread_against_grid_reference(eigs):
    # reference.py needs ~14,000 grid steps (5 s) for the 1e3 spread; the
    # 1e6 spread would need ~1e7
    A, B, C = stiff_plant(eigs)
    ref = reference_simulate(A, B, C, STIFF_PAIR, STIFF_X0, 3.0)
    mod = modal_simulate(A, B, C, STIFF_PAIR, STIFF_X0, 3.0)
    _agree(ref, mod, 20)
    assert mod["stats"]["sign_switches"] == ref["stats"]["sign_switches"] >= 1
    assert mod["stats"]["steps"] < ref["stats"]["steps"] / 3


# --------------------------------------------------------------------------
# 4. what the oracle refuses, and what it does not depend on
# --------------------------------------------------------------------------
def test_defective_matrix_is_rejected():
    with pytest.raises(ValueError, match="defective"):
        modal_spikes([[-1.0, 1.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]],
                     [pair(0.1, 0.5, 0.1)], [1.0, 1.0], 1.0)


def test_near_resonance_is_rejected():
    with pytest.raises(ValueError, match="resonant"):
        modal_spikes([[-0.5 + 1e-15]], [[1.0]], [[1.0]], [pair(0.1, 0.5, 0.1)], [1.0], 1.0)


def test_independent_of_neurospike_and_numpy():
    # independent flows, shared event rules: the oracles import reference_events only
    for path in (reference_modal.__file__, reference_events.__file__):
        with open(path) as fh:
            imports = {ln.split()[1] for ln in fh if ln.startswith(("import ", "from "))}
        assert imports <= {"mpmath", "math", "reference_events"}, (path, imports)


def test_tangential_approach_just_below_threshold_fires():
    # undamped oscillator (eigenvalues +/- i): threshold 1e-9 below the
    # maximum of xi1, both crossings within ~1e-4 of the maximum; the
    # extremum check must catch it (same case as in test_reference.py)
    from test_reference import OSC, _osc_xi1_max, _xi1_osc
    with mp.workdps(DPS):
        mu = mpf(0.3)
        tmax, vmax = _osc_xi1_max(mu)
        delta = float(vmax - mpf("1e-9"))
        t1 = mpmath.findroot(lambda t: _xi1_osc(t, mu) - mpf(delta),
                             (tmax - mpf("0.01"), tmax), solver="anderson")
    res = modal_simulate(OSC["A"], OSC["B"], OSC["C"], [pair(0.1, 0.3, (delta, 50.0))],
                         [2.0, 0.0], 1.5, max_spikes=1)
    got = res["spikes"]
    assert len(got) == 1 and (got[0]["pair"], got[0]["neuron"]) == (0, 1)
    assert abs(got[0]["time"] - t1) < mpf(10) ** -28
    assert res["stats"]["extremum_checks"] >= 1
