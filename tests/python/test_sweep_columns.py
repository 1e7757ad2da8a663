"""The sweep's column path (rows to the engine as arrays), its Parquet stream, Ctrl-C and Dask faults."""

from __future__ import annotations

import os
import pickle
import signal
import threading

import numpy as np
import pandas as pd
import pytest
from conftest import need_module

import importlib

import neurospike as ns
from neurospike import theory
from neurospike.sweep import SweepBase, SweepOutput, row_arguments, sweep

sweep_mod = importlib.import_module("neurospike.sweep")
PLANT = ns.Plant([[1.0]], [[1.0]], [[1.0]])
PAPER = SweepBase(PLANT, ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[20.0], t_final=20.0)
NOISY = SweepBase(PLANT, ns.NeuronPair((0.3, 0.5), (0.2, 0.5), (0.1, 0.2)), initial_state=[2.0], t_final=5.0,
                  noise={"step": 0.01, "amplitude": 0.1}, disturbance={"step": 0.02, "amplitude": 0.05})
TWO = SweepBase(ns.Plant([[0.0, 1.0], [2.0, -1.0]], [[0.0], [1.0]], [[1.0, 1.0]]),
                [ns.NeuronPair(0.5, 0.5, 0.05), ns.NeuronPair(0.3, 0.1, 0.1)], initial_state=[1.0, -0.5],
                t_final=3.0, noise={"step": 0.05, "amplitude": 0.02, "after": "zero"})


def _general(monkeypatch, base, grid, **kw):
    monkeypatch.setenv("NEUROSPIKE_SWEEP_PATH", "general")
    try:
        return sweep(base, grid, **kw)
    finally:
        monkeypatch.delenv("NEUROSPIKE_SWEEP_PATH")


@pytest.mark.parametrize("base, grid", [
    (PAPER, {"delta": [0.05, 0.1, -0.1], "alpha": [0.3, 0.5], "a": [1.0, 2.0], "t_final": [20.0, -1.0]}),
    (NOISY, [{"seed": s, "x0": x, "noise.amplitude": amp, "disturbance.step": st, "mu2": 0.3}
             for s, x, amp, st in [(0, 2.0, 0.1, 0.02), (1, -1.0, 0.0, 0.01), (2**40, 0.5, 0.2, 0.05),
                                   (3, 1.0, 0.1, -0.01)]]),
    (TWO, {"seed": [0, 7], "A[0,1]": [1.0, 1.5], "pair1.delta2": [0.1, 0.2], "x0_1": [-0.5, 0.5],
           "C[0,1]": [1.0, 0.5]}),
])
def test_the_column_path_equals_the_general_path_bit_for_bit(monkeypatch, base, grid):
    fast = sweep(base, grid, workers=2, keep_events=[1])
    slow = _general(monkeypatch, base, grid, workers=2, keep_events=[1])
    err_fast, err_slow = fast.pop("error"), slow.pop("error")
    pd.testing.assert_frame_equal(fast, slow)
    assert (err_fast.isna() == err_slow.isna()).all()
    np.testing.assert_array_equal(fast.attrs["events"][1]["time"], slow.attrs["events"][1]["time"])


def test_the_engine_draws_the_noise_numpy_draws():
    # the C++ generator against numpy's: a run with the signal built in Python gives the same numbers
    grid = [{"seed": s, "x0": 2.0} for s in (0, 1, 2**32 + 5, 123456789012)]
    df = sweep(NOISY, grid)
    for r, params in enumerate(grid):
        res = ns.simulate(**row_arguments(NOISY, params), record_events=False)
        assert int(df["spikes"][r]) == res.metrics["spikes"]
        assert df["x_final_0"][r] == res.final_state[0]
        assert df["ultimate_bound"][r] == res.metrics["max_abs_x_window"]


def test_theorem_columns_equal_guarantee():
    rng = np.random.default_rng(5)
    grid = pd.DataFrame({"delta": rng.uniform(0.01, 1.0, 60), "alpha": rng.uniform(0.1, 1.0, 60),
                         "mu": rng.uniform(0, 1, 60), "x0": rng.uniform(-2, 2, 60), "b": rng.uniform(0.5, 2, 60),
                         "a": rng.choice([1.0, -1.0, 0.5], 60), "t_final": 0.5})
    for rho in (None, 0.6):
        df = sweep(PAPER, grid, rho=rho)
        for r in range(len(df)):
            p = grid.iloc[r]
            row = df.iloc[r]
            if p.a <= 0:
                assert pd.isna(row.theorem_holds) and np.isnan(row.psi)
                continue
            rr = theory.best_rho(p.a, p.alpha, p.mu, p.delta, p.b, 1.0) if rho is None else rho
            assert row.rho_min == pytest.approx(p.delta * (p.mu + p.a) / (p.b * p.alpha), rel=1e-15)
            if rr is None:
                assert row.theorem_holds is False or row.theorem_holds == False  # noqa: E712
                assert np.isnan(row.rho) and np.isnan(row.psi)
                continue
            g = theory.guarantee(p.a, p.alpha, p.mu, p.delta, rr, b=p.b, c=1.0, x0=p.x0)
            for col, v in (("rho", g.rho), ("delta_bound", g.delta_bound), ("psi", g.psi), ("region", g.region),
                           ("guaranteed_bound", g.ultimate_bound), ("tau", g.tau), ("rho_min", g.rho_min)):
                assert row[col] == pytest.approx(v, rel=1e-14, abs=0), col
            assert bool(row.theorem_holds) == g.holds


def test_out_streams_parquet_equal_to_the_table(tmp_path):
    need_module("pyarrow")
    grid = {"delta": np.linspace(0.05, 0.2, 7), "x0": [1.0, -3.0, 20.0]}
    df = sweep(PAPER, grid)
    res = sweep(PAPER, grid, out=tmp_path / "s.parquet", chunk_size=4)
    assert isinstance(res, SweepOutput) and res.rows == res.rows_written == 21 and not res.interrupted
    assert res.terminations == {"T_FINAL": 21} and pickle.loads(pickle.dumps(res)) == res
    back = pd.read_parquet(tmp_path / "s.parquet")
    assert back["row"].tolist() == list(range(21))
    back = back.drop(columns="row")
    for c in df.columns:
        if c == "error":
            assert back[c].isna().all()
        else:
            np.testing.assert_array_equal(back[c].to_numpy(dtype=float), df[c].to_numpy(dtype=float), err_msg=c) \
                if df[c].dtype.kind in "fiu" else None
    assert (back["termination"] == df["termination"]).all()


def test_ctrl_c_keeps_every_finished_row_on_disk(tmp_path):
    need_module("pyarrow")
    R = 6000
    grid = {"x0": np.linspace(1.0, 20.0, R)}
    fired = []

    def progress(done, total):
        if done >= 1000 and not fired:  # as Ctrl-C would: SIGINT to this process, mid-chunk
            fired.append(done)
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt) as stop:  # as simulate: raised once the finished rows are written
        sweep(PAPER, grid, out=tmp_path / "c.parquet", chunk_size=2000, progress=progress, workers=1)
    res = stop.value.result
    assert res.interrupted and 500 <= res.rows_written < R
    back = pd.read_parquet(tmp_path / "c.parquet")
    assert len(back) == res.rows_written and (back["termination"] == "T_FINAL").all()
    full = sweep(PAPER, {"x0": grid["x0"][back["row"].to_numpy()]})
    np.testing.assert_array_equal(back["spikes"].to_numpy(), full["spikes"].to_numpy())
    np.testing.assert_array_equal(back["x_final_0"].to_numpy(), full["x_final_0"].to_numpy())


def test_a_bad_row_gets_its_error_and_a_diverging_row_its_own_cause():
    base = SweepBase(PLANT, ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[1.0], t_final=20.0, state_bound=1e6)
    df = sweep(base, [{"a": 1.0}, {"a": 1.0, "delta": 0.0}, {"a": 3.0, "x0": 50.0, "alpha": 0.01, "delta": 100.0}, {"a": 1.0, "mu": -1.0}])
    assert df["error"].isna().tolist() == [True, False, True, False]
    assert "delta for neuron 1 must be > 0" in df["error"][1] and "mu for neuron 1 must be >= 0" in df["error"][3]
    # a = 3 against kicks of at most 0.01 / 100 per unit of |x|: proved diverging at once
    assert df["termination"].tolist() == ["T_FINAL", "ERROR", "DIVERGED", "ERROR"]
    assert bool(df["diverged"][2]) and not bool(df["diverged"][0])
    alone = sweep(base, [{"a": 1.0}])
    assert int(alone["spikes"][0]) == int(df["spikes"][0]) and alone["x_final_0"][0] == df["x_final_0"][0]


def test_results_pickle():
    df = sweep(NOISY, [{"seed": s} for s in range(3)])
    back = pickle.loads(pickle.dumps(df))
    pd.testing.assert_frame_equal(back, df)


def test_a_killed_dask_worker_loses_no_rows():
    distributed = need_module("distributed")
    grid = {"x0": np.linspace(1.0, 20.0, 12_000)}
    local = sweep(PAPER, grid, workers=1)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
            killed = []

            def progress(done, total):
                if not killed:  # the first chunk is back: the other worker is busy with its own
                    killed.append(pids[0])
                    os.kill(pids[0], signal.SIGKILL)

            remote = sweep(PAPER, grid, client=client, chunk_size=1000, progress=progress)
    assert killed
    assert remote["error"].isna().all()
    pd.testing.assert_frame_equal(remote, local)


def test_cli_runs_per_second_counts_the_runs_not_the_set_up(tmp_path, capsys, monkeypatch):
    """runs/s is runs over the sweep's own clock of the runs (``run_elapsed``), not over the
    CLI's wall time (TOML, grid, cluster start): the sweep's clock is replaced by a known value."""
    import dataclasses
    import json

    import neurospike.cli.sweep as cli_sweep

    real = cli_sweep.sweep
    clock = 0.125

    def timed(*args, **kwargs):
        res = real(*args, **kwargs)
        if dataclasses.is_dataclass(res):  # streamed to Parquet: a SweepOutput
            return dataclasses.replace(res, run_elapsed=clock)
        res.attrs["run_elapsed"] = clock
        return res

    monkeypatch.setattr(cli_sweep, "sweep", timed)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text('base = "paper"\n[grid]\ndelta = [0.05, 0.1]\nalpha = [0.5, 1.0]\n')
    for out in ("r.parquet", "r.csv"):
        capsys.readouterr()
        assert cli_sweep.main(["s.toml", "--out", out, "--json", "--no-progress", "--local-cluster", "1"]
                              if out == "r.csv" else ["s.toml", "--out", out, "--json", "--no-progress"]) == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary["runs"] == 4
        assert summary["elapsed_s"] == clock and summary["runs_per_s"] == 4 / clock, summary
