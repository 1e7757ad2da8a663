"""Tests of the mpmath oracle itself (tests/python/reference.py).

Each case has a closed form, or an independent computation (explicit
solutions, mpmath.quad, mpmath.findroot), so the oracle used by
test_exactness.py is itself checked.  None of these tests need neurospike.
"""

import os
import sys

import mpmath
import pytest
from mpmath import mp, mpf

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference import reference_simulate, reference_spikes  # noqa: E402

DPS = 40
TIGHT = mpf(10) ** -32  # agreement required between oracle and closed forms


def pair(alpha, mu, delta, output=0, input=0):
    return dict(alpha=alpha, mu=mu, delta=delta, output=output, input=input)


def _first_crossing(f, t0, t1, step):
    """First sign change of f from < 0 to >= 0 on [t0, t1], refined."""
    a, fa = mpf(t0), f(mpf(t0))
    assert fa < 0
    while a < t1:
        b = min(a + step, mpf(t1))
        fb = f(b)
        if fb >= 0:
            return mpmath.findroot(f, (a, b), solver="anderson")
        a, fa = b, fb
    return None


# --------------------------------------------------------------------------
# scalar plant: explicit solution between spikes, chained spike by spike
# --------------------------------------------------------------------------
def scalar_closed_form(a, b, c, alpha, mu, delta, x0, xi0, t_final, nmax):
    """Spikes of x' = a x, y = c x with one pair, from explicit formulas.

    Between jumps x(s) = x_j e^{a s}; if y > 0 the first potential is
    xi1(s) = xi1_j e^{-mu1 s} + c x_j (e^{a s} - e^{-mu1 s}) / (a + mu1)
    and the second decays; symmetrically if y < 0.
    """
    a, b, c = mpf(a), mpf(b), mpf(c)
    al = [mpf(alpha[0]), mpf(alpha[1])]
    mu = [mpf(mu[0]), mpf(mu[1])]
    de = [mpf(delta[0]), mpf(delta[1])]
    x, xi = mpf(x0), [mpf(xi0[0]), mpf(xi0[1])]
    t = mpf(0)
    out = []
    while len(out) < nmax:
        for l in (0, 1):  # jumps enabled now
            if xi[l] >= de[l]:
                x += (-1 if l == 0 else 1) * b * al[l]
                xi[l] = mpf(0)
                out.append((t, 0, l + 1))
        y = c * x
        l = 0 if y > 0 else 1  # the potential driven on this flow
        sgn = 1 if l == 0 else -1
        xj, xil, xio = x, xi[l], xi[1 - l]

        def pot(s, xj=xj, xil=xil, l=l, sgn=sgn):
            return (xil * mpmath.exp(-mu[l] * s) + sgn * c * xj
                    * (mpmath.exp(a * s) - mpmath.exp(-mu[l] * s)) / (a + mu[l]))

        s = _first_crossing(lambda s: pot(s) - de[l], 0, t_final - t, mpf("0.002"))
        if s is None:
            break
        t += s
        x = xj * mpmath.exp(a * s)
        xi[l] = de[l]
        xi[1 - l] = xio * mpmath.exp(-mu[1 - l] * s)
    return out[:nmax]


SCALAR_CASES = {
    "paper_symmetric": dict(a=1, b=1, c=1, alpha=(0.5, 0.5), mu=(0.5, 0.5),
                            delta=(0.1, 0.1), x0=20, xi0=(0, 0), t_final=8, nmax=60),
    "paper_asymmetric": dict(a=1, b=1, c=1, alpha=(0.3, 0.5), mu=(0.2, 0.5),
                             delta=(0.1, 0.2), x0=20, xi0=(0, 0), t_final=12,
                             nmax=80),
    "stable_negative_start": dict(a=-0.5, b=2.0, c=1.5, alpha=(0.2, 0.35),
                                  mu=(0.7, 0.3), delta=(0.15, 0.05), x0=-8.0,
                                  xi0=(0.05, 0.02), t_final=20, nmax=50),
    "unstable_fast": dict(a=2.5, b=-0.5, c=-2.0, alpha=(0.4, 0.7), mu=(1.5, 0.1),
                          delta=(0.3, 0.2), x0=0.7, xi0=(0.0, 0.1), t_final=15,
                          nmax=60),
}


@pytest.mark.parametrize("name", list(SCALAR_CASES))
def test_scalar_closed_form_chain(name):
    cs = SCALAR_CASES[name]
    with mp.workdps(DPS):
        expected = scalar_closed_form(**cs)
    got = reference_spikes([[cs["a"]]], [[cs["b"]]], [[cs["c"]]],
                           [pair(cs["alpha"], cs["mu"], cs["delta"])],
                           [cs["x0"]], cs["t_final"], xi0=[cs["xi0"]],
                           max_spikes=cs["nmax"])
    assert len(expected) >= 10
    assert [(p, k) for _, p, k in got] == [(p, k) for _, p, k in expected]
    for (tg, _, _), (te, _, _) in zip(got, expected):
        assert abs(tg - te) < TIGHT * (1 + abs(te))


def test_paper_first_spike_closed_form():
    # xi1(t) = 20 (e^t - e^{-mu t}) / (1 + mu) = delta
    with mp.workdps(DPS):
        t1 = mpmath.findroot(
            lambda t: 20 * (mpmath.exp(t) - mpmath.exp(-mpf(0.5) * t)) / (1 + mpf(0.5))
            - mpf(0.1), mpf("0.005"))
        got = reference_spikes([[1.0]], [[1.0]], [[1.0]], [pair(0.5, 0.5, 0.1)],
                               [20.0], 1.0, max_spikes=1)
        assert got[0][1:] == (0, 1)
        assert abs(got[0][0] - t1) < mpf(10) ** -36
        assert mpmath.nstr(got[0][0], 14) == "0.0049937500324609"


# --------------------------------------------------------------------------
# harmonic oscillator: the output changes sign during the flow
# y = 2 cos t for x0 = (2, 0), A = [[0, 1], [-1, 0]], C = [1, 0]
# --------------------------------------------------------------------------
OSC = dict(A=[[0.0, 1.0], [-1.0, 0.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0]])


def _xi1_osc(t, mu):
    # integral_0^t e^{-mu (t-s)} 2 cos s ds, valid while cos > 0
    return 2 * (mu * mpmath.cos(t) + mpmath.sin(t) - mu * mpmath.exp(-mu * t)) / (1 + mu**2)


def _xi2_osc(t, mu):
    # integral_{pi/2}^t e^{-mu (t-s)} (-2 cos s) ds, valid on (pi/2, 3 pi/2)
    return -2 * ((mu * mpmath.cos(t) + mpmath.sin(t))
                 - mpmath.exp(-mu * (t - mpmath.pi / 2))) / (1 + mu**2)


def test_oscillator_first_spike_neuron1():
    with mp.workdps(DPS):
        mu = mpf(0.3)
        t1 = mpmath.findroot(lambda t: _xi1_osc(t, mu) - mpf(0.5), (mpf(0), mpf(1.5)),
                             solver="anderson")
        got = reference_spikes(OSC["A"], OSC["B"], OSC["C"], [pair(0.1, 0.3, 0.5)],
                               [2.0, 0.0], 3.0, max_spikes=1)
        assert got[0][1:] == (0, 1)
        assert abs(got[0][0] - t1) < TIGHT


def test_oscillator_sign_change_then_neuron2():
    # neuron 1 never fires (huge threshold); neuron 2 integrates -y after pi/2
    with mp.workdps(DPS):
        mu2 = mpf(0.3)
        t2 = mpmath.findroot(lambda t: _xi2_osc(t, mu2) - mpf(0.5),
                             (mpmath.pi / 2 + mpf("1e-9"), mpmath.pi), solver="anderson")
        res = reference_simulate(OSC["A"], OSC["B"], OSC["C"],
                                 [pair((0.1, 0.25), (0.4, 0.3), (10.0, 0.5))],
                                 [2.0, 0.0], 3.0, max_spikes=1)
        s = res["spikes"][0]
        assert (s["pair"], s["neuron"]) == (0, 2)
        assert abs(s["time"] - t2) < TIGHT
        # jump: x+ = x + B alpha2, potential 2 reset, potential 1 untouched
        x_exact = [2 * mpmath.cos(t2), -2 * mpmath.sin(t2)]
        for i in range(2):
            assert abs(s["state_before"][i] - x_exact[i]) < TIGHT
        assert abs(s["state_after"][1] - (x_exact[1] + mpf(0.25))) < TIGHT
        assert s["potentials_after"][0][1] == 0
        # potential 1 decays after pi/2 from its value there
        xi1_half = _xi1_osc(mpmath.pi / 2, mpf(0.4))
        xi1_t2 = xi1_half * mpmath.exp(-mpf(0.4) * (t2 - mpmath.pi / 2))
        assert abs(s["potentials_after"][0][0] - xi1_t2) < TIGHT


def _osc_xi1_max(mu):
    tmax = mpmath.findroot(lambda t: -mu * _xi1_osc(t, mu) + 2 * mpmath.cos(t),
                           (mpf("0.1"), mpmath.pi / 2), solver="anderson")
    return tmax, _xi1_osc(tmax, mu)


@pytest.mark.parametrize("hfac", [0.25, 1.0, 3.0])
def test_tangential_approach_just_below_threshold_fires(hfac):
    # threshold 1e-9 below the maximum of xi1: both crossings lie within
    # ~1e-4 of the maximum, far inside one grid step, with the same sign of
    # xi1 - delta at every grid point.  The extremum check must catch it.
    with mp.workdps(DPS):
        mu = mpf(0.3)
        tmax, vmax = _osc_xi1_max(mu)
        delta = float(vmax - mpf("1e-9"))
        t1 = mpmath.findroot(lambda t: _xi1_osc(t, mu) - mpf(delta),
                             (tmax - mpf("0.01"), tmax), solver="anderson")
        got = reference_spikes(OSC["A"], OSC["B"], OSC["C"],
                               [pair(0.1, 0.3, (delta, 50.0))], [2.0, 0.0], 1.5,
                               max_spikes=1, hfac=hfac)
        assert len(got) == 1 and got[0][1:] == (0, 1)
        assert abs(got[0][0] - t1) < mpf(10) ** -28
        assert abs(got[0][0] - tmax) < mpf("1e-3")


@pytest.mark.parametrize("hfac", [0.25, 3.0])
def test_tangential_approach_just_above_threshold_does_not_fire(hfac):
    with mp.workdps(DPS):
        mu = mpf(0.3)
        _, vmax = _osc_xi1_max(mu)
        delta = float(vmax + mpf("1e-9"))
        got = reference_spikes(OSC["A"], OSC["B"], OSC["C"],
                               [pair(0.1, 0.3, (delta, 50.0))], [2.0, 0.0], 1.5,
                               hfac=hfac)
        assert got == []


def test_pure_integrator_neuron_mu_zero():
    # mu = 0: xi1 = int_0^t e^s ds = e^t - 1 = delta  ->  t = log(1 + delta)
    with mp.workdps(DPS):
        got = reference_spikes([[1.0]], [[1.0]], [[1.0]], [pair(0.25, 0.0, 0.3)], [1.0], 2.0,
                               max_spikes=1)
        assert abs(got[0][0] - mpmath.log(1 + mpf(0.3))) < TIGHT


def test_zero_state_never_spikes():
    # y is identically zero: no sign to choose, no potential ever grows
    res = reference_simulate(OSC["A"], OSC["B"], OSC["C"], [pair(0.1, 0.3, 0.5)],
                             [0.0, 0.0], 50.0)
    assert res["spikes"] == [] and res["t_end"] == 50


def test_output_starting_at_zero_takes_sign_of_derivative():
    # x0 = (0, 1): y = sin t starts at 0 and grows, so neuron 1 integrates:
    # xi1 = (mu sin t - cos t + e^{-mu t}) / (1 + mu^2)
    with mp.workdps(DPS):
        mu = mpf(0.5)
        t1 = mpmath.findroot(lambda t: (mu * mpmath.sin(t) - mpmath.cos(t) + mpmath.exp(-mu * t))
                             / (1 + mu**2) - mpf(0.2), (mpf("0.01"), mpf(1.5)), solver="anderson")
        got = reference_spikes(OSC["A"], OSC["B"], OSC["C"], [pair(0.1, 0.5, 0.2)],
                               [0.0, 1.0], 3.0, max_spikes=1)
        assert got[0][1:] == (0, 1)
        assert abs(got[0][0] - t1) < TIGHT


def test_restart_from_recorded_jump_reproduces_the_rest():
    kw = dict(E=[[0.3], [0.0], [1.0], [0.2]],
              v=([0.0, 0.7, 1.9, 3.0], [[0.2], [-0.4], [0.1], [0.3]], "zero"))
    full = reference_simulate(MIMO["A"], MIMO["B"], MIMO["C"], MIMO["pairs"], MIMO["x0"],
                              4.0, max_spikes=30, **kw)["spikes"]
    j = 12
    rest = reference_simulate(MIMO["A"], MIMO["B"], MIMO["C"], MIMO["pairs"],
                              full[j]["state_after"], 4.0, xi0=full[j]["potentials_after"],
                              t_start=full[j]["time"], max_spikes=30 - j - 1, **kw)["spikes"]
    assert [(s["pair"], s["neuron"]) for s in rest] == [(s["pair"], s["neuron"]) for s in full[j + 1:]]
    for a, b in zip(rest, full[j + 1:]):
        assert abs(a["time"] - b["time"]) < mpf(10) ** -30


# --------------------------------------------------------------------------
# simultaneity rule and initial potentials
# --------------------------------------------------------------------------
def test_initial_potentials_fire_at_zero_in_pair_order():
    A, B, C = [[0.5, 0.0], [0.0, -1.0]], [[1.0, 0.0], [0.0, 2.0]], [[1.0, 0.0], [0.0, 1.0]]
    pairs = [pair((0.1, 0.2), 0.5, 0.1, output=0, input=0),
             pair((0.3, 0.4), 0.5, (0.2, 0.5), output=1, input=1)]
    res = reference_simulate(A, B, C, pairs, [1.0, -1.0], 0.0,
                             xi0=[[0.2, 0.3], [0.0, 0.5]])
    sp = res["spikes"]
    assert [(s["time"], s["pair"], s["neuron"]) for s in sp] == [(0, 0, 1), (0, 0, 2), (0, 1, 2)]
    x = [mpf(1), mpf(-1)]
    with mp.workdps(DPS):
        for s, dx in zip(sp, ([-mpf(0.1), 0], [mpf(0.2), 0], [0, 2 * mpf(0.4)])):
            assert s["state_before"] == x
            x = [a + d for a, d in zip(x, dx)]
            assert s["state_after"] == x
    assert sp[-1]["potentials_after"] == [[0, 0], [0, 0]]
    assert sp[0]["potentials_after"] == [[0, mpf(0.3)], [0, mpf(0.5)]]


def test_identical_pairs_fire_simultaneously_in_order():
    pairs = [pair(0.5, 0.5, 0.1), pair(0.5, 0.5, 0.1)]
    single = reference_spikes([[1.0]], [[1.0]], [[1.0]], [pair(1.0, 0.5, 0.1)],
                              [20.0], 5.0, max_spikes=20)
    double = reference_spikes([[1.0]], [[1.0]], [[1.0]], pairs, [20.0], 5.0,
                              max_spikes=40)
    # two identical pairs of amplitude 0.5 act as one pair of amplitude 1
    assert len(double) == 40
    for j, (t, p, k) in enumerate(double):
        ts, ps, ks = single[j // 2]
        assert (p, k) == (j % 2, ks)
        assert abs(t - ts) < mpf(10) ** -35


# --------------------------------------------------------------------------
# signals
# --------------------------------------------------------------------------
def test_constant_disturbance_closed_form():
    # x' = x + c: x = (x0 + c) e^t - c, xi1 = (x0+c)(e^t - e^{-mu t})/(1+mu)
    #                                          - c (1 - e^{-mu t}) / mu
    with mp.workdps(DPS):
        c, x0, mu, delta = mpf(-0.7), mpf(2.0), mpf(0.5), mpf(0.3)
        f = lambda t: ((x0 + c) * (mpmath.exp(t) - mpmath.exp(-mu * t)) / (1 + mu)
                       - c * (1 - mpmath.exp(-mu * t)) / mu - delta)
        t1 = _first_crossing(f, 0, 2, mpf("0.01"))
        got = reference_spikes([[1.0]], [[1.0]], [[1.0]], [pair(0.5, 0.5, 0.3)],
                               [2.0], 2.0, v=([0.0], [[-0.7]], "hold"), max_spikes=1)
        assert abs(got[0][0] - t1) < TIGHT


def test_noise_ramp_sign_change_closed_form():
    # A = 0: x = 1; w(t) = -t, so y = 1 - t changes sign at t = 1 by noise only;
    # xi2(1 + u) = u/mu - (1 - e^{-mu u})/mu^2
    with mp.workdps(DPS):
        mu2, d2 = mpf(0.5), mpf(0.05)
        u = mpmath.findroot(lambda u: u / mu2 - (1 - mpmath.exp(-mu2 * u)) / mu2**2 - d2,
                            (mpf("1e-6"), mpf(1)), solver="anderson")
        got = reference_spikes([[0.0]], [[1.0]], [[1.0]],
                               [pair(0.2, (0.3, 0.5), (10.0, 0.05))], [1.0], 3.0,
                               w=([0.0, 10.0], [[0.0], [-10.0]], "hold"), max_spikes=1)
        assert got[0][1:] == (0, 2)
        assert abs(got[0][0] - (1 + u)) < TIGHT


def test_noise_after_zero_jump_of_output():
    # A = 0, x = 1, w: 0 -> -3 on [0, 2] then zero: y = 1 - 1.5 t on [0, 2)
    # (negative after 2/3), y = 1 after t = 2.  xi1 integrates on [0, 2/3],
    # leaks until 2, then xi1' = -mu xi1 + 1.
    with mp.workdps(DPS):
        mu, d1 = mpf(0.5), mpf(0.8)
        t0 = mpf(2) / 3
        xi_a = mpmath.quad(lambda s: mpmath.exp(-mu * (t0 - s)) * (1 - mpf(1.5) * s), [0, t0])
        x2 = xi_a * mpmath.exp(-mu * (2 - t0))
        u = mpmath.findroot(lambda u: x2 * mpmath.exp(-mu * u) + (1 - mpmath.exp(-mu * u)) / mu - d1,
                            (mpf(0), mpf(5)), solver="anderson")
        got = reference_spikes([[0.0]], [[1.0]], [[1.0]],
                               [pair(0.2, 0.5, (0.8, 100.0))], [1.0], 6.0,
                               w=([0.0, 2.0], [[0.0], [-3.0]], "zero"), max_spikes=1)
        assert got[0][1:] == (0, 1)
        assert abs(got[0][0] - (2 + u)) < TIGHT


def test_disturbance_held_before_first_breakpoint_then_ramp():
    # A = 0, E = 1: v = 0.3 before t = 1, ramps to 2.3 at t = 3, held after.
    # x(t) is piecewise polynomial; xi1 = int e^{-mu (t-s)} x(s) ds via quad.
    with mp.workdps(DPS):
        mu, d1, x0 = mpf(0.1), mpf(1.0), mpf(0.2)

        slope = (mpf(2.3) - mpf(0.3)) / 2  # the float data, not exactly 1

        def x(s):
            if s <= 1:
                return x0 + mpf(0.3) * s
            if s <= 3:
                return x0 + mpf(0.3) * s + slope * (s - 1) ** 2 / 2
            return x0 + mpf(0.3) * 3 + slope * 2 + mpf(2.3) * (s - 3)

        def xi1(t):
            pts = [p for p in (0, 1, 3) if p < t] + [t]
            return mpmath.quad(lambda s: mpmath.exp(-mu * (t - s)) * x(s), pts)

        t1 = _first_crossing(lambda t: xi1(t) - d1, mpf("1e-9"), 5, mpf("0.25"))
        got = reference_spikes([[0.0]], [[1.0]], [[1.0]], [pair(0.2, 0.1, (1.0, 9.0))],
                               [0.2], 5.0, E=[[1.0]],
                               v=([1.0, 3.0], [[0.3], [2.3]], "hold"), max_spikes=1)
        assert got[0][1:] == (0, 1)
        assert abs(got[0][0] - t1) < mpf(10) ** -30


# --------------------------------------------------------------------------
# internal consistency: the grid step must not matter
# --------------------------------------------------------------------------
MIMO = dict(
    A=[[0.2, 1.0, 0.0, 0.0], [-1.5, 0.1, 0.3, 0.0], [0.0, 0.0, -0.4, 2.0],
       [0.0, -0.5, -2.0, -0.4]],
    B=[[0.0, 0.0], [1.0, 0.0], [0.0, 0.5], [0.0, 1.0]],
    C=[[1.0, 0.0, 0.5, 0.0], [0.0, 0.0, 1.0, -0.3]],
    pairs=[pair((0.3, 0.2), (0.5, 0.8), (0.1, 0.15), output=0, input=0),
           pair((0.25, 0.35), (0.3, 0.6), (0.2, 0.12), output=1, input=1),
           pair(0.15, (1.0, 0.4), (0.3, 0.25), output=0, input=1)],
    x0=[1.5, -0.5, 0.8, 0.3],
)


def test_grid_step_invariance_mimo_with_signals():
    kw = dict(max_spikes=60, E=[[0.3], [0.0], [1.0], [0.2]],
              v=([0.0, 0.7, 1.9, 3.0], [[0.2], [-0.4], [0.1], [0.3]], "zero"),
              w=([0.5, 1.5, 2.5], [[0.0, 0.05], [0.1, -0.1], [-0.05, 0.0]], "hold"))
    runs = [reference_spikes(MIMO["A"], MIMO["B"], MIMO["C"], MIMO["pairs"],
                             MIMO["x0"], 6.0, hfac=h, **kw) for h in (0.25, 0.07, 1.5)]
    assert len(runs[0]) >= 30
    assert len({p for _, p, _ in runs[0]}) == 3
    for other in runs[1:]:
        assert [s[1:] for s in other] == [s[1:] for s in runs[0]]
        for a, b in zip(other, runs[0]):
            assert abs(a[0] - b[0]) < mpf(10) ** -30


def test_precision_convergence():
    # 40 and 60 digits agree to ~35 digits on a complex-eigenvalue case
    args = (MIMO["A"], MIMO["B"], MIMO["C"], MIMO["pairs"], MIMO["x0"], 4.0)
    r40 = reference_spikes(*args, max_spikes=40, dps=40)
    r60 = reference_spikes(*args, max_spikes=40, dps=60)
    assert [s[1:] for s in r40] == [s[1:] for s in r60]
    with mp.workdps(60):
        for a, b in zip(r40, r60):
            assert abs(a[0] - b[0]) < mpf(10) ** -33


def test_flow_between_spikes_matches_expm_and_quadrature():
    """Independent check of the flow: between consecutive spikes the plant
    state follows expm(A dt), the potential that fires sits at its threshold,
    and every potential equals its variation-of-constants integral
    xi(t) = e^{-mu dt} xi(t_j) + int e^{-mu (t - s)} max(0, +-y(s)) ds
    (y from the eigendecomposition of A, quadrature split at the sign
    changes of y)."""
    A, B, C = MIMO["A"], MIMO["B"], MIMO["C"]
    res = reference_simulate(A, B, C, MIMO["pairs"], MIMO["x0"], 3.0, max_spikes=40)
    sp = res["spikes"]
    with mp.workdps(DPS):
        Am = mpmath.matrix(A)
        lam, V = mpmath.eig(Am)
        Vinv = V**-1
        checked = 0
        for j in range(len(sp) - 1):
            a, b = sp[j], sp[j + 1]
            dt = b["time"] - a["time"]
            if dt == 0:
                continue
            x_a = mpmath.matrix(a["state_after"])
            x_b = mpmath.expm(Am * dt) * x_a
            for i in range(4):
                assert abs(x_b[i] - b["state_before"][i]) < TIGHT
            k, l = b["pair"], b["neuron"]
            assert abs(b["potentials_before"][k][l - 1]
                       - mpf(MIMO["pairs"][k]["delta"][l - 1])) < TIGHT
            if checked >= 6 or dt < mpf("0.01"):
                continue
            coef = Vinv * x_a
            for kk, pr in enumerate(MIMO["pairs"]):
                o = pr["output"]
                cv = [sum(mpf(C[o][r]) * V[r, c] for r in range(4)) * coef[c] for c in range(4)]
                y = lambda s, cv=cv: mpmath.re(sum(cc * mpmath.exp(ll * s) for cc, ll in zip(cv, lam)))
                grid = [dt * i / 400 for i in range(401)]
                cuts = [mpf(0)]
                for s0, s1 in zip(grid, grid[1:]):
                    if (y(s0) > 0) != (y(s1) > 0):
                        cuts.append(mpmath.findroot(y, (s0, s1), solver="anderson"))
                cuts.append(dt)
                for ll, sgn in ((1, 1), (2, -1)):
                    mu = mpf(pr["mu"][ll - 1] if hasattr(pr["mu"], "__iter__") else pr["mu"])
                    integ = mpf(0)
                    for c0, c1 in zip(cuts, cuts[1:]):
                        mid = (c0 + c1) / 2
                        if sgn * y(mid) > 0:
                            integ += mpmath.quad(lambda s: mpmath.exp(-mu * (dt - s)) * sgn * y(s), [c0, c1])
                    expect = mpmath.exp(-mu * dt) * a["potentials_after"][kk][ll - 1] + integ
                    assert abs(b["potentials_before"][kk][ll - 1] - expect) < mpf(10) ** -28
            checked += 1
        assert checked == 6
