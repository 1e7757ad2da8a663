"""Bad input and faults: every public entry point rejects bad data with a clear error, nothing
crashes or hangs, Ctrl-C stops a long run promptly and keeps what it had, memory stays bounded.

Error types (the documented contract):

* ``neurospike`` (ns.Plant, ns.NeuronPair, ns.PiecewiseLinear, ns.simulate, res.sample):
  ValueError for every invalid value, shape or type, raised before any work is done.
* ``neurospike_cpp`` called directly (System, NeuronPair, PiecewiseLinear, Simulator,
  sample_arc, run_batch): ValueError (std::invalid_argument) for invalid values and shapes;
  TypeError from pybind11 when an argument cannot be converted at all (a string for a
  matrix, None for a System, an int beyond 64 bits).  run_batch records the error of a run
  that could not be made in ``error`` and runs the others.

The neurospike_cpp calls run in a child process (a crash there would otherwise take pytest
down with it); so do the Ctrl-C, hang and memory checks.  Several tests here are regression
tests of bugs they found (fixed in 5468279): hangs on tiny outputs and huge rates, sample()
at t_end after a final jump, the initial state beyond state_bound, max_jumps beyond 64 bits,
complex sample times.

Run time: ~13 s, most of it the memory check (1.1e7 spikes, ~5 s), the Ctrl-C children and
the hang probes (run concurrently, their steps counted).
"""

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import neurospike as ns
from neurospike.errors import InvalidInputError, InvalidTypeError

PY = sys.executable


def child(code, timeout=60.0):
    """Run `code` in a fresh interpreter; returns (returncode, stdout, stderr)."""
    p = subprocess.run([PY, "-X", "faulthandler", "-c", textwrap.dedent(code)], capture_output=True,
                       text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def scalar_plant():
    return ns.Plant([[1.0]], [[1.0]], [[1.0]])


PAIR = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)


# --------------------------------------------------------------------------
# the public Python API: ValueError with a message naming the problem
# --------------------------------------------------------------------------
PLANT_CASES = {
    "A string": (("x", [[1.0]], [[1.0]]), "A must be a real matrix"),
    "A None": ((None, [[1.0]], [[1.0]]), "not finite"),
    "A complex": (([[1j]], [[1.0]], [[1.0]]), "A must be a real matrix"),
    "A ragged": (([[1.0], [1.0, 2.0]], [[1.0]], [[1.0]]), "A must be a real matrix"),
    "A 3-D": ((np.zeros((1, 1, 1)), [[1.0]], [[1.0]]), "A must be 2-D"),
    "A empty": (([], [[1.0]], [[1.0]]), "A must"),
    "A empty 2-D": ((np.zeros((0, 0)), [[1.0]], [[1.0]]), "A must not be empty"),
    "A NaN": (([[math.nan]], [[1.0]], [[1.0]]), r"A\[0, 0\] is not finite"),
    "A inf": (([[math.inf]], [[1.0]], [[1.0]]), "not finite"),
    "A not square": (([[1.0, 2.0]], [[1.0]], [[1.0]]), "A must be square"),
    "B rows": (([[1.0]], [[1.0], [2.0]], [[1.0]]), "B must have 1 rows"),
    "B row vector": ((np.eye(2), [[1.0, 2.0]], [[1.0, 2.0]]), "row vector"),
    "B 1-D": ((np.eye(2), [1.0, 2.0], [[1.0, 2.0]]), "B must be 2-D"),
    "B NaN": (([[1.0]], [[math.nan]], [[1.0]]), "B.* not finite"),
    "C columns": (([[1.0]], [[1.0]], [[1.0, 2.0]]), "C must have 1 columns"),
    "C empty": (([[1.0]], [[1.0]], np.zeros((0, 1))), "C must not be empty"),
    "C -inf": (([[1.0]], [[1.0]], [[-math.inf]]), "C.* not finite"),
}


@pytest.mark.parametrize("name", list(PLANT_CASES))
def test_plant_rejects(name):
    args, match = PLANT_CASES[name]
    with pytest.raises(InvalidInputError, match=match):  # the documented type of bad input, a ValueError
        ns.Plant(*args)


def test_plant_accepts_extreme_but_finite_magnitudes():
    p = ns.Plant([[1e300]], [[1e-300]], [[-1e300]])
    assert p.A[0, 0] == 1e300 and p.nstates == 1
    assert ns.Plant(1.0, 1.0, 1.0).A.shape == (1, 1)  # scalars are 1 x 1


def test_plant_from_control_rejects():
    import control as ct

    with pytest.raises(InvalidInputError, match="continuous-time"):
        ns.Plant.from_control(ct.ss(1.0, 1.0, 1.0, 0.0, dt=0.1))
    with pytest.raises(ValueError, match="feedthrough D must be zero"):
        ns.Plant.from_control(ct.ss(1.0, 1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="expected a python-control"):
        ns.Plant.from_control("x")


PAIR_CASES = {
    "alpha 0": (dict(alpha=0.0), "alpha for neuron 1 must be > 0"),
    "alpha negative": (dict(alpha=(0.5, -1.0)), "alpha for neuron 2 must be > 0"),
    "alpha NaN": (dict(alpha=math.nan), "alpha for neuron 1 must be finite"),
    "alpha inf": (dict(alpha=math.inf), "must be finite"),
    "alpha string": (dict(alpha="a"), "alpha must be a number or a pair"),
    "alpha None": (dict(alpha=None), "alpha must be a number or a pair"),
    "alpha 3 values": (dict(alpha=(1, 2, 3)), "got 3 values"),
    "alpha empty": (dict(alpha=()), "got 0 values"),
    "alpha bool": (dict(alpha=True), "alpha must be a number or a pair"),
    "alpha complex": (dict(alpha=1j), "alpha must be a number or a pair"),
    "mu negative": (dict(mu=-0.1), "mu for neuron 1 must be >= 0"),
    "mu NaN": (dict(mu=(0.5, math.nan)), "mu for neuron 2 must be finite"),
    "delta 0": (dict(delta=0.0), "delta for neuron 1 must be > 0"),
    "delta -0.0": (dict(delta=-0.0), "must be > 0"),
    "delta -inf": (dict(delta=-math.inf), "must be finite"),
    "output negative": (dict(output=-1), "output must be a non-negative integer"),
    "output float": (dict(output=1.0), "output must be a non-negative integer"),
    "output bool": (dict(output=True), "output must be a non-negative integer"),
    "input string": (dict(input="0"), "input must be a non-negative integer"),
}


@pytest.mark.parametrize("name", list(PAIR_CASES))
def test_neuron_pair_rejects(name):
    kw, match = PAIR_CASES[name]
    args = dict(alpha=0.5, mu=0.5, delta=0.1)
    args.update(kw)
    with pytest.raises(InvalidInputError, match=match):
        ns.NeuronPair(**args)


def test_neuron_pair_accepts_extreme_but_valid_values():
    p = ns.NeuronPair(alpha=1e300, mu=1e-300, delta=1e-300, output=np.int64(0))
    assert p.alpha == (1e300, 1e300) and p.output == 0


PWL_CASES = {
    "empty": (([], []), "at least one breakpoint"),
    "unsorted": (([1.0, 0.0], [1.0, 2.0]), "unsorted"),
    "repeated": (([0.0, 0.0], [1.0, 2.0]), "repeated"),
    "NaN time": (([0.0, math.nan], [1.0, 2.0]), "times must be finite"),
    "inf value": (([0.0, 1.0], [1.0, math.inf]), r"values\[1, 0\] is not finite"),
    "length mismatch": (([0.0, 1.0], [1.0]), "values must have shape"),
    "times 2-D": ((np.zeros((2, 2)), [1.0, 2.0]), "times must be 1-D"),
    "values 3-D": (([0.0, 1.0], np.zeros((2, 1, 1))), "values must have shape"),
    "zero channels": (([0.0, 1.0], np.zeros((2, 0))), "at least one channel"),
    "strings": (("ab", [1.0, 2.0]), "could not convert"),
}


@pytest.mark.parametrize("name", list(PWL_CASES))
def test_piecewise_linear_rejects(name):
    args, match = PWL_CASES[name]
    with pytest.raises(InvalidInputError, match=match):
        ns.PiecewiseLinear(*args)
    with pytest.raises(ValueError, match="after must be one of"):
        ns.PiecewiseLinear([0.0, 1.0], [1.0, 2.0], after="bad")


def _sim(**kw):
    d = dict(plant=scalar_plant(), pairs=PAIR, t_final=1.0, initial_state=[1.0])
    d.update(kw)
    return ns.simulate(d.pop("plant"), d.pop("pairs"), d.pop("t_final"), d.pop("initial_state"), **d)


SIM_CASES = {
    "plant string": (dict(plant="x"), "expected a python-control"),
    "plant None": (dict(plant=None), "expected a python-control"),
    "pairs empty": (dict(pairs=[]), "at least one NeuronPair"),
    "pairs None": (dict(pairs=None), "pairs must be a NeuronPair"),
    "pairs string": (dict(pairs="ab"), r"pairs\[0\] must be a NeuronPair"),
    "pairs ints": (dict(pairs=[1]), r"pairs\[0\] must be a NeuronPair"),
    "output out of range": (dict(pairs=ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1, output=1)), "out of range"),
    "output huge": (dict(pairs=ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1, output=2**40)), "out of range"),
    "input out of range": (dict(pairs=ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1, input=1)), "out of range"),
    "t_final 0": (dict(t_final=0.0), "t_final must be finite and > 0"),
    "t_final negative": (dict(t_final=-1.0), "t_final must be finite and > 0"),
    "t_final NaN": (dict(t_final=math.nan), "t_final must be finite"),
    "t_final inf": (dict(t_final=math.inf), "t_final must be finite"),
    "t_final string": (dict(t_final="1"), "t_final must be a real number"),
    "t_final None": (dict(t_final=None), "t_final must be a real number"),
    "t_final bool": (dict(t_final=True), "t_final must be a real number"),
    "t_final array": (dict(t_final=np.array([1.0])), "t_final must be a real number"),
    "x0 length": (dict(initial_state=[1.0, 2.0]), "initial_state must have 1 entries"),
    "x0 empty": (dict(initial_state=[]), "initial_state must have 1 entries"),
    "x0 NaN": (dict(initial_state=[math.nan]), "not finite"),
    "x0 inf": (dict(initial_state=[-math.inf]), "not finite"),
    "x0 string": (dict(initial_state=["a"]), "initial_state must be a real vector"),
    "x0 None": (dict(initial_state=None), "initial_state"),
    "x0 2-D": (dict(initial_state=[[1.0, 2.0], [3.0, 4.0]]), "initial_state must have 1 entries"),
    "xi0 negative": (dict(initial_potentials=[[-0.1, 0.0]]), "finite and >= 0"),
    "xi0 NaN": (dict(initial_potentials=[[math.nan, 0.0]]), "finite and >= 0"),
    "xi0 shape": (dict(initial_potentials=[[0.0, 0.0, 0.0]]), r"shape \(1, 2\)"),
    "xi0 string": (dict(initial_potentials="ab"), "initial_potentials must be a real"),
    "max_jumps negative": (dict(max_jumps=-1), "max_jumps must be a non-negative integer"),
    "max_jumps float": (dict(max_jumps=1.5), "max_jumps must be a non-negative integer"),
    "max_jumps bool": (dict(max_jumps=True), "max_jumps must be a non-negative integer"),
    "max_jumps string": (dict(max_jumps="5"), "max_jumps must be a non-negative integer"),
    "state_bound 0": (dict(state_bound=0.0), "state_bound must be > 0"),
    "state_bound negative": (dict(state_bound=-1.0), "state_bound must be > 0"),
    "state_bound NaN": (dict(state_bound=math.nan), "state_bound must be > 0"),
    "state_bound string": (dict(state_bound="x"), "state_bound must be a number"),
    "state_bound None": (dict(state_bound=None), "state_bound must be a number"),
    "window_start NaN": (dict(window_start=math.nan), "window_start must be finite"),
    "window_start string": (dict(window_start="x"), "could not convert"),
    "disturbance type": (dict(disturbance=5), "disturbance must be a neurospike.PiecewiseLinear"),
    "disturbance channels": (dict(disturbance=ns.PiecewiseLinear([0.0, 1.0], np.zeros((2, 2)))), "channel"),
    "E without disturbance": (dict(disturbance_matrix=[[1.0]]), "without a disturbance"),
    "E rows": (dict(disturbance=ns.PiecewiseLinear([0.0, 1.0], [0.0, 1.0]), disturbance_matrix=[[1.0], [2.0]]),
               "disturbance_matrix must have 1 rows"),
    "E NaN": (dict(disturbance=ns.PiecewiseLinear([0.0, 1.0], [0.0, 1.0]), disturbance_matrix=[[math.nan]]),
              "disturbance_matrix must be finite"),
    "E string": (dict(disturbance=ns.PiecewiseLinear([0.0, 1.0], [0.0, 1.0]), disturbance_matrix="x"),
                 "disturbance_matrix must be a real matrix"),
    "noise type": (dict(noise=[0.0, 1.0]), "noise must be a neurospike.PiecewiseLinear"),
    "noise channels": (dict(noise=ns.PiecewiseLinear([0.0, 1.0], np.zeros((2, 3)))), "noise has 3 channel"),
    "chunks 0": (dict(chunks=0), "chunks must be a positive integer"),
    "chunks float": (dict(chunks=1.5), "chunks must be a positive integer"),
    "chunks bool": (dict(chunks=True), "chunks must be a positive integer"),
}


@pytest.mark.parametrize("name", list(SIM_CASES))
def test_simulate_rejects(name):
    kw, match = SIM_CASES[name]
    with pytest.raises(InvalidInputError, match=match):
        _sim(**kw)


def test_simulate_max_jumps_beyond_64_bits():
    try:
        res = _sim(max_jumps=2**70)
    except ValueError:
        return
    assert res.termination == ns.Termination.T_FINAL


def test_simulate_extreme_magnitudes_terminate_with_a_clear_cause():
    T = ns.Termination
    # beyond the default state bound (1e150) from the start
    assert _sim(initial_state=[1e300]).termination == T.STATE_BOUND
    # a kick of 1e300 (alpha 1e300 on delta 1e-300) lands beyond the bound
    res = _sim(pairs=ns.NeuronPair(alpha=1e300, mu=0.5, delta=1e-300))
    assert res.termination == T.STATE_BOUND and len(res.spikes) == 1
    # a far horizon bounded by max_jumps is a normal request ("run 1000 spikes"), not refused
    far = _sim(t_final=1e12, max_jumps=1000, record_events=False)
    assert far.termination == T.MAX_JUMPS and far.metrics["spikes"] == 1000
    # A = 1e300: ~1e300 steps to t_final; refused up front with the step count
    with pytest.raises(ValueError, match="steps"):
        _sim(plant=ns.Plant([[1e300]], [[1.0]], [[1.0]]))
    # ... while a run that overflows within the step budget stops as NON_FINITE
    # (run on past its proof of divergence, which stops it at t = 0 by default)
    overflow = dict(plant=ns.Plant([[1e3]], [[1.0]], [[1.0]]), initial_state=[1e300], state_bound=math.inf,
                    pairs=ns.NeuronPair(alpha=0.5, mu=0.5, delta=1.7e308))
    assert _sim(**overflow).termination == T.DIVERGED
    assert _sim(**overflow, stop_diverged=False).termination == T.NON_FINITE
    # tiny and huge but harmless values run to t_final
    for kw in (dict(initial_state=[1e-300]), dict(initial_potentials=[[1e300, 1e300]]),
               dict(pairs=ns.NeuronPair(alpha=1e-300, mu=0.5, delta=0.1)),
               dict(pairs=ns.NeuronPair(alpha=0.5, mu=1e-300, delta=0.1)),
               dict(pairs=ns.NeuronPair(alpha=0.5, mu=0.5, delta=1e300)),
               dict(plant=ns.Plant([[1e-300]], [[1.0]], [[1.0]])),
               dict(plant=ns.Plant([[1.0]], [[1.0]], [[1e-300]])), dict(t_final=1e-300)):
        # (kicks of 1e-300, thresholds of 1e300 or an output of 1e-300 cannot hold x' = x: such a
        # run is provably diverging, stopped at t = 0 by default; here it runs on, as asked)
        res = _sim(**kw, stop_diverged=False)
        assert res.termination == T.T_FINAL, kw
        assert np.all(np.isfinite(res.final_state)) and np.all(np.isfinite(res.final_potentials))
    # initial potentials of 1e300 fire at t = 0, once each
    res = _sim(initial_potentials=[[1e300, 1e300]])
    assert list(res.spikes.time[:2]) == [0.0, 0.0] and list(res.spikes.neuron[:2]) == [1, 2]


def test_initial_state_beyond_state_bound_stops_at_zero():
    res = _sim(initial_state=[1.0], state_bound=0.5)
    assert res.termination == ns.Termination.STATE_BOUND
    assert res.t_end == 0.0 and len(res.spikes) == 0


@pytest.fixture(scope="module")
def paper_result():
    return _sim(t_final=1.0)


SAMPLE_CASES = {
    "after t_end": ([2.0], r"timepts must lie in \[0, t_end"),
    "negative": ([-1.0], r"timepts must lie in \[0, t_end"),
    "NaN": ([math.nan], "timepts must be finite"),
    "inf": ([math.inf], "timepts must be finite"),
    "2-D": (np.zeros((2, 2)), "timepts must be 1-D"),
    "string": (["a"], "timepts must be real|could not convert"),
    "None": (None, "timepts must be finite"),
}


@pytest.mark.parametrize("name", list(SAMPLE_CASES))
def test_sample_rejects(paper_result, name):
    t, match = SAMPLE_CASES[name]
    with pytest.raises(InvalidInputError, match=match):
        paper_result.sample(t)


def test_sample_edge_inputs(paper_result):
    assert paper_result.sample([]).states.shape == (1, 0)
    assert paper_result.sample(0.5).states.shape == (1, 1)
    res = _sim(record_events=False)
    with pytest.raises(ValueError, match="needs the event log"):
        res.sample([0.5])
    with pytest.raises(ValueError, match="needs the event log"):
        res.hybrid_arc()


def test_sample_complex_times(paper_result):
    with pytest.raises(ValueError):
        paper_result.sample([0.5j])


def test_sample_at_t_end_after_a_final_jump_is_post_jump():
    # A horizon ending exactly at a spike of the paper example: the last jump is at t_end
    # (to rounding), and sampling there must give the post-jump state.
    plant, pair = ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)
    T = float(ns.simulate(plant, pair, 1.0, [20.0]).spikes.time[5])
    res = ns.simulate(plant, pair, T, [20.0])
    assert len(res.spikes) == 6 and abs(res.spikes.time[-1] - res.t_end) <= 4e-16
    s = res.sample([res.t_end])
    # Equal to rounding: a remnant flow of an ulp may follow the jump before t_end is reached.
    np.testing.assert_allclose(s.states[:, 0], res.final_state, rtol=1e-15)
    np.testing.assert_allclose(s.potentials[:, :, 0], res.final_potentials, atol=1e-15)
    assert s.potentials[0, 0, 0] <= 1e-15  # post-jump: the potential that fired is reset
    assert abs(s.states[0, 0] - res.spikes.state_after[-1, 0]) <= 1e-14


# --------------------------------------------------------------------------
# neurospike_cpp called directly, in a child process
# --------------------------------------------------------------------------
CPP_CHILD = r'''
import json, math, sys
import numpy as np
import neurospike_cpp as cpp

def NP(**k):
    d = dict(alpha=(0.5, 0.5), mu=(0.5, 0.5), delta=(0.1, 0.1)); d.update(k)
    return cpp.NeuronPair(**d)

def S(**k):
    d = dict(A=[[1.0]], B=[[1.0]], C=[[1.0]], pairs=[NP()]); d.update(k)
    return cpp.System(**d)

good = S()
PWL = cpp.PiecewiseLinear

def sim(**k):
    d = dict(system=good, initial_state=[1.0], initial_potentials=[[0.0, 0.0]], t_final=1.0, max_jumps=10)
    d.update(k)
    return cpp.Simulator(d.pop("system"), d.pop("initial_state"), d.pop("initial_potentials"), **d)

def seg(t=(0.0,), z=None, sign=None, t_end=1.0, times=(0.5,), system=None, flow=cpp.FlowMethod.TAYLOR):
    z = np.ones((len(t), 3)) if z is None else z
    sign = np.ones((len(t), 1), np.int8) if sign is None else sign
    return cpp.sample_arc(good if system is None else system, np.asarray(t, float), z, sign, t_end, times,
                          flow=flow)

def batch(systems=None, x0=None, **k):
    systems = [good] if systems is None else systems
    x0 = np.ones((len(systems), 1)) if x0 is None else x0
    R = len(systems)
    d = dict(t_final=[1.0] * R, max_jumps=10, state_bound=1e9, window_start=[0.0] * R); d.update(k)
    return cpp.run_batch(systems, x0, **d)

def one(**k):  # neurospike_cpp.run, the one-call path of simulate()
    d = dict(system=good, initial_state=[1.0], initial_potentials=[[0.0, 0.0]], t_final=1.0, max_jumps=10,
             state_bound=1e9, record=True, window_start=0.0)
    d.update(k)
    return cpp.run(*d.values())

def fortran_potentials_read_as_given():
    # (K, 2) potentials in Fortran order: neuron 2's potential 0.2 is at its threshold's double
    # and must fire at t = 0, neuron 1's (0.0) must not.
    out = one(initial_potentials=np.asfortranarray([[0.0, 0.2]]))
    t, pair, neuron = out[5][:3]
    assert t[0] == 0.0 and neuron[0] == 2, (t[:2], neuron[:2])

def run_error(**k):  # a run that could not be made: recorded, not raised
    r = batch(**k)
    assert r.error[0], r
    assert r.termination[0] == 0
    raise ValueError(r.error[0])

CASES = {
    "System A string": lambda: S(A="x"),
    "System A 3-D": lambda: S(A=np.zeros((1, 1, 1))),
    "System A NaN": lambda: S(A=[[math.nan]]),
    "System A inf": lambda: S(A=[[math.inf]]),
    "System A empty": lambda: S(A=np.zeros((0, 0))),
    "System A not square": lambda: S(A=[[1.0, 2.0]]),
    "System B rows": lambda: S(B=[[1.0], [2.0]]),
    "System B no columns": lambda: S(B=np.zeros((1, 0))),
    "System B NaN": lambda: S(B=[[math.nan]]),
    "System C columns": lambda: S(C=[[1.0, 2.0]]),
    "System C no rows": lambda: S(C=np.zeros((0, 1))),
    "System pairs empty": lambda: S(pairs=[]),
    "System pairs None element": lambda: S(pairs=[None]),
    "System pairs not a list": lambda: S(pairs=5),
    "System output out of range": lambda: S(pairs=[NP(output=3)]),
    "System output negative": lambda: S(pairs=[NP(output=-1)]),
    "System input out of range": lambda: S(pairs=[NP(input=1)]),
    "System alpha 0": lambda: S(pairs=[NP(alpha=(0.0, 1.0))]),
    "System alpha NaN": lambda: S(pairs=[NP(alpha=(math.nan, 1.0))]),
    "System mu negative": lambda: S(pairs=[NP(mu=(-1.0, 1.0))]),
    "System mu inf": lambda: S(pairs=[NP(mu=(math.inf, 1.0))]),
    "System delta 0": lambda: S(pairs=[NP(delta=(0.0, 1.0))]),
    "System delta -inf": lambda: S(pairs=[NP(delta=(1.0, -math.inf))]),
    "System disturbance mismatch": lambda: S(E=[[1.0]], disturbance=PWL(times=[0.0, 1.0], values=[[1.0]])),
    "System disturbance unsorted": lambda: S(E=[[1.0]], disturbance=PWL(times=[1.0, 0.0], values=[[1.0], [2.0]])),
    "System disturbance NaN": lambda: S(E=[[1.0]], disturbance=PWL(times=[0.0, 1.0], values=[[1.0], [math.nan]])),
    "System disturbance without E": lambda: S(disturbance=PWL(times=[0.0, 1.0], values=[[1.0], [2.0]])),
    "System E shape": lambda: S(E=[[1.0, 2.0]], disturbance=PWL(times=[0.0, 1.0], values=[[1.0], [2.0]])),
    "System E NaN": lambda: S(E=[[math.nan]], disturbance=PWL(times=[0.0, 1.0], values=[[1.0], [2.0]])),
    "System noise channels": lambda: S(noise=PWL(times=[0.0, 1.0], values=[[1.0, 1.0], [2.0, 2.0]])),
    "NeuronPair 3 values": lambda: NP(alpha=(1.0, 2.0, 3.0)),
    "NeuronPair string": lambda: NP(alpha="ab"),
    "NeuronPair output float": lambda: NP(output=1.5),
    "NeuronPair output beyond int": lambda: NP(output=2**40),
    "PiecewiseLinear times 2-D": lambda: PWL(times=np.zeros((2, 2)), values=np.zeros((2, 1))),
    "Simulator x0 length": lambda: sim(initial_state=[1.0, 2.0]),
    "Simulator x0 empty": lambda: sim(initial_state=[]),
    "Simulator x0 NaN": lambda: sim(initial_state=[math.nan]),
    "Simulator x0 string": lambda: sim(initial_state="a"),
    "Simulator xi0 shape": lambda: sim(initial_potentials=[[0.0]]),
    "Simulator xi0 negative": lambda: sim(initial_potentials=[[-1.0, 0.0]]),
    "Simulator xi0 NaN": lambda: sim(initial_potentials=[[math.nan, 0.0]]),
    "Simulator t_final 0": lambda: sim(t_final=0.0),
    "Simulator t_final NaN": lambda: sim(t_final=math.nan),
    "Simulator t_final inf": lambda: sim(t_final=math.inf),
    "Simulator t_final string": lambda: sim(t_final="1"),
    "Simulator max_jumps negative": lambda: sim(max_jumps=-1),
    "Simulator max_jumps beyond 64 bits": lambda: sim(max_jumps=2**70),
    "Simulator max_jumps float": lambda: sim(max_jumps=1.5),
    "Simulator state_bound 0": lambda: sim(state_bound=0.0),
    "Simulator state_bound NaN": lambda: sim(state_bound=math.nan),
    "Simulator window_start NaN": lambda: sim(window_start=math.nan),
    "Simulator system None": lambda: sim(system=None),
    "Simulator advance_to NaN": lambda: sim().advance_to(math.nan),
    "Simulator advance_to string": lambda: sim().advance_to("x"),
    "sample_arc no segments": lambda: seg(t=(), z=np.zeros((0, 3)), sign=np.zeros((0, 1), np.int8)),
    "sample_arc z rows": lambda: seg(z=np.zeros((2, 3))),
    "sample_arc z columns": lambda: seg(z=np.zeros((1, 5))),
    "sample_arc sign columns": lambda: seg(sign=np.zeros((1, 4), np.int8)),
    "sample_arc time after t_end": lambda: seg(times=[2.0]),
    "sample_arc time NaN": lambda: seg(times=[math.nan]),
    "sample_arc segment time NaN": lambda: seg(t=(math.nan,)),
    "sample_arc flow auto": lambda: seg(flow=cpp.FlowMethod.AUTO),
    "sample_arc times 2-D": lambda: seg(times=np.zeros((2, 2))),
    "sample_arc system None": lambda: cpp.sample_arc(None, np.zeros(1), np.ones((1, 3)), np.ones((1, 1), np.int8), 1.0, [0.5]),
    "run_batch None system": lambda: batch(systems=[None]),
    "run_batch length mismatch": lambda: batch(systems=[good, good], x0=np.ones((1, 1))),
    "run_batch x0 columns": lambda: batch(x0=np.zeros((1, 0))),
    "run_batch xi0 shape": lambda: batch(initial_potentials=np.zeros((1, 1, 3))),
    "run_batch xi0 2-D": lambda: batch(initial_potentials=np.zeros((1, 2))),
    "run_batch xi0 string": lambda: batch(initial_potentials="abc"),
    "run_batch keep_events out of range": lambda: batch(keep_events=[5]),
    "run_batch keep_events negative": lambda: batch(keep_events=[-1]),
    "run_batch systems not a list": lambda: cpp.run_batch(good, np.ones((1, 1)), t_final=[1.0], max_jumps=5,
                                                          state_bound=1e9, window_start=[0.0]),
    "run_batch run t_final NaN": lambda: run_error(t_final=[math.nan]),
    "run_batch run max_jumps negative": lambda: run_error(max_jumps=-5),
    "run_batch run state_bound NaN": lambda: run_error(state_bound=math.nan),
    "run_batch run x0 NaN": lambda: run_error(x0=np.full((1, 1), math.nan)),
    "run_batch run xi0 negative": lambda: run_error(initial_potentials=-np.ones((1, 1, 2))),
    "run x0 length": lambda: one(initial_state=[1.0, 2.0]),
    "run x0 2-D": lambda: one(initial_state=[[1.0]]),
    "run x0 NaN": lambda: one(initial_state=[math.nan]),
    "run x0 string": lambda: one(initial_state="a"),
    "run xi0 1-D": lambda: one(initial_potentials=[0.0, 0.0]),
    "run xi0 shape": lambda: one(initial_potentials=[[0.0, 0.0, 0.0]]),
    "run xi0 negative": lambda: one(initial_potentials=[[-1.0, 0.0]]),
    "run t_final 0": lambda: one(t_final=0.0),
    "run system None": lambda: one(system=None),
    # accepted edge cases: must work (no exception)
    "ok run integer arrays": lambda: one(initial_state=np.array([1]), initial_potentials=np.zeros((1, 2), int)),
    "ok run Fortran-order potentials": fortran_potentials_read_as_given,
    "ok System huge entries": lambda: S(A=[[1e300]], B=[[1e-300]]),
    "ok Simulator advance_to negative": lambda: sim().advance_to(-1.0),
    "ok Simulator advance_to inf": lambda: sim().advance_to(math.inf),
    "ok Simulator advance after the end": lambda: (lambda s: (s.advance_to(2.0), s.advance_to(3.0)))(sim()),
    "ok sample_arc NaN state": lambda: seg(z=np.full((1, 3), math.nan)),
    "ok sample_arc huge state": lambda: seg(z=np.full((1, 3), 1e308)),
    "ok sample_arc odd sign codes": lambda: seg(sign=np.full((1, 1), 7, np.int8)),
    "ok sample_arc unsorted segments": lambda: seg(t=(0.0, 0.9, 0.3), z=np.zeros((3, 3)), sign=np.zeros((3, 1), np.int8),
                                                   times=[0.5, 0.95, 0.1]),
    "ok run_batch empty": lambda: batch(systems=[], x0=np.zeros((0, 1)), t_final=[], window_start=[]),
    "ok run_batch workers negative": lambda: batch(systems=[good] * 3, workers=-7),
    "ok run_batch workers huge": lambda: batch(systems=[good] * 3, workers=10**6),
}

for name in sys.argv[1:] or list(CASES):
    try:
        CASES[name]()
        out = dict(name=name, type=None, msg="")
    except BaseException as e:  # noqa: BLE001
        out = dict(name=name, type=type(e).__name__, msg=str(e)[:300])
    print(json.dumps(out), flush=True)
print(json.dumps(dict(name="__done__")), flush=True)
'''

# expected exception type per case (None: must succeed)
CPP_EXPECTED = {
    "System A string": "TypeError", "System A 3-D": "TypeError", "System A NaN": "ValueError",
    "System A inf": "ValueError", "System A empty": "ValueError", "System A not square": "ValueError",
    "System B rows": "ValueError", "System B no columns": "ValueError", "System B NaN": "ValueError",
    "System C columns": "ValueError", "System C no rows": "ValueError", "System pairs empty": "ValueError",
    "System pairs None element": "TypeError", "System pairs not a list": "TypeError",
    "System output out of range": "ValueError", "System output negative": "ValueError",
    "System input out of range": "ValueError", "System alpha 0": "ValueError", "System alpha NaN": "ValueError",
    "System mu negative": "ValueError", "System mu inf": "ValueError", "System delta 0": "ValueError",
    "System delta -inf": "ValueError", "System disturbance mismatch": "ValueError",
    "System disturbance unsorted": "ValueError", "System disturbance NaN": "ValueError",
    "System disturbance without E": "ValueError", "System E shape": "ValueError", "System E NaN": "ValueError",
    "System noise channels": "ValueError", "NeuronPair 3 values": "TypeError", "NeuronPair string": "TypeError",
    "NeuronPair output float": "TypeError", "NeuronPair output beyond int": "TypeError",
    "PiecewiseLinear times 2-D": "TypeError", "Simulator x0 length": "ValueError",
    "Simulator x0 empty": "ValueError", "Simulator x0 NaN": "ValueError", "Simulator x0 string": "TypeError",
    "Simulator xi0 shape": "ValueError", "Simulator xi0 negative": "ValueError",
    "Simulator xi0 NaN": "ValueError", "Simulator t_final 0": "ValueError", "Simulator t_final NaN": "ValueError",
    "Simulator t_final inf": "ValueError", "Simulator t_final string": "TypeError",
    "Simulator max_jumps negative": "ValueError", "Simulator max_jumps beyond 64 bits": "TypeError",
    "Simulator max_jumps float": "TypeError", "Simulator state_bound 0": "ValueError",
    "Simulator state_bound NaN": "ValueError", "Simulator window_start NaN": "ValueError",
    "Simulator system None": "TypeError", "Simulator advance_to NaN": "ValueError",
    "Simulator advance_to string": "TypeError", "sample_arc no segments": "ValueError",
    "sample_arc z rows": "ValueError", "sample_arc z columns": "ValueError", "sample_arc sign columns": "ValueError",
    "sample_arc time after t_end": "ValueError", "sample_arc time NaN": "ValueError",
    "sample_arc segment time NaN": "ValueError", "sample_arc flow auto": "ValueError",
    "sample_arc times 2-D": "TypeError",
    "sample_arc system None": "TypeError", "run_batch None system": "ValueError",
    "run_batch length mismatch": "ValueError", "run_batch x0 columns": "ValueError",
    "run_batch xi0 shape": "ValueError", "run_batch xi0 2-D": "ValueError", "run_batch xi0 string": "ValueError",
    "run_batch keep_events out of range": "ValueError", "run_batch keep_events negative": "ValueError",
    "run_batch systems not a list": "TypeError", "run_batch run t_final NaN": "ValueError",
    "run_batch run max_jumps negative": "ValueError", "run_batch run state_bound NaN": "ValueError",
    "run_batch run x0 NaN": "ValueError", "run_batch run xi0 negative": "ValueError",
    "run x0 length": "ValueError", "run x0 2-D": "ValueError", "run x0 NaN": "ValueError",
    "run x0 string": "TypeError", "run xi0 1-D": "ValueError", "run xi0 shape": "ValueError",
    "run xi0 negative": "ValueError", "run t_final 0": "ValueError", "run system None": "TypeError",
}
CPP_OK = ["ok run integer arrays", "ok run Fortran-order potentials", "ok System huge entries", "ok Simulator advance_to negative", "ok Simulator advance_to inf",
          "ok Simulator advance after the end", "ok sample_arc NaN state", "ok sample_arc huge state",
          "ok sample_arc odd sign codes", "ok sample_arc unsorted segments", "ok run_batch empty",
          "ok run_batch workers negative", "ok run_batch workers huge"]


@pytest.fixture(scope="module")
def cpp_outcomes():
    rc, out, err = child(CPP_CHILD, timeout=120)
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    names = [r["name"] for r in rows]
    assert rc == 0 and names and names[-1] == "__done__", (
        f"neurospike_cpp child crashed (rc {rc}) after {names[-1:] or 'nothing'}:\n{err[-3000:]}")
    return {r["name"]: r for r in rows}


@pytest.mark.parametrize("name", list(CPP_EXPECTED))
def test_neurospike_cpp_rejects(cpp_outcomes, name):
    r = cpp_outcomes[name]
    assert r["type"] == CPP_EXPECTED[name], f"{name}: got {r['type']}: {r['msg']}"
    if r["type"] == "ValueError":
        assert len(r["msg"]) > 10  # a message naming the problem


@pytest.mark.parametrize("name", CPP_OK)
def test_neurospike_cpp_accepts_edge_cases(cpp_outcomes, name):
    r = cpp_outcomes[name]
    assert r["type"] is None, f"{name}: {r['type']}: {r['msg']}"


def test_neurospike_cpp_cases_all_covered():
    # every case of the child has an expectation here, and vice versa
    code = CPP_CHILD.split("CASES = {", 1)[1].split("\n}\n", 1)[0]
    listed = {line.split('":', 1)[0].strip().strip('"') for line in code.splitlines()
              if line.startswith('    "')}
    assert listed == set(CPP_EXPECTED) | set(CPP_OK)


# --------------------------------------------------------------------------
# diverging runs stop with a clear termination cause
# --------------------------------------------------------------------------
def test_diverging_runs_stop_with_a_clear_cause():
    T = ns.Termination
    # no spike can help (threshold out of reach): x' = 3x provably diverges at once ...
    res = ns.simulate(ns.Plant([[3.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=1e300),
                      1e4, [1.0])
    assert res.termination == T.DIVERGED and res.t_end == 0.0
    # ... and run on, grows to the default bound 1e150
    res = ns.simulate(ns.Plant([[3.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=1e300),
                      1e4, [1.0], stop_diverged=False)
    assert res.termination == T.STATE_BOUND and 1e150 < abs(res.final_state[0]) < 1e151
    assert res.t_end == pytest.approx(math.log(1e150) / 3, rel=1e-2)
    # without a bound the state overflows: NON_FINITE, the last finite state kept
    res = ns.simulate(ns.Plant([[3.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=1.7e308),
                      1e4, [1.0], state_bound=math.inf, stop_diverged=False)
    assert res.termination == T.NON_FINITE and np.all(np.isfinite(res.final_state))
    assert res.t_end == pytest.approx(math.log(1.7e308) / 3, rel=1e-2)
    # an unstable oscillator likewise (output changing sign all along)
    res = ns.simulate(ns.Plant([[0.5, 2.0], [-2.0, 0.5]], [[0.0], [1.0]], [[1.0, 0.0]]),
                      ns.NeuronPair(alpha=0.5, mu=0.5, delta=1.7e308), 1e4, [1.0, 0.0], state_bound=math.inf,
                      stop_diverged=False)
    assert res.termination == T.NON_FINITE and np.all(np.isfinite(res.final_state))
    # spikes too weak to stabilise: proved at once (||x||' >= 0.5 ||x||, kicks at most 0.01 ||x||),
    # or run on, stopped by the bound after a bounded number of spikes and steps
    plant = ns.Plant([[0.5, 2.0], [-2.0, 0.5]], [[0.0], [1.0]], [[1.0, 0.0]])
    weak = ns.NeuronPair(alpha=1e-3, mu=0.5, delta=0.1)
    res = ns.simulate(plant, weak, 1e4, [1.0, 0.0], state_bound=1e3, record_events=False)
    assert res.termination == T.DIVERGED and res.metrics["spikes"] == 0
    sim = ns.Simulator(plant, weak, 1e4, [1.0, 0.0], state_bound=1e3, record_events=False, stop_diverged=False)
    assert sim.advance_to(1e4) == T.STATE_BOUND and np.abs(sim.result().final_state).max() > 1e3
    assert sim.steps < 10**6 and sim.jumps < 10**6


# --------------------------------------------------------------------------
# hangs: runs that never finish (probed concurrently, counted in steps)
# --------------------------------------------------------------------------
HANG_PROBES = {
    # reported bug: an output ~1e-30 next to leaking potentials (mu > 0) makes every step
    # advance ~1e-21 s: the output sign-switch search is given the tail of the whole state
    # (dominated by the potentials) as the output's enclosure radius, so |y(0)| < radius and
    # first_nonpositive returns a "zero" at its floor width, step after step.
    "tiny output next to leaking potentials": """
        import neurospike as ns
        s = ns.Simulator(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.5),
                         1.0, [1e-30], initial_potentials=[[0.3, 0.2]])
        print(s.advance_to(1.0).name, s.steps)
    """,
    "tiny output, A = 0": """
        import neurospike as ns
        s = ns.Simulator(ns.Plant([[0.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.5),
                         1.0, [1e-100], initial_potentials=[[0.3, 0.2]])
        print(s.advance_to(1.0).name, s.steps)
    """,
    # reported: the step is 1 / ||M||_inf (A, mu and |C| rows), so a huge leak or output gain
    # needs ~1e300 steps; nothing rejects it (a clear ValueError, or a step budget, expected)
    "huge leak mu = 1e300": """
        import neurospike as ns
        try:
            r = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=1e300, delta=0.1),
                            1.0, [1.0])
            print(r.termination.name)
        except ValueError as e:
            print("ValueError", e)
    """,
    "huge output gain C = 1e300": """
        import neurospike as ns
        try:
            r = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1e300]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1),
                            1.0, [1.0], max_jumps=1000)
            print(r.termination.name)
        except ValueError as e:
            print("ValueError", e)
    """,
    # neurospike_cpp: sample_arc accepts t_end = inf and then propagates for 1e300 s
    "sample_arc t_end inf": """
        import numpy as np, neurospike_cpp as cpp
        s = cpp.System(A=[[1.0]], B=[[1.0]], C=[[1.0]], pairs=[cpp.NeuronPair(alpha=(0.5, 0.5), mu=(0.5, 0.5), delta=(0.1, 0.1))])
        try:
            cpp.sample_arc(s, np.zeros(1), np.ones((1, 3)), np.ones((1, 1), np.int8), float("inf"), [1e300],
                           flow=cpp.FlowMethod.TAYLOR)
            print("returned")
        except ValueError as e:
            print("ValueError", e)
    """,
}
# Only a hang guard, never an assertion: a probe that hung before its fix (steps of 1e-21 s,
# or 1e300 of them) is caught by its step count or its refusal; the guard keeps a regression
# from hanging the suite.
HANG_GUARD = 120.0
MAX_STEPS = 100  # the tiny-output probes take 2 steps to t_final = 1


# Imported before the clock starts: importing the package (python-control, scipy) takes
# seconds of CPU, and five of them at once on a loaded machine would eat the budget.
PRELUDE = "import sys, neurospike, neurospike_cpp\nprint('ready', flush=True)\n"


@pytest.fixture(scope="module")
def hang_outcomes():
    procs = {name: subprocess.Popen([PY, "-c", PRELUDE + textwrap.dedent(code)], stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)
             for name, code in HANG_PROBES.items()}
    for name, p in procs.items():  # wait for every import (a failure to import shows below)
        assert p.stdout is not None
        p.stdout.readline()
    deadline = time.monotonic() + HANG_GUARD
    out = {}
    for name, p in procs.items():
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
            # Through the same buffered stream that read the first line (communicate() would
            # miss what it has already buffered).
            so, se = p.stdout.read(), p.stderr.read()
            out[name] = ("done", p.returncode, so.strip(), se[-2000:])
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            out[name] = ("hang", None, "", "")
        finally:
            p.stdout.close()
            p.stderr.close()
    return out


@pytest.mark.parametrize("name", list(HANG_PROBES))
def test_no_hang(hang_outcomes, name):
    # all of these hung before the fixes of 5468279; now they finish, the huge ones refused
    state, rc, so, se = hang_outcomes[name]
    assert state == "done", f"{name}: still running after {HANG_GUARD} s"
    assert rc == 0, se
    if "huge" in name or "inf" in name:
        assert so.startswith("ValueError"), so
    else:
        term, steps = so.split()
        assert term == "T_FINAL" and 0 < int(steps) <= MAX_STEPS, so


# --------------------------------------------------------------------------
# Ctrl-C: a long run stops promptly with INTERRUPTED and keeps what it had
# --------------------------------------------------------------------------
SIGINT_CHILD = r'''
import json, sys, time
import numpy as np
import neurospike as ns
kind = sys.argv[1]
if kind == "paper":  # ~1e6 spikes/s, none recorded
    args = (ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), 1e9, [20.0])
    kw = dict(max_jumps=10**15, record_events=False)
elif kind in ("stiff", "stiff-modal"):
    T = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    Ti = np.linalg.inv(T)
    A = T @ np.diag([-1e-3, -1.0, -1e4]) @ Ti
    args = (ns.Plant(A, [[1.0], [0.5], [0.2]], [[1.0, -0.3, 0.2]]), ns.NeuronPair(alpha=0.05, mu=0.5, delta=0.002),
            1e6, [1.0, 2.0, -3.0])
    # Taylor: ~2e6 steps/s, a few hundred spikes per second, recorded. Modal: ~1e6 spikes/s.
    kw = dict(flow="taylor") if kind == "stiff" else dict(record_events=False, max_jumps=10**15)
    if kind == "stiff-modal":
        args = args[:2] + (1e12,) + args[3:]
elif kind == "stiff-leak":  # a leak of 1e8: 1e11 steps to t_final, no spike
    args = (ns.Plant([[-1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=1e8, delta=0.1), 1e3, [1.0])
    kw = {}
print("started", flush=True)
try:
    ns.simulate(*args, **kw)
    raise SystemExit("the run was not interrupted")
except KeyboardInterrupt as stop:  # simulate raises it, the run up to the stop on .result
    res = stop.result
out = dict(termination=res.termination.name, spikes=int(res.metrics["spikes"]), recorded=len(res.spikes),
           t_end=res.t_end, t_final=res.t_final, steps_left=res.t_final - res.t_end)
if res.recorded and len(res.spikes):
    s = res.sample(np.linspace(0.0, res.t_end, 11))
    out["sample_ok"] = bool(np.all(np.isfinite(s.states)))
print(json.dumps(out), flush=True)
'''


@pytest.mark.parametrize("kind", ["paper", "stiff", "stiff-modal", "stiff-leak"])
def test_ctrl_c_stops_a_long_run_and_keeps_the_events(kind):
    with subprocess.Popen([PY, "-c", SIGINT_CHILD, kind], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True) as p:
        try:
            assert p.stdout.readline().strip() == "started"
            time.sleep(1.0)
            p.send_signal(signal.SIGINT)
            p.wait(timeout=120)  # a hang guard only; the child prints little: no pipe can fill up
            so, se = p.stdout.read(), p.stderr.read()  # (communicate would skip readline's buffer)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert p.returncode == 0, se[-3000:]
    r = json.loads(so.strip().splitlines()[-1])
    assert r["termination"] == "INTERRUPTED", r
    # promptly: stopped a small way into a run that would take hours (a second or so of a few
    # 1e6 spikes or steps per second, against t_final's 1e9 s of spikes or 1e11 steps; the
    # fraction reached in that second depends on the machine, hence a tenth)
    assert r["t_end"] < 0.1 * r["t_final"], r
    if kind != "stiff-leak":
        assert r["spikes"] > 0
    if kind == "stiff":
        assert r["recorded"] == r["spikes"] and r["sample_ok"]


SWEEP_SIGINT_CHILD = r'''
import json, sys, time
import numpy as np
import neurospike as ns
base = ns.SweepBase(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), [20.0],
                    t_final=1e7, max_jumps=10**12)  # each row ~10 s
print("started", flush=True)
try:
    ns.sweep(base, {"delta": np.linspace(0.05, 0.2, 6)}, workers=int(sys.argv[1]))
    raise SystemExit("the sweep was not interrupted")
except KeyboardInterrupt as stop:  # raised once the runs stopped, the table on .result
    df = stop.result
print(json.dumps(dict(interrupted=bool(df.attrs["interrupted"]), t_end=float(df["t_end"].max()),
                      terminations=sorted(set(df["termination"].astype(str))))), flush=True)
'''


@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_stops_a_threaded_sweep(workers):
    # Python handles signals only in its main thread: the batch runner must poll there, not
    # in its worker threads (with 2 workers a Ctrl-C once went unseen until every run ended).
    with subprocess.Popen([PY, "-c", SWEEP_SIGINT_CHILD, str(workers)], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True) as p:
        try:
            assert p.stdout.readline().strip() == "started"
            time.sleep(1.0)
            p.send_signal(signal.SIGINT)
            p.wait(timeout=120)  # a hang guard only
            so, se = p.stdout.read(), p.stderr.read()
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert p.returncode == 0, se[-3000:]
    r = json.loads(so.strip().splitlines()[-1])
    assert r["interrupted"] and any("INTERRUPTED" in t for t in r["terminations"]), r
    # promptly: every row stopped a tiny way into its 1e7 s (about 10 s of wall time each)
    assert r["t_end"] < 0.5 * 1e7, r


def test_a_failing_progress_callback_warns_and_keeps_the_runs():
    import importlib

    import neurospike_cpp as cpp

    build_system = importlib.import_module("neurospike.engine").build_system
    system = build_system(ns.Plant([[1.0]], [[1.0]], [[1.0]]), (ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1),))
    calls = []

    def progress(done, total):
        calls.append(done)
        raise RuntimeError("bar closed")

    with pytest.warns(RuntimeWarning, match="progress callback raised .*bar closed"):
        res = cpp.run_batch([system] * 3, np.full((3, 1), 20.0), t_final=np.full(3, 20.0), max_jumps=10**6,
                            state_bound=1e150, window_start=np.full(3, 10.0), workers=2, progress=progress)
    assert len(calls) == 1  # not called again after it raised
    assert list(res.spikes) == [84, 84, 84] and all(e is None for e in res.error)


# --------------------------------------------------------------------------
# memory: record_events=False keeps RSS bounded whatever the spike count
# --------------------------------------------------------------------------
MEMORY_CHILD = r'''
import json
import neurospike as ns

def kb(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])

plant, pair = ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)
out = {}
for n in (10**5, 10**6, 10**7):
    res = ns.simulate(plant, pair, 1e9, [20.0], max_jumps=n, record_events=False)
    assert res.metrics["spikes"] == n and res.termination.name == "MAX_JUMPS"
    out[str(n)] = dict(rss_kb=kb("VmRSS"), hwm_kb=kb("VmHWM"))
print(json.dumps(out))
'''


def test_unrecorded_run_memory_is_bounded():
    rc, so, se = child(MEMORY_CHILD, timeout=120)
    assert rc == 0, se[-3000:]
    m = json.loads(so.strip().splitlines()[-1])
    growth_mb = (m[str(10**7)]["hwm_kb"] - m[str(10**6)]["hwm_kb"]) / 1024
    assert growth_mb < 20, f"peak RSS grew by {growth_mb:.1f} MB from 1e6 to 1e7 spikes: {m}"


# --------------------------------------------------------------------------
# one check per rule (neurospike.validation), whoever takes the argument
# --------------------------------------------------------------------------
def test_positive_real_refuses_inf_as_its_docstring_says():
    from neurospike.validation import positive_real

    with pytest.raises(ValueError, match="t_final must be finite and > 0, got inf"):
        positive_real(math.inf, "t_final")
    with pytest.raises(ValueError, match="t_final must be finite and > 0, got inf"):
        ns.Simulator(scalar_plant(), ns.NeuronPair(0.5, 0.5, 0.1), t_final=np.float64(math.inf), initial_state=[1.0])


@pytest.mark.parametrize("changes, match", [
    (dict(t_final=-1.0), "t_final must be finite and > 0"),
    (dict(t_final=math.inf), "t_final must be finite and > 0"),
    (dict(initial_state=[1.0, 2.0]), "initial_state must have 1 entries"),
    (dict(initial_potentials=[[0.1, -0.1]]), "initial_potentials must be finite and >= 0"),
    (dict(initial_potentials=[[0.1, 0.1, 0.1]]), r"initial_potentials must have shape \(1, 2\)"),
    (dict(max_jumps=1.5), "max_jumps must be a non-negative integer"),
    (dict(state_bound=0.0), "state_bound must be > 0"),
])
def test_a_sweep_base_checks_as_simulate_does(changes, match):
    kw = dict(plant=scalar_plant(), pairs=ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[1.0], t_final=1.0)
    kw.update(changes)
    with pytest.raises(ValueError, match=match):
        ns.SweepBase(**kw)
    sim_kw = {k: v for k, v in kw.items() if k not in ("plant", "pairs")}
    with pytest.raises(ValueError, match=match):
        ns.simulate(kw["plant"], kw["pairs"], **sim_kw)


@pytest.mark.parametrize("pairs, match", [
    (None, "pairs must be a NeuronPair or a sequence of them, got NoneType"),
    (3, "pairs must be a NeuronPair or a sequence of them, got int"),
    ([], "at least one NeuronPair is required"),
    ("ab", r"pairs\[0\] must be a NeuronPair, got str"),
    ([ns.NeuronPair(0.5, 0.5, 0.1), 1], r"pairs\[1\] must be a NeuronPair, got int"),
])
def test_every_entry_point_checks_pairs_with_one_rule(pairs, match):
    # one check (neurons.as_pairs): the same InvalidInputError from a run, a sweep and a bound
    plant = scalar_plant()
    calls = [lambda: ns.simulate(plant, pairs, 1.0, [1.0]), lambda: ns.Simulator(plant, pairs, 1.0, [1.0]),
             lambda: ns.SweepBase(plant, pairs, [1.0], t_final=1.0), lambda: ns.theory.practical_bound(plant, pairs),
             lambda: ns.theory.analog_equivalent(plant, pairs)]
    for call in calls:
        with pytest.raises(InvalidInputError, match=match):
            call()


def test_bad_input_types_are_the_builtins_too():
    """InvalidTypeError is caught as TypeError and as InvalidInputError; every documented error is bad input."""
    from neurospike import errors

    with pytest.raises(InvalidTypeError, match="save\\(\\) takes a SimulationResult") as info:
        ns.save("not a result", "x.npz")
    assert isinstance(info.value, TypeError) and isinstance(info.value, ValueError)
    for name in errors.__all__:
        cls = getattr(errors, name)
        if isinstance(cls, type):
            assert issubclass(cls, InvalidInputError), name


def test_the_guarantees_refuse_bad_input_with_the_documented_type():
    """ns.theory's argument checks raise InvalidInputError like the rest of the package, so that
    the command line reports them as bad input (status 2), not as an internal error."""
    plant = ns.Plant([[1.0]], [[1.0]], [[1.0]])
    pair = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)
    cases = [
        (lambda: ns.theory.practical_bound(plant, pair, initial_state=[np.nan]), "initial_state"),
        (lambda: ns.theory.practical_bound(plant, pair, disturbance=[-1.0], disturbance_matrix=[[1.0]]),
         "disturbance"),
        (lambda: ns.theory.rate_bound(ns.theory.practical_bound(plant, pair, initial_state=[1.0]), (2.0, 1.0)),
         "window"),
        (lambda: ns.design(plant, gain=[[1.0]]), "threshold"),
    ]
    for call, match in cases:
        with pytest.raises(InvalidInputError, match=match):
            call()


def test_a_forced_flow_that_refuses_the_plant_is_bad_input():
    """flow='modal' on a Jordan block is a combination of arguments neurospike refuses: the
    documented type, with the engine's reason, from simulate and from the Simulator."""
    plant = ns.Plant([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    pair = ns.NeuronPair(alpha=0.1, mu=0.5, delta=0.1)
    with pytest.raises(InvalidInputError, match="flow='modal' refuses this plant .defective"):
        ns.simulate(plant, pair, 1.0, [1.0, 0.0], flow="modal")
    with pytest.raises(InvalidInputError, match="flow='modal' refuses this plant"):
        ns.Simulator(plant, pair, 1.0, [1.0, 0.0], flow="modal")
