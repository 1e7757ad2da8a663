"""Tests for neurospike.theory: closed-form figures, validation, design, explain.

Values are computed by hand in the tests (see the comments).  The b, c
scaling is verified by simulating the original and the transformed system.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from neurospike import theory as th


def close(x, y, rel=1e-12, abs_=1e-15):
    return math.isclose(x, y, rel_tol=rel, abs_tol=abs_)


# ---------------------------------------------------------------------------
# closed-form figures
# ---------------------------------------------------------------------------


def test_rho_half_by_hand():
    # rho = 0.5: (rho+1)^2 - 1 = 1.25, Psi = 1.5/1.25 alpha = 1.2 alpha
    a, alpha, mu, delta = 2.0, 0.5, 1.0, 0.05
    g = th.guarantee(a, alpha, mu, delta, rho=0.5, sigma=0.95)
    assert close(g.psi, 1.2 * alpha)
    assert close(g.region, 0.95 * 1.2 * alpha)
    assert close(g.delta_bound, 0.5 * alpha / 3.0)  # rho alpha / (mu + a)
    assert close(g.sigma_min, 1.25 / 2.25)  # = 5/9
    assert close(g.gamma_paper, math.sqrt(1.0 - 0.05 * 2.25))
    # proved rate: sigma Psi = 1.14 alpha > alpha, so 1 - (1-rho) alpha/(sigma Psi)
    assert close(g.gamma, 1.0 - 0.5 / 1.14)
    assert close(g.upsilon, 1.2 * alpha + 2 * alpha)
    assert close(g.tau, delta / (3.2 * alpha))
    assert close(g.ultimate_bound, 2 * alpha)
    assert close(g.rho_min, delta * 3.0 / alpha)  # 0.3
    assert g.holds
    assert [c.name for c in g.conditions] == ["delta", "sigma_lower", "sigma_upper"]
    assert all(c.holds for c in g.conditions)


def test_gamma_zero_when_region_below_alpha():
    # sigma = 0.8: sigma Psi = 0.96 alpha <= alpha, no spike starts above alpha, so
    # |x| <= 2 alpha throughout and gamma = 0 is a valid rate
    g = th.guarantee(2.0, 0.5, 1.0, 0.05, rho=0.5, sigma=0.8)
    assert close(g.region, 0.96 * 0.5)
    assert g.gamma == 0.0
    assert close(g.gamma_paper, math.sqrt(0.55))
    assert g.holds


def test_rho_quarter_by_hand():
    # rho = 1/4: (5/4)^2 - 1 = 9/16, Psi = (5/4)/(9/16) alpha = 20/9 alpha
    g = th.guarantee(a=1.0, alpha=0.9, mu=0.0, delta=0.2, rho=0.25, sigma=0.5)
    assert close(g.psi, 20.0 / 9.0 * 0.9)  # = 2.0
    assert close(g.sigma_min, 9.0 / 25.0)
    assert close(g.region, 1.0)
    assert close(g.delta_bound, 0.225)
    assert close(g.gamma_paper, math.sqrt(1.0 - 0.5 * 25.0 / 16.0))
    assert close(g.gamma, 1.0 - 0.75 * 0.9 / 1.0)  # region 1 > alpha 0.9
    assert close(g.tau, 0.2 / (2.0 + 1.8))
    assert g.holds


def test_default_sigma_is_smallest_admissible():
    # sigma_min * Psi = alpha/(1+rho): the smallest region, gamma = 0
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5)
    assert g.sigma == g.sigma_min
    assert close(g.region, 0.5 / 1.5)
    assert g.gamma == 0.0
    assert g.gamma_paper == 0.0
    assert g.holds


def test_default_sigma_with_x0_is_tightest_covering():
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, x0=-0.5)
    assert close(g.sigma, 0.5 / 0.6)  # |x0| / Psi, above sigma_min = 5/9
    assert close(g.region, 0.5)
    assert g.holds and g.conditions[-1].name == "region"
    assert g.x0 == -0.5
    # small x0: clipped at sigma_min
    g2 = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, x0=0.01)
    assert g2.sigma == g2.sigma_min and g2.holds


def test_state_bound_method():
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, sigma=0.9, x0=0.5)
    assert close(g.state_bound(0), 0.5 + 1.0)
    assert close(g.state_bound(3), g.gamma**3 * 0.5 + 1.0)
    assert close(g.state_bound(3, paper=True), g.gamma_paper**3 * 0.5 + 1.0)
    np.testing.assert_allclose(g.state_bound([0, 1]), [1.5, g.gamma * 0.5 + 1.0])


def test_psi_decreasing_and_range():
    rhos = np.linspace(1e-3, 1 - 1e-9, 2000)
    psis = np.array([th.psi_of_rho(r, 1.0) for r in rhos])
    assert np.all(np.diff(psis) < 0)
    assert close(th.psi_of_rho(1 - 1e-12), 2.0 / 3.0, rel=1e-9)
    assert th.psi_of_rho(1e-8) > 1e7


@pytest.mark.parametrize("r", [0.6667, 0.7, 1.0, 1.2, 3.0, 50.0, 1e8])
def test_rho_of_psi_roundtrip(r):
    rho = th.rho_of_psi(r, 2.0)  # alpha = 2 -> Psi/alpha = r/2
    if r / 2.0 <= 2.0 / 3.0:
        assert rho is None
    else:
        assert 0 < rho < 1
        assert close(th.psi_of_rho(rho, 2.0), r, rel=1e-12)


def test_rho_of_psi_hand_value():
    # Psi = 1.2 alpha  <=>  rho = 0.5:  r rho^2 + (2r - 1) rho - 1 = 0.3 + 0.7 - 1 = 0
    assert close(th.rho_of_psi(1.2, 1.0), 0.5)
    assert th.rho_of_psi(2.0 / 3.0, 1.0) is None
    assert th.rho_of_psi(0.1, 1.0) is None


# ---------------------------------------------------------------------------
# failing conditions are reported with margins
# ---------------------------------------------------------------------------


def test_delta_too_large_reports_margin():
    g = th.guarantee(1.0, 0.5, 0.5, delta=0.2, rho=0.3)
    assert not g.holds
    (bad,) = g.failed
    assert bad.name == "delta"
    assert close(bad.bound, 0.1)
    assert close(bad.margin, -0.1)
    assert bad.value == 0.2 and bad.relation == "<="
    assert "FAIL" in str(bad)


def test_sigma_out_of_range_is_a_failed_condition():
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, sigma=0.5)  # sigma_min = 5/9
    assert [c.name for c in g.failed] == ["sigma_lower"]
    assert close(g.failed[0].margin, 0.5 - 5.0 / 9.0)
    assert math.isnan(g.gamma_paper)  # radicand 1 - 0.5*2.25 < 0
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, sigma=1.0)
    assert [c.name for c in g.failed] == ["sigma_upper"]
    assert g.failed[0].margin == 0.0  # strict: sigma < 1


def test_x0_outside_region():
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.5, x0=0.6)  # Psi = 0.6 exactly
    assert [c.name for c in g.failed] == ["region"]
    assert g.sigma == g.sigma_min


def test_best_rho_is_admissible_despite_rounding():
    # rho = delta (mu + a) / alpha; the recomputed bound may round below delta
    for a, alpha, mu, delta in [(1, 0.5, 0.5, 0.1), (0.3, 0.7, 0.1, 0.01), (3, 1e-3, 2, 1e-4)]:
        rho = th.best_rho(a, alpha, mu, delta)
        assert close(rho, delta * (mu + a) / alpha)
        assert th.guarantee(a, alpha, mu, delta, rho).holds


# ---------------------------------------------------------------------------
# input validation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, text",
    [
        (dict(a=math.nan), "a must be finite"),
        (dict(alpha=math.inf), "alpha must be finite"),
        (dict(mu=-0.1), "-0.1"),
        (dict(alpha=0.0), "alpha must be > 0, got 0.0"),
        (dict(alpha=-1.0), "-1.0"),
        (dict(delta=0.0), "delta must be > 0"),
        (dict(delta=-2.5), "-2.5"),
        (dict(rho=0.0), "rho must be in (0, 1), got 0.0"),
        (dict(rho=1.0), "got 1.0"),
        (dict(rho=1.7), "1.7"),
        (dict(rho=math.nan), "rho must be finite"),
        (dict(sigma=math.nan), "sigma must be finite"),
        (dict(b="x"), "b must be a real number"),
    ],
)
def test_invalid_inputs_raise_valueerror(kwargs, text):
    args = dict(a=1.0, alpha=0.5, mu=0.5, delta=0.1, rho=0.5)
    args.update(kwargs)
    with pytest.raises(ValueError) as exc:
        th.guarantee(**args)
    assert text in str(exc.value)


@pytest.mark.parametrize("a", [0.0, -1.0])
def test_stable_plant_not_applicable(a):
    with pytest.raises(th.NotApplicableError, match="no guarantee is computed"):
        th.guarantee(a, 0.5, 0.5, 0.1, 0.5)
    assert issubclass(th.NotApplicableError, ValueError)


@pytest.mark.parametrize("b, c", [(1.0, -1.0), (-2.0, 0.5), (0.0, 1.0), (1.0, 0.0)])
def test_wrong_sign_gains_not_applicable(b, c):
    with pytest.raises(th.NotApplicableError, match="c\\*b > 0"):
        th.guarantee(1.0, 0.5, 0.5, 0.1, 0.5, b=b, c=c)


def test_best_rho_none_when_delta_too_large():
    # delta (mu + a) / alpha = 0.4 * 1.5 / 0.5 = 1.2 >= 1
    assert th.best_rho(1.0, 0.5, 0.5, 0.4) is None
    assert th.best_rho(1.0, 0.5, 0.5, 1.0 / 3.0 * (1 + 1e-12)) is None
    with pytest.raises(ValueError):
        th.best_rho(1.0, 0.5, -1.0, 0.1)


# ---------------------------------------------------------------------------
# b, c scaling (pure part)
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("b, c", [(2.5, 0.4), (-1.5, -0.8), (0.5, 3.0)])
def test_scaling_formulas_match_unit_system(b, c):
    a, alpha, mu, delta, rho, sigma = 0.8, 0.6, 0.3, 0.05, 0.4, 0.9
    gx = th.guarantee(a, alpha, mu, delta, rho, sigma, b=b, c=c)
    gz = th.guarantee(a, c * b * alpha, mu, delta, rho, sigma)  # z = c x, alpha_z = c b alpha
    assert close(gx.psi, gz.psi / abs(c))
    assert close(gx.region, gz.region / abs(c))
    assert close(gx.ultimate_bound, gz.ultimate_bound / abs(c))
    assert close(gx.ultimate_bound, 2 * abs(b) * alpha)
    assert close(gx.delta_bound, gz.delta_bound)
    assert close(gx.tau, gz.tau)
    assert close(gx.upsilon, gz.upsilon)
    assert gx.gamma == pytest.approx(gz.gamma, rel=1e-12)
    assert gx.gamma_paper == pytest.approx(gz.gamma_paper, rel=1e-12)
    assert gx.sigma_min == gz.sigma_min
    assert close(gx.rho_min, gz.rho_min)


# ---------------------------------------------------------------------------
# the erratum: the printed gamma is not a bound (hand computation)
# ---------------------------------------------------------------------------


def test_printed_gamma_counterexample_by_hand():
    # a = alpha = 1, mu = 0, rho = 0.01, delta = rho alpha / a = 0.01, sigma = 0.7.
    # With mu = 0 the potential is x0 (e^{aT} - 1)/a, so the first spike fires at
    # x = x0 + a delta and leaves x1 = x0 + 0.01 - 1.
    g = th.guarantee(1.0, 1.0, 0.0, 0.01, 0.01, sigma=0.7)
    assert g.holds
    psi = 1.01 / (1.01**2 - 1)
    assert close(g.psi, psi)
    x0 = 0.7 * psi  # ~35.174
    x1 = x0 + 0.01 - 1.0
    printed = math.sqrt(1 - 0.3 * 1.01**2)
    assert close(g.gamma_paper, printed)
    assert x1 > printed * x0 + 2.0  # 34.18 > 31.30: the printed bound fails at j = 1
    # the proved rate holds along the whole contraction phase
    x = x0
    for j in range(1, 40):
        x = x + 0.01 - 1.0
        assert x <= g.gamma**j * x0 + 2.0
        assert x + 1.0 <= g.gamma ** (j - 1) * x0 + 2.0  # flow maximum before jump j


def test_proved_gamma_never_exceeds_corrected_lyapunov_rate():
    # gamma <= gamma_L = sqrt((rho+1)^2 - ((rho+1)^2 - 1)/sigma) on the admissible range
    for rho in np.linspace(0.01, 0.99, 50):
        smin = th.guarantee(1, 1, 0, 1e-3, rho).sigma_min
        for sigma in np.linspace(smin, 0.999, 50):
            g = th.guarantee(1, 1, 0, 1e-3, rho, sigma)
            gl2 = (1 + rho) ** 2 - ((1 + rho) ** 2 - 1) / sigma
            assert 0.0 <= g.gamma < 1.0
            assert g.gamma**2 <= max(gl2, 0.0) + 1e-12
            assert g.gamma_paper**2 <= max(gl2, 0.0) + 1e-12


# ---------------------------------------------------------------------------
# design
# ---------------------------------------------------------------------------


def test_design_by_hand():
    # ultimate bound 1 -> alpha = 0.5; region 0.594 = 0.99 Psi with Psi = 0.6 = 1.2 alpha
    # -> rho = 0.5; delta = rho alpha / (mu + a) = 0.25 / 2
    d = th.design(a=1.5, mu=0.5, region=0.594, ultimate_bound=1.0)
    assert close(d.alpha, 0.5)
    assert close(d.rho, 0.5)
    assert close(d.delta, 0.125)
    assert close(d.psi, 0.6)
    assert d.guarantee.holds
    # The guarantee returned covers the requested region itself (sigma Psi = region).
    assert close(d.guarantee.sigma, 0.99) and close(d.guarantee.region, 0.594)
    assert close(d.guarantee.ultimate_bound, 1.0)
    assert d.guarantee.delta == d.guarantee.delta_bound


def test_design_large_region_and_scaling():
    d = th.design(a=1.0, mu=0.2, region=1e4, ultimate_bound=0.1, b=2.0, c=0.5)
    assert close(d.alpha, 0.1 / 4.0)
    assert close(d.guarantee.psi, 1e4 / 0.99, rel=1e-10)
    assert close(d.guarantee.region, 1e4, rel=1e-10)
    assert close(d.guarantee.ultimate_bound, 0.1)
    assert d.guarantee.holds


@pytest.mark.parametrize("region", [0.99 / 3.0, 0.3, 1e-6])
def test_design_infeasible(region):
    # Psi(rho) = region / 0.99 ranges over (2 alpha/3, inf) = (ultimate_bound/3, inf)
    with pytest.raises(th.InfeasibleDesignError, match="must exceed sigma ultimate_bound/3"):
        th.design(a=1.0, mu=0.5, region=region, ultimate_bound=1.0)


def test_design_just_feasible():
    d = th.design(a=1.0, mu=0.5, region=0.99 / 3.0 * (1 + 1e-6), ultimate_bound=1.0)
    assert 0.99 < d.rho < 1


def test_design_validation():
    with pytest.raises(ValueError, match="region must be > 0"):
        th.design(1.0, 0.5, -1.0, 1.0)
    with pytest.raises(th.NotApplicableError):
        th.design(-1.0, 0.5, 2.0, 1.0)


# ---------------------------------------------------------------------------
# paper example: explain and format
# ---------------------------------------------------------------------------


def test_explain_paper_example():
    e = th.explain(a=1.0, alpha=0.5, mu=0.5, delta=0.1, x0=20.0)
    assert close(e.rho_min, 0.3)  # delta (mu + a)/alpha = 0.15/0.5
    psi03 = 1.3 / (1.3**2 - 1) * 0.5  # 0.94203
    assert close(e.psi_sup, psi03)
    assert e.psi_sup < 1.0
    assert not e.feasible and e.rho_interval is None
    # Psi(rho_max) = 20 -> r = 40: rho = (1 - 80 + sqrt(6401))/80
    assert close(e.rho_max, (1 - 80 + math.sqrt(6401)) / 80, rel=1e-9)
    assert close(e.delta_needed, e.rho_max * 0.5 / 1.5)
    text = str(e)
    assert "rho >= delta*(mu+a)/(c*b*alpha) = 0.3" in text
    assert "outside the guaranteed region of attraction" in text
    assert "0.942029" in text
    assert e.guarantee is not None and not e.guarantee.holds
    assert [c.name for c in e.guarantee.failed] == ["region"]


def test_explain_feasible_and_infeasible_threshold():
    e = th.explain(1.0, 0.5, 0.5, 0.1, x0=0.3)
    assert e.feasible and e.rho_interval[0] == e.rho_min
    assert e.rho_interval[1] == 1.0  # |x0| <= 2 alpha / 3: every rho covers it
    e = th.explain(1.0, 0.5, 0.5, 0.1, x0=0.8)  # needs Psi(rho) > 0.8
    lo, hi = e.rho_interval
    assert close(lo, 0.3) and close(th.psi_of_rho(hi, 0.5), 0.8, rel=1e-12)
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=(lo + hi) / 2, x0=0.8)
    assert g.holds
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=min(hi * 1.01, 0.999), x0=0.8)
    assert not g.holds
    e = th.explain(1.0, 0.5, 0.5, 1.0, x0=0.1)
    assert not e.feasible and e.guarantee is None and math.isnan(e.psi_sup)
    assert "no rho in (0, 1) satisfies it" in str(e)


def test_format_guarantee_paper_example():
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, rho=th.best_rho(1.0, 0.5, 0.5, 0.1), x0=20.0)
    emp = th.Empirical(
        x0=20.0,
        max_state=20.1,
        ultimate_bound=0.375,
        steady_from=5.0,
        min_isi=0.005,
        min_isi_window=0.341,
        first_spike=0.005,
        n_spikes=63,
        t_end=10.0,
        exact=True,
    )
    text = th.format_guarantee(g, emp)
    assert "requires rho >= 0.3" in text
    assert "sigma*Psi < 0.942029" in text
    assert "x(0) = 20 lies OUTSIDE the guaranteed region of attraction" in text
    assert "conditions FAIL" in text
    for row in ("ultimate bound", "min inter-spike time", "guaranteed", "empirical"):
        assert row in text
    assert "0.375" in text and "0.341" in text
    # without x0 the table still says where the region ends
    text = th.format_guarantee(th.guarantee(1.0, 0.5, 0.5, 0.1, rho=0.3))
    assert "requires rho >= 0.3" in text and "conditions HOLD" in text


def test_records_are_frozen():
    g = th.guarantee(1.0, 0.5, 0.5, 0.1, 0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.alpha = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.conditions[0].holds = False
    assert isinstance(g.conditions, tuple)


# ---------------------------------------------------------------------------
# guarantee_for with duck-typed stand-ins (engine-free) ...
# ---------------------------------------------------------------------------


def _fake_plant(a, b=1.0, c=1.0):
    return SimpleNamespace(A=np.array([[a]]), B=np.array([[b]]), C=np.array([[c]]))


def _fake_pair(alpha, mu, delta):
    def two(v):
        return tuple(v) if isinstance(v, tuple) else (float(v), float(v))

    return SimpleNamespace(alpha=two(alpha), mu=two(mu), delta=two(delta), output=0, input=0)


def test_guarantee_for_fakes():
    g = th.guarantee_for(_fake_plant(1.0), _fake_pair(0.5, 0.5, 0.1))
    assert close(g.rho, 0.3) and g.holds
    g = th.guarantee_for(_fake_plant(1.0, 2.0, 0.5), [_fake_pair(0.5, 0.5, 0.1)], rho=0.6)
    assert g.rho == 0.6 and g.b == 2.0 and g.c == 0.5
    with pytest.raises(th.NotApplicableError, match="symmetric"):
        th.guarantee_for(_fake_plant(1.0), _fake_pair((0.3, 0.5), 0.5, 0.1))
    with pytest.raises(th.NotApplicableError, match="a > 0"):
        th.guarantee_for(_fake_plant(-1.0), _fake_pair(0.5, 0.5, 0.1))
    with pytest.raises(th.NotApplicableError, match="no rho in \\(0, 1\\)"):
        th.guarantee_for(_fake_plant(1.0), _fake_pair(0.5, 0.5, 1.0))
    two = SimpleNamespace(A=np.eye(2), B=np.ones((2, 1)), C=np.ones((1, 2)))
    with pytest.raises(th.NotApplicableError, match="scalar"):
        th.guarantee_for(two, _fake_pair(0.5, 0.5, 0.1))
    with pytest.raises(th.NotApplicableError, match="exactly one neuron pair"):
        th.guarantee_for(_fake_plant(1.0), [_fake_pair(0.5, 0.5, 0.1)] * 2)


# ---------------------------------------------------------------------------
# ... and with the real engine types
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ns():
    import neurospike

    return neurospike


def test_guarantee_for_engine_types(ns):
    plant = ns.Plant([[1.0]], [[1.0]], [[1.0]])
    g = th.guarantee_for(plant, ns.NeuronPair(0.5, 0.5, 0.1), x0=20.0)
    assert close(g.rho, 0.3) and not g.holds
    assert [c.name for c in g.failed] == ["region"]
    with pytest.raises(th.NotApplicableError):
        th.guarantee_for(plant, ns.NeuronPair((0.3, 0.5), (0.2, 0.5), (0.1, 0.2)))
    with pytest.raises(th.NotApplicableError):
        th.guarantee_for(ns.Plant([[-1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(0.5, 0.5, 0.1))
    with pytest.raises(th.NotApplicableError):
        th.guarantee_for(
            ns.Plant(np.eye(2), np.ones((2, 1)), np.ones((1, 2))), ns.NeuronPair(0.5, 0.5, 0.1)
        )


def test_guarantee_for_python_control(ns):
    import control  # a dependency of neurospike: no guard that could only skip
    g = th.guarantee_for(control.ss([[1.0]], [[2.0]], [[0.5]], [[0.0]]), ns.NeuronPair(0.5, 0.5, 0.1))
    assert g.b == 2.0 and g.c == 0.5 and close(g.rho, 0.3)
    with pytest.raises(th.NotApplicableError, match="D = 0"):
        th.guarantee_for(control.ss([[1.0]], [[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(0.5, 0.5, 0.1))


# ---------------------------------------------------------------------------
# b, c scaling verified by simulation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("b, c", [(2.5, 0.4), (-1.5, -0.8), (0.5, 3.0)])
def test_scaling_by_simulation(ns, b, c):
    a, alpha, mu, rho, sigma = 0.8, 0.6, 0.3, 0.4, 0.9
    delta = rho * c * b * alpha / (mu + a)  # largest admissible
    gx = th.guarantee(a, alpha, mu, delta, rho, sigma, b=b, c=c)
    x0 = -gx.region  # the edge of the region
    gx = th.guarantee(a, alpha, mu, delta, rho, sigma, b=b, c=c, x0=x0)
    assert gx.holds
    rx = ns.simulate(ns.Plant([[a]], [[b]], [[c]]), ns.NeuronPair(alpha, mu, delta), 8.0, [x0])
    # the unit-gain system for z = c x with amplitude c b alpha
    rz = ns.simulate(
        ns.Plant([[a]], [[1.0]], [[1.0]]), ns.NeuronPair(c * b * alpha, mu, delta), 8.0, [c * x0]
    )
    assert len(rx.spikes) == len(rz.spikes) > 5
    np.testing.assert_allclose(rx.spikes.time, rz.spikes.time, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(rx.spikes.neuron, rz.spikes.neuron)
    np.testing.assert_allclose(
        c * np.asarray(rx.spikes.state_before), rz.spikes.state_before, rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(
        c * np.asarray(rx.spikes.state_after), rz.spikes.state_after, rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(
        rx.spikes.potentials_before, rz.spikes.potentials_before, rtol=1e-9, atol=1e-12
    )
    # bounds in x are the z-bounds divided by |c|
    gz = th.guarantee(a, c * b * alpha, mu, delta, rho, sigma, x0=c * x0)
    cx, cz = th.certify(rx, gx), th.certify(rz, gz)
    assert cx.ok and cz.ok and cx.preconditions_hold and cz.preconditions_hold
    assert close(cx.state_margin, cz.state_margin / abs(c), rel=1e-8)
    emp = th.empirical(rx)
    assert emp.max_state <= gx.region + gx.ultimate_bound
    assert emp.ultimate_bound <= gx.ultimate_bound
    assert emp.min_isi >= gx.tau


def test_design_guarantee_certifies_runs_from_its_whole_region():
    # The design's own guarantee must accept runs from anywhere in the requested region.
    import neurospike as ns

    d = th.design(1.0, 0.5, region=20.0, ultimate_bound=0.5)
    assert d.guarantee.region >= 20.0 * (1 - 1e-12)
    for x0 in (19.0, 20.0, -20.0):
        res = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), [ns.NeuronPair(d.alpha, 0.5, d.delta)],
                          t_final=20.0, initial_state=[x0])
        cert = ns.certify(res, d.guarantee)
        assert cert.ok and cert.preconditions_hold, str(cert)
