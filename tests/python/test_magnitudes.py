"""Exactness when magnitudes differ: every rounding allowance relative to its own quantity.

The engine's zero tests, threshold enclosures and touch rule must be relative to the
magnitudes that enter each quantity (the terms summed to form an output, a potential and its
threshold), never to the size of the whole state. The reproducers below each failed when
they were not: a small observed output next to a large unobserved state read as rounding
noise, a tiny threshold 'touched' at once, a large drive made a plateau below the threshold
fire. Each is checked against the independent mpmath reference (tests/python/reference.py)
or a closed form, and a change of units (a diagonal rescaling of the state, of the outputs
with the thresholds, of the inputs with the amplitudes) must leave spike times unchanged to
rounding. Chunked runs must be bit-identical to one call.
"""

import os
import sys

import mpmath
import numpy as np
import pytest

import neurospike as ns

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference import reference_simulate  # noqa: E402

TIME_TOL = 1e-12


def _ref_times(A, B, C, pairs, x0, t_final, max_spikes=None, dps=50):
    spec = [dict(alpha=p.alpha, mu=p.mu, delta=p.delta, output=p.output, input=p.input) for p in pairs]
    ref = reference_simulate(A, B, C, spec, x0, t_final, max_spikes=max_spikes, dps=dps)
    return np.array([float(s["time"]) for s in ref["spikes"]]), [(s["pair"], s["neuron"]) for s in ref["spikes"]]


def _assert_matches_reference(res, ref_times, ref_ids, tol=TIME_TOL):
    assert res.spikes.time.size == ref_times.size, (res.spikes.time, ref_times)
    ids = list(zip(res.spikes.pair.tolist(), res.spikes.neuron.tolist()))
    assert ids == ref_ids
    assert np.max(np.abs(res.spikes.time - ref_times), initial=0.0) <= tol


# --- 1. a small observed output next to a large unobserved state ------------------------------

def test_small_output_next_to_large_unobserved_state_keeps_its_spikes():
    A, B, C = [[0.1, 0.0], [0.0, -0.5]], [[0.0], [1.0]], [[0.0, 1.0]]
    pairs = [ns.NeuronPair(1e-8, 0.0, 1e-8)]
    for big in (1e6, 1e7, 1e12):
        res = ns.simulate(ns.Plant(A, B, C), pairs, t_final=1.0, initial_state=[big, 1e-7])
        # y = 1e-7 e^{-t/2} integrates to 1e-8 first at t = -2 ln(0.95), whatever x1 is.
        assert res.spikes.time.size == 5
        assert abs(res.spikes.time[0] - float(-2 * mpmath.log(mpmath.mpf("0.95")))) <= TIME_TOL
    ref_t, ref_ids = _ref_times(A, B, C, pairs, [1e7, 1e-7], 1.0)
    _assert_matches_reference(res_for(A, B, C, pairs, [1e7, 1e-7], 1.0), ref_t, ref_ids)


def res_for(A, B, C, pairs, x0, t_final, **kw):
    return ns.simulate(ns.Plant(A, B, C), pairs, t_final=t_final, initial_state=x0, **kw)


def _potential_invariants(res, pairs, samples=4001):
    """Potentials in [0, delta] along the flows, and each neuron integrating its own sign only."""
    t = np.linspace(0.0, res.t_end, samples)
    s = res.sample(t)
    xi = np.asarray(s.potentials)  # (K, 2, T): the time-series convention, time last
    y = np.asarray(s.outputs)  # (p, T)
    assert xi.shape == (len(pairs), 2, samples) and y.shape[1] == samples
    for k, p in enumerate(pairs):
        delta = np.broadcast_to(np.asarray(p.delta, dtype=float), (2,))
        for l in range(2):
            v = xi[k, l]
            assert np.all(v >= 0.0), f"pair {k} neuron {l + 1}: potential {v.min()} < 0"
            assert np.all(v <= delta[l] * (1 + 1e-12)), f"pair {k} neuron {l + 1} above its threshold"
            # A neuron rises only while its sign of y holds (leak alone never raises it).
            rising = np.diff(v) > 1e-14 * delta[l]
            yo = y[p.output, 1:]
            wrong = (yo < 0) if l == 0 else (yo > 0)
            # Allow the samples straddling a sign switch.
            yo_prev = y[p.output, :-1]
            straddle = np.sign(yo) != np.sign(yo_prev)
            assert not np.any(rising & wrong & ~straddle), f"pair {k} neuron {l + 1} integrated the wrong sign"


@pytest.mark.parametrize("coupling", [1e-12, 1e-11])
def test_weakly_coupled_large_state_matches_reference_and_invariants(coupling):
    # x1 = 1e6 leaks into the observed x2 = 1e-6 through a weak coupling: the output's sign
    # must come from its own value, not from its slope.
    A, B, C = [[0.1, 0.0], [coupling, -0.5]], [[0.0], [1.0]], [[0.0, 1.0]]
    pairs = [ns.NeuronPair(1e-8, 0.0, 1e-8)]
    res = res_for(A, B, C, pairs, [1e6, 1e-6], 0.3)
    ref_t, ref_ids = _ref_times(A, B, C, pairs, [1e6, 1e-6], 0.3)
    assert ref_t.size > 0
    _assert_matches_reference(res, ref_t, ref_ids)
    _potential_invariants(res, pairs)


# --- 2. a tiny threshold, a potential that starts flat ----------------------------------------

@pytest.mark.parametrize("delta, x2", [(1e-15, 1.0), (1e-6, 1e9)])
def test_tiny_threshold_from_a_flat_start_fires_on_time(delta, x2):
    # y = x1 starts at 0 (as at every sign switch); the first spike is where the potential
    # reaches delta, not at t = 0+ .
    A, B, C = [[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]]
    pairs = [ns.NeuronPair(delta, 0.1, delta)]
    res = res_for(A, B, C, pairs, [0.0, x2], 4.0, max_jumps=5)
    ref_t, ref_ids = _ref_times(A, B, C, pairs, [0.0, x2], 4.0, max_spikes=5)
    # Spike times are of size sqrt(2 delta / x2): compare relative to that time scale.
    _assert_matches_reference(res, ref_t, ref_ids, tol=TIME_TOL * ref_t[0])
    _potential_invariants(res, pairs)


# --- 3. the touch rule at the potential's own scale -------------------------------------------

def _plateau(x1, x2):
    """Where y = x1 cos t + x2 sin t (x' = [[0, 1], [-1, 0]] x, y = x1) first returns to 0, and
    the integral of y up to there: the value a potential with mu = 0 plateaus at."""
    with mpmath.workdps(60):
        a, b = mpmath.mpf(x1), mpmath.mpf(x2)
        t = mpmath.atan2(a, -b)  # a cos t + b sin t = 0 with t in (0, pi)
        if t <= 0:
            t += mpmath.pi
        return a * mpmath.sin(t) - b * mpmath.cos(t) + b


@pytest.mark.parametrize("amplitude", [1.0, 1e3, 1e6, 1e8])
def test_plateau_below_threshold_does_not_fire_at_any_amplitude(amplitude):
    # A large output drives the potential for a short while onto a plateau near 1e-4: whether
    # it fires depends on the plateau against the threshold, at the potential's scale.
    A, B, C = [[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]]
    phase = np.sqrt(2 / amplitude) * 0.01
    x0 = [amplitude * np.sin(phase), -amplitude * np.cos(phase)]
    P = _plateau(*x0)
    for margin in (1e-6, 1e-8, 1e-10, 1e-12, 1e-13):
        delta = float(P * (1 + mpmath.mpf(margin)))
        res = res_for(A, B, C, [ns.NeuronPair(1e-30, 0.0, (delta, 1e300))], x0, 0.5)
        assert res.spikes.time.size == 0, f"fired {margin} (relative) below the threshold"
    # Touching it exactly (threshold at the plateau, rounded down) fires, at the touch.
    delta = float(P)
    if delta > P:
        delta = float(np.nextafter(delta, 0.0))
    res = res_for(A, B, C, [ns.NeuronPair(1e-30, 0.0, (delta, 1e300))], x0, 0.5)
    assert res.spikes.time.size == 1


# --- 4. a change of units does not change the spikes ------------------------------------------

def _random_case(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    K = int(rng.integers(1, 3))
    A = rng.normal(size=(n, n)) - 0.3 * np.eye(n)
    B = rng.normal(size=(n, K))
    C = rng.normal(size=(K, n))
    pairs = [ns.NeuronPair(alpha=0.2, mu=float(rng.uniform(0.0, 1.0)), delta=0.05, output=k, input=k)
             for k in range(K)]
    x0 = rng.normal(size=n)
    return A, B, C, pairs, x0


def _spread(A, B, C, pairs, x0, t_final, max_jumps):
    """How far rounding-sized changes of the initial state move the spike times: the scale
    against which 'unchanged to rounding' is judged for this (possibly ill-conditioned) case."""
    base = res_for(A, B, C, pairs, x0, t_final, max_jumps=max_jumps)
    worst = 0.0
    for sgn in (1, -1):
        r = res_for(A, B, C, pairs, np.asarray(x0) * (1 + sgn * 1e-14), t_final, max_jumps=max_jumps)
        if r.spikes.time.size != base.spikes.time.size:
            return base, np.inf
        worst = max(worst, float(np.max(np.abs(r.spikes.time - base.spikes.time), initial=0.0)))
    return base, worst


def test_spike_times_invariant_to_a_change_of_units():
    # Random plants; a case counts when rounding-sized changes of x0 leave its spike sequence
    # and move its times by at most 1e-9 (the others are ill-conditioned: there rounding
    # alone decides). Each counted case is rescaled three ways at once, with factors from
    # 1e-8 to 1e8, and its spikes must stay within rounding of the original's.
    counted = 0
    for seed in range(24):
        A, B, C, pairs, x0 = _random_case(seed)
        n, K = A.shape[0], len(pairs)
        t_final, max_jumps = 3.0, 40
        base, spread = _spread(A, B, C, pairs, x0, t_final, max_jumps)
        if not (np.isfinite(spread) and spread <= 1e-9 and base.spikes.time.size >= 3):
            continue
        counted += 1
        tol = max(1e-12, 1e3 * spread)
        rng = np.random.default_rng(1000 + seed)
        d = 10.0 ** rng.uniform(-8, 8, size=n)          # x = D x~
        c = 10.0 ** rng.uniform(-8, 8, size=K)          # y~ = c y, delta~ = c delta
        b = 10.0 ** rng.uniform(-8, 8, size=K)          # u~ = u / b, alpha~ = b alpha
        As = A * d[None, :] / d[:, None]
        Bs = B / d[:, None] / b[None, :]
        Cs = C * d[None, :] * c[:, None]
        spairs = [ns.NeuronPair(alpha=np.multiply(p.alpha, b[k]), mu=p.mu, delta=np.multiply(p.delta, c[k]), output=k, input=k)
                  for k, p in enumerate(pairs)]
        scaled = res_for(As, Bs, Cs, spairs, np.asarray(x0) / d, t_final, max_jumps=max_jumps)
        assert scaled.spikes.time.size == base.spikes.time.size, f"seed {seed}"
        np.testing.assert_array_equal(scaled.spikes.pair, base.spikes.pair)
        np.testing.assert_array_equal(scaled.spikes.neuron, base.spikes.neuron)
        err = np.max(np.abs(scaled.spikes.time - base.spikes.time), initial=0.0)
        assert err <= tol, f"seed {seed}: spike times moved by {err:.3g} (rounding moves them {spread:.3g})"
        # The states agree once brought back to the original units.
        np.testing.assert_allclose(scaled.final_state * d, base.final_state, rtol=1e-6,
                                   atol=1e-9 * np.max(np.abs(base.final_state)))
    assert counted >= 16, f"only {counted} of 24 random cases were well conditioned"


def test_badly_scaled_plant_matches_reference_in_its_own_units():
    # A nice 2-state loop in units 1e6 and 1e-6 apart. The reference gets the very same
    # problem (the float matrices the engine gets), brought back to balanced units in 50-digit
    # arithmetic, which changes no spike time and keeps its own step grid affordable.
    A = np.array([[0.3, 1.0], [-2.0, -0.4]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.2]])
    d = np.array([1e6, 1e-6])
    As, Bs, Cs = A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :]
    pairs = [ns.NeuronPair(0.3, 0.5, 0.05)]
    x0 = np.array([1.0, -0.5]) / d
    res = res_for(As, Bs, Cs, pairs, x0, 4.0)
    with mpmath.workdps(50):
        D = [mpmath.mpf(v) for v in d]
        Ab = [[mpmath.mpf(As[i, j]) * D[i] / D[j] for j in range(2)] for i in range(2)]
        Bb = [[mpmath.mpf(Bs[i, 0]) * D[i]] for i in range(2)]
        Cb = [[mpmath.mpf(Cs[0, j]) / D[j] for j in range(2)]]
        xb = [mpmath.mpf(x0[i]) * D[i] for i in range(2)]
        ref_t, ref_ids = _ref_times(Ab, Bb, Cb, pairs, xb, 4.0)
    assert ref_t.size > 5
    _assert_matches_reference(res, ref_t, ref_ids)


# --- 5. chunked runs are bit-identical ---------------------------------------------------------

def _six_state():
    rng = np.random.default_rng(3)
    n = 6
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, 2))
    C = rng.normal(size=(2, n))
    pairs = [ns.NeuronPair(0.3, 0.5, 0.05, output=0, input=0), ns.NeuronPair(0.3, 0.2, 0.05, output=1, input=1)]
    return ns.Plant(A, B, C), pairs, rng.normal(size=n)


@pytest.mark.parametrize("chunks", [2, 13, 200])
def test_chunked_run_is_bit_identical_to_one_call(chunks):
    plant, pairs, x0 = _six_state()
    one = ns.simulate(plant, pairs, t_final=1.0, initial_state=x0)
    cut = ns.simulate(plant, pairs, t_final=1.0, initial_state=x0, chunks=chunks)
    assert one.spikes.time.size > 100
    np.testing.assert_array_equal(cut.spikes.time, one.spikes.time)
    np.testing.assert_array_equal(cut.spikes.state_before, one.spikes.state_before)
    np.testing.assert_array_equal(cut.final_state, one.final_state)
    t = np.linspace(0.0, 1.0, 97)
    np.testing.assert_array_equal(cut.sample(t).states, one.sample(t).states)


def test_chunked_run_at_a_tangential_touch_is_bit_identical():
    # The exact touch of the plateau test: its time is ill-conditioned (a square root of the
    # rounding), so any difference in the steps would show.
    A, B, C = [[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]]
    x0 = [np.sin(0.01), -np.cos(0.01)]
    delta = float(_plateau(*x0))
    pairs = [ns.NeuronPair(1e-30, 0.0, (float(np.nextafter(delta, 0.0)), 1e300))]
    one = res_for(A, B, C, pairs, x0, 0.5)
    assert one.spikes.time.size == 1
    for chunks in (3, 17, 101):
        cut = res_for(A, B, C, pairs, x0, 0.5, chunks=chunks)
        np.testing.assert_array_equal(cut.spikes.time, one.spikes.time)


def test_simulator_stepped_by_hand_is_bit_identical():
    plant, pairs, x0 = _six_state()
    one = ns.simulate(plant, pairs, t_final=0.5, initial_state=x0)
    sim = ns.Simulator(plant, pairs, 0.5, x0)
    for t in np.linspace(0.0, 0.5, 38)[1:]:
        sim.advance_to(float(t))
        assert sim.time == pytest.approx(float(t), abs=0.0)
    res = sim.result()
    np.testing.assert_array_equal(res.spikes.time, one.spikes.time)
    np.testing.assert_array_equal(res.final_state, one.final_state)
