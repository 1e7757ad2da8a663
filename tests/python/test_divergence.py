"""DIVERGED: a run whose state provably outgrows what its kicks can pull back stops at once;
a run the kicks can hold is never stopped; a user who wants the long run can have it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import neurospike as ns
from neurospike.cli import main
from neurospike.scenarios import builtin_scenarios, load_scenario

# x' = 3x against kicks that pull |x| back at a rate of at most alpha / delta = 0.5 per unit of
# |x|: it used to grind to 1e7 spikes (21.7 s and 1.9 GB from Python, 2 min 15 s in the CLI).
DIVERGING = dict(plant=ns.Plant([[3.0]], [[1.0]], [[1.0]]), pairs=ns.NeuronPair(alpha=0.05, mu=0.5, delta=0.1),
                 t_final=50.0, initial_state=[20.0])
TOML = """
name = "grind"
t_final = 50.0
initial_state = [20.0]
[plant]
A = 3.0
B = 1.0
C = 1.0
[[pairs]]
alpha = 0.05
mu = 0.5
delta = 0.1
"""
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_a_diverging_run_stops_at_once_with_diverged():
    res = ns.simulate(**DIVERGING)
    assert res.termination == ns.Termination.DIVERGED
    assert len(res.spikes) == 0 and res.metrics["spikes"] == 0 and res.t_end == 0.0
    assert res.regime.diverging and res.summary()["regime"] == "diverging"
    # the same from the incremental simulator, and as the sweep's row
    sim = ns.Simulator(**DIVERGING)
    assert sim.advance_to(50.0) == ns.Termination.DIVERGED and sim.jumps == 0 and sim.steps == 0
    row = ns.sweep(ns.SweepBase(**DIVERGING), {"x0": [20.0]}).iloc[0]
    assert row["termination"] == "DIVERGED" and row["spikes"] == 0 and bool(row["diverged"])


def test_the_long_run_is_there_for_who_asks():
    res = ns.simulate(**DIVERGING, stop_diverged=False, max_jumps=5000, record_events=False)
    assert res.termination == ns.Termination.MAX_JUMPS and res.metrics["spikes"] == 5000
    assert abs(res.final_state[0]) > 20.0  # it never came back
    with pytest.raises(ValueError, match="stop_diverged must be True or False"):
        ns.simulate(**DIVERGING, stop_diverged="no")


def test_the_cli_exits_4_on_a_diverged_run(tmp_path, capsys):
    toml = tmp_path / "grind.toml"
    toml.write_text(TOML)
    rc = main(["run", str(toml), "--json", "--no-progress", "--out", str(tmp_path / "grind.rrd")])
    out, err = capsys.readouterr()
    assert rc == 4 and "diverged (DIVERGED at t = 0 s)" in err
    s = json.loads(out)
    assert s["termination"] == "DIVERGED" and s["spikes"] == 0
    rc = main(["run", str(toml), "--json", "--no-progress", "--out", str(tmp_path / "grind.rrd"), "--max-jumps",
               "300", "--no-stop-diverged"])
    out, _ = capsys.readouterr()
    assert rc == 0 and json.loads(out)["spikes"] == 300  # ran on to max_jumps, as asked


def test_the_paper_run_is_never_stopped():
    res = load_scenario("paper").simulate()
    assert res.termination == ns.Termination.T_FINAL and len(res.spikes) == 84
    assert res.summary()["ultimate_bound"] == pytest.approx(0.374554, abs=5e-7)


@pytest.mark.parametrize("name", sorted(builtin_scenarios()) + sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_no_example_scenario_is_stopped(name):
    sc = load_scenario(str(EXAMPLES / name) if name.endswith(".toml") else name)
    res = sc.simulate(record_events=False)
    assert res.termination == ns.Termination.T_FINAL, res.termination
    assert np.isfinite(res.final_state).all()
