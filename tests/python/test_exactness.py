"""The engine against the mpmath oracle (tests/python/reference.py).

For every case the engine must produce the same spike sequence (pair,
neuron) as the 40-digit reference, every spike time within 1e-12 of the
reference, and post-jump states within 1e-9 (relative).  The cases cover
scalar to 4-state plants, stable and unstable, real and complex eigenvalues
(outputs changing sign during flows), 1 to 3 pairs with asymmetric neurons
and MIMO wiring, the simultaneity rule, and (in the ``test_signals_*``
functions, run them alone with ``-k signals``) piecewise-linear disturbances
and measurement noise.

Every case of the global comparison was checked to be well conditioned:
perturbing the initial state by 1e-12 (relative) moves no reference spike
time by more than ~100 times that, so double-precision rounding inside an
exact engine cannot account for a 1e-12 miss.  The paper's example is not
well conditioned over a long horizon: when x passes close to 0 at the end of
the transient (t ~ 1.5) the next inter-spike interval is long and amplifies
earlier rounding by ~1e3 (a 1e-12 relative change of x0 = 20 moves later
spikes by ~1e-9), so a last-ulp difference in the first spikes legitimately
grows to ~1e-12.  For these LONG_CASES the test is *local*: every engine
spike is compared with the reference restarted from the engine's own
post-jump state of the previous spike (same 1e-12 tolerance, which an exact
engine meets by orders of magnitude); that checks every flow and jump of the
long run without depending on the conditioning.
"""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference import reference_simulate  # noqa: E402


TIME_TOL = 1e-12
STATE_RTOL = 1e-9

# paper example: first spike where 20 (e^t - e^{-mu t}) / (1 + mu) = delta
PAPER_FIRST_SPIKE = 0.004993750032460938626661409042341293359829


def _ns():
    import neurospike

    return neurospike


def P(alpha, mu, delta, output=0, input=0):
    return dict(alpha=alpha, mu=mu, delta=delta, output=output, input=input)


def _random_signal(seed, t_end, step, amplitude, channels):
    rng = np.random.default_rng(seed)
    times = np.arange(0.0, t_end + step / 2, step)
    values = rng.uniform(-amplitude, amplitude, size=(times.size, channels))
    return times, values


# --------------------------------------------------------------------------
# cases without exogenous signals
# --------------------------------------------------------------------------
CASES = {
    # the paper's numerical example (Section 5), symmetric and asymmetric neurons:
    # the transient only, see LONG_CASES for the long horizon
    "scalar_paper_symmetric": dict(
        A=[[1.0]], B=[[1.0]], C=[[1.0]], pairs=[P(0.5, 0.5, 0.1)],
        x0=[20.0], t_final=60.0, nmax=50),
    "scalar_paper_asymmetric": dict(
        A=[[1.0]], B=[[1.0]], C=[[1.0]], pairs=[P((0.3, 0.5), (0.2, 0.5), (0.1, 0.2))],
        x0=[20.0], t_final=60.0, nmax=95),
    "scalar_stable_initial_potentials": dict(
        A=[[-0.5]], B=[[2.0]], C=[[1.5]], pairs=[P((0.2, 0.35), (0.7, 0.3), (0.15, 0.05))],
        x0=[-20.0], xi0=[[0.05, 0.02]], t_final=20.0, nmax=100, min_spikes=20),
    "scalar_unstable_negative_gains": dict(
        A=[[2.5]], B=[[-0.5]], C=[[-2.0]], pairs=[P((0.4, 0.7), (1.5, 0.1), (0.3, 0.2))],
        x0=[0.7], xi0=[[0.0, 0.1]], t_final=15.0, nmax=150),
    "osc2_unstable_complex": dict(
        A=[[0.1, 1.0], [-1.0, 0.1]], B=[[0.0], [1.0]], C=[[1.0, 0.0]],
        pairs=[P((0.2, 0.3), (0.4, 0.6), (0.3, 0.4))],
        x0=[2.0, 0.0], t_final=60.0, nmax=150),
    "real2_unstable_saddle": dict(
        A=[[0.0, 1.0], [2.0, -1.0]], B=[[0.0], [1.0]], C=[[1.0, 0.5]],
        pairs=[P((0.08, 0.05), (0.5, 0.9), (0.04, 0.03))],
        x0=[1.0, -1.0], t_final=40.0, nmax=150),
    "chain3_stable_complex": dict(
        A=[[-0.2, 2.0, 0.0], [-2.0, -0.2, 0.5], [0.0, 0.0, -1.0]],
        B=[[0.0], [0.0], [1.0]], C=[[1.0, 0.0, 0.3]],
        pairs=[P((0.1, 0.12), (0.3, 0.2), (0.08, 0.1))],
        x0=[1.5, -0.5, 0.2], xi0=[[0.01, 0.015]], t_final=40.0, nmax=150),
    "mimo3_cross_coupled": dict(
        A=[[0.3, 1.0, 0.0], [-1.0, 0.3, 0.0], [0.2, 0.0, 0.5]],
        B=[[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], C=[[0.0, 0.0, 1.0], [1.0, 0.2, 0.0]],
        pairs=[P((0.1, 0.15), (0.6, 0.4), (0.05, 0.04), output=1, input=0),
               P((0.2, 0.1), (0.3, 0.5), (0.03, 0.06), output=0, input=1)],
        x0=[0.8, -0.3, 0.5], t_final=30.0, nmax=150),
    "mimo4_two_pairs": dict(
        A=[[0.0, 1.0, 0.0, 0.0], [-2.0, -0.1, 0.5, 0.0], [0.0, 0.0, 0.0, 1.0],
           [0.3, 0.0, -3.0, 0.05]],
        B=[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
        C=[[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
        pairs=[P((0.2, 0.25), (0.5, 0.7), (0.05, 0.06), output=0, input=0),
               P((0.15, 0.1), (0.8, 0.3), (0.04, 0.05), output=1, input=1)],
        x0=[1.0, 0.0, -0.8, 0.4], t_final=40.0, nmax=200),
    "mimo4_three_pairs": dict(
        A=[[0.2, 1.0, 0.0, 0.0], [-1.5, 0.1, 0.3, 0.0], [0.0, 0.0, -0.4, 2.0],
           [0.0, -0.5, -2.0, -0.4]],
        B=[[0.0, 0.0], [1.0, 0.0], [0.0, 0.5], [0.0, 1.0]],
        C=[[1.0, 0.0, 0.5, 0.0], [0.0, 0.0, 1.0, -0.3]],
        pairs=[P((0.3, 0.2), (0.5, 0.8), (0.1, 0.15), output=0, input=0),
               P((0.25, 0.35), (0.3, 0.6), (0.2, 0.12), output=1, input=1),
               P(0.15, (1.0, 0.4), (0.3, 0.25), output=0, input=1)],
        x0=[1.5, -0.5, 0.8, 0.3], t_final=30.0, nmax=200),
    # the simultaneity rule: identical pairs fire at the same instants, pair order
    "scalar_identical_pairs_simultaneous": dict(
        A=[[1.0]], B=[[1.0]], C=[[1.0]], pairs=[P(0.25, 0.5, 0.1), P(0.25, 0.5, 0.1)],
        x0=[5.0], t_final=30.0, nmax=120),
    # initial potentials at/above threshold fire at t = 0 in pair order
    "mimo2_initial_potentials_fire_at_zero": dict(
        A=[[0.5, 0.2], [0.0, -1.0]], B=[[1.0, 0.0], [0.0, 2.0]], C=[[1.0, 0.0], [0.0, 1.0]],
        pairs=[P((0.1, 0.2), 0.5, 0.1, output=0, input=0),
               P((0.3, 0.4), 0.5, (0.2, 0.5), output=1, input=1)],
        x0=[1.0, -1.0], xi0=[[0.2, 0.3], [0.0, 0.5]], t_final=13.0, nmax=100,
        min_spikes=25),
}


# --------------------------------------------------------------------------
# cases with piecewise-linear disturbance v (through E) and noise w
# --------------------------------------------------------------------------
def _signal_cases():
    cases = {}
    # the paper's second experiment: asymmetric neurons, v and w random points
    # every 0.01 s in [-0.1, 0.1], linear in between
    tv, vv = _random_signal(1, 4.0, 0.01, 0.1, 1)
    tw, wv = _random_signal(2, 4.0, 0.01, 0.1, 1)
    cases["scalar_paper_asymmetric_noise_disturbance"] = dict(
        A=[[1.0]], B=[[1.0]], C=[[1.0]], pairs=[P((0.3, 0.5), (0.2, 0.5), (0.1, 0.2))],
        x0=[20.0], t_final=4.0, nmax=150,
        v=(tv, vv, "hold"), w=(tw, wv, "hold"))
    # oscillator, two-channel disturbance through a non-matched E, noise
    tv, vv = _random_signal(3, 12.0, 0.1, 0.3, 2)
    tw, wv = _random_signal(4, 12.0, 0.07, 0.05, 1)
    cases["osc2_two_channel_disturbance_E"] = dict(
        A=[[0.1, 1.0], [-1.0, 0.1]], B=[[0.0], [1.0]], C=[[1.0, 0.0]],
        pairs=[P((0.2, 0.3), (0.4, 0.6), (0.05, 0.08))],
        x0=[2.0, 0.0], t_final=12.0, nmax=120,
        E=[[1.0, 0.0], [0.5, 1.0]], v=(tv, vv, "hold"), w=(tw, wv, "zero"))
    # MIMO with noise on both outputs ending in zero, disturbance held
    tv, vv = _random_signal(5, 5.0, 0.05, 0.2, 1)
    tw, wv = _random_signal(6, 4.0, 0.04, 0.03, 2)
    cases["mimo4_three_pairs_noise_zero_after"] = dict(
        A=CASES["mimo4_three_pairs"]["A"], B=CASES["mimo4_three_pairs"]["B"],
        C=CASES["mimo4_three_pairs"]["C"], pairs=CASES["mimo4_three_pairs"]["pairs"],
        x0=CASES["mimo4_three_pairs"]["x0"], t_final=6.0, nmax=150,
        E=[[0.3], [0.0], [1.0], [0.2]], v=(tv, vv, "hold"), w=(tw, wv, "zero"))
    # signals starting after t = 0 (first value held before), matched E = B
    cases["mimo3_late_signals_matched"] = dict(
        A=CASES["mimo3_cross_coupled"]["A"], B=CASES["mimo3_cross_coupled"]["B"],
        C=CASES["mimo3_cross_coupled"]["C"], pairs=CASES["mimo3_cross_coupled"]["pairs"],
        x0=CASES["mimo3_cross_coupled"]["x0"], t_final=10.0, nmax=120,
        v=([1.0, 2.5, 4.0, 6.0], [[0.1, -0.2], [-0.3, 0.1], [0.2, 0.0], [0.0, 0.3]], "hold"),
        w=([0.5, 3.0, 7.0], [[0.02, -0.05], [-0.04, 0.03], [0.0, 0.01]], "zero"))
    return cases


SIGNAL_CASES = _signal_cases()

# long horizons, compared spike by spike from the engine's own jumps
LONG_CASES = {
    "scalar_paper_symmetric_t100": dict(CASES["scalar_paper_symmetric"], t_final=100.0,
                                        nmax=300),
    "scalar_paper_asymmetric_t100": dict(CASES["scalar_paper_asymmetric"], t_final=100.0,
                                         nmax=250),
}
LONG_SIGNAL_CASES = {
    "scalar_paper_asymmetric_noise_disturbance_t10": dict(
        SIGNAL_CASES["scalar_paper_asymmetric_noise_disturbance"], t_final=10.0, nmax=200,
        v=(*_random_signal(7, 10.0, 0.01, 0.1, 1), "hold"),
        w=(*_random_signal(8, 10.0, 0.01, 0.1, 1), "hold")),
}

_REF_CACHE = {}


def _reference(name, case):
    if name not in _REF_CACHE:
        _REF_CACHE[name] = reference_simulate(
            case["A"], case["B"], case["C"], case["pairs"], case["x0"], case["t_final"],
            xi0=case.get("xi0"), max_spikes=case["nmax"], E=case.get("E"),
            v=case.get("v"), w=case.get("w"))["spikes"]
    return _REF_CACHE[name]


def _engine(case):
    ns = _ns()
    plant = ns.Plant(np.array(case["A"]), np.array(case["B"]), np.array(case["C"]))
    pairs = [ns.NeuronPair(alpha=p["alpha"], mu=p["mu"], delta=p["delta"],
                           output=p["output"], input=p["input"]) for p in case["pairs"]]
    kw = {}
    if case.get("xi0") is not None:
        kw["initial_potentials"] = np.array(case["xi0"], dtype=float)
    if case.get("v") is not None:
        t, vals, after = case["v"]
        kw["disturbance"] = ns.PiecewiseLinear(np.array(t, float), np.array(vals, float),
                                               after=after)
        if case.get("E") is not None:
            kw["disturbance_matrix"] = np.array(case["E"], dtype=float)
    if case.get("w") is not None:
        t, vals, after = case["w"]
        kw["noise"] = ns.PiecewiseLinear(np.array(t, float), np.array(vals, float), after=after)
    return ns.simulate(plant, pairs, case["t_final"], np.array(case["x0"], dtype=float),
                       max_jumps=case["nmax"], **kw)


def _compare(name, case):
    ref = _reference(name, case)
    res = _engine(case)
    sp = res.spikes
    assert len(ref) >= case.get("min_spikes", 30), "case too short to be useful"
    seq_ref = [(s["pair"], s["neuron"]) for s in ref]
    seq_eng = list(zip((int(p) for p in sp.pair), (int(k) for k in sp.neuron)))
    n = min(len(seq_ref), len(seq_eng))
    for j in range(n):
        t_ref = float(ref[j]["time"])
        t_eng = float(sp.time[j])
        assert seq_eng[j] == seq_ref[j], (
            f"{name}: spike {j}: engine (pair, neuron) = {seq_eng[j]} at t = {t_eng!r}, "
            f"reference {seq_ref[j]} at t = {t_ref!r}")
        assert abs(t_eng - t_ref) <= TIME_TOL, (
            f"{name}: spike {j} {seq_ref[j]}: engine t = {t_eng!r}, reference t = "
            f"{ref[j]['time']} (diff {t_eng - t_ref:.3e})")
        x_ref = np.array([float(a) for a in ref[j]["state_after"]])
        x_eng = np.asarray(sp.state_after[j], dtype=float)
        assert np.all(np.abs(x_eng - x_ref) <= STATE_RTOL * (1 + np.abs(x_ref))), (
            f"{name}: spike {j}: state_after engine {x_eng}, reference {x_ref}")
    assert len(seq_eng) == len(seq_ref), (
        f"{name}: engine has {len(seq_eng)} spikes, reference {len(seq_ref)}"
        + (f"; first extra engine spike at t = {float(sp.time[n])!r} {seq_eng[n]}"
           if len(seq_eng) > n else
           f"; first missing spike at t = {float(ref[n]['time'])!r} {seq_ref[n]}"))


def _compare_local(name, case):
    res = _engine(case)
    sp = res.spikes
    assert len(sp) >= 100, f"{name}: only {len(sp)} spikes"
    seq_eng = list(zip((int(p) for p in sp.pair), (int(k) for k in sp.neuron)))
    common = dict(E=case.get("E"), v=case.get("v"), w=case.get("w"), max_spikes=1)
    # first spike from the initial condition, then each spike from the previous one
    starts = [(0.0, case["x0"], case.get("xi0"))]
    starts += [(float(sp.time[j]), np.asarray(sp.state_after[j], float).tolist(),
                np.asarray(sp.potentials_after[j], float).tolist()) for j in range(len(sp))]
    for j, (t0, x0, xi0) in enumerate(starts):
        nxt = reference_simulate(case["A"], case["B"], case["C"], case["pairs"], x0,
                                 case["t_final"], xi0=xi0, t_start=t0, **common)["spikes"]
        if j == len(sp):  # after the engine's last spike
            if len(sp) < case["nmax"]:
                assert not nxt, (f"{name}: engine stopped after {len(sp)} spikes, reference "
                                 f"has a spike at t = {nxt[0]['time']} {(nxt[0]['pair'], nxt[0]['neuron'])}")
            break
        assert nxt, f"{name}: engine spike {j} at t = {float(sp.time[j])!r} has no reference spike"
        s = nxt[0]
        t_ref = float(s["time"])
        t_eng = float(sp.time[j])
        assert seq_eng[j] == (s["pair"], s["neuron"]), (
            f"{name}: spike {j}: engine {seq_eng[j]} at t = {t_eng!r}, reference restarted "
            f"from the previous engine jump: {(s['pair'], s['neuron'])} at t = {t_ref!r}")
        assert abs(t_eng - t_ref) <= TIME_TOL, (
            f"{name}: spike {j} {seq_eng[j]}: engine t = {t_eng!r}, reference restarted from "
            f"the previous engine jump t = {s['time']} (diff {t_eng - t_ref:.3e})")


@pytest.mark.parametrize("name", list(LONG_CASES))
def test_long_horizon_local_exactness(name):
    _compare_local(name, LONG_CASES[name])


@pytest.mark.parametrize("name", list(LONG_SIGNAL_CASES))
def test_signals_long_horizon_local_exactness(name):
    _compare_local(name, LONG_SIGNAL_CASES[name])


@pytest.mark.parametrize("name", list(CASES))
def test_spikes_match_reference(name):
    _compare(name, CASES[name])


@pytest.mark.parametrize("name", list(SIGNAL_CASES))
def test_signals_spikes_match_reference(name):
    _compare(name, SIGNAL_CASES[name])


def test_paper_first_spike_time():
    ns = _ns()
    res = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]),
                      ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), 1.0, [20.0], max_jumps=1)
    assert len(res.spikes) == 1
    assert int(res.spikes.pair[0]) == 0 and int(res.spikes.neuron[0]) == 1
    assert abs(float(res.spikes.time[0]) - PAPER_FIRST_SPIKE) <= 1e-15
    ref = _reference("scalar_paper_symmetric", CASES["scalar_paper_symmetric"])
    assert abs(float(ref[0]["time"]) - PAPER_FIRST_SPIKE) <= 1e-18


def test_simultaneous_spikes_follow_pair_order():
    # the reference itself shows simultaneous pairs; the engine must agree
    name = "scalar_identical_pairs_simultaneous"
    ref = _reference(name, CASES[name])
    assert [(s["pair"], s["neuron"]) for s in ref[:2]] == [(0, 1), (1, 1)]
    assert ref[0]["time"] == ref[1]["time"]
    res = _engine(CASES[name])
    t = np.asarray(res.spikes.time)
    assert np.all(t[0::2][:50] == t[1::2][:50])
    assert list(np.asarray(res.spikes.pair)[:6]) == [0, 1, 0, 1, 0, 1]
