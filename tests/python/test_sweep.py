"""Parameter sweeps and Monte Carlo runs (neurospike.sweep), their heat map and the ``sweep`` command."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from conftest import need_module

import neurospike as ns
import importlib

sweep_mod = importlib.import_module("neurospike.sweep")  # the module; ns.sweep is the function
from neurospike import theory
from neurospike.sweep import SweepBase, parameter_names, row_arguments, sweep

PLANT = ns.Plant([[1.0]], [[1.0]], [[1.0]])
PAPER = SweepBase(PLANT, ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[20.0], t_final=20.0)
NOISY = SweepBase(PLANT, ns.NeuronPair((0.3, 0.5), (0.2, 0.5), (0.1, 0.2)), initial_state=[2.0], t_final=5.0,
                  noise={"step": 0.01, "amplitude": 0.1}, disturbance={"step": 0.01, "amplitude": 0.1})
TWO = SweepBase(ns.Plant([[0.0, 1.0], [2.0, -1.0]], [[0.0], [1.0]], [[1.0, 1.0]]), ns.NeuronPair(0.5, 0.5, 0.05),
                initial_state=[1.0, -0.5], t_final=5.0)


def _simulate_metrics(kw) -> dict:
    res = ns.simulate(**kw, record_events=False)
    return dict(res.metrics, termination=res.termination.name, t_end=res.t_end, final=np.asarray(res.final_state))


def _check_row(row, m) -> None:
    assert row["termination"] == m["termination"]
    assert int(row["spikes"]) == m["spikes"]
    assert row["t_end"] == m["t_end"]
    assert row["min_isi"] == m["min_isi"]
    assert row["min_isi_window"] == m["min_isi_window"]
    assert row["ultimate_bound"] == m["max_abs_x_window"]
    assert row["max_abs_y_window"] == m["max_abs_y_window"]
    np.testing.assert_array_equal([row[f"x_final_{i}"] for i in range(m["final"].size)], m["final"])


# ----------------------------------------------------------------------------------------------- grid
def test_grid_is_the_cartesian_product_in_order():
    grid = {"delta": [0.05, 0.1], "alpha": [0.5, 1.0, 2.0], "mu": 0.5}
    df = sweep(PAPER, grid)
    expected = list(itertools.product([0.05, 0.1], [0.5, 1.0, 2.0], [0.5]))
    assert list(df.columns[:3]) == ["delta", "alpha", "mu"]
    assert [tuple(r) for r in df[["delta", "alpha", "mu"]].to_numpy()] == expected
    assert list(df.index) == list(range(6))
    assert df.columns[3] == "spikes"
    assert {"termination", "ultimate_bound", "x_final_0", "error", "theorem_holds", "diverged"} <= set(df.columns)
    assert (df["termination"] == "T_FINAL").all()
    assert df["error"].isna().all()


def test_rows_equal_individual_simulate_runs():
    grid = {"delta": [0.05, 0.2], "alpha": [0.5, 1.0], "x0": [20.0, -3.0]}
    df = sweep(PAPER, grid, workers=2)
    for r in (0, 3, 5, 7):
        row = df.iloc[r]
        pair = ns.NeuronPair(alpha=row["alpha"], mu=0.5, delta=row["delta"])
        m = _simulate_metrics(dict(plant=PLANT, pairs=pair, t_final=20.0, initial_state=[row["x0"]],
                                   max_jumps=10**6, state_bound=1e150))
        _check_row(row, m)


def test_per_neuron_per_pair_and_matrix_names():
    df = sweep(TWO, [{"alpha1": 0.4, "pair0.delta2": 0.08, "A[1,0]": 1.5, "x0_1": 0.25, "t_final": 4.0}])
    row = df.iloc[0]
    plant = ns.Plant([[0.0, 1.0], [1.5, -1.0]], [[0.0], [1.0]], [[1.0, 1.0]])
    m = _simulate_metrics(dict(plant=plant, pairs=ns.NeuronPair((0.4, 0.5), 0.5, (0.05, 0.08)), t_final=4.0,
                               initial_state=[1.0, 0.25], max_jumps=10**6, state_bound=1e150))
    _check_row(row, m)
    assert np.isnan(row["rho_min"]) and pd.isna(row["theorem_holds"])  # two states: no Theorem 1
    # the more specific name wins, whatever the order of the columns
    a = sweep(PAPER, [{"alpha1": 0.3, "alpha": 0.7}]).iloc[0]
    b = sweep(PAPER, [{"alpha": 0.7, "alpha1": 0.3}]).iloc[0]
    m = _simulate_metrics(row_arguments(PAPER, {"alpha": 0.7, "alpha1": 0.3}))
    assert row_arguments(PAPER, {"alpha": 0.7, "alpha1": 0.3})["pairs"][0].alpha == (0.3, 0.7)
    _check_row(a, m)
    _check_row(b, m)
    c = sweep(PAPER, {"a": [0.5]}).iloc[0]
    _check_row(c, _simulate_metrics(dict(plant=ns.Plant([[0.5]], [[1.0]], [[1.0]]), pairs=ns.NeuronPair(0.5, 0.5, 0.1),
                                        t_final=20.0, initial_state=[20.0], max_jumps=10**6, state_bound=1e150)))


# ----------------------------------------------------------------------------------------------- Monte Carlo
def test_monte_carlo_rows_with_seeds():
    rows = [{"seed": s, "x0": x} for s, x in [(0, 2.0), (1, 2.0), (0, 2.0), (2, -1.0)]]
    df = sweep(NOISY, rows)
    assert list(df["seed"]) == [0, 1, 0, 2]
    assert df["theorem_holds"].isna().all()  # noise: outside Theorem 1
    # the same seed gives the same run, another seed another one
    assert df.iloc[0]["spikes"] == df.iloc[2]["spikes"] and df.iloc[0]["min_isi"] == df.iloc[2]["min_isi"]
    assert df.iloc[0]["min_isi"] != df.iloc[1]["min_isi"]
    for r in (0, 1, 3):
        _check_row(df.iloc[r], _simulate_metrics(row_arguments(NOISY, rows[r])))
    # the documented seeding, built by hand
    PL = ns.PiecewiseLinear
    kw = dict(plant=PLANT, pairs=NOISY.pairs, t_final=5.0, initial_state=[-1.0], max_jumps=10**6, state_bound=1e150,
              disturbance=PL.uniform_random(5.0, 0.01, 0.1, seed=[2, 0]),
              noise=PL.uniform_random(5.0, 0.01, 0.1, seed=[2, 1]))
    _check_row(df.iloc[3], _simulate_metrics(kw))
    # a DataFrame grid is the same as the list of dicts, and keeps its index
    frame = pd.DataFrame(rows, index=[10, 11, 12, 13])
    d2 = sweep(NOISY, frame)
    assert list(d2.index) == [10, 11, 12, 13]
    pd.testing.assert_frame_equal(d2.reset_index(drop=True), df)
    # a row without a name takes the base's value
    d3 = sweep(NOISY, [{"seed": 0}, {"seed": 0, "x0": 2.0}, {"seed": 0, "x0": 1.0}])
    assert d3["x0"].tolist() == [2.0, 2.0, 1.0] and d3.iloc[0]["min_isi"] == d3.iloc[1]["min_isi"]


def test_noise_amplitude_and_keep_events_and_progress():
    calls = []
    df = sweep(NOISY, {"noise.amplitude": [0.0, 0.2], "seed": [3]}, keep_events=[1],
               progress=lambda d, t: calls.append((d, t)))
    assert calls and calls[-1] == (2, 2)
    kw = row_arguments(NOISY, {"noise.amplitude": 0.2, "seed": 3})
    res = ns.simulate(**kw)
    ev = df.attrs["events"][1]
    np.testing.assert_array_equal(ev["time"], res.spikes.time)
    np.testing.assert_array_equal(ev["neuron"], res.spikes.neuron)
    assert list(df.attrs["events"]) == [1]


# ----------------------------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "grid, match",
    [
        ({"deltaa": [0.1]}, r"unknown sweep parameter 'deltaa'.*valid names.*delta"),
        ({"pair1.alpha": [0.1]}, "unknown sweep parameter 'pair1.alpha'"),
        ({"seed": [1]}, "unknown sweep parameter 'seed'"),  # no random signal to seed
        ({}, "empty"),
        ([], "empty"),
        ({"delta": []}, "empty"),
        (pd.DataFrame({"delta": []}), "empty"),
        ({"delta": [0.1, float("nan")]}, "not finite"),
        ([{"x0": math.inf}], "not finite"),
        ({"delta": ["0.1"]}, "real number"),
        ({"delta": [True]}, "real number"),
        ([{"delta": 0.1}, {"window_start": 2.0}], "row 0 has no 'window_start'"),
        ([{"delta": 0.1}, {"alhpa": 0.2}], "unknown sweep parameter 'alhpa'"),
        ("delta", "grid must be"),
    ],
)
def test_bad_grids_fail_before_any_run(grid, match, monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a run was started")

    monkeypatch.setattr(sweep_mod.columns, "run_task", boom)
    with pytest.raises(ValueError, match=match):
        sweep(PAPER, grid)


def test_names_depend_on_the_base():
    names = parameter_names(PAPER)
    assert {"alpha", "delta2", "x0", "x0_0", "a", "b", "c", "A[0,0]", "t_final"} <= set(names)
    assert "seed" not in names and "seed" in parameter_names(NOISY)
    with pytest.raises(ValueError, match="unknown sweep parameter 'a'"):
        sweep(TWO, {"a": [1.0]})
    with pytest.raises(ValueError, match="unknown sweep parameter 'x0_2'"):
        sweep(TWO, {"x0_2": [1.0]})
    with pytest.raises(ValueError, match="seed"):
        sweep(NOISY, {"seed": [1.5]})
    with pytest.raises(ValueError, match="workers"):
        sweep(PAPER, {"delta": [0.1]}, workers=-1)
    with pytest.raises(ValueError, match="keep_events"):
        sweep(PAPER, {"delta": [0.1]}, keep_events=[1])


def test_a_failing_row_gets_an_error_and_the_others_run():
    df = sweep(PAPER, {"delta": [0.1, -0.1, 0.2], "t_final": [20.0, -1.0]})
    assert len(df) == 6
    bad_delta = df["delta"] < 0
    assert df.loc[bad_delta, "error"].str.contains("delta for neuron 1 must be > 0").all()
    bad_t = (df["t_final"] < 0) & ~bad_delta
    assert df.loc[bad_t, "error"].str.contains("t_final").all()
    good = ~bad_delta & ~bad_t
    assert good.sum() == 2 and df.loc[good, "error"].isna().all()
    assert (df.loc[~good, "termination"] == "ERROR").all() and df.loc[~good, "spikes"].isna().all()
    assert df.loc[~good, "ultimate_bound"].isna().all() and df.loc[~good, "theorem_holds"].isna().all()
    for r in np.flatnonzero(good.to_numpy()):
        row = df.iloc[r]
        _check_row(row, _simulate_metrics(row_arguments(PAPER, {"delta": row["delta"], "t_final": 20.0})))


def test_diverging_runs_are_flagged():
    base = SweepBase(PLANT, ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[20.0], t_final=20.0, state_bound=1e4)
    df = sweep(base, {"delta": [0.1, 5.0]})
    assert list(df["diverged"]) == [False, True]
    assert df.loc[1, "termination"] == "DIVERGED"  # a = 1 against kicks of at most 0.5 / 5 per unit of |x|
    assert df.loc[1, "t_end"] == 0.0 and df.loc[1, "spikes"] == 0
    assert np.isnan(df.loc[1, "ultimate_bound"])  # stopped before its window [10, 20]


# ----------------------------------------------------------------------------------------------- theorem
def test_theorem_columns_for_the_paper_case():
    df = sweep(PAPER, {"x0": [20.0, 0.3]})
    g = theory.guarantee_for(PLANT, ns.NeuronPair(0.5, 0.5, 0.1), x0=20.0)
    row = df.iloc[0]
    assert row["rho_min"] == pytest.approx(0.3) and row["rho"] == pytest.approx(0.3)
    assert row["delta_bound"] == pytest.approx(0.1) and row["delta_max"] == pytest.approx(1 / 3)
    assert row["psi"] == pytest.approx(0.5 * 1.3 / (0.3 * 2.3))
    for col, attr in [("psi", "psi"), ("region", "region"), ("guaranteed_bound", "ultimate_bound"), ("tau", "tau")]:
        assert row[col] == getattr(g, attr)
    assert row["guaranteed_bound"] == 1.0
    assert not row["theorem_holds"]  # x0 = 20 lies outside the region of attraction (see theory)
    assert df.iloc[1]["theorem_holds"]  # x0 = 0.3 inside
    assert row["ultimate_bound"] <= row["guaranteed_bound"]
    # a fixed rho
    d2 = sweep(PAPER, {"delta": [0.1, 0.3]}, rho=0.5)
    assert d2["rho"].tolist() == [0.5, 0.5]
    assert d2.iloc[0]["delta_bound"] == pytest.approx(0.5 * 0.5 / 1.5)
    assert d2.iloc[1]["delta_bound"] < 0.3 and not d2.iloc[1]["theorem_holds"]
    # no admissible rho; a stable plant; an asymmetric pair
    d3 = sweep(PAPER, [{"delta": 0.5, "a": 1.0}, {"delta": 0.1, "a": -1.0}, {"delta": 0.1, "a": 1.0}])
    assert d3.iloc[0]["rho_min"] == pytest.approx(1.5) and np.isnan(d3.iloc[0]["rho"])
    assert d3.iloc[0]["theorem_holds"] == False  # noqa: E712 (a pandas boolean, not NA)
    assert np.isnan(d3.iloc[1]["rho_min"]) and pd.isna(d3.iloc[1]["theorem_holds"])
    d4 = sweep(PAPER, {"delta1": [0.2]})
    assert pd.isna(d4.iloc[0]["theorem_holds"]) and np.isnan(d4.iloc[0]["psi"])


def test_scenario_base():
    from neurospike.scenarios import load_scenario

    sc = load_scenario("paper")
    df = sweep(sc, {"delta": [0.1]})
    m = _simulate_metrics(dict(plant=sc.plant, pairs=sc.pairs, t_final=20.0, initial_state=[20.0],
                               window_start=10.0, max_jumps=sc.max_jumps, state_bound=sc.state_bound))
    _check_row(df.iloc[0], m)


# ----------------------------------------------------------------------------------------------- dask
# distributed warns (UserWarning) when its scratch directory takes over 1 s to create: harmless on a loaded machine
@pytest.mark.filterwarnings("ignore:Creating scratch directories is taking a surprisingly long time:UserWarning")
def test_dask_local_cluster_equals_threads():
    distributed = need_module("distributed")
    grid = {"delta": [0.05, 0.1, -1.0, 0.2], "x0": [1.0, 20.0, -3.0]}
    rows = [{"seed": s, "x0": 2.0} for s in range(5)]
    local = sweep(PAPER, grid, workers=2)
    local_mc = sweep(NOISY, rows)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as client:
            remote = sweep(PAPER, grid, client=client, chunk_size=5)
            remote_mc = sweep(NOISY, rows, client=client, chunk_size=2, keep_events=[3])
        by_address = sweep(PAPER, grid, client=cluster.scheduler_address)  # connects, then disconnects
    pd.testing.assert_frame_equal(remote, local)
    pd.testing.assert_frame_equal(by_address, local)
    pd.testing.assert_frame_equal(remote_mc, local_mc)
    assert set(remote_mc.attrs["events"]) == {3}
    assert remote.loc[remote["delta"] < 0, "error"].notna().all()


# ----------------------------------------------------------------------------------------------- picture
def test_plot_sweep_map(tmp_path):
    from neurospike.viz.sweep_map import plot_sweep_map

    base = SweepBase(PLANT, ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[20.0], t_final=10.0, max_jumps=2000)
    df = sweep(base, {"delta": np.geomspace(0.01, 2.0, 6), "alpha": [0.25, 0.5, 1.0]})
    out = tmp_path / "map.png"
    fig = plot_sweep_map(df, "delta", "alpha", "ultimate_bound", out)
    assert out.stat().st_size > 10_000
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("ρ → 1" in s for s in labels) and any("ρ = 0.5" in s for s in labels)
    assert any("diverged" in s for s in labels)
    fig2 = plot_sweep_map(df, "alpha", "delta", "spikes", theorem=False)
    assert not any("ρ" in t.get_text() for leg in fig2.legends for t in leg.get_texts())
    with pytest.raises(ValueError, match="no column"):
        plot_sweep_map(df, "delta", "mu", "spikes")


# ----------------------------------------------------------------------------------------------- CLI
SWEEP_TOML = """
[base]
t_final = 10.0
initial_state = [20.0]
[base.plant]
A = 1.0
B = 1.0
C = 1.0
[[base.pairs]]
alpha = 0.5
mu = 0.5
delta = 0.1

[grid]
delta = { start = 0.05, stop = 0.8, num = 4, log = true }
alpha = [0.5, 1.0]

[sweep]
max_jumps = 5000

[plot]
metric = "ultimate_bound"
"""

MC_TOML = """
base = "paper"
[[rows]]
x0 = 1.0
[[rows]]
x0 = 5.0
delta = -0.1
"""


def test_cli_sweep_end_to_end(tmp_path, capsys, monkeypatch):
    from neurospike import cli
    from neurospike.cli.sweep import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(SWEEP_TOML)
    assert main(["s.toml", "--out", "r.parquet", "--plot", "map.png", "--workers", "2"]) == 0
    df = pd.read_parquet(tmp_path / "r.parquet")
    assert len(df) == 8 and list(df.columns[:2]) == ["delta", "alpha"]
    np.testing.assert_allclose(df["delta"].unique(), np.geomspace(0.05, 0.8, 4))
    assert (tmp_path / "map.png").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "8 in" in out and "r.parquet" in out
    # the same through the main CLI, as CSV
    assert cli.main(["sweep", "s.toml", "--out", "r.csv", "--no-progress", "--json"]) == 0
    csv = pd.read_csv(tmp_path / "r.csv")
    np.testing.assert_array_equal(csv["spikes"].to_numpy(), df["spikes"].to_numpy())
    # Monte Carlo rows on a built-in base; one row fails, the other is kept
    (tmp_path / "mc.toml").write_text(MC_TOML)
    capsys.readouterr()
    assert main(["mc.toml", "--out", "mc.csv"]) == 0
    mc = pd.read_csv(tmp_path / "mc.csv")
    assert mc["termination"].tolist() == ["T_FINAL", "ERROR"]
    assert "delta" in mc.loc[1, "error"]


@pytest.mark.parametrize(
    "text, args, match",
    [
        (SWEEP_TOML, ["--out", "r.txt"], ".parquet or .csv"),
        (SWEEP_TOML, ["--plot", "m.png", "--x", "mu"], "'mu' is not swept"),
        (SWEEP_TOML.replace("alpha = [0.5, 1.0]", "alfa = [0.5]"), [], "unknown sweep parameter 'alfa'"),
        (SWEEP_TOML.replace("num = 4", "num = 0"), [], "must be > 0"),
        (SWEEP_TOML + "\n[[rows]]\nx0 = 1.0\n", [], "exactly one of"),
        ("[grid]\ndelta = [0.1]\n", [], "missing \\[base\\]"),
        ("base = 'nope'\n[grid]\ndelta = [0.1]\n", [], "nope"),
        ("base = 'paper'\n[grid\n", [], "invalid TOML"),
        ("base = 'paper'\n[grid]\ndelta = [0.1, nan]\n", [], "finite"),
    ],
)
def test_cli_sweep_errors(tmp_path, capsys, monkeypatch, text, args, match):
    from neurospike.cli.sweep import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(text)
    assert main(["s.toml", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("neurospike sweep: error:")
    assert __import__("re").search(match, err), err


def test_sweep_map_resists_outliers_and_ticks_the_swept_values():
    import pandas as pd

    from neurospike.viz.sweep_map import plot_sweep_map

    xs = np.geomspace(0.01, 0.5, 8)
    ys = np.geomspace(0.1, 2.0, 6)
    X, Y = np.meshgrid(xs, ys)
    Z = 1.0 + 0.1 * X + Y  # values in [1, 3.1] ...
    Z[0, 0] = 1e4  # ... but for one outlying cell
    df = pd.DataFrame({"delta": X.ravel(), "alpha": Y.ravel(), "spikes": Z.ravel()})
    fig = plot_sweep_map(df, "delta", "alpha", "spikes", theorem=False, log=False)
    ax = fig.axes[0]
    mesh = ax.collections[0]
    assert mesh.norm.vmax < 10.0  # the colours span the bulk of the cells, not the outlier
    assert fig.axes[1].get_ylabel()  # the colour bar ...
    assert mesh.colorbar.extend == "max"  # ... with an arrow for the cells beyond it
    np.testing.assert_allclose(ax.get_xticks(), xs)  # log axes: ticks at the swept values
    np.testing.assert_allclose(ax.get_yticks(), ys)
