"""Event geometry with known answers: the hard cases of the event search.

Every case has a closed form (evaluated with mpmath at 40 digits) or is compared with the
independent mpmath reference (tests/python/reference.py).  Tolerances:

* 1e-12 (absolute, in seconds) where the geometry is well conditioned: the event function
  crosses zero with a slope |f'| that is not small compared with its magnitude, so the
  double-precision rounding of the state (a few eps |x|) moves the event by a few eps |x| /
  |f'|, far below 1e-12.  The engine usually meets these by orders of magnitude (the tests
  then also check a much tighter bound where stated).
* Conditioning-limited tolerances where the event is a near-double root (grazing, touching,
  creeping): a value error e of the event function moves a simple root by e / |f'| and a
  double root by sqrt(2 e / |f''|).  The value error e is the rounding of the state, e ~ 8 eps
  times the magnitudes that cancel in f; each test states its bound and where it comes from.

Run time: a few seconds (the reference runs are short).
"""

import math
import os
import sys
import time

import mpmath
import numpy as np
import pytest
from mpmath import mpf

import neurospike as ns

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference import reference_simulate  # noqa: E402

EPS = np.finfo(float).eps
TIME_TOL = 1e-12


@pytest.fixture(autouse=True)
def _mp_40_digits():
    # closed forms in 40 digits, without changing mpmath's precision for other test files
    with mpmath.workdps(40):
        yield


def P(alpha, mu, delta, output=0, input=0):
    return dict(alpha=alpha, mu=mu, delta=delta, output=output, input=input)


def run(A, B, C, pairs, x0, t_final, **kw):
    plant = ns.Plant(np.array(A, float), np.array(B, float), np.array(C, float))
    prs = [ns.NeuronPair(alpha=p["alpha"], mu=p["mu"], delta=p["delta"], output=p["output"],
                         input=p["input"]) for p in pairs]
    return ns.simulate(plant, prs, t_final, np.array(x0, float), **kw)


def ref(A, B, C, pairs, x0, t_final, **kw):
    return reference_simulate(np.asarray(A, float).tolist(), np.asarray(B, float).tolist(),
                              np.asarray(C, float).tolist(), pairs, list(map(float, x0)),
                              t_final, **kw)


def assert_matches_reference(res, r, tol=TIME_TOL, what=""):
    sp = res.spikes
    seq_e = [(int(p), int(n)) for p, n in zip(sp.pair, sp.neuron)]
    seq_r = [(s["pair"], s["neuron"]) for s in r["spikes"]]
    assert seq_e == seq_r, f"{what}: engine sequence {seq_e[:10]}..., reference {seq_r[:10]}..."
    for j, s in enumerate(r["spikes"]):
        d = abs(float(sp.time[j]) - float(s["time"]))
        assert d <= tol, f"{what}: spike {j}: engine {sp.time[j]!r}, reference {s['time']} (diff {d:.3e})"


def segment_times(res):
    """Starts of the engine's flow segments (every output sign switch and jump instant)."""
    return np.asarray(res.flow_record.segment_times), np.asarray(res.flow_record.output_signs)


# --------------------------------------------------------------------------
# outputs grazing zero: y(t) = R cos(t - 2) - b on an oscillator plus a constant state
# --------------------------------------------------------------------------
OSC_A = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
OSC_C = [[1.0, 0.0, -1.0]]
OSC_B = [[0.0], [0.0], [-1.0]]  # neuron 1 lowers y, neuron 2 raises it (negative feedback)


def graze_x0(gap, t_peak=2.0):
    # x1(t) = cos(t - t_peak), x3 = 1 - gap: y peaks at ~gap, below zero elsewhere
    return [math.cos(-t_peak), math.sin(t_peak), 1.0 - gap]


def graze_exact(x0):
    """Exact crossings and lobe integral of y = x0[0] cos t + x0[1] sin t - x0[2] (from the
    double initial state, in mpmath): y = R cos(t - phi) - b."""
    a, s, b = (mpf(v) for v in x0)
    R = mpmath.sqrt(a * a + s * s)
    phi = mpmath.atan2(s, a)
    w = mpmath.acos(b / R)
    return phi - w, phi + w, 2 * R * mpmath.sin(w) - 2 * b * w, R * mpmath.sin(w)


@pytest.mark.parametrize("gap", [1e-6, 1e-10])
def test_output_with_two_zero_crossings_a_tiny_time_apart(gap):
    # y rises to +gap and falls back: two sign switches 2 sqrt(2 gap) apart (2.8e-3 s and
    # 2.8e-5 s).  Both must be found (neuron 1 integrates the positive lobe, nothing else).
    x0 = graze_x0(gap)
    t1, t2, lobe, slope = graze_exact(x0)
    res = run(OSC_A, OSC_B, OSC_C, [P(0.1, 0.0, (1.0, 1e3))], x0, 3.0)
    assert len(res.spikes) == 0
    st, sign = segment_times(res)
    assert st.size == 3 and list(sign[:, 0]) == [-1, 1, -1], (st, sign)
    # Conditioning: y is computed as x1 - x3 with |x| ~ 1, rounding e ~ 8 eps; the crossings
    # move by e / |y'| with |y'| = R sin(w) ~ sqrt(2 gap) (1.4e-3 and 1.4e-5): 1.3e-12 and
    # 1.3e-10.  (The engine's errors: 1.8e-14 and 1.5e-12.)
    tol = 8 * EPS / float(slope)
    assert abs(st[1] - float(t1)) <= tol, (st[1], t1)
    assert abs(st[2] - float(t2)) <= tol, (st[2], t2)
    assert st[2] - st[1] == pytest.approx(float(t2 - t1), rel=1e-6)
    # The lobe integral 2 R sin w - 2 b w, to the same relative conditioning: y is known to
    # 8 eps absolute on a lobe of height gap (relative 8 eps / gap).
    xi1 = res.final_potentials[0, 0]
    assert xi1 == pytest.approx(float(lobe), rel=max(8 * EPS / gap, 1e-12))
    # neuron 2 integrates -y everywhere else: compare with the reference
    r = ref(OSC_A, OSC_B, OSC_C, [P(0.1, 0.0, (1.0, 1e3))], x0, 3.0)
    assert not r["spikes"]
    assert res.final_potentials[0, 1] == pytest.approx(float(r["final_potentials"][0][1]), rel=1e-13)


def test_spike_inside_a_grazing_lobe():
    # The positive lobe of height 1e-8 lasts 2.8e-4 s and holds 1.9e-12 of potential; a
    # threshold of 1e-12 is reached inside it.  Conditioning: the potential (~1e-12) is known
    # to ~8 eps |x| * (time since the crossing) ~ 3e-20, its rate there is y ~ 7e-9, so the
    # spike time is determined to ~5e-12 by the data; the engine agrees with the reference
    # to 2e-13, we require 1e-11.
    gap = 1e-8
    x0 = graze_x0(gap)
    t1, t2, lobe, _ = graze_exact(x0)
    assert float(lobe) > 1.5e-12
    pairs = [P(0.1, 0.0, (1e-12, 1e3))]
    res = run(OSC_A, OSC_B, OSC_C, pairs, x0, 3.0, max_jumps=1)
    r = ref(OSC_A, OSC_B, OSC_C, pairs, x0, 3.0, max_spikes=1)
    assert len(res.spikes) == 1 and float(t1) < res.spikes.time[0] < float(t2)
    assert_matches_reference(res, r, tol=1e-11, what="spike in grazing lobe")


@pytest.mark.parametrize("x1_0, t_touch", [(-1.0, math.pi), (1.0, 0.0)])
def test_output_touching_zero_without_crossing(x1_0, t_touch):
    # y = x1_0 cos t - 1 <= 0 touches zero at t_touch + 2 pi k (first case: during the flow,
    # second: at t = 0 with y = y' = 0).  Neuron 1 must never fire; neuron 2 integrates -y.
    # Conditioning: near a touch y = -s^2/2 + e with rounding e ~ 8 eps, so the sign of y is
    # undecidable for |s| < sqrt(2 e) ~ 6e-8: at most e * 2 sqrt(2 e) ~ 2e-22 of spurious
    # potential per touch may reach neuron 1.
    x0 = [x1_0, 0.0, 1.0]
    res = run(OSC_A, OSC_B, OSC_C, [P(0.1, 0.0, (1e-12, 1e3))], x0, 20.0)
    assert len(res.spikes) == 0
    touches = 3
    assert 0.0 <= res.final_potentials[0, 0] <= touches * 8 * EPS * 2 * math.sqrt(16 * EPS)
    t = 20.0
    exact = t - x1_0 * math.sin(t)  # integral of 1 - x1_0 cos t
    assert res.final_potentials[0, 1] == pytest.approx(exact, rel=1e-13)
    s = res.sample(np.linspace(0.0, t, 4001))
    assert np.all(s.potentials >= 0.0)
    assert np.all(s.outputs <= 8 * EPS)


# --------------------------------------------------------------------------
# potentials approaching the threshold tangentially:
# x' = -x, y = x, x0 = 1, mu = 2: xi1(t) = e^{-t} - e^{-2t}, maximum exactly 1/4 at ln 2
# with xi1'' = -1/2 there.
# --------------------------------------------------------------------------
def _tangent(delta, x0=1.0, t_final=3.0):
    return run([[-1.0]], [[1.0]], [[1.0]], [P(0.1, 2.0, (delta, 1.0))], [x0], t_final,
               max_jumps=1)


def _xi_tangent(t, x0=1.0):
    return x0 * (mpmath.exp(-t) - mpmath.exp(-2 * t))


@pytest.mark.parametrize("margin", [1e-9, 1e-12])
def test_potential_rising_to_just_below_threshold_turns_back(margin):
    # max xi1 = 0.25 < delta = 0.25 + margin: no spike.  1e-12 is still 4500 ulp of 0.25,
    # well above the rounding of the potential (a few ulp).
    res = _tangent(0.25 + margin)
    assert len(res.spikes) == 0
    assert res.final_potentials[0, 0] == pytest.approx(float(_xi_tangent(mpf(3))), rel=1e-14)
    r = ref([[-1.0]], [[1.0]], [[1.0]], [P(0.1, 2.0, (0.25 + margin, 1.0))], [1.0], 3.0)
    assert not r["spikes"]


def test_potential_crossing_just_below_its_maximum():
    # delta = 0.25 - 1e-9: two crossings ln 2 -+ sqrt(2e-9 / 0.5) = ln 2 -+ 6.3e-5; the first
    # fires.  Conditioning: the slope there is 0.5 * 6.3e-5 = 3.2e-5 and the potential is
    # known to ~8 eps * 0.5 (the cancelling terms e^{-t}, e^{-2t}), so the time is determined
    # to ~3e-11; we require 5e-11 (the engine is off by 2.9e-13).
    delta = 0.25 - 1e-9
    root = mpmath.findroot(lambda t: _xi_tangent(t) - mpf(delta), mpmath.log(2) - mpf("6.3e-5"))
    assert abs(root - (mpmath.log(2) - mpmath.sqrt(mpf(2e-9) / mpf(0.5)))) < 1e-8
    res = _tangent(delta)
    assert len(res.spikes) == 1
    assert abs(res.spikes.time[0] - float(root)) <= 5e-11
    r = ref([[-1.0]], [[1.0]], [[1.0]], [P(0.1, 2.0, (delta, 1.0))], [1.0], 3.0, max_spikes=1)
    assert_matches_reference(res, r, tol=5e-11, what="crossing near the maximum")


def test_potential_touching_threshold_exactly_fires():
    # The rule: a potential that reaches its threshold within rounding fires.  xi1 = x0
    # (e^{-t} - e^{-2t}) has its maximum exactly x0 / 4 at ln 2 (exactly representable for
    # these x0).  Conditioning of the spike time at a double root: the potential is known to
    # e ~ 8 eps * x0 / 2, so the touch is located to sqrt(2 e / |xi''|) = sqrt(16 eps) ~ 6e-8
    # for every x0 here; we require 2e-7.  The reference fires at ln 2 for all of them.
    # Consistency is the point: the outcome must not depend on last-ulp rounding, so many x0
    # (each rounding differently) are tried, and a threshold 1e-13 above the maximum (well
    # outside rounding) must never fire.
    x0s = np.concatenate([[1.0, 0.1, 3.0, 7.0, 1e3], 10 ** np.random.default_rng(1).uniform(-3, 3, 60)])
    missing, spurious = [], []
    for x0 in x0s:
        res = run([[-1.0]], [[1.0]], [[1.0]], [P(0.1, 2.0, (0.25 * x0, 1.0))], [x0], 3.0,
                  max_jumps=1)
        if len(res.spikes) != 1 or abs(res.spikes.time[0] - math.log(2)) > 2e-7:
            missing.append(x0)
        above = run([[-1.0]], [[1.0]], [[1.0]], [P(0.1, 2.0, (0.25 * x0 * (1 + 1e-13), 1.0))], [x0],
                    3.0, max_jumps=1)
        if len(above.spikes):
            spurious.append(x0)
    r = ref([[-1.0]], [[1.0]], [[1.0]], [P(0.1, 2.0, (0.25, 1.0))], [1.0], 3.0, max_spikes=1)
    assert len(r["spikes"]) == 1 and abs(float(r["spikes"][0]["time"]) - math.log(2)) < 1e-15
    assert not missing, f"no spike at the exact touch for x0 in {missing}"
    assert not spurious, f"a spike 1e-13 below the threshold for x0 in {spurious}"


# --------------------------------------------------------------------------
# spikes of different pairs 1e-12 apart and exactly together
# --------------------------------------------------------------------------
def test_two_pairs_spiking_1e12_apart_keep_their_order():
    # Decoupled closed form: A = 0, B = C = I, constant outputs 1 and 1: xi = t, pair 1 fires
    # at 0.5, pair 0 at 0.5 + 1e-12 (both neuron 1; the kicks do not touch the other output).
    d0 = 0.5 + 1e-12
    res = run(np.zeros((2, 2)), np.eye(2), np.eye(2),
              [P(0.1, 0.0, (d0, 9.0), 0, 0), P(0.1, 0.0, (0.5, 9.0), 1, 1)], [1.0, 1.0], 0.75)
    sp = res.spikes
    assert list(sp.pair) == [1, 0] and list(sp.neuron) == [1, 1] and list(sp.jump) == [1, 2]
    assert sp.time[0] == pytest.approx(0.5, abs=4 * EPS)
    assert sp.time[1] == pytest.approx(d0, abs=4 * EPS)
    assert sp.time[1] - sp.time[0] == pytest.approx(1e-12, rel=1e-3)
    # Coupled (the paper's plant, shared state): pair 1 (delta 0.1) fires first, its kick
    # slows pair 0 (delta 0.1 + 2e-11), which follows 1.02e-12 later; both against the
    # reference, much tighter than the gap (the geometry is well conditioned).
    pairs = [P(0.5, 0.5, 0.1 + 2e-11), P(0.5, 0.5, 0.1)]
    res = run([[1.0]], [[1.0]], [[1.0]], pairs, [20.0], 1.0, max_jumps=6)
    r = ref([[1.0]], [[1.0]], [[1.0]], pairs, [20.0], 1.0, max_spikes=6)
    assert_matches_reference(res, r, tol=1e-16, what="1e-12 apart")
    t = res.spikes.time
    assert list(res.spikes.pair) == [1, 0] * 3 and list(res.spikes.jump) == [1, 2, 3, 4, 5, 6]
    assert np.all(np.diff(t) > 0)
    assert 0.9e-12 < t[1] - t[0] < 1.2e-12


def test_spikes_exactly_together_fire_in_pair_order_once_each():
    # Decoupled, exact: outputs +1 and -2 reach delta 0.5 and 1.0 at t = 0.5 exactly; pair 0
    # neuron 1 then pair 1 neuron 2, at the same instant, j = 1 and 2.
    res = run(np.zeros((2, 2)), np.eye(2), np.eye(2),
              [P(0.25, 0.0, (0.5, 9.0), 0, 0), P(0.25, 0.0, (9.0, 1.0), 1, 1)], [1.0, -2.0], 0.75)
    sp = res.spikes
    assert list(zip(sp.pair, sp.neuron, sp.jump)) == [(0, 1, 1), (1, 2, 2)]
    assert sp.time[0] == sp.time[1] == pytest.approx(0.5, abs=4 * EPS)
    np.testing.assert_array_equal(sp.state_after[1], [0.75, -1.75])
    np.testing.assert_array_equal(sp.state_before[1], sp.state_after[0])  # no flow between
    # Coupled, equal only to rounding: outputs y and 3y with thresholds 0.1 and 0.3.  As
    # doubles 0.3 < 3 * 0.1 by 2.8e-17, so in exact arithmetic pair 1 reaches its threshold
    # ~5e-19 s before pair 0 (the 40-digit reference fires (1, 1) then (0, 1), 5e-19 s
    # apart); the engine's simultaneity rule (events within ~8 ulp of the step fire together)
    # fires both at one instant, in pair order.
    pairs = [P(0.5, 0.5, 0.1, 0, 0), P(0.5, 0.5, 0.3, 1, 0)]
    res = run([[1.0]], [[1.0]], [[1.0], [3.0]], pairs, [20.0], 1.0, max_jumps=8)
    r = ref([[1.0]], [[1.0]], [[1.0], [3.0]], pairs, [20.0], 1.0, max_spikes=8)
    assert [(s["pair"], s["neuron"]) for s in r["spikes"]] == [(1, 1), (0, 1)] * 4
    t_ref = np.array([float(s["time"]) for s in r["spikes"]])
    assert np.all(np.abs(t_ref[0::2] - t_ref[1::2]) < 1e-17)
    assert list(zip(res.spikes.pair, res.spikes.neuron)) == [(0, 1), (1, 1)] * 4
    t = res.spikes.time
    np.testing.assert_allclose(t, t_ref, rtol=0, atol=1e-16)
    assert np.all(t[0::2] == t[1::2]) and np.all(np.diff(t[0::2]) > 0)
    assert list(res.spikes.jump) == list(range(1, 9))
    # after both kicks of an instant, x dropped by 2 alpha
    np.testing.assert_allclose(res.spikes.state_after[1::2, 0],
                               res.spikes.state_before[0::2, 0] - 1.0, rtol=0, atol=1e-14)


def test_spikes_at_equal_recorded_times_are_in_pair_order():
    # Found by the fuzzer (tests/fuzz/fuzz_engine.cpp), fixed by grouping zeros within two ulps
    # of t into one instant (before, the two events below, < 1e-18 s apart, fired as separate
    # instants with equal recorded times, pair 1 first).  Both pairs integrate the same output
    # with mu = 0; pair 1 (delta 0.1) fires 5 times for every spike of pair 0 (delta 0.5), so
    # every 5th spike of pair 1 coincides with one of pair 0 to rounding (at t = 13.0146...
    # pair 0's potential is 1 ulp below 0.5 when pair 1 fires).
    pairs = [P((1e-3, 1.0), (0.0, 5.0), (0.5, 1.0)), P((0.01, 1.0), (0.0, 5.0), (0.1, 1.0))]
    res = run([[-0.3]], [[1.0]], [[1.0]], pairs, [20.0], 20.0, max_jumps=600)
    sp = res.spikes
    order = 2 * sp.pair + sp.neuron
    same = np.flatnonzero(np.diff(sp.time) == 0)
    assert same.size > 0  # the coincidences happen (as simultaneous or as equal times)
    bad = same[np.diff(order)[same] <= 0]
    assert bad.size == 0, [(int(i), float(sp.time[i]), int(sp.pair[i]), int(sp.pair[i + 1])) for i in bad[:3]]


# --------------------------------------------------------------------------
# a jump landing exactly on y = 0 (double / triple integrators: exact polynomial flows)
# --------------------------------------------------------------------------
def test_jump_lands_on_zero_output_then_derivative_decides():
    # x1 = 2 - t/2, x2 = -1/2: xi1 = 2t - t^2/4 reaches 1.75 at t = 1 where x1 = 1.5; alpha 1.5
    # puts y exactly at 0 with y' = -1/2 < 0, so neuron 2 integrates (t - 1)^2 / 4 = 0.25 at
    # t = 2.  Then x1 = 1 - (t - 2)/2: neuron 1 (mu = 0, still 0) peaks at 1 < 1.75 at t = 4;
    # neuron 2 reaches 0.25 again at t = 5; x1 = 1 - (t - 5)/2 and neuron 1, holding 1,
    # reaches 1.75 at t = 6; x1 = -1 - (t - 6)/2, neuron 2: s + s^2/4 = 1/4 at s = sqrt 5 - 2.
    A, B, C = [[0.0, 1.0], [0.0, 0.0]], [[1.0], [0.0]], [[1.0, 0.0]]
    res = run(A, B, C, [P(1.5, 0.0, (1.75, 0.25))], [2.0, -0.5], 10.0, max_jumps=5)
    sp = res.spikes
    assert [int(n) for n in sp.neuron] == [1, 2, 2, 1, 2]
    np.testing.assert_allclose(sp.time, [1.0, 2.0, 5.0, 6.0, 4.0 + math.sqrt(5)], rtol=0,
                               atol=TIME_TOL)
    assert sp.state_after[0, 0] == 0.0  # landed exactly on y = 0
    r = ref(A, B, C, [P(1.5, 0.0, (1.75, 0.25))], [2.0, -0.5], 10.0, max_spikes=5)
    assert_matches_reference(res, r, what="landing, y' < 0")
    # Landing with y' > 0: neuron 1 integrates again, (t - 1)^2 / 4 = 1.25 at 1 + sqrt(5).
    res = run(A, B, C, [P((1.5, 1.0), 0.0, (1.25, 1.25))], [1.0, 0.5], 4.0, max_jumps=2)
    assert [int(n) for n in res.spikes.neuron] == [1, 1]
    np.testing.assert_allclose(res.spikes.time, [1.0, 1.0 + math.sqrt(5)], rtol=0, atol=TIME_TOL)
    # Landing with y == 0 afterwards (x = (1, 0), alpha 1): nothing ever fires again.
    res = run(A, B, C, [P(1.0, 0.0, 1.0)], [1.0, 0.0], 10.0)
    assert len(res.spikes) == 1 and res.termination == ns.Termination.T_FINAL
    assert res.spikes.time[0] == pytest.approx(1.0, abs=4 * EPS)
    np.testing.assert_array_equal(res.final_state, [0.0, 0.0])
    np.testing.assert_array_equal(res.final_potentials, [[0.0, 0.0]])


def test_jump_lands_on_a_double_zero_of_the_output():
    # Triple integrator x1' = x2, x2' = x3 = -3, x(0) = (1/2, 3, -3): x1 = 1/2 + 3t - 3t^2/2 > 0
    # on [0, 1], xi1 = t/2 + 3t^2/2 - t^3/2 = 1.5 at t = 1, where x1 = 2 and x2 = 0.  alpha 2
    # lands on y = y' = 0 with y'' = -3: y = -3 (t-1)^2 / 2, neuron 2's potential (t-1)^3 / 2
    # reaches 0.5 at t = 2 exactly.
    A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
    res = run(A, [[1.0], [0.0], [0.0]], [[1.0, 0.0, 0.0]], [P((2.0, 1.0), 0.0, (1.5, 0.5))],
              [0.5, 3.0, -3.0], 10.0, max_jumps=2)
    sp = res.spikes
    assert [int(n) for n in sp.neuron] == [1, 2]
    np.testing.assert_allclose(sp.time, [1.0, 2.0], rtol=0, atol=TIME_TOL)
    np.testing.assert_allclose(sp.state_after[0], [0.0, 0.0, -3.0], rtol=0, atol=1e-15)


# --------------------------------------------------------------------------
# initial potentials at or above threshold
# --------------------------------------------------------------------------
def test_initial_potentials_at_or_above_threshold_fire_at_zero_in_pair_order():
    A, B, C = [[1.0, 0.0], [0.0, -1.0]], np.eye(2), np.eye(2)
    pairs = [P(0.1, 0.5, (0.2, 0.3), 0, 0), P(0.2, 0.5, (0.4, 0.5), 1, 1)]
    xi0 = [[0.2, 0.7], [1e3, 0.5]]  # at, above, far above, at
    res = run(A, B, C, pairs, [1.0, -1.0], 1.0, initial_potentials=xi0, max_jumps=12)
    sp = res.spikes
    assert list(zip(sp.time[:4], sp.pair[:4], sp.neuron[:4], sp.jump[:4])) == [
        (0.0, 0, 1, 1), (0.0, 0, 2, 2), (0.0, 1, 1, 3), (0.0, 1, 2, 4)]
    np.testing.assert_array_equal(sp.potentials_before[0], xi0)
    np.testing.assert_array_equal(sp.potentials_after[3], np.zeros((2, 2)))
    np.testing.assert_allclose(sp.state_after[3], [1.0, -1.0], atol=1e-15)  # kicks cancel
    assert np.all(sp.time[4:] > 0)
    r = ref(A, B, C, pairs, [1.0, -1.0], 1.0, xi0=xi0, max_spikes=12)
    assert_matches_reference(res, r, what="initial potentials")
    # One ulp below threshold, not integrating (neuron 1 on a negative output): no spike at
    # t = 0 and never (it only leaks).  The same potential on a positive output fires after
    # 1 ulp / y.
    below = [[np.nextafter(0.2, 0.0), 0.0], [np.nextafter(0.4, 0.0), 0.0]]
    res = run(A, B, C, pairs, [-1.0, 1.0], 0.05, initial_potentials=below, max_jumps=5)
    assert [(int(p), int(n)) for p, n in zip(res.spikes.pair, res.spikes.neuron)] == [(1, 1)]
    assert 0.0 < res.spikes.time[0] <= 1e-15


# --------------------------------------------------------------------------
# very fast and very slow spiking
# --------------------------------------------------------------------------
PAPER = dict(A=[[1.0]], B=[[1.0]], C=[[1.0]], pairs=[P(0.5, 0.5, 0.1)])


@pytest.mark.parametrize("x0", [20.0, 1e6])
def test_fast_spiking_matches_reference(x0):
    # x0 = 20: the paper's example, first spikes every ~0.005 s; x0 = 1e6: every ~1e-7 s.
    # Well conditioned: besides 1e-12 absolute, each spike time and each inter-spike interval
    # must agree with the reference to 1e-13 relative (the engine: ~1e-15).
    res = run(**PAPER, x0=[x0], t_final=1.0, max_jumps=40)
    r = ref(**PAPER, x0=[x0], t_final=1.0, max_spikes=40)
    assert_matches_reference(res, r, what=f"fast x0={x0}")
    t_ref = np.array([float(s["time"]) for s in r["spikes"]])
    np.testing.assert_allclose(res.spikes.time, t_ref, rtol=1e-13, atol=0)
    np.testing.assert_allclose(np.diff(res.spikes.time), np.diff(t_ref), rtol=1e-9, atol=0)
    isi = np.diff(res.spikes.time)
    assert np.all(isi > 0) and isi[0] == pytest.approx(0.0051 if x0 == 20.0 else 1.0e-7, rel=0.02)


def test_large_state_converges_with_millions_of_spikes():
    # x0 = 1e6 needs ~2e6 spikes of 0.5 to come down (spikes every ~0.1 / x s remove 0.5 each:
    # x decays like e^{-4t}, to O(1) in ~3.5 s); the run must get there (T_FINAL) and end
    # in the same steady oscillation as the paper's run from x0 = 20 (|x| < 1).
    t0 = time.perf_counter()
    res = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1),
                      8.0, [1e6], record_events=False)
    elapsed = time.perf_counter() - t0
    assert res.termination == ns.Termination.T_FINAL
    assert res.metrics["spikes"] > 2_000_000
    assert abs(res.final_state[0]) < 1.0 and res.metrics["max_abs_x_window"] < 1.0
    print(f"x0 = 1e6: {res.metrics['spikes']} spikes in {elapsed:.2f} s")


def test_slow_spiking_creeping_over_1e4_seconds():
    # (a) x' = -1e-4 x, y = x, x0 = 1, mu = 0: xi1 = 1e4 (1 - e^{-1e-4 t}) reaches
    #     delta = 1e4 (1 - e^{-1}) at t = 1e4.  Conditioning: the rate there is e^{-1} = 0.37
    #     while xi ~ 6.3e3 is the sum of ~1e4 steps, each rounded at ~eps |xi|: an error up
    #     to ~1e4 eps 6.3e3 / 0.37 ~ 4e-8 in the worst case, ~4e-10 for random rounding; we
    #     require 1e-10 relative to t (1e-6 s); the engine: ~1e-11 s.
    delta = 1e4 * (1 - math.exp(-1))
    exact = -mpmath.log(1 - mpf(delta) / 10**4) * 10**4
    res = run([[-1e-4]], [[1.0]], [[1.0]], [P(0.5, 0.0, (delta, 1e9))], [1.0], 2e4, max_jumps=1)
    assert len(res.spikes) == 1
    assert abs(res.spikes.time[0] - float(exact)) <= 1e-10 * 1e4
    # (b) a leaky neuron creeping to an asymptote: y = 1e-3 constant, mu = 1e-3: xi1 =
    #     1 - e^{-1e-3 t} reaches delta = 1 - e^{-10} at t = 1e4 with rate 4.5e-8: the time
    #     is conditioned by eps / 4.5e-8 ~ 5e-9 per ulp of the potential; we require 1e-7
    #     (the engine: 1.1e-8).
    delta = 1 - math.exp(-10)
    exact = -mpmath.log(1 - mpf(delta)) / mpf(1e-3)
    res = run([[0.0]], [[1.0]], [[1.0]], [P(0.5, 1e-3, (delta, 1e9))], [1e-3], 2e4, max_jumps=1)
    assert len(res.spikes) == 1
    assert abs(res.spikes.time[0] - float(exact)) <= 1e-7
    # ... and a threshold the asymptote never reaches: no spike in 2e4 s
    res = run([[0.0]], [[1.0]], [[1.0]], [P(0.5, 1e-3, (1.0 + 1e-9, 1e9))], [1e-3], 2e4)
    assert len(res.spikes) == 0
    assert res.final_potentials[0, 0] == pytest.approx(float(1 - mpmath.exp(-20)), rel=1e-13)


# --------------------------------------------------------------------------
# stiff, defective and oscillatory plants
# --------------------------------------------------------------------------
STIFF_T = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
STIFF_TI = np.array([[1.0, -1.0, 1.0], [0.0, 1.0, -1.0], [0.0, 0.0, 1.0]])
STIFF = dict(A=STIFF_T @ np.diag([-1e-3, -1.0, -1e4]) @ STIFF_TI,
             B=[[1.0], [0.5], [0.2]], C=[[1.0, -0.3, 0.2]], pairs=[P(0.05, 0.5, 0.002)])


def test_stiff_plant_matches_reference():
    # eigenvalues -1e-3, -1, -1e4 (non-normal): the engine's step is 1 / ||A|| ~ 5e-5 s.
    assert np.allclose(sorted(np.linalg.eigvals(STIFF["A"]).real), [-1e4, -1.0, -1e-3])
    res = run(**STIFF, x0=[1.0, 2.0, -3.0], t_final=0.05)
    r = ref(**STIFF, x0=[1.0, 2.0, -3.0], t_final=0.05)
    assert len(r["spikes"]) >= 8
    assert_matches_reference(res, r, what="stiff")


def test_stiff_plant_long_run_cost_and_flow():
    # The cost of a run is its steps, not its seconds: on the Taylor path a step is at most
    # 1 / ||M||_inf (||A||_inf = 1e4 here), so 100 s take about 1e6 steps, plus a few per
    # spike; the modal path takes the fast mode in closed form and needs a thousand times
    # fewer. The flow after the last spike must be expm(A dt) of its post-jump state.
    from scipy.linalg import expm

    plant = ns.Plant(STIFF["A"], np.array(STIFF["B"], float), np.array(STIFF["C"], float))
    p = STIFF["pairs"][0]
    pair = ns.NeuronPair(alpha=p["alpha"], mu=p["mu"], delta=p["delta"])
    norm = float(np.abs(STIFF["A"]).sum(axis=1).max())
    for flow, most in (("taylor", 1.2 * 100.0 * norm), ("modal", 0.01 * 100.0 * norm)):
        sim = ns.Simulator(plant, pair, 100.0, [1.0, 2.0, -3.0], flow=flow)
        assert sim.advance_to(100.0) == ns.Termination.T_FINAL
        res = sim.result()
        assert len(res.spikes) > 500
        assert sim.steps <= most + 4 * len(res.spikes), (flow, sim.steps)
        tj = res.spikes.time[-1]
        x_pred = expm(STIFF["A"] * (100.0 - tj)) @ res.spikes.state_after[-1]
        np.testing.assert_allclose(res.final_state, x_pred, rtol=1e-9, atol=1e-12)


JORDAN2 = dict(A=[[-0.5, 1.0], [0.0, -0.5]], B=[[0.0], [1.0]], C=[[1.0, 0.0]],
               pairs=[P((0.2, 0.3), (0.4, 0.6), (0.05, 0.08))])
JORDAN3 = dict(A=[[0.2, 1.0, 0.0], [0.0, 0.2, 1.0], [0.0, 0.0, 0.2]], B=[[0.0], [0.0], [1.0]],
               C=[[1.0, 0.5, 0.0]], pairs=[P(0.1, 0.3, 0.05)])


def test_defective_plant_jordan_block_closed_form_first_spike():
    # x' = [[-1/2, 1], [0, -1/2]] x: y = x1 = e^{-t/2} (x1_0 + t x2_0); neuron 1 (mu = 0.4)
    # xi1 = int_0^t e^{-0.4 (t - s)} y(s) ds, first spike where it reaches 0.05.
    x0 = [0.3, 1.0]

    def xi1(t):
        return mpmath.quad(lambda s: mpmath.exp(-mpf(0.4) * (t - s)) * mpmath.exp(-s / 2)
                           * (mpf(0.3) + s), [0, t])

    t1 = mpmath.findroot(lambda t: xi1(t) - mpf(0.05), mpf(0.1))
    res = run(**JORDAN2, x0=x0, t_final=1.0, max_jumps=1)
    assert abs(res.spikes.time[0] - float(t1)) <= TIME_TOL


@pytest.mark.parametrize("case", [JORDAN2, JORDAN3], ids=["jordan2_stable", "jordan3_unstable"])
def test_defective_plant_matches_reference(case):
    x0 = [0.3, 1.0] if len(case["A"]) == 2 else [0.5, -0.2, 0.1]
    res = run(**case, x0=x0, t_final=12.0, max_jumps=60)
    r = ref(**case, x0=x0, t_final=12.0, max_spikes=60)
    assert len(r["spikes"]) >= 15
    assert_matches_reference(res, r, what="jordan")


def test_complex_eigenvalues_fast_lightly_damped_oscillation():
    # eigenvalues -0.02 +- 30 i: the output changes sign ~10 times per second between spikes
    A = [[-0.02, 30.0], [-30.0, -0.02]]
    case = dict(A=A, B=[[0.0], [1.0]], C=[[1.0, 0.0]], pairs=[P((0.5, 0.4), (0.3, 0.2), (0.02, 0.03))])
    res = run(**case, x0=[2.0, 0.0], t_final=3.0, max_jumps=60)
    r = ref(**case, x0=[2.0, 0.0], t_final=3.0, max_spikes=60)
    assert len(r["spikes"]) >= 20 and r["stats"]["sign_switches"] >= 10
    assert_matches_reference(res, r, what="fast oscillation")


def test_samples_do_not_depend_on_the_grid():
    # no spikes: x = e^{-1e-3 t} on [0, 10]
    res = run([[-1e-3]], [[1.0]], [[1.0]], [P(0.1, 0.0, 1e9)], [1.0], 10.0)
    t = np.linspace(0.0, 10.0, 100_001)
    dense = res.sample(t).states[0]
    exact = np.exp(-1e-3 * t)
    single = np.array([res.sample([tq]).states[0, 0] for tq in t[::5000]])
    assert np.max(np.abs(single - exact[::5000]) / exact[::5000]) <= 4 * EPS  # one at a time: exact
    assert np.max(np.abs(dense - exact) / exact) <= 8 * EPS
    # Each sample comes from a checkpoint fixed by the segment alone, so it is bit-identical
    # whether sampled alone or on a dense grid.
    np.testing.assert_array_equal(dense[::5000], single)


def test_no_spurious_spikes_at_a_breakpoint_that_ends_a_chunk():
    # Found by the fuzzer.  x' = -v, v = 1 until t = 5 (then a ramp down), x0 = 5: x, and with
    # it y = -x, reaches 0 at t = 5, the breakpoint; neuron 2 integrates x with leak 3 (below
    # 5/3 < delta = 2), neuron 1 nothing.  No spike can happen, whatever the chunks.
    plant = ns.Plant([[0.0]], [[-1.0]], [[-1.0]])
    pair = ns.NeuronPair(alpha=2.0, mu=3.0, delta=2.0)
    dist = ns.PiecewiseLinear([5.0, 15.0], [1.0, 0.0])
    one = ns.simulate(plant, pair, 10.0, [5.0], disturbance=dist, chunks=1)
    assert len(one.spikes) == 0
    two = ns.simulate(plant, pair, 10.0, [5.0], disturbance=dist, chunks=2)  # a chunk ends at 5
    assert len(two.spikes) == 0, [(float(t), int(n), p.tolist()) for t, n, p in
                                  zip(two.spikes.time, two.spikes.neuron, two.spikes.potentials_before)]
