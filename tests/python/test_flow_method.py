"""The flow method as part of a run's record: every result, flow record, saved file, batch and
sweep outcome says which method the run took; sampling uses that method instead of choosing
again; a forced method that refuses a plant says why."""

import os
import sys

import numpy as np
import pytest

import neurospike as ns
import neurospike_cpp as cpp
from neurospike.engine import run_batch
from neurospike.sweep import SweepBase, sweep

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference_modal import reference_simulate  # noqa: E402

PAIR = ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.05)


def stiff():
    """Eigenvalues 1, -1e3, -1e6 in rotated coordinates: "auto" takes the modal flow."""
    rng = np.random.default_rng(3)
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = q * np.sign(np.diag(r))
    B = rng.standard_normal((3, 1))
    B /= np.linalg.norm(B)
    return ns.Plant(Q @ np.diag([1.0, -1e3, -1e6]) @ Q.T, B, B.T)


def actuated_double_integrator(pole=-1e3):
    """x1' = x2, x2' = x3, x3' = pole (x3 - u): a Jordan block, which no eigenvector basis has."""
    A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, pole]]
    return ns.Plant(A, [[0.0], [0.0], [-pole]], [[1.0, 0.0, 0.0]])


X0 = np.array([1.0, -0.5, 0.25])


@pytest.mark.parametrize("flow, taken", [("auto", "modal"), ("taylor", "taylor"), ("modal", "modal")])
def test_every_record_carries_the_method_taken(flow, taken):
    sim = ns.Simulator(stiff(), PAIR, 0.5, X0, flow=flow)
    sim.advance_to(0.5)
    res = sim.result()
    one = ns.simulate(stiff(), PAIR, 0.5, X0, flow=flow)
    metrics_only = ns.simulate(stiff(), PAIR, 0.5, X0, flow=flow, record_events=False)
    assert sim.flow == res.flow == res.flow_record.flow == one.flow == one.flow_record.flow == taken
    assert metrics_only.flow == taken and metrics_only.flow_record is None
    assert len(res.spikes) >= 3


def test_save_and_load_keep_the_method_and_the_samples(tmp_path):
    res = ns.simulate(stiff(), PAIR, 0.5, X0, flow="taylor")
    ns.save(res, tmp_path / "run.npz")
    back = ns.load(tmp_path / "run.npz")
    assert back.flow == back.flow_record.flow == "taylor"
    t = np.linspace(0.0, res.t_end, 41)
    a, b = res.sample(t), back.sample(t)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.potentials, b.potentials)


def test_sampling_takes_the_run_s_method_not_a_new_choice():
    # "auto" would take the modal flow for this plant; a run forced onto the Taylor flow is
    # sampled by the Taylor flow, and the two flows round differently on a stiff plant.
    res = ns.simulate(stiff(), PAIR, 0.5, X0, flow="taylor")
    rec = res.flow_record
    t = np.linspace(0.0, res.t_end, 41)
    s = res.sample(t)
    by = {m: cpp.sample_arc(rec.system, rec.segment_times, rec._z, rec.output_signs, res.t_end, t, flow=m)
          for m in (cpp.FlowMethod.TAYLOR, cpp.FlowMethod.MODAL)}
    assert np.array_equal(s.states, by[cpp.FlowMethod.TAYLOR]["states"].T)
    assert not np.array_equal(by[cpp.FlowMethod.TAYLOR]["states"], by[cpp.FlowMethod.MODAL]["states"])
    with pytest.raises(ValueError, match="not 'auto'"):
        cpp.sample_arc(rec.system, rec.segment_times, rec._z, rec.output_signs, res.t_end, t,
                       flow=cpp.FlowMethod.AUTO)


def near_defective(seed=6):
    """Eigenvalues -1 and -1 - 5e-4 with eigenvectors 5e-4 apart (cond(V) ~ 1e4, inside the
    modal gate) and an actuator at -1e3: the modal flow is exact to about cond(V) ulps only,
    where the Taylor and block flows are exact to a few, and "auto" takes the block flow."""
    rng = np.random.default_rng(seed)
    d = 5e-4 * rng.uniform(0.5, 2)
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    V = q @ np.array([[1.0, np.cos(d), 0.3], [0.0, np.sin(d), 0.2], [0.0, 0.0, 1.0]])
    A = V @ np.diag([-1.0, -1.0 - 5e-4, -1e3]) @ np.linalg.inv(V)
    B, C = rng.standard_normal((3, 1)), rng.standard_normal((1, 3))
    return ns.Plant(A, B, C if (C @ B)[0, 0] > 0 else -C), rng.standard_normal(3)


def test_samples_of_a_forced_taylor_run_are_the_taylor_flow_s():
    # Sampled on the modal flow, this run's potentials read up to 2e-12 delta above their
    # threshold just before the spikes; on its own flow they read the threshold the oracle
    # gives there, to rounding.
    plant, x0 = near_defective()
    pair = ns.NeuronPair(alpha=0.3, mu=0.2, delta=0.04)
    assert ns.Simulator(plant, pair, 1.0, x0).flow == "block"
    res = ns.simulate(plant, pair, 4.0, x0, flow="taylor", max_jumps=6)
    ref = reference_simulate(plant.A.tolist(), plant.B.tolist(), plant.C.tolist(),
                             [dict(alpha=0.3, mu=0.2, delta=0.04, output=0, input=0)], x0.tolist(), 4.0,
                             max_spikes=6)["spikes"]
    assert len(res.spikes) == len(ref) == 6
    assert np.max(np.abs(res.spikes.time - np.array([float(s["time"]) for s in ref]))) <= 1e-13
    before = np.nextafter(res.spikes.time, -np.inf)
    xi = res.sample(before).potentials[0]  # (2, spikes)
    fired = xi[res.spikes.neuron - 1, np.arange(len(ref))]
    oracle = np.array([float(s["potentials_before"][0][s["neuron"] - 1]) for s in ref])
    assert np.max(np.abs(fired - oracle)) <= 64 * np.finfo(float).eps * 0.04
    assert xi.max() <= 0.04 * (1 + 64 * np.finfo(float).eps)


def test_a_refused_method_says_why():
    plant = actuated_double_integrator()
    with pytest.raises(ValueError, match=r"flow='modal' refuses this plant \((defective|ill-conditioned)\)"):
        ns.simulate(plant, PAIR, 1.0, X0, flow="modal")
    sim = ns.Simulator(plant, PAIR, 1.0, X0)
    assert sim.flow == "block"  # "auto" takes the block flow, and says why not the modal one
    assert sim.flow_declined.startswith(("defective", "ill-conditioned")) and "Jordan block" in sim.flow_declined
    assert ns.Simulator(stiff(), PAIR, 1.0, X0).flow_declined == ""
    assert ns.Simulator(stiff(), PAIR, 1.0, X0, flow="taylor").flow_declined == ""


def test_batch_runs_take_the_flow_argument_and_report_their_method():
    plants = [stiff(), actuated_double_integrator()]
    systems = [ns.engine.build_system(p, [PAIR]) for p in plants]
    kw = dict(initial_potentials=None, t_final=np.full(2, 0.3), max_jumps=50, state_bound=1e9,
              window_start=np.zeros(2), workers=1, keep_events=[], progress=None)
    auto = run_batch(systems, np.vstack([X0, X0]), **kw)
    assert list(ns.engine.flow_names(auto.flow)) == ["modal", "block"]
    taylor = run_batch(systems, np.vstack([X0, X0]), flow="taylor", **kw)
    assert list(ns.engine.flow_names(taylor.flow)) == ["taylor", "taylor"]
    # the same spikes in fewer steps: the actuator pole is an exponential term on the block path
    assert auto[1].metrics.spikes == taylor[1].metrics.spikes and auto[1].steps < taylor[1].steps
    modal = run_batch(systems, np.vstack([X0, X0]), flow="modal", **kw)
    assert modal[0].flow == cpp.FlowMethod.MODAL and modal.error[0] is None
    assert modal[1].flow == cpp.FlowMethod.AUTO and "refuses this plant" in modal.error[1]
    with pytest.raises(ValueError, match="flow must be one of"):
        run_batch(systems, np.vstack([X0, X0]), flow="fast", **kw)


@pytest.mark.parametrize("path", ["columns", "general"])
def test_sweeps_take_the_flow_argument_and_report_their_method(path, monkeypatch):
    if path == "general":
        monkeypatch.setenv("NEUROSPIKE_SWEEP_PATH", "general")
    # A[0, 1] = 0 leaves 0 a double eigenvalue with two eigenvectors (diagonalisable, a fast
    # actuator: "auto" takes the modal flow); A[0, 1] = 1 makes it a Jordan block, for which
    # "auto" takes the block flow.
    base = SweepBase(actuated_double_integrator(), PAIR, X0, 0.3, max_jumps=50)
    grid = {"A[0,1]": [0.0, 1.0]}
    assert list(sweep(base, grid)["flow"]) == ["modal", "block"]
    assert list(sweep(base, grid, flow="taylor")["flow"]) == ["taylor", "taylor"]
    forced = ns.sweep(base, grid, flow="modal")
    assert list(forced["flow"]) == ["modal", ""]
    assert forced["error"].isna().tolist() == [True, False] and "refuses this plant" in forced["error"][1]
    assert list(sweep(base, grid, flow="block")["flow"]) == ["block", "block"]
    with pytest.raises(ValueError, match="flow must be one of"):
        sweep(base, grid, flow="fast")
