"""Tests for neurospike.theory.analog (with .l1 and .gain_design): the analogue equivalent and its global practical bound.

The bound is checked against engine runs at every jump side (``PracticalBound.check``), the
change of coordinates against the run's exact samples, and the certified L1 norms against an
independent mpmath computation (zeros of the impulse response located to 30 digits, |h|
integrated in closed form between them).
"""

from __future__ import annotations

import doctest

import control as ct
import mpmath as mp
import numpy as np
import pytest

import neurospike as ns
from neurospike.theory import analog, arc_check, bound, gain_design, l1, l1_modal

PAPER_PLANT = ns.Plant([[1.0]], [[1.0]], [[1.0]])
PAPER_PAIR = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)


def test_docstring_examples():
    failures, tried = doctest.testmod(analog, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failures == 0
    for module in (bound, gain_design, l1, l1_modal, arc_check):
        assert doctest.testmod(module, optionflags=doctest.ELLIPSIS).failed == 0


def test_exported_from_theory():
    assert ns.theory.analog_equivalent is analog.analog_equivalent
    assert ns.theory.practical_bound is bound.practical_bound
    assert ns.theory.design_from_gain is gain_design.design_from_gain


# --------------------------------------------------------------------------- the paper's example


def test_paper_example_bound_and_tightness():
    eq = analog.analog_equivalent(PAPER_PLANT, PAPER_PAIR)
    assert eq.A_cl.item() == -4.0 and eq.G.item() == pytest.approx(-17.5)  # g (A_cl + mu) b = 5 (-3.5)
    b = bound.practical_bound(PAPER_PLANT, PAPER_PAIR, initial_state=[20.0])
    # |eta| <= |G| delta / |A_cl| = 0.4375 and |x - eta| = g |s| <= alpha = 0.5
    assert b.covered and b.hurwitz and b.norm == "inf"
    assert b.ultimate_inf == pytest.approx(0.9375, rel=1e-9) and b.rigorous and 0 < b.certified_error < 1e-6
    res = ns.simulate(PAPER_PLANT, PAPER_PAIR, t_final=20.0, initial_state=[20.0])
    c = b.check(res)
    assert c.ok, str(c)
    arc = res.hybrid_arc()
    limit_cycle = float(np.abs(arc.states[:, arc.time >= 10.0]).max())
    assert limit_cycle == pytest.approx(0.3746, abs=5e-4)
    assert b.ultimate_inf / limit_cycle < 3.0  # 2.50: within the 3x asked for
    # Theorem 1 gives nothing from x(0) = 20; this bound holds from any initial state.
    assert b.dwell_time[0, 0] <= float(np.diff(res.spikes.time).min())


def test_paper_asymmetric_example_is_covered_by_small_gain():
    pair = ns.NeuronPair(alpha=(0.3, 0.5), mu=(0.2, 0.5), delta=(0.1, 0.2))
    b = bound.practical_bound(PAPER_PLANT, pair, initial_state=[20.0])
    assert b.covered and 0 < b.small_gain < 1 and "small gain" in b.method
    res = ns.simulate(PAPER_PLANT, pair, t_final=40.0, initial_state=[20.0])
    c = b.check(res)
    assert c.ok and c.observed_after.size, str(c)


def test_small_gain_failure_is_reported_not_covered():
    pair = ns.NeuronPair(alpha=(1.0, 0.01), mu=0.5, delta=0.1)  # gains 10 and 0.1
    b = bound.practical_bound(PAPER_PLANT, pair, initial_state=[1.0])
    assert b.hurwitz and not b.covered and b.small_gain >= 1
    assert "small-gain" in b.reason and "not covered" in str(b)
    assert np.all(np.isinf(b.ultimate)) and np.all(np.isinf(b.transient([0.0, 1.0])))


# --------------------------------------------------------------------------- not Hurwitz


def test_not_hurwitz_is_reported_and_diverges():
    pair = ns.NeuronPair(alpha=0.05, mu=0.5, delta=0.1)  # g = 0.5 < a = 1: A_cl = +0.5
    b = bound.practical_bound(PAPER_PLANT, pair, initial_state=[1.0])
    assert not b.hurwitz and not b.covered and "not Hurwitz" in b.reason
    assert b.spectral_abscissa == pytest.approx(0.5)
    # The engine proves this divergence and stops (DIVERGED); run on past the proof to see its rate.
    assert ns.simulate(PAPER_PLANT, pair, t_final=60.0, initial_state=[1.0]).termination is ns.Termination.DIVERGED
    res = ns.simulate(PAPER_PLANT, pair, t_final=60.0, initial_state=[1.0], max_jumps=20_000, state_bound=1e6,
                      stop_diverged=False)
    assert res.termination in (ns.Termination.MAX_JUMPS, ns.Termination.STATE_BOUND)
    assert abs(res.final_state[0]) > 500
    # ... at the analogue loop's rate: |x| grows like e^{0.5 t} (spikes ever faster, x ever larger).
    assert np.log(abs(res.final_state[0])) / res.t_end == pytest.approx(0.5, rel=0.05)

    # Two states, two pairs: the analogue loop has an unstable mode the pairs cannot see.
    plant = ns.Plant([[0.3, 0.0], [0.0, -1.0]], np.eye(2), [[0.0, 1.0], [0.0, 1.0]])
    pairs = [ns.NeuronPair(alpha=0.2, mu=0.1, delta=0.1, output=0, input=1),
             ns.NeuronPair(alpha=0.1, mu=0.3, delta=0.05, output=1, input=1)]
    b = bound.practical_bound(plant, pairs, initial_state=[1.0, 1.0])
    assert not b.covered and b.spectral_abscissa == pytest.approx(0.3)
    res = ns.simulate(plant, pairs, t_final=60.0, initial_state=[1.0, 1.0], state_bound=1e6)
    assert res.termination == ns.Termination.STATE_BOUND


# --------------------------------------------------------------------------- change of coordinates


def _loop_3x2():
    A = np.array([[0.5, 1.0, 0.0], [0.0, -0.2, 1.0], [-0.3, 0.0, 0.1]])
    B = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 1.0]])
    C = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]])
    pairs = (ns.NeuronPair(alpha=0.2, mu=0.7, delta=0.1, output=0, input=1),
             ns.NeuronPair(alpha=(0.12, 0.1), mu=(0.2, 0.6), delta=(0.1, 0.08), output=1, input=0),
             ns.NeuronPair(alpha=0.05, mu=0.0, delta=0.05, output=0, input=0))
    return ns.Plant(A, B, C), pairs


def test_eta_is_continuous_across_jumps_and_obeys_the_analogue_flow():
    plant, pairs = _loop_3x2()
    eq = analog.analog_equivalent(plant, pairs)
    assert np.max(np.linalg.eigvals(eq.A_cl).real) < 0
    res = ns.simulate(plant, pairs, t_final=15.0, initial_state=[4.0, -3.0, 2.0])
    sp = res.spikes
    assert len(sp) > 50
    before = eq.eta(sp.state_before.T, np.moveaxis(sp.potentials_before, 0, -1))
    after = eq.eta(sp.state_after.T, np.moveaxis(sp.potentials_after, 0, -1))
    assert np.max(np.abs(after - before)) <= 1e-12 * (1 + np.abs(before).max())
    # Along flows: central differences of eta against A_cl eta + G_xi xi + E v, v = -d |y|.
    gaps = np.diff(sp.time)
    idx = np.nonzero(gaps > 1e-3)[0][:40]
    mids, hs = (sp.time[idx] + sp.time[idx + 1]) / 2, gaps[idx] * 1e-3
    smp = res.sample(np.concatenate([mids - hs, mids, mids + hs]))
    k = idx.size
    eta = eq.eta(smp.states, smp.potentials)
    d_num = (eta[:, 2 * k:] - eta[:, :k]) / (2 * hs)
    xi = smp.potentials[:, :, k:2 * k].reshape(2 * len(pairs), k)
    y = eq.C_y @ smp.states[:, k:2 * k]
    rhs = eq.A_cl @ eta[:, k:2 * k] + eq.G_xi @ xi + eq.E @ (-eq.sector[:, None] * np.abs(y))
    assert np.max(np.abs(d_num - rhs)) <= 1e-5 * (1 + np.abs(rhs).max())
    # The python-control model carries the same matrices.
    sysm = eq.system
    assert sysm.ninputs == 3 * len(pairs) and sysm.noutputs == plant.nstates + len(pairs)
    assert np.allclose(sysm.A, eq.A_cl) and np.allclose(sysm.D[:plant.nstates, :2 * len(pairs)], eq.F)
    with pytest.raises(ValueError, match="symmetric"):
        eq.G  # noqa: B018


def test_symmetric_analogue_matches_the_formula_with_shared_channels():
    # Two pairs on one input and one output: gains add up in K.
    plant = ns.Plant([[0.0, 1.0], [1.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0], [1.0, 1.0]])
    pairs = [ns.NeuronPair(alpha=0.3, mu=0.2, delta=0.1, output=0, input=0),
             ns.NeuronPair(alpha=0.1, mu=1.0, delta=0.05, output=0, input=0),
             ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.1, output=1, input=0)]
    eq = analog.analog_equivalent(plant, pairs)
    assert eq.symmetric and np.allclose(eq.K, [[5.0, 2.0]])
    assert np.allclose(eq.A_cl, plant.A - plant.B @ eq.K @ plant.C)
    for k, p in enumerate(pairs):
        g, b = p.alpha[0] / p.delta[0], plant.B[:, 0]
        assert np.allclose(eq.G[:, k], g * (eq.A_cl + p.mu[0] * np.eye(2)) @ b)
    s = eq.symmetric_system()
    assert s.ninputs == 3 and s.noutputs == 2


# --------------------------------------------------------------------------- certified L1 norms


def _l1_mpmath(A, c, b, dps=30):
    """int_0^inf |c e^{At} b| dt from the eigendecomposition: zeros by findroot, |h| in closed form."""
    with mp.workdps(dps):
        lam, V = mp.eig(mp.matrix(A.tolist()))
        w = mp.lu_solve(V, mp.matrix(b.tolist()))
        cv = mp.matrix([c.tolist()]) * V
        r = [cv[0, i] * w[i] for i in range(len(lam))]
        h = lambda t: mp.re(mp.fsum(ri * mp.exp(li * t) for ri, li in zip(r, lam)))  # noqa: E731
        H = lambda t: mp.re(mp.fsum(ri / li * mp.exp(li * t) for ri, li in zip(r, lam)))  # noqa: E731
        decay = -max(float(mp.re(li)) for li in lam)
        T = 70.0 / decay
        ts = np.linspace(0.0, T, 40_001)
        rf, lf = np.array([complex(ri) for ri in r]), np.array([complex(li) for li in lam])
        hv = np.real(np.exp(np.outer(ts, lf)) @ rf)  # only to bracket the sign changes
        pts = [mp.mpf(0)]
        for i in np.nonzero(hv[:-1] * hv[1:] < 0)[0]:
            pts.append(mp.findroot(h, (mp.mpf(ts[i]), mp.mpf(ts[i + 1])), solver="anderson"))
        total = mp.fsum(abs(H(q) - H(p)) for p, q in zip(pts[:-1], pts[1:])) + abs(H(pts[-1]))
        return float(total)


@pytest.mark.parametrize("case", ["scalar", "oscillator", "non_normal", "random_mimo"])
def test_certified_l1_against_mpmath(case):
    rng = np.random.default_rng(7)
    if case == "scalar":
        A, C, B = np.array([[-4.0]]), np.array([[1.0]]), np.array([[-17.5]])
    elif case == "oscillator":  # lightly damped: about 130 sign changes
        A, C, B = np.array([[-0.2, 3.0], [-3.0, -0.2]]), np.array([[1.0, 0.0]]), np.array([[0.3], [1.0]])
    elif case == "non_normal":  # transient growth by a factor of ~50
        A = np.array([[-1.0, 10.0, 0.0], [0.0, -1.1, 10.0], [0.0, 0.0, -1.2]])
        C, B = np.array([[1.0, -0.5, 0.2]]), np.array([[0.0], [1.0], [-1.0]])
    else:
        M = rng.normal(size=(5, 5))
        A = M - (np.max(np.linalg.eigvals(M).real) + 0.3) * np.eye(5)
        C, B = rng.normal(size=(2, 5)), rng.normal(size=(5, 2))
    lo, hi = l1.l1_norms(A, C, B, rtol=1e-7)
    enc = l1_modal.l1_enclosure(*(l1_modal.to_arb_mat(M) for M in (A, C, B)), rtol=1e-7)
    assert enc is not None
    for i in range(C.shape[0]):
        for j in range(B.shape[1]):
            ref = _l1_mpmath(A, C[i], B[:, j])
            assert lo[i, j] <= ref * (1 + 1e-10) and ref <= hi[i, j] * (1 + 1e-10), (lo[i, j], ref, hi[i, j])
            assert hi[i, j] - lo[i, j] <= 1e-5 * ref
            # The Arb enclosure holds with no tolerance at all.
            assert enc.lo[i, j] <= ref <= enc.hi[i, j], (enc.lo[i, j], ref, enc.hi[i, j])
            assert enc.hi[i, j] - enc.lo[i, j] <= 1e-6 * ref


# --------------------------------------------------------------------------- random plants


def _random_loop(rng):
    """A plant built around a Hurwitz analogue loop: A = A_cl + B K C with K from random pairs."""
    n, m = int(rng.integers(1, 7)), int(rng.integers(1, 4))
    ni, no = int(rng.integers(1, 4)), int(rng.integers(1, 4))
    B, C = rng.normal(size=(n, ni)), rng.normal(size=(no, n))
    links = [(int(rng.integers(ni)), int(rng.integers(no))) for _ in range(m)]
    g = np.exp(rng.uniform(np.log(0.3), np.log(3.0), size=m))
    K = np.zeros((ni, no))
    for k, (i, o) in enumerate(links):
        K[i, o] += g[k]
    M = rng.normal(size=(n, n)) / np.sqrt(n)
    M -= (np.max(np.linalg.eigvals(M).real) + rng.uniform(0.2, 2.0)) * np.eye(n)
    symmetric = rng.random() < 0.75
    pairs = []
    for k, (i, o) in enumerate(links):
        d = float(rng.uniform(0.02, 0.2))
        if symmetric:
            pairs.append(ns.NeuronPair(alpha=g[k] * d, mu=float(rng.uniform(0, 2)), delta=d, output=o, input=i))
        else:  # gains g (1 +- e), e < 0.15 (mean g keeps A_cl), thresholds and leaks differing
            dd, e = d * rng.uniform(0.5, 2.0, size=2), float(rng.uniform(-0.15, 0.15))
            pairs.append(ns.NeuronPair(alpha=tuple(g[k] * np.array([1 + e, 1 - e]) * dd),
                                       mu=tuple(rng.uniform(0, 2, size=2)), delta=tuple(dd), output=o, input=i))
    return ns.Plant(M + B @ K @ C, B, C), tuple(pairs)


def test_random_plants_never_exceed_the_bounds(record_property):
    rng = np.random.default_rng(2025)
    checks, unstable_tight, stable_open, windows = 0, [], 0, 0
    while checks < 60:  # tools/bench_guarantees.py runs 210, with and without signals
        plant, pairs = _random_loop(rng)
        x0 = rng.normal(size=plant.nstates)
        x0 *= 50.0 / np.abs(x0).max()
        b = bound.practical_bound(plant, pairs, x0)
        assert b.hurwitz
        if not b.covered:  # an asymmetric loop failing the small-gain test: said, not bounded
            assert "small-gain" in b.reason
            continue
        t_final = float(min(1.2 * b.settling_time + 10.0 / b.decay_rate, 300.0))
        res = ns.simulate(plant, pairs, t_final, x0, max_jumps=20_000)
        c = b.check(res)
        settled = res.t_end >= b.settling_time
        assert not c.violated and c.ok_transient and c.ok_dwell and c.ok == settled, f"plant {checks}:\n{c}"
        checks += 1
        windows += settled
        if np.max(np.linalg.eigvals(plant.A).real) > 0:
            if settled:  # spiking persists: a limit cycle to compare with
                unstable_tight.append(c.tightness)
        else:
            stable_open += 1  # spikes stop and x -> 0: no finite factor to state
    t = np.array(unstable_tight)
    record_property("tightness_median", float(np.median(t)))
    record_property("tightness_max", float(t.max()))
    print(f"\nbound / observed after settling, open-loop unstable ({t.size}): median {np.median(t):.3g}, "
          f"max {t.max():.3g}; open-loop stable: {stable_open}; runs reaching settling: {windows}")
    assert t.size >= 8 and stable_open >= 8
    assert windows >= 54
    assert np.median(t) < 4.0 and t.max() < 50.0


# --------------------------------------------------------------------------- design


def test_design_from_lqr_gain_with_negative_entries():
    A = np.array([[0.2, -1.0], [1.0, 0.3]])  # unstable focus
    B = np.array([[0.0], [1.0]])
    plant = ns.Plant(A, B, np.eye(2))
    K, _, _ = ct.lqr(A, B, np.eye(2), 1.0)  # [[-0.80, 1.94]]
    assert K[0, 0] < 0 < K[0, 1]
    d = gain_design.design_from_gain(plant, K, ultimate_bound=0.2, leak=0.5, initial_state=[2.0, -1.0])
    assert d.plant.noutputs == 3 and np.allclose(d.plant.C[2], [-1.0, 0.0])  # -x_1 appended
    assert np.allclose(d.analog.A_cl, A - B @ K, atol=1e-12)
    assert d.bound.covered and d.bound.ultimate_inf <= 0.2 * (1 + 1e-6)
    res = ns.simulate(d.plant, d.pairs, 40.0, [2.0, -1.0])
    assert d.bound.check(res).ok
    with pytest.raises(ValueError, match="negative feedback"):
        gain_design.design_from_gain(plant, K, threshold=0.1, negative="raise")


def test_design_from_placed_poles_and_optimal_leak():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, -1.0, 0.5]])
    B = np.array([[0.0], [0.0], [1.0]])
    poles = [-1.0, -1.5, -2.0]
    K = ct.place(A, B, poles)
    d = gain_design.design_from_gain(ns.Plant(A, B, np.eye(3)), K, threshold=0.05)
    assert np.allclose(np.sort(np.linalg.eigvals(d.analog.A_cl).real), np.sort(poles), atol=1e-8)
    fixed = gain_design.design_from_gain(ns.Plant(A, B, np.eye(3)), K, threshold=0.05, leak=0.0)
    assert d.bound.ultimate_inf <= fixed.bound.ultimate_inf
    # Homogeneity: the bound is linear in the threshold.
    half = gain_design.design_from_gain(ns.Plant(A, B, np.eye(3)), K, threshold=0.025, leak=[p.mu[0] for p in d.pairs])
    assert half.bound.ultimate_inf == pytest.approx(d.bound.ultimate_inf / 2, rel=1e-6)
    assert "spiking realisation" in str(d)


def test_design_refuses_gains_it_cannot_realise():
    plant = ns.Plant([[1.0, 0.0], [0.0, 2.0]], [[1.0], [1.0]], [[1.0, 0.0]])
    with pytest.raises(ValueError, match="measured"):
        gain_design.design_from_gain(plant, [[1.0, 1.0]], threshold=0.1)
    with pytest.raises(ValueError, match="no guarantee"):
        gain_design.design_from_gain(plant, [[3.0]], threshold=0.1)  # the second mode stays unstable
    with pytest.raises(ValueError, match="exactly one"):
        gain_design.design_from_gain(plant, [[3.0]])


# --------------------------------------------------------------------------- the result object


def test_result_object_and_check_refusals():
    b = bound.practical_bound(PAPER_PLANT, PAPER_PAIR)
    assert b.uniform is None and b.dwell_time is None and b.initial_state is None
    with pytest.raises(ValueError, match="initial state"):
        b.transient([0.0])
    text = str(b)
    assert "limsup |x|_inf <= 0.9375" in text and "rigorous enclosure" in text
    res = ns.simulate(PAPER_PLANT, PAPER_PAIR, t_final=5.0, initial_state=[3.0])
    assert b.check(res).ok  # a bound without x0 checks a run with the run's own x0
    noisy = ns.simulate(PAPER_PLANT, PAPER_PAIR, t_final=1.0, initial_state=[3.0],
                        noise=ns.PiecewiseLinear([0.0, 1.0], [0.0, 0.01]))
    c = b.check(noisy)  # checked against a bound for the run's own noise, |w| <= 0.01
    assert c.bound.noise_bound.tolist() == [0.01] and c.bound.ultimate_inf > b.ultimate_inf
    assert c.status == "not checked" and not c.ultimate_checked and not c.violated  # 1 s < settling time
    other = ns.simulate(PAPER_PLANT, ns.NeuronPair(alpha=0.5, mu=0.4, delta=0.1), t_final=1.0, initial_state=[3.0])
    with pytest.raises(ValueError, match="other pairs"):
        b.check(other)
    with pytest.raises(ValueError, match="initial_potentials"):
        bound.practical_bound(PAPER_PLANT, PAPER_PAIR, [1.0], [[-0.2, 0.0]])
    with pytest.raises(ValueError, match="initial_state"):
        bound.practical_bound(PAPER_PLANT, PAPER_PAIR, [1.0, 2.0])


def test_certify_accepts_a_practical_bound():
    res = ns.simulate(PAPER_PLANT, [PAPER_PAIR], t_final=20.0, initial_state=[20.0])
    b = ns.theory.practical_bound(PAPER_PLANT, [PAPER_PAIR], initial_state=[20.0])
    c = ns.certify(res, b)
    assert isinstance(c, ns.theory.BoundCheck) and c.ok
    with pytest.raises(ValueError, match="gamma"):
        ns.certify(res, b, gamma=0.5)


def test_design_has_a_gain_mode_and_keeps_theorem_1s():
    plant = ns.Plant([[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]])
    K, _, _ = ct.lqr(plant.A, plant.B, np.eye(2), np.eye(1))
    d = ns.design(plant, gain=K, ultimate_bound=0.2)
    assert isinstance(d, ns.theory.GainDesign) and d.bound.covered
    res = ns.simulate(d.plant, list(d.pairs), t_final=15.0, initial_state=[1.0, 0.0])
    assert ns.certify(res, ns.theory.practical_bound(d.plant, list(d.pairs), [1.0, 0.0])).ok
    assert isinstance(ns.design(1.0, 0.5, 20.0, 0.5), ns.theory.Design)
    with pytest.raises(ValueError, match="ultimate_bound= or threshold="):
        ns.design(plant, 0.5, gain=K, ultimate_bound=0.2)
    with pytest.raises(TypeError):
        ns.design(1.0, 0.5)
