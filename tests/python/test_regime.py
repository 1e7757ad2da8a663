"""A diverging or chattering run is reported as such, never with an 'ultimate bound' as if settled."""

import numpy as np

import neurospike as ns
from neurospike.cli import main

PAPER = ns.Plant([[1.0]], [[1.0]], [[1.0]])
OSC = ns.Plant([[0.3, 2.0], [-2.0, 0.3]], np.eye(2), np.eye(2))  # unstable oscillator, two pairs


def _weak_pairs(alpha):
    return [ns.NeuronPair(alpha, 0.5, 0.1, output=0, input=0), ns.NeuronPair(alpha, 0.5, 0.1, output=1, input=1)]


def test_paper_example_settles():
    res = ns.simulate(PAPER, [ns.NeuronPair(0.5, 0.5, 0.1)], t_final=20.0, initial_state=[20.0])
    assert res.regime.settled
    s = res.summary()
    assert s["regime"] == "settled" and not s["diverging"] and not s["chattering"]


def test_too_weak_kicks_diverge_and_say_so():
    # ||x||' >= 0.3 ||x|| while the kicks pull back at most 2 * 0.01 / 0.1 = 0.2 ||x||: proved
    res = ns.simulate(OSC, _weak_pairs(0.01), t_final=10.0, initial_state=[1.0, 0.0])
    assert res.termination == ns.Termination.DIVERGED and res.t_end == 0.0
    assert res.regime.diverging and res.summary()["regime"] == "diverging"
    # run on, the envelope of the run says the same
    res = ns.simulate(OSC, _weak_pairs(0.01), t_final=10.0, initial_state=[1.0, 0.0], stop_diverged=False)
    assert res.termination == ns.Termination.T_FINAL  # nothing stopped it ...
    assert res.regime.diverging and not res.regime.settled  # ... but its envelope rises
    assert res.summary()["regime"] == "diverging"
    # Strong enough kicks hold the same plant.
    held = ns.simulate(OSC, _weak_pairs(0.05), t_final=10.0, initial_state=[1.0, 0.0])
    assert held.regime.settled


def test_state_bound_counts_as_diverging():
    res = ns.simulate(OSC, _weak_pairs(0.01), t_final=10.0, initial_state=[1.0, 0.0], state_bound=5.0,
                      stop_diverged=False)
    assert res.termination == ns.Termination.STATE_BOUND
    assert res.regime.diverging and "state_bound" in res.regime.reason


def test_regime_survives_pickling():
    import pickle

    res = ns.simulate(OSC, _weak_pairs(0.01), t_final=10.0, initial_state=[1.0, 0.0], stop_diverged=False)
    again = pickle.loads(pickle.dumps(res))
    assert again.regime == res.regime


def test_cli_and_figure_flag_a_diverging_run(tmp_path, capsys):
    toml = tmp_path / "div.toml"
    toml.write_text("""t_final = 10.0
initial_state = [1.0, 0.0]
[plant]
A = [[0.3, 2.0], [-2.0, 0.3]]
B = [[1.0, 0.0], [0.0, 1.0]]
C = [[1.0, 0.0], [0.0, 1.0]]
[[pairs]]
alpha = 0.01
mu = 0.5
delta = 0.1
output = 0
input = 0
[[pairs]]
alpha = 0.01
mu = 0.5
delta = 0.1
output = 1
input = 1
""")
    rc = main(["run", str(toml), "--out", str(tmp_path / "div.rrd")])
    out, err = capsys.readouterr()
    assert rc == 4 and "DIVERGED at t = 0" in out and "diverged" in err  # stopped at once
    rc = main(["run", str(toml), "--out", str(tmp_path / "div.rrd"), "--no-stop-diverged"])
    out, err = capsys.readouterr()
    assert rc == 0  # run on to t_final: the run ended as asked, though it diverges
    assert "DIVERGING" in out and "no bound: not settled" in out
    assert "per pair" in out
    res = ns.simulate(OSC, _weak_pairs(0.01), t_final=10.0, initial_state=[1.0, 0.0], stop_diverged=False)
    fig = ns.plot_run(res)
    titles = [ax.get_title() for ax in fig.axes]
    assert any("not settled" in t for t in titles)
    assert "DIVERGING" in fig._suptitle.get_text()
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_reprs_are_short_and_html_shows_the_summary():
    res = ns.simulate(PAPER, [ns.NeuronPair(0.5, 0.5, 0.1)], t_final=20.0, initial_state=[20.0])
    r = repr(res)
    assert "\n" not in r and len(r) < 120 and "84 spikes" in r
    a = repr(res.hybrid_arc())
    assert "\n" not in a and "170 points" in a and "[" not in a.split("t in")[0]
    h = res._repr_html_()
    assert h.startswith("<table>") and "ultimate_bound" in h and "settled" in h
