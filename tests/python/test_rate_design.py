"""The least-spike-rate design (ns.rate_design, ns.design(minimize="spike_rate"), ns.tradeoff)
against a brute-force grid over the same parameters, and its certificate against the budget.

The grid is run by a different path (ns.sweep's column engine, its own rows of alpha per pair,
mu and delta; feasibility by its own practical bound), from the same initial states and over
the same window, so that the design is compared with what an exhaustive search finds. Sizes
are small and horizons short: each plant takes a few seconds."""

from __future__ import annotations

import functools
import math

import numpy as np
import pandas as pd
import pytest

import neurospike as ns
from neurospike.errors import InfeasibleDesignError
from neurospike.sweep import SweepBase, sweep
from neurospike.theory import practical_bound

SCALES = np.geomspace(0.3, 8.0, 7)
NUS = [0.0, 0.3, 1.0, 3.0]

PAPER = ns.Plant([[1.0]], [[1.0]], [[1.0]])
UNSTABLE_2 = ns.Plant([[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]], np.eye(2))
MIMO = ns.Plant([[0.5, 1.0], [-1.0, 0.2]], np.eye(2), np.eye(2))
CASES = {  # plant, budget, initial state, horizon, signals
    "paper scalar": (PAPER, 0.9375, [20.0], 100.0),
    "paper scalar, |v|, |w| <= 0.1": (PAPER, 0.6, [20.0], 160.0),
    "2-state unstable": (UNSTABLE_2, 0.1, [0.1, 0.0], 60.0),
    "MIMO, 4 pairs": (MIMO, 0.2, [0.2, -0.1], 120.0),
}


SIGNALS = {"paper scalar, |v|, |w| <= 0.1": dict(noise=0.1, disturbance=0.1, signal_step=0.1)}


@functools.lru_cache(maxsize=None)
def _design(name):
    plant, b, x0, T = CASES[name]
    return ns.rate_design(plant, b, initial_state=x0, t_final=T, scales=SCALES, leaks=NUS, rounds=2,
                          **SIGNALS.get(name, {}))


def grid_best(d: ns.RateDesign, scales, leaks, fractions) -> tuple[pd.Series, int]:
    """The least worst-case window rate over a grid of (gain multiplier, leak, threshold) whose
    practical bound is within the budget: rows of the sweep, independent of the design's search."""
    b = d.ultimate_bound
    g = [p.alpha[0] / p.delta[0] / d.gain_scale for p in d.pairs]  # the base gain of every pair
    # the signals' sups for the certificate, the signals themselves for the runs
    sups = {k: float(np.abs(getattr(d, k).values).max()) for k in ("noise", "disturbance") if getattr(d, k) is not None}
    T, t0 = d.window[1], d.window[0]
    rows = []
    for s in scales:
        for mu in leaks:
            unit = practical_bound(d.plant, [ns.NeuronPair(s * gk, mu, 1.0, output=p.output, input=p.input)
                                             for gk, p in zip(g, d.pairs)], rigorous=False).ultimate_inf
            if not math.isfinite(unit):
                continue
            for f in fractions:
                delta = f * b / unit
                pairs = [ns.NeuronPair(s * gk * delta, mu, delta, output=p.output, input=p.input)
                         for gk, p in zip(g, d.pairs)]
                if practical_bound(d.plant, pairs, rigorous=False, **sups).ultimate_inf > b:
                    continue
                for x in d.initial_states:
                    rows.append({"point": len(rows) // len(d.initial_states), "mu": mu, "delta": delta,
                                 **{f"pair{k}.alpha": s * gk * delta for k, gk in enumerate(g)},
                                 **{f"x0_{j}": float(v) for j, v in enumerate(x)}})
    grid = pd.DataFrame(rows)
    base = SweepBase(d.plant, list(d.pairs), initial_state=d.initial_states[0], t_final=T, noise=d.noise,
                     disturbance=d.disturbance)
    df = sweep(base, grid.drop(columns="point"), spike_rates=True, window_start=t0)
    df["point"] = grid["point"].to_numpy()
    df.loc[df["termination"] != "T_FINAL", "spike_rate"] = np.inf
    worst = df.sort_values("spike_rate").groupby("point").last()  # the worst initial state of each point
    return worst.sort_values("spike_rate").iloc[0], len(worst)


@pytest.mark.parametrize("name", list(CASES))
def test_design_is_within_20_percent_of_the_best_feasible_grid_point(name):
    d = _design(name)
    plant, b, _, _ = CASES[name]
    assert d.bound.covered and d.bound.rigorous and d.bound.ultimate_inf <= b
    omega = float(np.max(np.abs(np.linalg.eigvals(d.bound.analog.A_cl))))
    # thresholds: fractions of the largest one without signals (with them, the feasible ones only)
    fractions = [1.0, 0.5] if name not in SIGNALS else [0.9, 0.7, 0.5, 0.3]
    best, points = grid_best(d, np.geomspace(0.35, 7.0, 6), [0.0] + list(omega * np.array([0.1, 0.4, 1.5])),
                             fractions)
    print(f"{name}: design {d.spike_rate:.4g}/s ({d.spikes_window} spikes), grid best {best['spike_rate']:.4g}/s "
          f"({best['spikes_window']} spikes) of {points} feasible points")
    assert points >= 20
    assert best["spikes_window"] >= 20  # the grid's best is resolved: enough spikes in the window
    assert d.spike_rate <= 1.2 * best["spike_rate"]


@pytest.mark.parametrize("name", list(CASES))
def test_the_reported_rate_is_the_rate_of_a_plain_run_of_the_design(name):
    d = _design(name)
    rates = [ns.simulate(d.plant, d.pairs, d.window[1], x0, window_start=d.window[0], noise=d.noise,
                         disturbance=d.disturbance).summary()["spike_rate"] for x0 in d.initial_states]
    assert d.spike_rate == max(rates)
    assert d.spike_rate <= d.rate_bound.total_window


def test_certified_bound_never_exceeds_the_budget_with_signals():
    for b in (0.4, 1.0):
        d = ns.rate_design(PAPER, b, initial_state=[5.0], t_final=20.0, noise=0.1, disturbance=0.1,
                           signal_step=0.05, scales=SCALES, leaks=NUS, rounds=1, spread=0.0)
        assert d.bound.covered and np.any(d.bound.noise_bound) and d.bound.ultimate_inf <= b
        run = ns.simulate(d.plant, d.pairs, 20.0, [5.0], noise=ns.PiecewiseLinear.uniform_random(
            t_final=20.0, step=0.05, amplitude=0.1, seed=[0, 1]), disturbance=ns.PiecewiseLinear.uniform_random(
            t_final=20.0, step=0.05, amplitude=0.1, seed=[0, 0]))
        assert run.summary()["spike_rate"] == d.spike_rate > 0


def test_a_budget_below_the_noise_share_is_infeasible():
    # |x| cannot be held below the noise's own share of the bound, whatever the gain
    with pytest.raises(InfeasibleDesignError, match="signals"):
        ns.rate_design(PAPER, 0.05, initial_state=[1.0], t_final=10.0, noise=0.1, scales=[0.5, 2.0, 8.0],
                       leaks=[0.0, 1.0], rounds=1)


def test_homogeneity_same_spike_times_when_state_threshold_and_kick_scale_together():
    pair = ns.NeuronPair(0.5, 0.5, 0.1)
    r1 = ns.simulate(UNSTABLE_2, [ns.NeuronPair(0.05, 0.3, 0.02, output=0), ns.NeuronPair(0.03, 0.3, 0.02, output=1)],
                     20.0, [0.4, 0.1])
    c = 8.0
    r2 = ns.simulate(UNSTABLE_2, [ns.NeuronPair(0.05 * c, 0.3, 0.02 * c, output=0),
                                  ns.NeuronPair(0.03 * c, 0.3, 0.02 * c, output=1)], 20.0, [0.4 * c, 0.1 * c])
    assert len(r1.spikes.time) > 50
    np.testing.assert_allclose(r2.spikes.time, r1.spikes.time, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r2.spikes.state_after, c * r1.spikes.state_after, rtol=1e-9, atol=1e-12)
    assert pair.alpha == (0.5, 0.5)


def test_without_signals_the_steady_rate_does_not_depend_on_the_budget():
    # homogeneity: the same (s, mu) at two budgets is the same loop at two scales
    rates = []
    for b in (0.2, 2.0):
        d = ns.rate_design(PAPER, b, initial_state=[b], t_final=60.0, scales=[1.0], leaks=[0.5], rounds=1, spread=0)
        rates.append((d.spike_rate, d.threshold / b))
    assert rates[0][0] == pytest.approx(rates[1][0], abs=1 / 30.0)  # one spike in a 30 s window
    assert rates[0][1] == pytest.approx(rates[1][1], rel=1e-6)  # the threshold is linear in the budget


def test_design_dispatch_keeps_the_other_designs():
    d = ns.design(PAPER, ultimate_bound=0.9375, minimize="spike_rate", initial_state=[20.0], t_final=40.0,
                  scales=[1.0, 2.0], leaks=[0.0, 1.0], rounds=1)
    assert isinstance(d, ns.RateDesign)
    assert isinstance(ns.design(PAPER, gain=[[5.0]], threshold=0.1, leak=0.5), ns.theory.GainDesign)
    assert isinstance(ns.design(1.0, 0.5, 5.0, 1.0), ns.theory.Design)
    with pytest.raises(ValueError, match="minimize"):
        ns.design(PAPER, ultimate_bound=1.0, minimize="energy")
    with pytest.raises(ValueError, match="ultimate_bound"):
        ns.rate_design(PAPER, -1.0)
    with pytest.raises(ValueError, match="initial_state"):
        ns.rate_design(PAPER, 1.0, initial_state=[1.0, 2.0])


def test_tradeoff_table():
    df = ns.tradeoff(PAPER, [0.05, 0.5], initial_state=[1.0], t_final=20.0, noise=0.1, signal_step=0.05,
                     scales=[0.5, 1.0, 2.0, 4.0], leaks=[0.0, 1.0], rounds=1)
    assert list(df["feasible"]) == [False, True]
    assert "signals" in df["reason"][0] and math.isnan(df["spike_rate"][0])
    assert df["certified_bound"][1] <= 0.5
    assert df["spike_rate"][1] <= df["spike_rate_bound_window"][1]
    assert set(df.attrs["designs"]) == {1}


def test_the_certified_bound_is_affine_in_the_threshold_with_signals_and_linear_without():
    def U(delta, **sig):
        # gains 2.5 and 1.5: A_cl has the distinct eigenvalues -0.5 and -1 (3 and 2 would give a
        # double one, where the Arb enclosure of the L1 norms is wide)
        return practical_bound(UNSTABLE_2, [ns.NeuronPair(2.5 * delta, 0.4, delta, output=0),
                                            ns.NeuronPair(1.5 * delta, 0.4, delta, output=1)], **sig).ultimate
    u1, u2, u3 = (U(d, noise=0.01, disturbance=0.02) for d in (0.1, 0.2, 0.3))
    np.testing.assert_allclose(u3 - u2, u2 - u1, rtol=1e-6)
    assert np.all(2 * u1 - u2 > 1e-3)  # the signals' share: what the threshold cannot remove
    v1, v2 = U(0.1), U(0.3)
    np.testing.assert_allclose(v2, 3 * v1, rtol=1e-6)
