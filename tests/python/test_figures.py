"""One record of a run's figures (``neurospike.arc.figures``): ``summary()``, ``neurospike run``,
``theory.empirical`` and a sweep's table show one value under each name, NaN for "no data",
and the ultimate bound is the sup of the exact arc over the window."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import neurospike as ns
from neurospike import arc
from neurospike.cli import main
from neurospike.sweep import SweepBase, sweep

# A damped oscillator whose state turns between events: the window's sup is not at a jump side.
PLANT = ns.Plant([[-0.2, 1.0], [-1.0, -0.2]], [[0.0], [1.0]], [[1.0, 0.0]])
PAIR = ns.NeuronPair(alpha=0.3, mu=0.5, delta=0.1)
TOML = """
name = "osc"
t_final = 20.0
initial_state = [2.0, 0.0]
{extra}
[plant]
A = [[-0.2, 1.0], [-1.0, -0.2]]
B = [[0.0], [1.0]]
C = [[1.0, 0.0]]

[[pairs]]
alpha = 0.3
mu = 0.5
delta = 0.1
"""


def _four(tmp_path, capsys, max_jumps=None):
    """The figures of one run from summary(), the CLI's --json, theory.empirical and the sweep."""
    kw = {} if max_jumps is None else {"max_jumps": max_jumps}
    res = ns.simulate(PLANT, PAIR, 20.0, [2.0, 0.0], **kw)
    toml = tmp_path / "osc.toml"
    toml.write_text(TOML.format(extra="" if max_jumps is None else f"max_jumps = {max_jumps}"))
    assert main(["run", str(toml), "--json", "--out", str(tmp_path / "osc.rrd")]) == 0
    cli = json.loads(capsys.readouterr().out)
    emp = ns.theory.empirical(res)
    row = sweep(SweepBase(PLANT, PAIR, [2.0, 0.0], t_final=20.0, **kw), {"x0_0": [2.0]}).iloc[0]
    return res, res.summary(), cli, emp, row


def test_one_value_per_name_everywhere(tmp_path, capsys):
    res, s, cli, emp, row = _four(tmp_path, capsys)
    assert s["termination"] == cli["termination"] == row["termination"] == "T_FINAL"
    assert s["spikes"] == cli["spikes"] == emp.n_spikes == row["spikes"] == 63
    for name in ("ultimate_bound", "min_isi", "min_isi_window"):
        values = {s[name], cli[name], getattr(emp, name), float(row[name])}
        assert len(values) == 1, (name, values)
    assert s["window_start"] == cli["window_start"] == emp.steady_from == 10.0
    # the same run without its event log: the engine's own figures, the same values
    bare = ns.simulate(PLANT, PAIR, 20.0, [2.0, 0.0], record_events=False).summary()
    for name in ("ultimate_bound", "min_isi", "min_isi_window", "spikes", "termination"):
        assert bare[name] == s[name], name


def test_no_data_is_nan_everywhere(tmp_path, capsys):
    # stopped by max_jumps before its window [10, 20]: no steady-state figure anywhere
    res, s, cli, emp, row = _four(tmp_path, capsys, max_jumps=5)
    assert res.termination == ns.Termination.MAX_JUMPS and res.t_end < 10.0
    for name in ("ultimate_bound", "min_isi_window"):
        assert math.isnan(s[name]) and math.isnan(getattr(emp, name)) and math.isnan(row[name]), name
        assert cli[name] is None, name  # JSON has no NaN: null
    assert s["min_isi"] == cli["min_isi"] == emp.min_isi == row["min_isi"] > 0
    # a single spike: no inter-spike time at all, NaN (the engine's inf is not shown)
    one = ns.simulate(PLANT, PAIR, 20.0, [2.0, 0.0], max_jumps=1)
    bare = ns.simulate(PLANT, PAIR, 20.0, [2.0, 0.0], max_jumps=1, record_events=False)
    assert math.isinf(bare.metrics["min_isi"])
    for r in (one, bare):
        assert math.isnan(r.summary()["min_isi"]) and math.isnan(ns.theory.empirical(r).min_isi)


def test_ultimate_bound_is_the_sup_of_the_exact_arc():
    res = ns.simulate(PLANT, PAIR, 20.0, [2.0, 0.0])
    ub = res.summary()["ultimate_bound"]
    # dense exact samples never exceed it and come within their spacing's quadratic error
    t = np.linspace(10.0, 20.0, 400001)
    dense = float(np.abs(res.sample(t).states).max())
    assert dense <= ub <= dense * (1 + 1e-9)
    # the jump sides and step ends alone (what the engine kept before) are well below it
    _, _, states = arc.jump_sides(res)
    time = arc.jump_sides(res)[0]
    sides = float(np.abs(states[:, time >= 10.0]).max())
    assert sides < ub * (1 - 1e-3)
    # a window of the caller's own, computed from the record, is the same figure
    assert arc.ultimate_bound(res, (10.0, 20.0)).max() == pytest.approx(ub, rel=1e-13)


def test_max_state_is_the_engines_sup_over_the_whole_run():
    # x1' = -x1, x2' = 10 x1 - 2 x2 from (1, 0), too weak to spike: x2 = 10 (e^-t - e^-2t)
    # peaks at 2.5 at t = ln 2, inside a step and before the window [5, 8].
    plant = ns.Plant([[-1.0, 0.0], [10.0, -2.0]], [[0.0], [1.0]], [[0.0, 1.0]])
    pair = ns.NeuronPair(alpha=0.3, mu=0.5, delta=100.0)
    res = ns.simulate(plant, pair, 8.0, [1.0, 0.0], window_start=5.0)
    bare = ns.simulate(plant, pair, 8.0, [1.0, 0.0], window_start=5.0, record_events=False)
    assert len(res.spikes) == 0
    for r in (res, bare):
        assert r.metrics["max_abs_x"] == pytest.approx(2.5, abs=4e-15)
        assert r.summary()["max_state"] == r.metrics["max_abs_x"]
        assert ns.theory.empirical(r).max_state == r.metrics["max_abs_x"]
    # the engine's window is its own: the whole run's figure does not leak into it
    assert res.metrics["max_abs_x_window"] < 0.1
    # a run whose metrics predate max_abs_x (a file saved before it was kept) falls back to the
    # sampler over the event log, which finds the same turning point
    from neurospike.engine import metrics_from_state

    old = metrics_from_state(tuple(res.metrics.__getstate__())[:7])
    assert math.isnan(old["max_abs_x"])
    assert arc.figures(dataclasses.replace(res, metrics=old)).max_state == pytest.approx(2.5, abs=1e-13)
