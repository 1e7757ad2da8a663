"""ns.save / ns.load: a run written to .npz and read back equals the original bit for bit."""

import json

import numpy as np
import pytest

import neurospike as ns


def _runs():
    paper = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), [ns.NeuronPair(0.5, 0.5, 0.1)], t_final=20.0,
                        initial_state=[20.0])
    A = [[0.5, 0.0, 0.0, 0.1], [1.0, -0.5, 3.0, 0.0], [0.0, -3.0, -0.5, 0.0], [0.0, 0.0, 0.2, 0.3]]
    B = [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 1.0]]
    C = [[1.0, 0.4, 0.0, 0.0], [0.0, 0.0, 0.4, 1.0]]
    pairs = [ns.NeuronPair((0.2, 0.3), (0.5, 0.4), 0.05, output=0, input=0),
             ns.NeuronPair(0.2, 0.5, 0.05, output=1, input=1)]
    mimo = ns.simulate(ns.Plant(A, B, C), pairs, t_final=3.0, initial_state=[2.0, 0.0, 0.0, -1.0])
    w = ns.PiecewiseLinear.uniform_random(t_final=5.0, step=0.01, amplitude=0.05, seed=3)
    v = ns.PiecewiseLinear([0.0, 2.0, 4.0], [0.0, 0.3, -0.1])
    noisy = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), [ns.NeuronPair(0.5, 0.5, 0.1)], t_final=5.0,
                        initial_state=[3.0], disturbance=v, noise=w)
    metrics_only = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), [ns.NeuronPair(0.5, 0.5, 0.1)], t_final=20.0,
                               initial_state=[20.0], record_events=False)
    return {"paper": paper, "mimo": mimo, "noisy": noisy, "metrics_only": metrics_only}


@pytest.mark.parametrize("name", ["paper", "mimo", "noisy", "metrics_only"])
def test_round_trip_is_exact(tmp_path, name):
    res = _runs()[name]
    path = tmp_path / f"{name}.npz"
    ns.save(res, path)
    back = ns.load(path)
    for attr in ("time", "pair", "neuron", "jump", "state_before", "state_after", "potentials_before", "input"):
        np.testing.assert_array_equal(getattr(back.spikes, attr), getattr(res.spikes, attr))
    for attr in ("initial_state", "final_state", "initial_potentials", "final_potentials"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(res, attr))
    assert back.termination == res.termination and back.t_end == res.t_end and back.t_final == res.t_final
    assert dict(back.metrics) == dict(res.metrics)
    assert back.pairs == res.pairs
    # every figure, the metrics-only run's too (from the engine's metrics); NaN is "no data"
    a_sum, b_sum = back.summary(), res.summary()
    assert a_sum.keys() == b_sum.keys()
    for k in a_sum:
        assert a_sum[k] == b_sum[k] or (a_sum[k] != a_sum[k] and b_sum[k] != b_sum[k]), k
    assert b_sum["spikes"] == int(res.metrics["spikes"]) > 0
    if res.recorded:
        t = np.linspace(0.0, res.t_end, 301)
        a, b = res.sample(t), back.sample(t)
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_array_equal(a.potentials, b.potentials)
        np.testing.assert_array_equal(a.outputs, b.outputs)
    else:
        assert not back.recorded


def test_file_is_plain_numpy_with_a_documented_header(tmp_path):
    res = _runs()["paper"]
    ns.save(res, tmp_path / "run.bin")  # any name: no extension is added
    with np.load(tmp_path / "run.bin", allow_pickle=False) as f:
        header = json.loads(str(f["header"]))
        assert header["format"] == "neurospike-run" and header["version"] == 1
        assert f["spike_time"].shape == (84,)


def test_bad_files_are_refused(tmp_path):
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a neurospike run"):
        ns.load(tmp_path / "other.npz")
    np.savez(tmp_path / "future.npz", header=np.array(json.dumps({"format": "neurospike-run", "version": 99})))
    with pytest.raises(ValueError, match="version 99"):
        ns.load(tmp_path / "future.npz")
    with pytest.raises(TypeError):
        ns.save("not a result", tmp_path / "x.npz")


def test_cli_run_saves_the_run(tmp_path, capsys):
    from neurospike.cli import main

    path = tmp_path / "paper.npz"
    assert main(["run", "paper", "--save", str(path), "--out", str(tmp_path / "paper.rrd"), "--no-progress"]) == 0
    capsys.readouterr()
    back = ns.load(path)
    direct = _runs()["paper"]
    np.testing.assert_array_equal(back.spikes.time, direct.spikes.time)
