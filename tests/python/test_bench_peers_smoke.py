"""Smoke test of the peer benchmark (tools/bench_peers.py and its package tools/peers/).

Runs its ``--quick`` mode: neurospike must match the mpmath reference to 1e-12 and
every peer (heyoka and solve_ivp with events, fixed-step loops) must produce a sane spike
train. Correctness only -- no timing is asserted, CI machines are too noisy for that.
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import need_module

TOOLS = Path(__file__).resolve().parents[2] / "tools"
BENCH_PATH = TOOLS / "bench_peers.py"


@pytest.fixture(scope="module")
def bench():
    """The driver, loaded as a module; it puts tools/ on sys.path for its package."""
    spec = importlib.util.spec_from_file_location("bench_peers", BENCH_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def peers(bench):
    """The peers package's modules, as the drivers import them."""
    import peers.comparison
    import peers.fixed_step
    import peers.heyoka_taylor
    import peers.oracle
    import peers.problems
    import peers.scipy_ivp

    return peers


def _spikes(peers, rows):
    return peers.problems.Spikes.from_list(rows)


def test_compare_pairs_spikes_within_half_the_gap(peers):
    ref = _spikes(peers, [(1.0, 0, 1), (2.0, 0, 2), (3.0, 0, 1)])
    same = peers.comparison.compare(ref, _spikes(peers, [(1.1, 0, 1), (1.9, 0, 2), (3.0, 0, 1)]))
    assert same.sequence_ok and same.matched == 3
    assert same.max_error == pytest.approx(0.1)
    # A spike of the wrong neuron, one too far away, and one too many.
    off = peers.comparison.compare(ref, _spikes(peers, [(1.0, 0, 2), (2.6, 0, 2), (3.0, 0, 1), (3.2, 0, 1)]))
    assert not off.sequence_ok
    assert (off.matched, off.missed, off.extra) == (1, 2, 3)


def test_compare_handles_simultaneous_spikes(peers):
    ref = _spikes(peers, [(0.0, 0, 1), (0.0, 1, 1), (1.0, 0, 2)])
    assert peers.comparison.compare(ref, _spikes(peers, [(0.0, 0, 1), (0.0, 1, 1), (1.2, 0, 2)])).sequence_ok
    # Same instant, wrong order: the pair order of the simultaneity rule is part of the sequence.
    assert not peers.comparison.compare(ref, _spikes(peers, [(0.0, 1, 1), (0.0, 0, 1), (1.0, 0, 2)])).sequence_ok


def _two_identical_pairs(peers):
    """Two identical pairs reach their thresholds together; initial potentials at the
    threshold fire at t = 0 (the contract's rules); the mpmath reference's spikes."""
    reference_spikes = peers.oracle.load_reference()
    A = B = C = np.array([[1.0]])
    pairs = [peers.problems.pair(0.25, 0.5, 0.1), peers.problems.pair(0.25, 0.5, 0.1)]
    xi0 = [[0.1, 0.0], [0.1, 0.0]]
    ref = peers.problems.Spikes.from_list([(float(t), k, l) for t, k, l in
                                           reference_spikes(A, B, C, pairs, [2.0], 1.0, xi0=xi0)])
    assert list(ref.pair[:4]) == [0, 1, 0, 1] and ref.time[0] == ref.time[1] == 0.0
    return A, B, C, pairs, xi0, ref


def test_solve_ivp_peer_fires_simultaneous_neurons_in_pair_order(peers):
    A, B, C, pairs, xi0, ref = _two_identical_pairs(peers)
    for method in ("RK45", "DOP853", "LSODA"):
        got = peers.scipy_ivp.simulate_solve_ivp(A, B, C, pairs, np.array([2.0]), 1.0, method=method, rtol=1e-10,
                                                 xi0=xi0)
        c = peers.comparison.compare(ref, got)
        assert c.sequence_ok and c.max_error < 1e-8, (method, c)
    got = peers.fixed_step.fixed_step(A, B, C, pairs, np.array([2.0]), 1.0, scheme="rk4", dt=1e-5, xi0=xi0)
    assert peers.comparison.compare(ref, got).sequence_ok


def test_vectorised_fixed_step_loop_equals_per_step_loop(peers):
    p = peers.problems.PROBLEMS[1]
    for scheme in ("euler", "rk4"):
        a = peers.fixed_step.fixed_step_loop(p.A, p.B, p.C, p.pairs, p.x0, 3.0, scheme=scheme, dt=1e-3)
        b = peers.fixed_step.fixed_step(p.A, p.B, p.C, p.pairs, p.x0, 3.0, scheme=scheme, dt=1e-3)
        assert len(a) > 20
        np.testing.assert_array_equal(a.pair, b.pair)
        np.testing.assert_array_equal(a.neuron, b.neuron)
        np.testing.assert_allclose(a.time, b.time, rtol=0, atol=1e-12)


def test_heyoka_peer_fires_simultaneous_neurons_in_pair_order(peers):
    need_module("heyoka")
    A, B, C, pairs, xi0, ref = _two_identical_pairs(peers)
    got = peers.heyoka_taylor.simulate_heyoka(A, B, C, pairs, np.array([2.0]), 1.0, tol=1e-15, xi0=xi0)
    c = peers.comparison.compare(ref, got)
    assert c.sequence_ok and c.max_error < 1e-12, c


def test_heyoka_peer_follows_sign_switches_and_matches_the_reference(peers):
    """On the oscillator the output changes sign between spikes, so the integrator's sign
    pattern (its runtime parameters) must switch at the sign events for the spikes to match
    (without the switches 44 of these 60 spikes are missed); a second run of the same compiled
    integrator starts afresh."""
    need_module("heyoka")
    p = peers.problems.PROBLEMS[1]
    ref = peers.oracle.compute_reference(p, 60)
    h = peers.heyoka_taylor.HeyokaLoop(p.A, p.B, p.C, p.pairs, tol=1e-15)
    for _ in range(2):
        c = peers.comparison.compare(ref.spikes, h.simulate(p.x0, ref.horizon))
        assert c.sequence_ok and c.max_error < 1e-11, c


def test_quick_mode_is_correct(bench, tmp_path, capsys):
    need_module("heyoka")
    figure, table = tmp_path / "wp.png", tmp_path / "table.md"
    rc = bench.main(["--quick", "--figure", str(figure), "--markdown", str(table)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "CORRECTNESS FAILURE" not in out
    assert figure.stat().st_size > 10_000
    text = table.read_text(encoding="utf-8")
    for tool in ("neurospike", "heyoka", "RK45", "DOP853", "LSODA", "Euler", "RK4"):
        assert f"| {tool} |" in text
