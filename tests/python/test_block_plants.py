"""The engine on plants outside the well-conditioned diagonalisable class -- Jordan blocks
(the double integrator behind a fast actuator), clusters of close eigenvalues, widely spread
fast modes -- against the block oracle (reference_block.py, checked against closed forms and
the other oracles in test_reference_block.py).

Each case is held to the bar every plant must reach: spike times within 1e-12 x t_final of
the oracle, the same neurons in the same order, sampled potentials within 1e-12 x t_final x
delta of the oracle's and never above their threshold. A flow that cannot reach the bar on a plant must
refuse it with a clear error. Costs are counted in steps, never timed."""

import math
import os
import sys

import numpy as np
import pytest

import neurospike as ns

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference_block import reference_simulate as block_simulate  # noqa: E402

PAIR = ns.NeuronPair(alpha=0.1, mu=0.5, delta=0.005)
NEAR_PAIR = ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.04)


def double_integrator(pole):
    """Position, velocity, actuator state: a Jordan block at 0 behind an actuator pole at
    -pole (unit DC gain); the output mixes position and velocity (a PD-like loop)."""
    A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -pole]]
    return ns.Plant(A, [[0.0], [0.0], [pole]], [[1.0, 1.0, 0.0]])


def double_integrator_fast_pair(a=1e4, w=3e4):
    """The double integrator behind a lightly damped fast actuator, poles -a +- i w (unit DC
    gain): a Jordan block beside a fast complex pair."""
    A = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, -a, w], [0.0, 0.0, -w, -a]]
    return ns.Plant(A, [[0.0], [0.0], [0.0], [(a * a + w * w) / w]], [[1.0, 1.0, 0.0, 0.0]])


def double_integrator_double_pole(pole):
    """The double integrator behind a double actuator pole at -pole (unit DC gain): a Jordan
    block at 0 beside a fast Jordan block."""
    A = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, -pole, pole], [0.0, 0.0, 0.0, -pole]]
    return ns.Plant(A, [[0.0], [0.0], [0.0], [pole]], [[1.0, 1.0, 0.0, 0.0]])


def double_integrator_repeated_pole(pole, k):
    """The double integrator behind k equal actuator poles at -pole in series (unit DC gain):
    a Jordan block at 0 beside a fast k x k one."""
    n = 2 + k
    A = np.zeros((n, n))
    A[0, 1] = A[1, 2] = 1.0
    for j in range(k):
        A[2 + j, 2 + j] = -pole
        if j + 1 < k:
            A[2 + j, 3 + j] = pole
    B = np.zeros((n, 1))
    B[-1, 0] = pole
    C = np.zeros((1, n))
    C[0, :2] = 1.0
    return ns.Plant(A, B, C)


def double_integrator_close_poles(pole, sep):
    """The double integrator behind two actuator poles -pole and -pole (1 + sep) in series:
    with pole sep <= 0.1 a fast 2x2 cluster (its eigenvectors about sep from parallel; the
    oracle's clusters are 0.1 wide) whose eigenvalues differ, so its closed form has cosh and sinh terms beyond the Jordan block's
    1 + N t."""
    A = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, -pole, pole], [0.0, 0.0, 0.0, -pole * (1 + sep)]]
    return ns.Plant(A, [[0.0], [0.0], [0.0], [pole * (1 + sep)]], [[1.0, 1.0, 0.0, 0.0]])


def near_defective(sep):
    """Eigenvalues -1 and -1 - sep of a triangular A: cond(V) about 2 / sep."""
    return ns.Plant([[-1.0, 1.0], [0.0, -1.0 - sep]], [[0.0], [1.0]], [[1.0, 0.0]])


def spring_chain(pole):
    """Two unit masses, unit springs (wall-m1-m2), force on m1 through an actuator pole."""
    A = [[0.0, 1.0, 0.0, 0.0, 0.0],
         [-2.0, 0.0, 1.0, 0.0, 1.0],
         [0.0, 0.0, 0.0, 1.0, 0.0],
         [1.0, 0.0, -1.0, 0.0, 0.0],
         [0.0, 0.0, 0.0, 0.0, -pole]]
    return ns.Plant(A, [[0.0], [0.0], [0.0], [0.0], [pole]], [[1.0, 1.0, 0.0, 0.0, 0.0]])


def spread_modes(seed=1):
    """Eigenvalues 1, -1, -1e5, -1e7 in random orthogonal coordinates, collocated B, C."""
    rng = np.random.default_rng(seed)
    q, r = np.linalg.qr(rng.standard_normal((4, 4)))
    Q = q * np.sign(np.diag(r))
    B = rng.standard_normal((4, 1))
    B /= np.linalg.norm(B)
    return ns.Plant(Q @ np.diag([1.0, -1.0, -1e5, -1e7]) @ Q.T, B, B.T)


def as_dicts(pair):
    return [dict(alpha=tuple(pair.alpha), mu=tuple(pair.mu), delta=tuple(pair.delta),
                 output=pair.output, input=pair.input)]


def oracle(plant, pair, x0, t_final, count, timepts=()):
    return block_simulate(plant.A.tolist(), plant.B.tolist(), plant.C.tolist(), as_dicts(pair),
                          [float(a) for a in x0], t_final, max_spikes=count, timepts=timepts)


def spike_time_error(res, ref):
    """Worst spike-time error, after checking that the same neurons fire in the same order."""
    spikes = ref["spikes"]
    assert len(res.spikes) == len(spikes) > 0
    assert [(int(p), int(l)) for p, l in zip(res.spikes.pair, res.spikes.neuron)] == \
        [(s["pair"], s["neuron"]) for s in spikes]
    return float(np.abs(res.spikes.time - np.array([float(s["time"]) for s in spikes])).max())


def sample_times(res, per_gap=8):
    """Times inside every inter-spike interval, and just before each spike (where a potential
    is closest to its threshold)."""
    t = np.concatenate([[0.0], res.spikes.time, [res.t_end]])
    pts = [np.linspace(a, b, per_gap + 2)[1:-1] for a, b in zip(t[:-1], t[1:]) if b > a]
    pts.append(np.nextafter(res.spikes.time[res.spikes.time > 0], -np.inf))
    return np.unique(np.concatenate(pts))


def overshoot(res, pair, times):
    """Worst excess of a sampled potential over its threshold, in units of delta."""
    s = res.sample(times)
    delta = np.asarray(pair.delta, float)
    return float(((s.potentials - delta[None, :, None]) / delta[None, :, None]).max())


# the rounding of delta: a few ulps of the threshold
ROUNDING = 8 * np.finfo(float).eps

CASES = {
    # name: (plant, pair, x0, t_final, flow, count)
    "double_integrator_1e3": (double_integrator(1e3), PAIR, [1.0, 0.0, 0.0], 1.0, "auto", None),
    "double_integrator_1e4": (double_integrator(1e4), PAIR, [1.0, 0.0, 0.0], 1.0, "auto", None),
    # the Taylor path needs about 1e5 steps per spike here: 6 spikes are enough
    "double_integrator_1e6": (double_integrator(1e6), PAIR, [1.0, 0.0, 0.0], 1.0, "auto", 6),
    "double_integrator_fast_pair": (double_integrator_fast_pair(), PAIR, [1.0, 0.0, 0.0, 0.0], 1.0, "auto", 10),
    "double_pole_1e5": (double_integrator_double_pole(1e5), PAIR, [1.0, 0.0, 0.0, 0.0], 1.0, "auto", 10),
    "double_pole_1e6": (double_integrator_double_pole(1e6), PAIR, [1.0, 0.0, 0.0, 0.0], 1.0, "auto", 10),
    "triple_pole_1e5": (double_integrator_repeated_pole(1e5, 3), PAIR, [1.0, 0.0, 0.0, 0.0, 0.0], 1.0, "auto", 10),
    "quadruple_pole_1e4": (double_integrator_repeated_pole(1e4, 4), PAIR, [1.0] + [0.0] * 5, 1.0, "auto", 10),
    "close_poles_1e5": (double_integrator_close_poles(1e5, 1e-6), PAIR, [1.0, 0.0, 0.0, 0.0], 1.0, "auto", 10),
    "close_poles_1e6": (double_integrator_close_poles(1e6, 5e-8), PAIR, [1.0, 0.0, 0.0, 0.0], 1.0, "auto", 10),
    "near_defective_3e-4_taylor": (near_defective(3e-4), NEAR_PAIR, [2.0, 1.0], 6.0, "taylor", None),
    "near_defective_5e-4_taylor": (near_defective(5e-4), NEAR_PAIR, [2.0, 1.0], 6.0, "taylor", None),
    "near_defective_3e-4_auto": (near_defective(3e-4), NEAR_PAIR, [2.0, 1.0], 6.0, "auto", None),
    "near_defective_5e-4_auto": (near_defective(5e-4), NEAR_PAIR, [2.0, 1.0], 6.0, "auto", None),
    "near_defective_3e-4_block": (near_defective(3e-4), NEAR_PAIR, [2.0, 1.0], 6.0, "block", None),
    "near_defective_5e-4_block": (near_defective(5e-4), NEAR_PAIR, [2.0, 1.0], 6.0, "block", None),
    "spring_chain_1e6": (spring_chain(1e6), PAIR, [1.0, 0.0, 0.5, 0.0, 0.0], 2.0, "auto", None),
    "spring_chain_1e6_block": (spring_chain(1e6), PAIR, [1.0, 0.0, 0.5, 0.0, 0.0], 2.0, "block", None),
    "spread_1e5_1e7_modal": (spread_modes(), PAIR, [2.0] * 4, 4.0, "modal", 20),
    "spread_1e5_1e7_taylor": (spread_modes(), PAIR, [2.0] * 4, 4.0, "taylor", 20),
    "spread_1e5_1e7_block": (spread_modes(), PAIR, [2.0] * 4, 4.0, "block", 20),
}

def _limit(count):
    return {} if count is None else dict(max_jumps=count)


def _run(name):
    plant, pair, x0, t_final, flow, count = CASES[name]
    res = ns.simulate(plant, pair, t_final, x0, flow=flow, **_limit(count))
    return res, pair, x0, t_final


@pytest.mark.parametrize("name", CASES)
def test_spike_times_match_the_block_oracle(name):
    res, pair, x0, t_final = _run(name)
    assert len(res.spikes) >= 6
    ref = oracle(CASES[name][0], pair, x0, t_final, len(res.spikes))
    assert spike_time_error(res, ref) <= 1e-12 * t_final


@pytest.mark.parametrize("name", CASES)
def test_sampled_potentials_never_exceed_their_threshold(name):
    res, pair, _, _ = _run(name)
    assert len(res.spikes) >= 6
    assert overshoot(res, pair, sample_times(res)) <= ROUNDING


@pytest.mark.parametrize("name", CASES)
def test_sampled_potentials_match_the_block_oracle(name):
    """Between events and just before each spike, sampled potentials are the oracle's to
    1e-12 x t_final x delta, the spike times' bar: the sampler's own propagation is exact,
    whatever bounds it to the threshold (forced Taylor on the spread plant: 1.1e-12 x delta,
    every other case 3e-14 or less)."""
    res, pair, x0, t_final = _run(name)
    # Inside the inter-spike intervals, and 1e-9 x t_final before each spike: close to the
    # threshold, and far enough from the jump that both runs are on the same side of it.
    spikes = res.spikes.time
    edges = np.concatenate([[0.0], spikes])
    times = np.concatenate([np.linspace(a, b, 4)[1:-1] for a, b in zip(edges[:-1], edges[1:]) if b > a]
                           + [spikes[np.diff(edges) > 2e-9 * t_final] - 1e-9 * t_final])
    times = np.unique(times[times > 0])
    ref = oracle(CASES[name][0], pair, x0, t_final, len(res.spikes), timepts=[float(t) for t in times])
    assert len(ref["samples"]) == len(times)
    xi_ref = np.array([[float(v) for v in np.ravel(xi)] for _, _, xi in ref["samples"]])
    xi = res.sample(times).potentials.reshape(-1, len(times)).T
    delta = np.asarray(pair.delta, float).ravel()  # one pair: xi's columns are its two neurons
    assert float((np.abs(xi - xi_ref) / delta).max()) <= 1e-12 * t_final


def test_the_flows_taken():
    """What each case exercises: the defective plants cannot take the modal path and take the
    block path, the near-defective pairs are refused by the modal flow (their eigenvalues are
    close: the modal basis resolves them to cond(V) ulps only), the spring chain is
    diagonalisable."""
    flows = {name: ns.Simulator(plant, pair, t_final, x0, flow=flow)
             for name, (plant, pair, x0, t_final, flow, _) in CASES.items()}
    for sep in (3e-4, 5e-4):
        with pytest.raises(ValueError, match="close eigenvalues"):
            ns.Simulator(near_defective(sep), NEAR_PAIR, 6.0, [2.0, 1.0], flow="modal")
        assert flows[f"near_defective_{sep:.0e}_auto".replace("e-0", "e-")].flow != "modal"
    # below the gate (cond(V) 2e2: the pair is exact on the modal path) it is kept
    assert ns.Simulator(near_defective(1e-2), NEAR_PAIR, 6.0, [2.0, 1.0], flow="modal").flow == "modal"
    for p in ("1e3", "1e4", "1e6"):
        sim = flows[f"double_integrator_{p}"]
        assert sim.flow == "block"
        assert sim.flow_declined.startswith(("defective", "ill-conditioned")), sim.flow_declined
    assert flows["double_integrator_fast_pair"].flow == "block"
    for name in ("double_pole_1e5", "double_pole_1e6", "triple_pole_1e5", "quadruple_pole_1e4",
                 "close_poles_1e5", "close_poles_1e6"):
        assert flows[name].flow == "block", name
    assert flows["spring_chain_1e6"].flow == "modal"
    assert all(flows[name].flow == "block" for name in CASES if name.endswith("_block"))
    with pytest.raises(ValueError, match="defective"):
        ns.simulate(double_integrator(1e3), PAIR, 1.0, [1.0, 0.0, 0.0], flow="modal")


def _steps_per_spike(name):
    plant, pair, x0, t_final, flow, count = CASES[name]
    sim = ns.Simulator(plant, pair, t_final, x0, flow=flow, **_limit(count))
    sim.advance_to(t_final)
    assert sim.jumps >= 6
    return sim.steps / sim.jumps


def test_double_integrator_costs_what_a_diagonalisable_plant_costs():
    # On the Taylor path the step follows the actuator pole: 72, 716 and 9,294 steps per spike
    # at -1e3, -1e4, -1e6; on the block path the fast pole is an exponential term.
    chain = _steps_per_spike("spring_chain_1e6")
    costs = [_steps_per_spike(f"double_integrator_{p}") for p in ("1e3", "1e4", "1e6")]
    assert max(costs) <= 3 * min(costs)
    assert max(costs) <= 3 * max(chain, 1.0)


def test_fast_jordan_blocks_cost_what_a_fast_pole_costs():
    # A fast double, triple or quadruple pole, or two fast poles 0.1 and 0.05 apart, is a
    # cluster carried in closed form, e^{lambda t} times a polynomial, at the step of the slow
    # blocks: about as many steps per spike as behind one fast pole (about 2.4). Folded once
    # decayed instead, the double pole took 54 and 57 steps per spike at -1e5 and -1e6 (the
    # short steps of some 45 time constants after each kick).
    single = max(_steps_per_spike(f"double_integrator_{p}") for p in ("1e3", "1e4", "1e6"))
    for name in ("double_pole_1e5", "double_pole_1e6", "triple_pole_1e5", "quadruple_pole_1e4",
                 "close_poles_1e5", "close_poles_1e6"):
        assert _steps_per_spike(name) <= 1.5 * single, name
