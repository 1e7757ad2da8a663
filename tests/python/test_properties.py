"""Property tests (hypothesis) of the hybrid arc on random closed loops.

Random plants with 1-4 states (entries in [-2, 2] shifted by a random multiple of I, so both
stable and unstable), 1-2 inputs and outputs, 1-3 neuron pairs with random wiring and
parameters, random initial states and potentials (some at or above threshold).  Properties:

* spike times are non-decreasing, equal only under simultaneity (then in pair order, each
  neuron once), and the jump counter counts every spike once;
* potentials stay in [0, delta] along the flow (dense res.sample grids) and at every jump:
  the firing neuron is at its threshold just before (within rounding), the others below;
* every jump moves x by exactly -alpha_1 or +alpha_2 along B[:, input], and the engine's own
  post-jump state (res.sample at the spike time) is the recorded state_after;
* between jumps the state is expm(A dt) of the last post-jump state (scipy);
* the quantity x - sum_k B[:, i_k] (alpha_k1 / delta_k1 xi_k1 - alpha_k2 / delta_k2 xi_k2)
  is continuous across every jump (it jumps by alpha B (xi/delta - 1) = 0 at threshold);
* the first few spikes equal the mpmath reference (few examples, short runs).

Tolerances are "rounding" tolerances: a few hundred eps times the magnitudes involved (see
``_tol``), far below any modelling error.  The file runs in ~10 s (derandomized, so CI sees
the same examples every time).
"""

import os
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

import neurospike as ns

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference import reference_simulate  # noqa: E402

# hypothesis imports its patch writer (libcst, which warns through mypy_extensions) only when
# it reports a failure; under filterwarnings = error that import would turn a failing example
# into an INTERNALERROR that hides it.  Import it now, with the warning silenced.
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    try:
        import hypothesis.extra._patching  # noqa: F401
    except Exception:  # pragma: no cover - optional dependency missing
        pass

EPS = np.finfo(float).eps
SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def grid(lo, hi, step=1e-3):
    """Floats on a grid of `step` in [lo, hi]: spread evenly (hypothesis's float strategy
    favours boundary and tiny values, which made a third of the runs spikeless) and still
    shrinking towards simple values.  Exact zeros and repeated values occur, and with them
    simultaneous spikes.  (Tiny magnitudes are excluded on purpose: a state ~1e-25 next to
    leaking potentials makes the engine crawl, which is reported and tested on its own in
    test_bad_input.py.)"""
    return st.integers(round(lo / step), round(hi / step)).map(lambda k: k * step)


coef = grid(-2.0, 2.0)
# nonzero entries in [-2, -0.1] U [0.1, 2], for C and x0, so that most runs spike
big = st.tuples(st.sampled_from([1.0, -1.0]), grid(0.1, 2.0)).map(lambda t: t[0] * t[1])


@st.composite
def _structured(draw, max_states=4, with_high_potentials=True):
    n = draw(st.integers(1, max_states))
    m = draw(st.integers(1, 2))
    p = draw(st.integers(1, 2))
    A = np.array(draw(st.lists(coef, min_size=n * n, max_size=n * n))).reshape(n, n)
    A = A - draw(grid(-0.5, 2.0)) * np.eye(n)
    B = np.array(draw(st.lists(coef, min_size=n * m, max_size=n * m))).reshape(n, m)
    C = np.array(draw(st.lists(big, min_size=p * n, max_size=p * n))).reshape(p, n)
    K = draw(st.integers(1, 3))
    pairs, xi0 = [], []
    for _ in range(K):
        alpha = (draw(grid(0.05, 1.0)), draw(grid(0.05, 1.0)))
        mu = (draw(grid(0.0, 2.0)), draw(grid(0.0, 2.0)))
        delta = (draw(grid(0.02, 1.0)), draw(grid(0.02, 1.0)))
        pairs.append(ns.NeuronPair(alpha=alpha, mu=mu, delta=delta,
                                   output=draw(st.integers(0, p - 1)),
                                   input=draw(st.integers(0, m - 1))))
        top = 1.3 if with_high_potentials else 0.999
        xi0.append([draw(grid(0.0, top)) * d for d in delta])
    x0 = 1.5 * np.array(draw(st.lists(big, min_size=n, max_size=n)))
    t_final = draw(grid(0.5, 5.0))
    return dict(plant=ns.Plant(A, B, C), pairs=pairs, x0=x0, xi0=np.array(xi0), t_final=t_final)


@st.composite
def _seeded(draw, max_states=4, with_high_potentials=True):
    """Uniformly random closed loops from a drawn seed: even coverage of typical plants
    (hypothesis's structured examples concentrate on small, simple values)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = int(rng.integers(1, max_states + 1))
    m, p, K = (int(v) for v in rng.integers(1, [3, 3, 4]))
    A = rng.uniform(-2, 2, (n, n)) - rng.uniform(-0.5, 2.0) * np.eye(n)
    B = rng.uniform(-2, 2, (n, m))
    C = rng.uniform(-2, 2, (p, n))
    pairs, xi0 = [], []
    for k in range(K):
        if k > 0 and rng.uniform() < 0.25:  # an identical copy: simultaneous spikes
            pairs.append(pairs[-1])
            xi0.append(list(xi0[-1]))
            continue
        delta = tuple(rng.uniform(0.02, 0.5, 2))
        pairs.append(ns.NeuronPair(alpha=tuple(rng.uniform(0.05, 1.0, 2)), mu=tuple(rng.uniform(0, 2, 2)),
                                   delta=delta, output=int(rng.integers(p)), input=int(rng.integers(m))))
        top = 1.3 if (with_high_potentials and rng.uniform() < 0.3) else 0.999
        xi0.append(list(rng.uniform(0, top, 2) * np.array(delta)))
    x0 = rng.uniform(-3, 3, n)
    return dict(plant=ns.Plant(A, B, C), pairs=pairs, x0=x0, xi0=np.array(xi0),
                t_final=float(rng.uniform(1.0, 5.0)))


def closed_loops(max_states=4, with_high_potentials=True):
    return st.one_of(_structured(max_states, with_high_potentials),
                     _seeded(max_states, with_high_potentials))


def simulate(case, max_jumps=150, chunks=1):
    # The properties are of the arc itself, so a loop that provably diverges is run on
    # (stop_diverged=False) instead of stopping at once; the divergence stop has its own tests.
    return ns.simulate(case["plant"], case["pairs"], case["t_final"], case["x0"],
                       initial_potentials=case["xi0"], max_jumps=max_jumps, state_bound=1e6,
                       chunks=chunks, stop_diverged=False)


def _deltas(res):
    return np.array([p.delta for p in res.pairs])  # (K, 2)


def _tol(scale):
    """Rounding tolerance: 256 eps relative to the magnitudes involved (at least 1)."""
    return 256 * EPS * np.maximum(1.0, scale)


@settings(max_examples=200, **SETTINGS)
@given(closed_loops(), st.integers(1, 8))
def test_spike_times_ordered_simultaneity_in_pair_order(case, chunks):
    # the run is advanced in `chunks` pieces (the result must not depend on it)
    res = simulate(case, chunks=chunks)
    sp = res.spikes
    N = len(sp)
    assert res.termination in (ns.Termination.T_FINAL, ns.Termination.MAX_JUMPS,
                               ns.Termination.STATE_BOUND)
    np.testing.assert_array_equal(sp.jump, np.arange(1, N + 1))
    assert np.all(np.diff(sp.time) >= 0), "spike times decrease"
    assert np.all((sp.time >= 0) & (sp.time <= res.t_end))
    order = 2 * sp.pair + (sp.neuron - 1)  # position in pair order
    same = np.diff(sp.time) == 0
    # equal times only for distinct neurons in strictly increasing pair order ...
    assert np.all(np.diff(order)[same] > 0), "simultaneous spikes out of pair order"
    # ... and every neuron of such a group was at/above its threshold before the instant
    delta = _deltas(res)
    xi_b = sp.potentials_before[np.arange(N), sp.pair, sp.neuron - 1]
    d = delta[sp.pair, sp.neuron - 1]
    assert np.all(xi_b >= d - _tol(d)), "a neuron fired below its threshold"
    assert res.metrics["spikes"] == N


@settings(max_examples=120, **SETTINGS)
@given(closed_loops())
def test_potentials_never_above_thresholds(case):
    res = simulate(case)
    sp = res.spikes
    N = len(sp)
    delta = _deltas(res)  # (K, 2)
    t = np.unique(np.concatenate([np.linspace(0.0, res.t_end, 1501), sp.time,
                                  (sp.time[1:] + sp.time[:-1]) / 2]))
    s = res.sample(t)
    pot = s.potentials  # (K, 2, T)
    scale = np.abs(s.outputs).max() if s.outputs.size else 1.0
    # after t = 0 (initial potentials may start above), every potential is in [0, delta]
    late = t > 0
    tol = _tol(delta)[:, :, None]
    assert np.all(pot[:, :, late] <= delta[:, :, None] + tol), "potential above threshold"
    assert np.all(pot >= -_tol(scale) * 1e-3), "negative potential"
    if N == 0:
        return
    # at each jump: the firing neuron at its threshold (exactly, to rounding) unless it
    # started above it at t = 0; everyone else at or below
    idx = np.arange(N)
    xi_b = sp.potentials_before[idx, sp.pair, sp.neuron - 1]
    d = delta[sp.pair, sp.neuron - 1]
    initial = (sp.time == 0) & (xi_b > d)
    assert np.all(np.abs(xi_b - d)[~initial] <= _tol(d)[~initial]), (
        f"before-jump potential off threshold by {np.abs(xi_b - d)[~initial].max():.3e}")
    others = sp.potentials_before.copy()
    others[idx, sp.pair, sp.neuron - 1] = 0.0
    later = sp.time > 0
    assert np.all(others[later] <= delta[None] + _tol(delta)[None])
    assert np.all(sp.potentials_after[idx, sp.pair, sp.neuron - 1] == 0.0)


@settings(max_examples=200, **SETTINGS)
@given(closed_loops())
def test_jumps_are_alpha_along_B_and_match_the_engine_state(case):
    res = simulate(case)
    sp = res.spikes
    N = len(sp)
    if N == 0:
        return
    B = res.plant.B
    inputs = np.array([p.input for p in res.pairs])[sp.pair]
    alpha = np.array([p.alpha for p in res.pairs])[sp.pair, sp.neuron - 1]
    np.testing.assert_array_equal(sp.input, np.where(sp.neuron == 1, -alpha, alpha))
    kick = B[:, inputs].T * sp.input[:, None]  # (N, n)
    dx = sp.state_after - sp.state_before
    scale = np.abs(sp.state_before) + np.abs(kick)
    assert np.all(np.abs(dx - kick) <= 2 * EPS * scale), "a jump is not alpha along B"
    # within a simultaneous group there is no flow: each jump starts where the last ended
    same = np.flatnonzero(np.diff(sp.time) == 0)
    np.testing.assert_array_equal(sp.state_before[same + 1], sp.state_after[same])
    np.testing.assert_array_equal(sp.potentials_before[same + 1], sp.potentials_after[same])
    # the engine's own post-jump state at each jump instant (sample returns post-jump
    # values) is the recorded state_after of the last spike of that instant, at t_end too.
    last = np.r_[np.diff(sp.time) > 0, True]
    sel = last
    if np.any(sel):
        s = res.sample(sp.time[sel])
        np.testing.assert_array_equal(s.states.T, sp.state_after[sel])
        np.testing.assert_array_equal(np.moveaxis(s.potentials, -1, 0), sp.potentials_after[sel])


@settings(max_examples=80, **SETTINGS)
@given(closed_loops(), st.integers(0, 2**32 - 1))
def test_flow_between_jumps_is_expm_of_the_last_post_jump_state(case, seed):
    res = simulate(case)
    sp = res.spikes
    A = res.plant.A
    normA = np.abs(A).sum(axis=1).max()
    # flow intervals (start, end, post-jump state at start); after initial jumps at t = 0 the
    # flow starts from the last of them (empty intervals are skipped)
    starts = np.r_[0.0, sp.time]
    ends = np.r_[sp.time, res.t_end]
    x_start = np.vstack([res.initial_state[None], sp.state_after])
    live = np.flatnonzero(ends > starts)
    rng = np.random.default_rng(seed)
    pick = rng.choice(live, size=min(live.size, 10), replace=False) if live.size else live
    t = starts[pick] + (ends[pick] - starts[pick]) * rng.uniform(0.01, 0.99, pick.size)
    t = np.clip(t, np.nextafter(starts[pick], np.inf), np.nextafter(ends[pick], -np.inf))
    ok = (t > starts[pick]) & (t < ends[pick])
    pick, t = pick[ok], t[ok]
    if pick.size:
        x_eng = res.sample(t).states.T
        for q, i in enumerate(pick):
            dt = t[q] - starts[i]
            x_pred = expm(A * dt) @ x_start[i]
            # rounding tolerance relative to the largest |x| the flow can pass through
            growth = np.exp(normA * dt) * np.abs(x_start[i]).max()
            assert np.all(np.abs(x_eng[q] - x_pred) <= 1e-11 * growth + 1e-300), (
                f"flow on ({starts[i]}, {ends[i]}) at {t[q]}: engine {x_eng[q]}, expm {x_pred}")
    # the final state is the flow from the last jump to t_end
    if ends[-1] > starts[-1]:
        dt = res.t_end - starts[-1]
        x_pred = expm(A * dt) @ x_start[-1]
        growth = np.exp(normA * dt) * np.abs(x_start[-1]).max()
        assert np.all(np.abs(res.final_state - x_pred) <= 1e-11 * growth + 1e-300)


@settings(max_examples=200, **SETTINGS)
@given(closed_loops(with_high_potentials=False))
def test_invariant_continuous_across_jumps(case):
    res = simulate(case)
    sp = res.spikes
    N = len(sp)
    if N == 0:
        return
    B = res.plant.B
    K = len(res.pairs)
    G = np.zeros((K, 2, B.shape[0]))  # invariant weights: x - sum_k,l G[k, l] xi_kl
    for k, p in enumerate(res.pairs):
        G[k, 0] = B[:, p.input] * p.alpha[0] / p.delta[0]
        G[k, 1] = -B[:, p.input] * p.alpha[1] / p.delta[1]

    def invariant(x, xi):
        return x - np.einsum("nkl,kli->ni", xi, G)

    before = invariant(sp.state_before, sp.potentials_before)
    after = invariant(sp.state_after, sp.potentials_after)
    scale = (np.abs(sp.state_before) + np.einsum("nkl,kli->ni", sp.potentials_before, np.abs(G))
             + np.abs(B).max() * max(a for p in res.pairs for a in p.alpha))
    assert np.all(np.abs(after - before) <= _tol(scale)), (
        f"invariant jumps by {np.abs(after - before).max():.3e}")


def _ref_pairs(pairs):
    return [dict(alpha=p.alpha, mu=p.mu, delta=p.delta, output=p.output, input=p.input)
            for p in pairs]


@settings(max_examples=25, **SETTINGS)
@given(closed_loops(max_states=3, with_high_potentials=False))
def test_first_spikes_equal_the_reference(case):
    case = dict(case, t_final=min(case["t_final"], 2.0))
    res = simulate(case, max_jumps=6)
    pl = res.plant
    r = reference_simulate(pl.A.tolist(), pl.B.tolist(), pl.C.tolist(), _ref_pairs(res.pairs),
                           case["x0"].tolist(), case["t_final"], xi0=case["xi0"].tolist(),
                           max_spikes=6)
    sp = res.spikes
    ref = r["spikes"]
    if res.termination == ns.Termination.STATE_BOUND:
        ref = ref[:len(sp)]
    assert [(int(a), int(b)) for a, b in zip(sp.pair, sp.neuron)] == [(s["pair"], s["neuron"]) for s in ref]
    for j, s in enumerate(ref):
        assert abs(float(sp.time[j]) - float(s["time"])) <= 1e-12, (j, sp.time[j], s["time"])


@pytest.mark.parametrize("seed", [0, 1])
def test_properties_smoke_fixed_cases(seed):
    # a deterministic sanity run of the generator outside hypothesis (fails loudly if the
    # strategy ever produced only trivial runs)
    rng = np.random.default_rng(seed)
    spikes = 0
    for _ in range(10):
        n = int(rng.integers(1, 5))
        plant = ns.Plant(rng.uniform(-2, 2, (n, n)) - 0.5 * np.eye(n), rng.uniform(-2, 2, (n, 1)),
                         rng.uniform(-2, 2, (1, n)))
        res = ns.simulate(plant, ns.NeuronPair(alpha=0.3, mu=0.5, delta=0.1), 3.0,
                          rng.uniform(-3, 3, n), max_jumps=150, state_bound=1e6)
        spikes += len(res.spikes)
    assert spikes > 50


def test_a_run_stopped_by_max_jumps_inside_an_instant_samples_its_state_after_the_last_jump():
    """Three identical pairs fire in one instant; max_jumps = 2 stops the run between the second
    and the third spike. The sampled end state is the state after the two jumps made."""
    pair = ns.NeuronPair(alpha=0.5, mu=0.0, delta=0.1)
    res = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), [pair, pair, pair], 5.0, [1.0], max_jumps=2)
    assert res.termination is ns.Termination.MAX_JUMPS and len(res.spikes) == 2
    assert res.spikes.time[0] == res.spikes.time[1] == res.t_end
    end = res.sample([res.t_end])
    assert end.states[0, -1] == res.final_state[0]
    assert end.states[0, -1] == res.spikes.state_before[0, 0] - 1.0  # both kicks of 0.5 applied
