"""The steady-state spike rate: one definition (neurospike.arc.spike_rates over the window of
the ultimate bound) shown alike by summary(), the CLI and a sweep's table; and the certified
rate bounds of neurospike.theory.rate_bound, never exceeded by a run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import need_module

import neurospike as ns
from neurospike.arc import spike_rates
from neurospike.sweep import SweepBase, sweep
from neurospike.theory import practical_bound, rate_bound

PAPER = ns.Plant([[1.0]], [[1.0]], [[1.0]])


def test_spike_rates_counts_the_closed_window():
    t = np.array([0.5, 1.0, 1.5, 2.0, 3.0])
    pair = np.array([0, 1, 0, 1, 0])
    neuron = np.array([1, 2, 2, 1, 1])
    total, per, count = spike_rates(t, pair, neuron, 2, (1.0, 2.0))  # 1.0, 1.5 and 2.0 are inside
    assert count == 3 and total == 3.0
    np.testing.assert_array_equal(per, [[0.0, 1.0], [1.0, 1.0]])
    total, per, count = spike_rates(t, pair, neuron, 2, (2.0, 2.0))
    assert math.isnan(total) and np.all(np.isnan(per)) and count == 1


def test_paper_rate_in_summary_is_the_window_count_over_its_length():
    r = ns.simulate(PAPER, ns.NeuronPair(0.5, 0.5, 0.1), 20.0, [20.0])
    s = r.summary()
    t = r.spikes.time
    assert s["spikes_window"] == int(np.sum((t >= 10.0) & (t <= 20.0))) == 21
    assert s["spike_rate"] == pytest.approx(2.1, abs=1e-15)
    (n1, n2), = s["spike_rate_per_neuron"]
    assert n1 + n2 == pytest.approx(s["spike_rate"]) and n1 == 1.0 and n2 == pytest.approx(1.1)
    assert ns.simulate(PAPER, ns.NeuronPair(0.5, 0.5, 0.1), 20.0, [20.0], record_events=False).summary()[
        "spike_rate"] != s["spike_rate"]  # NaN: no event log, nothing counted


def test_summary_cli_and_sweep_table_show_the_same_rate(tmp_path, capsys):
    from neurospike.cli import main

    plant = ns.Plant([[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]], np.eye(2))
    pairs = [ns.NeuronPair(0.03, 0.5, 0.01, output=0), ns.NeuronPair(0.02, 0.5, 0.01, output=1)]
    r = ns.simulate(plant, pairs, 30.0, [0.1, 0.0])
    s = r.summary()
    assert s["spikes_window"] > 10
    df = sweep(SweepBase(plant, pairs, initial_state=[0.1, 0.0], t_final=30.0), {"delta": [0.01]}, spike_rates=True)
    assert df["spike_rate"][0] == s["spike_rate"]
    assert df["spikes_window"][0] == s["spikes_window"]
    for k in range(2):
        for l in range(2):
            assert df[f"pair{k}.spike_rate{l + 1}"][0] == s["spike_rate_per_neuron"][k][l]
    toml = tmp_path / "two.toml"
    toml.write_text('name = "two"\ninitial_state = [0.1, 0.0]\nt_final = 30.0\n'
                    '[plant]\nA = [[0.0, 1.0], [2.0, 0.0]]\nB = [[0.0], [1.0]]\nC = [[1.0, 0.0], [0.0, 1.0]]\n'
                    '[[pairs]]\nalpha = 0.03\nmu = 0.5\ndelta = 0.01\noutput = 0\n'
                    '[[pairs]]\nalpha = 0.02\nmu = 0.5\ndelta = 0.01\noutput = 1\n')
    assert main(["run", str(toml), "--json", "--out", str(tmp_path / "two.rrd"), "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["spike_rate"] == s["spike_rate"]
    assert out["spike_rate_per_neuron"] == [list(v) for v in s["spike_rate_per_neuron"]]


def test_sweep_without_rates_has_no_rate_columns_and_keeps_only_asked_events():
    base = SweepBase(PAPER, ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[20.0], t_final=20.0)
    assert "spike_rate" not in sweep(base, {"delta": [0.1]}).columns
    df = sweep(base, {"delta": [0.05, 0.1]}, spike_rates=True, keep_events=[1])
    assert set(df.attrs["events"]) == {1} and list(df["spike_rate"]) == [4.7, 2.1]


CASES = [
    ("paper", PAPER, [ns.NeuronPair(0.5, 0.5, 0.1)], [20.0], {}),
    ("paper noisy", PAPER, [ns.NeuronPair(0.5, 0.5, 0.1)], [20.0], {"noise": 0.1, "disturbance": 0.1}),
    ("2-state", ns.Plant([[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]], np.eye(2)),
     [ns.NeuronPair(0.03, 0.5, 0.01, output=0), ns.NeuronPair(0.02, 0.5, 0.01, output=1)], [0.5, -0.2], {}),
    ("MIMO", ns.Plant([[0.5, 1.0], [-1.0, 0.2]], np.eye(2), np.eye(2)),
     [ns.NeuronPair(0.1, 1.0, 0.04, output=0, input=0), ns.NeuronPair(0.08, 1.0, 0.04, output=1, input=1)],
     [0.3, -0.2], {"noise": 0.01}),
    ("asymmetric, noisy", PAPER, [ns.NeuronPair(alpha=(0.3, 0.5), mu=(0.2, 0.5), delta=(0.1, 0.2))], [20.0],
     {"noise": 0.1, "disturbance": 0.1}),
]


@pytest.mark.parametrize("name,plant,pairs,x0,sig", CASES, ids=[c[0] for c in CASES])
def test_certified_rate_bounds_are_never_exceeded(name, plant, pairs, x0, sig):
    T = 30.0
    signals = {k: ns.PiecewiseLinear.uniform_random(t_final=T, step=0.01, amplitude=v,
                                                    channels=plant.noutputs if k == "noise" else plant.ninputs,
                                                    seed=[3, i])
               for i, (k, v) in enumerate(sig.items())}
    run = ns.simulate(plant, pairs, T, x0, **signals)
    b = practical_bound(plant, pairs, x0, **sig)
    assert b.covered
    windows = [(0.0, T), (T / 2, T), (0.25 * T, 0.5 * T), (0.9 * T, T)]
    checked = 0
    for t0, t1 in windows:
        rb = rate_bound(b, (t0, t1))
        s = run.summary(window_start=t0) if t1 == T else None
        total, per, count = spike_rates(run.spikes.time, run.spikes.pair, run.spikes.neuron, len(pairs), (t0, t1))
        if s is not None:
            assert s["spike_rate"] == total
        assert np.all(per <= rb.per_neuron_window) and total <= rb.total_window, (name, t0, t1)
        checked += count
    assert checked > 20
    # eventually: the long-run rate over the steady window, one spike per neuron of slack for its ends
    rb = rate_bound(b)
    _, per, _ = spike_rates(run.spikes.time, run.spikes.pair, run.spikes.neuron, len(pairs), (T / 2, T))
    assert np.all(per <= rb.per_neuron + 1 / (T / 2))
    assert rb.total == pytest.approx(float(np.sum(1 / b.dwell_time_ultimate)))


def test_dwell_time_after_zero_is_the_dwell_time_and_shrinks_to_the_ultimate_one():
    b = practical_bound(PAPER, ns.NeuronPair(0.5, 0.5, 0.1), [20.0])
    np.testing.assert_allclose(b.dwell_time_after(0.0), b.dwell_time, rtol=1e-12)
    late = b.dwell_time_after(100.0)
    assert np.all(late >= b.dwell_time) and np.allclose(late, b.dwell_time_ultimate, rtol=1e-9)
    with pytest.raises(ValueError, match="initial state"):
        practical_bound(PAPER, ns.NeuronPair(0.5, 0.5, 0.1)).dwell_time_after(1.0)
    with pytest.raises(ValueError, match="window"):
        rate_bound(b, (2.0, 1.0))


def test_rates_streamed_in_chunks_equal_the_table_in_memory(tmp_path):
    import pandas as pd

    need_module("pyarrow")
    base = SweepBase(PAPER, ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[20.0], t_final=20.0)
    grid = {"delta": [0.05, 0.1, 0.2], "alpha": [0.5, 1.0]}
    sweep(base, grid, spike_rates=True, out=tmp_path / "r.parquet", chunk_size=4)
    streamed = pd.read_parquet(tmp_path / "r.parquet")
    table = sweep(base, grid, spike_rates=True)
    for col in ("spikes_window", "spike_rate", "pair0.spike_rate1", "pair0.spike_rate2"):
        np.testing.assert_array_equal(streamed[col].to_numpy(dtype=float), table[col].to_numpy(dtype=float))
    assert list(table["spikes_window"]) == [47, 61, 21, 44, 9, 21]


def test_the_eventual_rate_bound_is_rounded_the_safe_way():
    """tau = -ln(1 - mu Delta / Y) / mu against mpmath at 50 digits, from the bound on |y| itself:
    the dwell time is never above it and the rate never below (plain floating point lands on
    either side of the exact value, about half the time each)."""
    mp = need_module("mpmath").mp
    mp.dps = 50
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(40):
        a, delta = float(rng.uniform(-1.0, 2.0)), float(rng.uniform(0.01, 0.3))
        pair = ns.NeuronPair(alpha=float(rng.uniform(1.2, 4.0)) * (a + 1.0) * delta, mu=float(rng.uniform(0.01, 2.0)),
                             delta=delta)
        b = practical_bound(ns.Plant([[a]], [[1.0]], [[1.0]]), pair)
        assert b.covered and b.rigorous
        Y, mu = mp.mpf(float(b.ultimate_output[0])), mp.mpf(pair.mu[0])  # the enclosure's upper end
        if mu * mp.mpf(delta) >= Y:  # the leak outweighs what the neuron can integrate
            assert np.all(b.dwell_time_ultimate == math.inf) and rate_bound(b).total == 0.0
            continue
        checked += 1
        tau = -mp.log(1 - mu * mp.mpf(delta) / Y) / mu
        assert np.all(b.dwell_time_ultimate <= float(tau)) and mp.mpf(float(b.dwell_time_ultimate[0, 0])) <= tau
        rb = rate_bound(b)
        assert mp.mpf(float(rb.total)) >= 2 / tau and np.all(rb.per_neuron >= float(1 / tau))
    assert checked >= 30
