"""The Python surface of simulate: python-control models in, numpy arrays and results out."""

import control as ct
import numpy as np
import pytest
import scipy.linalg

import neurospike as ns

PAPER = dict(t_final=20.0, initial_state=[20.0])


@pytest.fixture(scope="module")
def paper():
    return ns.simulate(ct.ss(1.0, 1.0, 1.0, 0.0), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), **PAPER)


def test_paper_figures(paper):
    """The paper's example: first spike, ultimate bound ~0.375 and minimum inter-spike times
    0.005 (whole run) and 0.341 (steady state, read as intervals ending at t >= 10 s)."""
    assert paper.termination == ns.Termination.T_FINAL
    assert paper.t_end == 20.0
    assert abs(paper.spikes.time[0] - 0.0049937500324609) < 1e-15
    s = paper.summary(window_start=10.0)
    assert s["ultimate_bound"] == pytest.approx(0.375, abs=5e-4)
    assert s["min_isi"] == pytest.approx(0.005, abs=1e-4)
    assert s["min_isi_window"] == pytest.approx(0.341, abs=5e-4)
    # The engine's running metrics agree with the figures recomputed from the event log.
    assert paper.metrics["spikes"] == len(paper.spikes)
    assert paper.metrics["min_isi"] == pytest.approx(s["min_isi"], rel=1e-15)


def test_transfer_function_and_matrices_agree(paper):
    tf = ct.tf([1.0], [1.0, -1.0])  # 1/(s - 1): the same plant up to a state scaling
    res = ns.simulate(tf, ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), t_final=5.0,
                      initial_state=[20.0 / ns.as_plant(tf).C[0, 0]])
    ref = paper.spikes.time[paper.spikes.time <= 5.0]
    assert len(res.spikes) == ref.size
    np.testing.assert_allclose(res.spikes.time, ref, rtol=0, atol=1e-12)


def test_mimo_statespace_and_pair_indices():
    A = [[0.3, 1.0], [-1.0, 0.2]]
    sys = ct.ss(A, np.eye(2), np.eye(2), np.zeros((2, 2)))
    pairs = [ns.NeuronPair(alpha=0.2, mu=0.3, delta=0.05, output=0, input=0),
             ns.NeuronPair(alpha=(0.1, 0.3), mu=(0.2, 0.4), delta=(0.05, 0.08), output=1, input=1)]
    res = ns.simulate(sys, pairs, t_final=10.0, initial_state=[1.0, -0.5])
    assert set(np.unique(res.spikes.pair)) == {0, 1}
    kick = res.spikes.state_after - res.spikes.state_before
    for k, p in enumerate(pairs):
        for neuron, sign, amp in ((1, -1, p.alpha[0]), (2, 1, p.alpha[1])):
            sel = (res.spikes.pair == k) & (res.spikes.neuron == neuron)
            expect = np.zeros(2)
            expect[p.input] = sign * amp
            np.testing.assert_allclose(kick[sel], np.broadcast_to(expect, kick[sel].shape), atol=1e-15)
    np.testing.assert_allclose(res.spikes.input, np.where(res.spikes.neuron == 1, -1, 1) *
                               np.array([pairs[k].alpha[n - 1] for k, n in zip(res.spikes.pair, res.spikes.neuron)]))


def test_sample_is_the_exact_flow_and_post_jump_at_spikes(paper):
    s = paper.spikes
    i = 40
    t0, t1 = s.time[i], s.time[i + 1]
    ts = np.linspace(t0, t1, 7)[1:-1]
    resp = paper.sample(ts)
    np.testing.assert_allclose(resp.states[0], s.state_after[i, 0] * np.exp(ts - t0), rtol=1e-13)
    at_spike = paper.sample([t0])
    assert at_spike.states[0, 0] == pytest.approx(s.state_after[i, 0], rel=1e-15)
    assert resp.states.shape == (1, 5) and resp.outputs.shape == (1, 5) and resp.potentials.shape == (1, 2, 5)


def test_sample_two_state_matches_expm():
    A = np.array([[0.1, 2.0], [-2.0, 0.1]])
    plant = ns.Plant(A, [[0.0], [1.0]], [[1.0, 0.0]])
    res = ns.simulate(plant, ns.NeuronPair(alpha=0.1, mu=0.2, delta=0.05), t_final=6.0, initial_state=[1.0, 0.0])
    s = res.spikes
    assert len(s) > 3
    t0, t1 = s.time[2], s.time[3]
    tm = 0.5 * (t0 + t1)
    x = res.sample([tm]).states[:, 0]
    np.testing.assert_allclose(x, scipy.linalg.expm(A * (tm - t0)) @ s.state_after[2], rtol=1e-12, atol=1e-14)


def test_hybrid_arc_has_both_sides_of_every_jump(paper):
    arc = paper.hybrid_arc()
    N = len(paper.spikes)
    assert arc.time.shape == (2 * N + 2,)
    assert np.all(np.diff(arc.time) >= 0)
    assert np.all(np.diff(arc.jump) >= 0)
    np.testing.assert_array_equal(arc.time[1:-1:2], arc.time[2:-1:2])
    np.testing.assert_array_equal(arc.jump[2:-1:2] - arc.jump[1:-1:2], np.ones(N, dtype=int))
    np.testing.assert_array_equal(arc.states[:, 1:-1:2].T, paper.spikes.state_before)
    assert arc.jump[-1] == N and arc.time[-1] == paper.t_end


def test_to_control_round_trip(paper):
    data = paper.sample(np.linspace(0, 20, 101)).to_control()
    assert isinstance(data, ct.TimeResponseData)
    assert data.states.shape == (101,) or data.states.shape == (1, 101)
    np.testing.assert_allclose(np.squeeze(data.outputs), paper.sample(np.linspace(0, 20, 101)).outputs[0])
    assert isinstance(paper.to_control(), ct.TimeResponseData)


def test_incremental_chunks_do_not_change_the_result(paper):
    res = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1),
                      chunks=53, **PAPER)
    # the engine's steps do not depend on where a call ends: the same arc, bit for bit
    np.testing.assert_array_equal(res.spikes.time, paper.spikes.time)
    np.testing.assert_array_equal(res.spikes.state_before, paper.spikes.state_before)
    np.testing.assert_array_equal(res.final_state, paper.final_state)


def test_progress_callable_sees_time_grow():
    seen = []
    ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1),
                progress=lambda t, total, spikes: seen.append((t, total, spikes)), **PAPER)
    assert len(seen) == 200
    assert seen[-1][0] == 20.0 and seen[-1][1] == 20.0
    assert all(a[0] <= b[0] and a[2] <= b[2] for a, b in zip(seen, seen[1:]))


def test_record_events_false_keeps_metrics_only(paper):
    res = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1),
                      record_events=False, window_start=10.0, **PAPER)
    assert len(res.spikes) == 0 and res.metrics["spikes"] == len(paper.spikes)
    assert res.metrics["min_isi_window"] == pytest.approx(paper.summary(10.0)["min_isi_window"], rel=1e-12)
    with pytest.raises(ValueError, match="record_events"):
        res.sample([1.0])


def test_terminations_are_reported():
    plant = ns.Plant([[1.0]], [[1.0]], [[1.0]])
    pair = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)
    assert ns.simulate(plant, pair, max_jumps=3, **PAPER).termination == ns.Termination.MAX_JUMPS
    slow = ns.NeuronPair(alpha=0.5, mu=0.5, delta=100.0)
    # x' = x against kicks of at most alpha / delta = 0.005 per unit of |x|: provably diverging
    res = ns.simulate(plant, slow, t_final=100.0, initial_state=[20.0], state_bound=1e4)
    assert res.termination == ns.Termination.DIVERGED and res.t_end == 0.0 and len(res.spikes) == 0
    res = ns.simulate(plant, slow, t_final=100.0, initial_state=[20.0], state_bound=1e4, stop_diverged=False)
    assert res.termination == ns.Termination.STATE_BOUND and res.t_end < 100.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(plant=ct.ss(1.0, 1.0, 1.0, 0.0, dt=0.1)), "continuous-time"),
    (dict(plant=ct.ss(1.0, 1.0, 1.0, 0.5)), "feedthrough"),
    (dict(initial_state=[np.nan]), "not finite"),
    (dict(initial_state=[1.0, 2.0]), "1 entries"),
    (dict(t_final=0.0), "t_final"),
    (dict(t_final=np.inf), "t_final"),
    (dict(pairs=[]), "at least one"),
    (dict(pairs=ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1, output=1)), "output"),
    (dict(pairs=ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1, input=2)), "input"),
    (dict(initial_potentials=[[0.0, -1.0]]), "initial_potentials"),
    (dict(max_jumps=-1), "max_jumps"),
])
def test_bad_input_is_a_clear_value_error(kwargs, match):
    args = dict(plant=ct.ss(1.0, 1.0, 1.0, 0.0), pairs=ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), **PAPER)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ns.simulate(args.pop("plant"), args.pop("pairs"), **args)


@pytest.mark.parametrize("kwargs, match", [
    (dict(alpha=0.0), "alpha"), (dict(delta=-1.0), "delta"), (dict(mu=-0.1), "mu"),
    (dict(alpha=(1.0, 2.0, 3.0)), "pair"), (dict(alpha=float("nan")), "finite"), (dict(output=-1), "output"),
])
def test_neuron_pair_validation(kwargs, match):
    args = dict(alpha=0.5, mu=0.5, delta=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ns.NeuronPair(**args)


def test_plant_validation():
    with pytest.raises(ValueError, match="square"):
        ns.Plant([[1.0, 2.0]], [[1.0]], [[1.0]])
    with pytest.raises(ValueError, match="rows"):
        ns.Plant(np.eye(2), [[1.0]], [[1.0, 0.0]])
    with pytest.raises(ValueError, match="not finite"):
        ns.Plant([[np.inf]], [[1.0]], [[1.0]])


def test_engine_system_cache_is_per_plant_and_pairs_and_weak():
    import gc
    import importlib

    simulate_module = importlib.import_module("neurospike.simulation")
    plant = ns.Plant([[1.0]], [[1.0]], [[1.0]])
    a, b = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.2)
    first = ns.simulate(plant, a, 5.0, [20.0])
    other = ns.simulate(plant, b, 5.0, [20.0])  # same plant, other pairs: not the cached System
    again = ns.simulate(plant, a, 5.0, [20.0])
    np.testing.assert_array_equal(first.spikes.time, again.spikes.time)
    fresh = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), b, 5.0, [20.0])
    assert len(other.spikes) != len(first.spikes)
    np.testing.assert_array_equal(other.spikes.time, fresh.spikes.time)
    assert len(simulate_module._SYSTEMS[plant]) == 2
    before = len(simulate_module._SYSTEMS)
    del plant, first, other, again, fresh
    gc.collect()
    assert len(simulate_module._SYSTEMS) == before - 2  # both plants gone, their Systems too


def test_one_call_run_equals_the_incremental_simulator():
    # simulate() makes one engine call for a whole run; Simulator advances in steps.  Same arc.
    A = np.array([[0.05, 1.0, 0.0, 0.0], [-1.0, 0.05, 0.2, 0.0], [0.0, 0.0, 0.05, 1.5], [0.1, 0.0, -1.5, 0.05]])
    plant = ns.Plant(A, [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], [[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.7]])
    pairs = [ns.NeuronPair((0.02, 0.024), (0.2, 0.3), (0.002, 0.0024), output=0, input=0),
             ns.NeuronPair((0.03, 0.02), (0.1, 0.2), (0.0016, 0.002), output=1, input=1)]
    one = ns.simulate(plant, pairs, 30.0, [1.0, -0.5, 0.5, 1.0])
    sim = ns.Simulator(plant, pairs, 30.0, [1.0, -0.5, 0.5, 1.0])
    for t in np.linspace(0.0, 30.0, 8)[1:]:
        sim.advance_to(t)
    inc = sim.result()
    assert len(one.spikes) > 100 and one.termination == inc.termination == ns.Termination.T_FINAL
    # the same steps, so the same roundings: bit for bit
    np.testing.assert_array_equal(one.spikes.time, inc.spikes.time)
    np.testing.assert_array_equal(one.spikes.pair, inc.spikes.pair)
    np.testing.assert_array_equal(one.spikes.neuron, inc.spikes.neuron)
    np.testing.assert_array_equal(one.final_state, inc.final_state)
    assert one.metrics.as_dict() == inc.metrics.as_dict()
    t = np.linspace(0.0, 30.0, 301)
    np.testing.assert_array_equal(one.sample(t).states, inc.sample(t).states)


def test_fast_result_construction_fills_every_field():
    import dataclasses

    res = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), 20.0, [20.0])
    assert set(vars(res)) == {f.name for f in dataclasses.fields(res)}
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.t_end = 0.0
    assert res.spikes.pair.dtype == np.int64 and not res.spikes.pair.flags.writeable
