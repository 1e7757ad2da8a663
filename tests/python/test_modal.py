"""The modal path (flow="modal", taken by "auto" for stiff and large plants) against the
mpmath oracles: the grid oracle where it is affordable, the modal oracle beyond (stiff plants
cost it no more than soft ones; it is checked against reference.py and mpmath.expm in
test_reference_modal.py). Costs are compared as step counts, which are deterministic; times
are for tools/bench_scale.py."""

import os
import sys

import mpmath
import numpy as np
import pytest

import neurospike as ns

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference import reference_spikes  # noqa: E402
from reference_modal import reference_simulate as modal_reference_simulate  # noqa: E402
from reference_modal import reference_spikes as modal_reference_spikes  # noqa: E402

PAIR = ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.05)


def stiff(spread, n=4, seed=1):
    """Eigenvalues +1, -1 .. -spread (log-spaced) in random orthogonal coordinates,
    collocated unit B and C = B^T (the plants of tools/plants.py)."""
    rng = np.random.default_rng(seed)
    lam = np.concatenate([[1.0], -np.logspace(0.0, np.log10(spread), n - 1)])
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    Q = q * np.sign(np.diag(r))
    B = rng.standard_normal((n, 1))
    B /= np.linalg.norm(B)
    return ns.Plant(Q @ np.diag(lam) @ Q.T, B, B.T)


def random_stable(n, seed=1):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.2 * np.eye(n)
    B = rng.standard_normal((n, 1))
    B /= np.linalg.norm(B)
    return ns.Plant(A, B, B.T)


def as_dicts(pairs):
    return [dict(alpha=tuple(p.alpha), mu=tuple(p.mu), delta=tuple(p.delta), output=p.output, input=p.input)
            for p in pairs]


def first_spikes(plant, pairs, x0, t_final, count, oracle):
    res = ns.simulate(plant, pairs, t_final, x0, max_jumps=count)
    ref = oracle(plant.A.tolist(), plant.B.tolist(), plant.C.tolist(), as_dicts(pairs), list(map(float, x0)),
                 t_final, max_spikes=count)
    return res, ref


def assert_same_spikes(res, ref, tol):
    assert len(res.spikes) == len(ref) > 0
    assert [(int(p), int(l)) for p, l in zip(res.spikes.pair, res.spikes.neuron)] == [(p, l) for _, p, l in ref]
    err = np.abs(res.spikes.time - np.array([float(t) for t, _, _ in ref]))
    assert err.max() <= tol, err


@pytest.mark.parametrize("spread", [1e2, 1e4, 1e6, 1e9])
def test_stiff_plants_match_the_modal_oracle(spread):
    plant = stiff(spread)
    assert ns.Simulator(plant, PAIR, 3.0, 2.0 * np.ones(4)).flow == "modal"
    res, ref = first_spikes(plant, [PAIR], 2.0 * np.ones(4), 3.0, 20, modal_reference_spikes)
    # 1e-12 of the time scale is the exactness bar; cond(V) = 3.3 here, and the errors are ulps.
    assert_same_spikes(res, ref, 1e-14)


def test_stiff_plant_matches_the_grid_oracle_where_it_is_affordable():
    plant = stiff(1e3)
    res, ref = first_spikes(plant, [PAIR], 2.0 * np.ones(4), 0.5, 12, reference_spikes)
    assert_same_spikes(res, ref, 1e-14)


def test_cost_does_not_grow_with_the_spread():
    """Steps per spike at spread 1e6 and 1e9 within 3x of spread 1e2 (the Taylor path takes
    about the spread times more)."""
    steps = {}
    for spread in (1e2, 1e6, 1e9):
        sim = ns.Simulator(stiff(spread), PAIR, 3.0, 2.0 * np.ones(4))
        sim.advance_to(3.0)
        steps[spread] = sim.steps / sim.jumps
    assert steps[1e6] <= 3 * steps[1e2] and steps[1e9] <= 3 * steps[1e2], steps
    taylor = ns.Simulator(stiff(1e4), PAIR, 0.3, 2.0 * np.ones(4), flow="taylor")
    taylor.advance_to(0.3)
    assert taylor.steps / taylor.jumps > 100 * steps[1e2]


def test_badly_scaled_stiff_plant_costs_what_its_balanced_version_costs():
    plant = stiff(1e6)
    D = np.array([1e6, 1.0, 1e-6, 1e3])
    scaled = ns.Plant((D[:, None] * plant.A) / D[None, :], D[:, None] * plant.B, plant.C / D[None, :])
    x0 = 2.0 * np.ones(4)
    a, b = ns.Simulator(plant, PAIR, 3.0, x0), ns.Simulator(scaled, PAIR, 3.0, D * x0)
    a.advance_to(3.0)
    b.advance_to(3.0)
    assert a.flow == b.flow == "modal"
    assert b.steps <= 1.05 * a.steps
    ra, rb = a.result(), b.result()
    assert len(ra.spikes) == len(rb.spikes) > 20
    # The two are different float matrices (each entry of the scaled one rounded after
    # scaling: 1e6-sized entries move its slow eigenvalues by ~1e-10), so each is held to its
    # own reference; they agree to what that difference allows.
    assert np.abs(ra.spikes.time - rb.spikes.time).max() < 1e-10
    ref = modal_reference_spikes(scaled.A.tolist(), scaled.B.tolist(), scaled.C.tolist(), as_dicts([PAIR]),
                                 list(D * x0), 3.0, max_spikes=15, dps=60)
    rb15 = ns.simulate(scaled, PAIR, 3.0, D * x0, max_jumps=15)
    assert_same_spikes(rb15, ref, 1e-14)


def test_dc_motor_matches_the_modal_oracle():
    # Current and speed: an electrical pole near -1e3 next to a mechanical one near -1.
    L, R, J, b, K = 1e-3, 1.0, 0.01, 0.1, 0.01
    A = np.array([[-R / L, -K / L], [K / J, -b / J]])
    plant = ns.Plant(A, [[1.0 / L], [0.0]], [[0.0, 1.0]])
    pair = ns.NeuronPair(alpha=0.01, mu=0.5, delta=0.05)
    assert ns.Simulator(plant, pair, 2.0, [0.0, 2.0]).flow == "modal"
    res, ref = first_spikes(plant, [pair], [0.0, 2.0], 2.0, 20, modal_reference_spikes)
    assert_same_spikes(res, ref, 1e-14)


@pytest.mark.parametrize("n", [32, 48])
def test_large_plants_match_the_modal_oracle(n):
    plant = random_stable(n)
    pair = ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.01)
    x0 = 2.0 * np.ones(n)
    assert ns.Simulator(plant, pair, 8.0, x0).flow == "modal"
    res, ref = first_spikes(plant, [pair], x0, 8.0, 10, modal_reference_spikes)
    # cond(V) is about 200 at n = 32: the modal model is A to about that many ulps.
    assert_same_spikes(res, ref, 1e-12)


def test_modal_and_taylor_paths_agree_on_a_large_plant():
    plant = random_stable(40, seed=3)
    pair = ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.01)
    x0 = 2.0 * np.ones(40)
    a = ns.simulate(plant, pair, 4.0, x0, flow="taylor")
    b = ns.simulate(plant, pair, 4.0, x0, flow="modal")
    assert len(a.spikes) == len(b.spikes) > 10
    assert np.abs(a.spikes.time - b.spikes.time).max() < 1e-11


def test_modal_sampling_between_events_matches_the_oracle():
    """res.sample() of a modal run inside its inter-spike intervals -- at midpoints, and 1e-7
    and 1e-6 after each kick, where the -1e6 mode is still e^-0.1 and e^-1 of its kick --
    against the modal oracle's closed-form state and potentials at those times. Each time is
    taken at the same offset after the oracle's own spike: the state moves at 2e5 per unit
    time there, so the ulp of a spike time alone would be a 2e-11 error."""
    plant, x0, count = stiff(1e6), 2.0 * np.ones(4), 12
    res = ns.simulate(plant, PAIR, 3.0, x0, flow="modal", max_jumps=count)
    args = (plant.A.tolist(), plant.B.tolist(), plant.C.tolist(), as_dicts([PAIR]), list(x0), 3.0)
    ref_times = [s["time"] for s in modal_reference_simulate(*args, max_spikes=count)["spikes"]]
    t = res.spikes.time
    assert len(t) == len(ref_times) == count
    pts = np.unique(np.concatenate([[t[0] / 2], (t[:-1] + t[1:]) / 2, t[:-1] + 1e-7, t[:-1] + 1e-6]))
    k = np.searchsorted(t, pts, side="right") - 1
    with mpmath.workdps(40):
        at = [mpmath.mpf(p) if i < 0 else mpmath.mpf(p) - mpmath.mpf(t[i]) + ref_times[i] for p, i in zip(pts, k)]
    ref = modal_reference_simulate(*args, max_spikes=count, timepts=at)["samples"]
    assert len(ref) == len(pts) == 3 * (count - 1) + 1
    s = res.sample(pts)
    x_ref = np.array([[float(a) for a in x] for _, x, _ in ref])
    xi_ref = np.array([[[float(a) for a in row] for row in xi] for _, _, xi in ref])
    # the first kick's fast transient is really sampled: from 1e-7 to 1e-6 after it, the -1e6
    # mode moves the state by more than 1e-3
    assert np.abs(x_ref[2] - x_ref[1]).max() > 1e-3
    err = np.abs(s.states.T - x_ref).max()
    assert err <= 1e-14, err
    assert np.abs(np.moveaxis(s.potentials, -1, 0) - xi_ref).max() <= 1e-15


def test_twin_pairs_fire_together_in_pair_order():
    """Identical pairs reach their thresholds at the same instant: they fire in it, in pair
    order, never at the same time in a later instant (found by the fuzzer on the modal path,
    where xi is formed from parts 3000x the threshold)."""
    plant = ns.Plant([[-1.0, -2.2499885557335775], [0.0, 0.0]], [[-1.0], [-1.0]], [[-1.0, 1.2813000686655984]])
    pairs = [ns.NeuronPair(alpha=1.0, mu=0.0, delta=0.1)] * 3
    xi0 = [[0.0, 0.0], [0.0, 0.018979171435111009], [0.0, 0.0]]
    for flow in ("modal", "taylor"):
        res = ns.simulate(plant, pairs, 3.7666729228656441, [4.9763485160601206, 0.0], initial_potentials=xi0,
                          max_jumps=2000, flow=flow)
        t, order = res.spikes.time, 2 * res.spikes.pair + res.spikes.neuron
        same = t[1:] == t[:-1]
        assert same.sum() > 100  # pairs 0 and 2 always fire together
        assert np.all(order[1:][same] > order[:-1][same]), flow


def test_stiff_plant_with_disturbance_and_noise_matches_the_grid_oracle():
    """The modes forced by a piecewise-linear disturbance (their series, the fast modes'
    particular solutions) and noise in the outputs, against reference.py's augmented flows."""
    plant = stiff(1e3)
    v = ns.PiecewiseLinear([0.0, 0.2, 0.4], [[0.5], [-0.8], [0.3]], after="zero")
    w = ns.PiecewiseLinear([0.0, 0.3], [[0.02], [-0.03]])
    x0 = 2.0 * np.ones(4)
    sim = ns.Simulator(plant, PAIR, 0.6, x0, disturbance=v, noise=w)
    assert sim.flow == "modal"
    res = ns.simulate(plant, PAIR, 0.6, x0, disturbance=v, noise=w, max_jumps=14)
    ref = reference_spikes(plant.A.tolist(), plant.B.tolist(), plant.C.tolist(), as_dicts([PAIR]), list(x0), 0.6,
                           max_spikes=14, E=plant.B.tolist(),
                           v=([0.0, 0.2, 0.4], [[0.5], [-0.8], [0.3]], "zero"), w=([0.0, 0.3], [[0.02], [-0.03]], "hold"))
    assert_same_spikes(res, ref, 1e-14)


def test_flow_argument_is_checked():
    plant = stiff(1e6)
    with pytest.raises(ValueError, match="flow must be one of"):
        ns.simulate(plant, PAIR, 1.0, np.ones(4), flow="fast")
    jordan = ns.Plant([[-1.0, 1.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    with pytest.raises(ValueError, match=r"flow='modal' refuses this plant \(defective\)"):
        ns.simulate(jordan, PAIR, 1.0, [1.0, 1.0], flow="modal")
    assert ns.Simulator(jordan, PAIR, 1.0, [1.0, 1.0]).flow == "taylor"
