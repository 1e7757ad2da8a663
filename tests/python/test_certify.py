"""Tests for neurospike.theory.certify (and empirical).

Two sources of runs:

* ``reference_run``: an exact, pure-Python solution of the scalar closed loop
  with zero initial potentials (closed-form flows, firing times by Brent's
  method to ~1e-15).  It builds an object with the attributes of
  ``ns.SimulationResult`` that certify uses, so the certificate logic is
  checked independently of the engine, and the engine is cross-checked
  against it.
* ``ns.simulate`` (the engine).
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from neurospike import theory as th

from scipy.optimize import brentq  # a dependency of neurospike: no guard that could only skip


# ---------------------------------------------------------------------------
# exact reference for x' = a x + b u, y = c x, one symmetric pair, xi(0) = 0
# ---------------------------------------------------------------------------


def reference_run(a, b, c, alpha, mu, delta, x0, t_final, max_jumps=200_000):
    """Exact closed-loop solution (zero initial potentials).

    Between spikes x(s) = x_i e^{a s}; only the neuron matching sign(c x) charges,
    xi(s) = |c x_i| (e^{a s} - e^{-mu s}) / (mu + a); the other stays at 0 (it was
    reset, or never charged).  A spike at xi = delta resets it and moves
    x by -b alpha (neuron 1, y > 0) or +b alpha (neuron 2, y < 0).
    """
    t, x = 0.0, float(x0)
    times, neur, before, after, pb, pa = [], [], [], [], [], []
    while len(times) < max_jumps:
        y = abs(c * x)
        if y == 0.0:
            break

        def f(s):
            # e^{as} - e^{-mu s} without cancellation for small s
            return y * (math.expm1(a * s) - math.expm1(-mu * s)) / (mu + a) - delta

        if f(t_final - t) < 0:
            break
        hi = min(delta / y, t_final - t)  # xi(s) >= y s e^{-mu s}: a few doublings at most
        while f(hi) < 0:
            hi *= 2.0
        s = brentq(f, 0.0, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)
        t += s
        xb = x * math.exp(a * s)
        k = 1 if c * xb > 0 else 2
        xa = xb - b * alpha if k == 1 else xb + b * alpha
        pot = np.zeros((1, 2))
        pot[0, k - 1] = delta
        times.append(t)
        neur.append(k)
        before.append([xb])
        after.append([xa])
        pb.append(pot)
        pa.append(np.zeros((1, 2)))
        x = xa
    t_end = t_final
    x_end = x * math.exp(a * (t_end - (times[-1] if times else 0.0)))
    n = len(times)
    spikes = SimpleNamespace(
        time=np.array(times, dtype=float),
        pair=np.zeros(n, dtype=int),
        neuron=np.array(neur, dtype=int),
        state_before=np.array(before, dtype=float).reshape(n, 1),
        state_after=np.array(after, dtype=float).reshape(n, 1),
        potentials_before=np.array(pb).reshape(n, 1, 2),
        potentials_after=np.array(pa).reshape(n, 1, 2),
        input=np.array([-alpha if k == 1 else alpha for k in neur], dtype=float),
    )
    return fake_result(a, b, c, alpha, mu, delta, x0, spikes, t_end, [x_end])


def fake_result(a, b, c, alpha, mu, delta, x0, spikes, t_end, final_state, potentials=None):
    pair = SimpleNamespace(
        alpha=(alpha, alpha), mu=(mu, mu), delta=(delta, delta), output=0, input=0
    )
    return SimpleNamespace(
        spikes=spikes,
        plant=SimpleNamespace(A=np.array([[a]]), B=np.array([[b]]), C=np.array([[c]])),
        pairs=(pair,),
        initial_state=np.array([x0], dtype=float),
        initial_potentials=np.zeros((1, 2)) if potentials is None else np.asarray(potentials),
        final_state=np.array(final_state, dtype=float),
        final_potentials=np.zeros((1, 2)),
        t_end=float(t_end),
        t_final=float(t_end),
        termination="T_FINAL",
    )


def synthetic(times, before, after, x0, x_end, t_end, **params):
    """A hand-made run (values need not be dynamically consistent)."""
    n = len(times)
    spikes = SimpleNamespace(
        time=np.asarray(times, dtype=float),
        state_before=np.asarray(before, dtype=float).reshape(n, 1),
        state_after=np.asarray(after, dtype=float).reshape(n, 1),
    )
    p = dict(a=1.0, b=1.0, c=1.0, alpha=0.5, mu=0.5, delta=0.1)
    p.update(params)
    return fake_result(
        p["a"], p["b"], p["c"], p["alpha"], p["mu"], p["delta"], x0, spikes, t_end, [x_end]
    )


def brute_force_dwell_ok(times, tau, t_end):
    """j - i <= (t - s)/tau + 1 over all pairs of hybrid-arc points (s, i), (t, j).

    The arc points are: start (0, 0), both sides of each jump, end (t_end, N).
    Checking them is enough because the inequality is monotone in t and s.
    """
    pts = [(0.0, 0)]
    for k, tk in enumerate(times, start=1):
        pts += [(tk, k - 1), (tk, k)]
    pts.append((t_end, len(times)))
    for s, i in pts:
        for t, j in pts:
            if s + i <= t + j and t >= s and j >= i:
                if j - i > (t - s) / tau + 1:
                    return False
    return True


# ---------------------------------------------------------------------------
# certify on synthetic runs: locations and margins are exact
# ---------------------------------------------------------------------------


G = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, sigma=0.9, x0=0.5)  # Psi 0.6, region 0.54


def test_synthetic_pass_counts_points():
    tau = G.tau
    times = [0.1, 0.1 + tau, 0.1 + 2.5 * tau]
    r = synthetic(times, [0.7, -0.6, 0.4], [0.2, -0.1, -0.1], 0.5, 0.2, 1.0)
    cert = th.certify(r, G)
    assert cert.ok and cert.state_ok and cert.dwell_ok
    assert cert.n_points == 2 * 3 + 2 and cert.n_pairs == 2
    assert cert.dwell_margin == pytest.approx(0.0, abs=1e-15)  # gap exactly tau
    assert cert.dwell_at == (times[1], 2)
    assert cert.preconditions_hold and not cert.violates_theorem
    assert cert.gamma == G.gamma


def test_synthetic_state_violation_located():
    g = G
    b1 = g.state_bound(1) + 0.25  # point (t_2, 1) before the second jump
    r = synthetic([0.1, 0.3], [0.7, b1], [0.2, 0.1], 0.5, 0.1, 1.0)
    cert = th.certify(r, g)
    assert not cert.ok and not cert.state_ok and cert.dwell_ok
    assert cert.state_margin == pytest.approx(-0.25, abs=1e-12)
    assert cert.state_at == (0.3, 1, "before jump")
    assert cert.state_violations == 1
    assert cert.violates_theorem  # preconditions hold, bound fails
    assert "VIOLATED" in str(cert)


def test_synthetic_end_point_and_after_jump():
    g = G
    r = synthetic([0.2], [0.6], [g.state_bound(1) + 1e-3], 0.5, 0.1, 1.0)
    cert = th.certify(r, g)
    assert cert.state_at[1:] == (1, "after jump")
    r = synthetic([0.2], [0.6], [0.1], 0.5, g.state_bound(1) + 2e-3, 1.0)
    cert = th.certify(r, g)
    assert cert.state_at == (1.0, 1, "end") and not cert.ok


def test_synthetic_dwell_violation_and_brute_force():
    tau = G.tau
    times = [0.05, 0.05 + 1.2 * tau, 0.05 + 2.0 * tau, 0.05 + 3.5 * tau]
    r = synthetic(times, [0.6, -0.6, 0.6, -0.6], [0.1, -0.1, 0.1, -0.1], 0.5, 0.1, 1.0)
    cert = th.certify(r, G)
    assert not cert.dwell_ok and cert.state_ok
    assert cert.dwell_margin == pytest.approx(-0.2 * tau, rel=1e-9)
    assert cert.dwell_at == (times[2], 3)
    assert cert.dwell_violations == 1
    assert not brute_force_dwell_ok(times, tau, 1.0)


@settings(max_examples=200, deadline=None)
@given(
    gaps=st.lists(st.integers(0, 24), min_size=0, max_size=8),
    t0=st.integers(0, 16),
    tau8=st.integers(1, 16),
)
def test_dwell_check_equals_all_pairs_definition(gaps, t0, tau8):
    # multiples of 1/8: all differences and sums are exact in binary floating point
    tau = tau8 / 8.0
    times = list(t0 / 8.0 + np.cumsum([0.0] + [k / 8.0 for k in gaps]))
    n = len(times)
    t_end = times[-1] + 1.0
    r = synthetic(times, [0.1] * n, [0.1] * n, 0.1, 0.1, t_end)
    g = dataclasses.replace(th.guarantee(1.0, 0.5, 0.5, 0.1, 0.5, sigma=0.9), tau=tau)
    cert = th.certify(r, g, tol=0.0)
    assert cert.dwell_ok == brute_force_dwell_ok(times, tau, t_end)


def test_preconditions_reported():
    r = synthetic([0.2], [0.6], [0.1], 0.59, 0.1, 1.0)  # outside region 0.54
    cert = th.certify(r, G)
    pre = {c.name: c for c in cert.preconditions}
    assert not pre["region"].holds and pre["region"].margin == pytest.approx(0.54 - 0.59)
    assert cert.ok and not cert.preconditions_hold and not cert.violates_theorem
    r = fake_result(1, 1, 1, 0.5, 0.5, 0.1, 0.5, r.spikes, 1.0, [0.1], potentials=[[0.05, 0]])
    pre = {c.name: c for c in th.certify(r, G).preconditions}
    assert not pre["zero_potentials"].holds and pre["zero_potentials"].value == 0.05
    r = synthetic([0.2], [0.6], [0.1], 0.5, 0.1, 1.0, delta=0.11)
    pre = {c.name: c for c in th.certify(r, G).preconditions}
    assert not pre["parameters"].holds
    bad = th.guarantee(1.0, 0.5, 0.5, 0.3, rho=0.5, x0=0.5)
    r = synthetic([0.2], [0.6], [0.1], 0.5, 0.1, 1.0, delta=0.3)
    pre = {c.name: c for c in th.certify(r, bad).preconditions}
    assert not pre["theorem"].holds and "delta" in pre["theorem"].description
    r.disturbance = object()
    pre = {c.name: c for c in th.certify(r, bad).preconditions}
    assert not pre["no_disturbance"].holds


def test_nan_state_is_a_violation():
    r = synthetic([0.2], [0.6], [0.1], 0.5, math.nan, 1.0)
    cert = th.certify(r, G)
    assert not cert.ok and cert.state_margin == -math.inf


def test_certify_rejects_non_scalar():
    r = synthetic([0.2], [0.6], [0.1], 0.5, 0.1, 1.0)
    r.plant = SimpleNamespace(A=np.eye(2), B=np.ones((2, 1)), C=np.ones((1, 2)))
    with pytest.raises(th.NotApplicableError):
        th.certify(r, G)


def test_no_jumps():
    r = synthetic([], [], [], 0.0, 0.0, 1.0)
    cert = th.certify(r, G)
    assert cert.ok and cert.n_points == 2 and cert.n_pairs == 0
    assert cert.dwell_margin == math.inf and cert.dwell_at is None


# ---------------------------------------------------------------------------
# reference solver: the paper example and the erratum (engine-free)
# ---------------------------------------------------------------------------


def test_reference_paper_example_outside_region_still_converges():
    r = reference_run(1.0, 1.0, 1.0, 0.5, 0.5, 0.1, 20.0, 10.0)
    g = th.guarantee_for(r.plant, r.pairs, x0=20.0)
    cert = th.certify(r, g)
    assert not cert.preconditions_hold
    assert [c.name for c in cert.preconditions if not c.holds] == ["region"]
    emp = th.empirical(r)
    # paper: first spike after ~0.005 s, converges to well inside 2 alpha = 1
    assert emp.first_spike == pytest.approx(0.005, rel=0.01)
    assert emp.min_isi < g.tau  # far outside the region the gaps are short
    assert emp.ultimate_bound < 0.5
    assert not cert.dwell_ok  # reported, but not a violation of the theorem
    assert not cert.violates_theorem


def _erratum_case():
    g = th.guarantee(1.0, 1.0, 0.0, 0.01, 0.01, sigma=0.7)
    return th.guarantee(1.0, 1.0, 0.0, 0.01, 0.01, sigma=0.7, x0=g.region)


def test_reference_erratum_printed_gamma_fails_proved_gamma_holds():
    g = _erratum_case()
    assert g.holds
    r = reference_run(1.0, 1.0, 1.0, 1.0, 0.0, 0.01, g.x0, 0.05)
    # mu = 0: each spike fires at x + 0.01 and removes 1 (hand computation)
    np.testing.assert_allclose(r.spikes.state_before[0, 0], g.x0 + 0.01, rtol=1e-13)
    np.testing.assert_allclose(r.spikes.state_after[0, 0], g.x0 - 0.99, rtol=1e-13)
    proved = th.certify(r, g)
    assert proved.ok and proved.preconditions_hold
    printed = th.certify(r, g, gamma=g.gamma_paper)
    assert printed.violates_theorem and not printed.state_ok and printed.dwell_ok
    assert printed.state_margin < -10.0


# ---------------------------------------------------------------------------
# random admissible parameters never violate the certificate
# ---------------------------------------------------------------------------

GAINS = [(1.0, 1.0), (2.0, 0.5), (-1.5, -0.4), (0.3, 3.0)]


@st.composite
def admissible(draw):
    a = draw(st.floats(0.1, 3.0))
    alpha = draw(st.floats(0.05, 2.0))
    mu = draw(st.floats(0.0, 2.0))
    # log-uniform: small rho (large Psi, long contraction phase) is the hard regime
    rho = 10.0 ** draw(st.floats(-2.0, math.log10(0.99)))
    b, c = draw(st.sampled_from(GAINS))
    dfrac = draw(st.one_of(st.just(1.0), st.floats(0.05, 1.0)))
    delta = dfrac * rho * c * b * alpha / (mu + a)
    smin = th.guarantee(a, alpha, mu, delta, rho, b=b, c=c).sigma_min
    sigma = smin + draw(st.floats(0.0, 0.999)) * (1.0 - smin)
    sigma = min(sigma, 0.999)
    g = th.guarantee(a, alpha, mu, delta, rho, sigma, b=b, c=c)
    x0 = draw(st.one_of(st.just(1.0), st.floats(0.0, 1.0))) * g.region
    x0 *= draw(st.sampled_from([-1.0, 1.0]))
    return th.guarantee(a, alpha, mu, delta, rho, sigma, b=b, c=c, x0=x0)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(g=admissible())
def test_reference_random_admissible_never_violates(g):
    assert g.holds
    r = reference_run(g.a, g.b, g.c, g.alpha, g.mu, g.delta, g.x0, 2.0 / g.a)
    cert = th.certify(r, g)
    assert cert.preconditions_hold
    assert cert.ok, str(cert)


@pytest.fixture(scope="module")
def ns():
    import neurospike

    return neurospike


def _simulate(ns, g, t_final, **kw):
    return ns.simulate(
        ns.Plant([[g.a]], [[g.b]], [[g.c]]),
        ns.NeuronPair(g.alpha, g.mu, g.delta),
        t_final,
        [g.x0],
        **kw,
    )


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(g=admissible())
def test_engine_random_admissible_never_violates(ns, g):
    assert g.holds
    res = _simulate(ns, g, min(4.0 / g.a, 10.0))
    assert res.termination == ns.Termination.T_FINAL
    cert = th.certify(res, g)
    assert cert.preconditions_hold, str(cert)
    assert cert.ok, str(cert)
    assert cert.n_points == len(res.hybrid_arc().time)


STRESS = [
    (rho, sigma, mu)
    for rho in (0.01, 0.02, 0.05, 0.2)
    for sigma in (0.5, 0.7, 0.9, 0.99)
    for mu in (0.0, 0.5)
]


@pytest.mark.parametrize("rho, sigma, mu", STRESS)
def test_engine_worst_case_grid(ns, rho, sigma, mu):
    # delta at its bound and x0 at the edge of the region: the proved rate is tight
    # for the first spike when mu = 0; the printed rate fails for small rho
    a, alpha = 1.0, 1.0
    delta = rho * alpha / (mu + a)
    g0 = th.guarantee(a, alpha, mu, delta, rho, max(sigma, 0.0))
    assert sigma >= g0.sigma_min  # the grid holds admissible sigmas only (sigma_min(0.2) = 0.31)
    g = th.guarantee(a, alpha, mu, delta, rho, sigma, x0=g0.region)
    assert g.holds
    res = _simulate(ns, g, 3.0)
    cert = th.certify(res, g)
    assert cert.preconditions_hold and cert.ok, str(cert)
    if mu == 0.0 and g.region > alpha:
        # first spike: x0 -> x0 + rho alpha - alpha = gamma x0 exactly
        assert res.spikes.state_after[0, 0] == pytest.approx(g.gamma * g.x0, rel=1e-9)
    if rho <= 0.02 and sigma in (0.5, 0.7):
        assert th.certify(res, g, gamma=g.gamma_paper).violates_theorem


# ---------------------------------------------------------------------------
# engine: violations are caught, and the engine agrees with the reference
# ---------------------------------------------------------------------------


def test_engine_divergent_run_is_caught(ns):
    # delta ten times above rho alpha/(mu+a): each spike is triggered only after x
    # has grown by ~delta (mu + a) = 2.5 > alpha, so x diverges.
    bound = 0.5 * 0.5 / 1.5
    g = th.guarantee(1.0, 0.5, 0.5, 10 * bound, rho=0.5, x0=5.0)
    assert [c.name for c in g.failed] == ["delta", "region"]
    # (the engine proves it at once: a = 1 against kicks of at most alpha / delta = 0.3 per
    # unit of |x|; run on to the bound, the certificate shows the violation)
    assert _simulate(ns, g, 20.0, state_bound=1e6).termination == ns.Termination.DIVERGED
    res = _simulate(ns, g, 20.0, state_bound=1e6, stop_diverged=False)
    assert res.termination == ns.Termination.STATE_BOUND
    cert = th.certify(res, g)
    assert not cert.ok and not cert.state_ok
    assert cert.state_violations > 0 and cert.state_margin < -1e5
    assert not cert.preconditions_hold and not cert.violates_theorem
    assert cert.termination == ns.Termination.STATE_BOUND


def test_engine_erratum_printed_gamma_is_violated(ns):
    g = _erratum_case()
    res = _simulate(ns, g, 0.05)
    np.testing.assert_allclose(res.spikes.state_after[0, 0], g.x0 - 0.99, rtol=1e-10)
    assert th.certify(res, g).ok
    printed = th.certify(res, g, gamma=g.gamma_paper)
    assert printed.violates_theorem
    assert printed.state_at[1] >= 1 and printed.state_margin < -10.0


@pytest.mark.parametrize(
    "params",
    [
        (1.0, 1.0, 1.0, 0.5, 0.5, 0.1, 20.0, 10.0),  # the paper's example
        (0.7, 2.0, -0.5, 0.3, 0.2, 0.01, -3.0, 5.0),  # c b < 0 is fine for the engine
        (2.0, -1.0, -2.0, 0.4, 0.0, 0.05, 1.5, 3.0),
    ],
)
def test_engine_matches_reference(ns, params):
    a, b, c, alpha, mu, delta, x0, tf = params
    if c * b < 0:
        # diverges super-exponentially (the spike rate grows with |y|): ~2000 spikes by
        # t = 0.2, millions by t = 1, so compare a short horizon
        tf = 0.2
    ref = reference_run(a, b, c, alpha, mu, delta, x0, tf)
    res = ns.simulate(ns.Plant([[a]], [[b]], [[c]]), ns.NeuronPair(alpha, mu, delta), tf, [x0])
    assert len(res.spikes) == len(ref.spikes.time)
    np.testing.assert_allclose(res.spikes.time, ref.spikes.time, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(res.spikes.neuron, ref.spikes.neuron)
    np.testing.assert_allclose(res.spikes.state_before, ref.spikes.state_before, rtol=1e-9)
    np.testing.assert_allclose(res.spikes.state_after, ref.spikes.state_after, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.final_state, ref.final_state, rtol=1e-9)


def test_engine_paper_example_figures(ns):
    res = ns.simulate(
        ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(0.5, 0.5, 0.1), 10.0, [20.0]
    )
    g = th.guarantee_for(res.plant, res.pairs, x0=20.0)
    text = th.format_guarantee(g, res)
    assert "requires rho >= 0.3" in text and "OUTSIDE" in text
    emp = th.empirical(res)
    assert emp.exact and emp.first_spike == pytest.approx(0.005, rel=0.01)
    assert emp.ultimate_bound < g.ultimate_bound
    cert = th.certify(res, g)
    assert not cert.violates_theorem


def test_engine_run_without_event_log_is_refused(ns):
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, sigma=0.9)
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, sigma=0.9, x0=g.region)
    res = _simulate(ns, g, 5.0, record_events=False)
    assert len(res.spikes) == 0 and res.metrics["spikes"] > 0
    with pytest.raises(ValueError, match="record_events=True"):
        th.certify(res, g)
    emp = th.empirical(res)  # falls back on the engine's metrics
    full = th.empirical(_simulate(ns, g, 5.0), steady_from=emp.steady_from)
    assert emp.n_spikes == full.n_spikes
    assert emp.min_isi == pytest.approx(full.min_isi, rel=1e-12)
    assert emp.ultimate_bound == pytest.approx(full.ultimate_bound, rel=1e-12)
    assert emp.min_isi_window == pytest.approx(full.min_isi_window, rel=1e-12)


def test_incomplete_log_is_refused():
    r = synthetic([0.2], [0.6], [0.1], 0.5, 0.1, 1.0)
    r.metrics = {"spikes": 5}
    with pytest.raises(ValueError, match="incomplete"):
        th.certify(r, G)
    r.recorded = False
    with pytest.raises(ValueError, match="record_events"):
        th.certify(r, G)
