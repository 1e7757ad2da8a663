"""ns.plot_run on plants from 2 to 256 states: renders without a warning (pytest's filterwarnings =
error turns matplotlib's "layout not applied" into a failure), with the structure of its layout."""

from __future__ import annotations

import numpy as np
import pytest

import neurospike as ns
from neurospike.viz.figure_large import MAX_LINES


def modal_plant(n: int, m: int):
    """n/2 lightly damped modes, m collocated force/velocity pairs of channels, two neuron pairs per
    input (watching different outputs): several pairs kick one input."""
    rng = np.random.default_rng(n)
    modes = n // 2
    w = 2 * np.pi * np.linspace(0.5, 20.0, modes)
    A = np.block([[np.zeros((modes, modes)), np.eye(modes)], [-np.diag(w ** 2), -np.diag(0.02 * w)]])
    phi = rng.uniform(-1.0, 1.0, (modes, m))
    B = np.vstack([np.zeros((modes, m)), phi])
    names = [f"q{i}" for i in range(modes)] + [f"dq{i}" for i in range(modes)]
    plant = ns.Plant(A, B, B.T, states=names, outputs=[f"v{i}" for i in range(m)])
    pairs = [ns.NeuronPair(alpha=0.05, mu=0.0, delta=0.01, output=(k + j) % m, input=k) for k in range(m)
             for j in range(2 if m > 1 else 1)]
    return plant, pairs, np.concatenate([np.zeros(modes), phi[:, 0]])


def legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    return [] if leg is None else [t.get_text() for t in leg.get_texts()]


@pytest.mark.parametrize("n, m", [(2, 1), (20, 2), (40, 3), (256, 4)])
def test_plot_run_is_readable_at_any_size(tmp_path, n, m):
    plant, pairs, x0 = modal_plant(n, m)
    res = ns.simulate(plant, pairs, t_final=2.0, initial_state=x0)
    assert len(res.spikes) > 0
    png = tmp_path / f"modal_{n}.png"
    fig = ns.plot_run(res, png, states=[0, n // 2] if n > MAX_LINES else None)
    assert png.stat().st_size > 10_000
    if n <= MAX_LINES:  # the paper's figure: x and u, each with its zoom; one legend entry per state
        assert len(fig.axes) == 4
        assert legend_texts(fig.axes[0]) == ["q0", "dq0"]
        return
    ax_y, ax_x, ax_s = fig.axes[:3]
    assert len(fig.axes) == 6  # outputs, states, spikes per pair; each with its zoom
    assert legend_texts(ax_y) == [f"v{i}" for i in range(m)]
    assert legend_texts(ax_x) == [f"max_i |x_i| ({n} states)", "q0", "dq0"]
    assert legend_texts(ax_s) == ["neuron 1 (−α)", "neuron 2 (+α)"]
    assert all(len(legend_texts(ax)) <= MAX_LINES for ax in fig.axes)
    # one raster row per pair: the two pairs on input 0 are apart
    rows = {round(float(y)) for line in ax_s.get_lines() for y in line.get_ydata()}
    assert rows == set(np.unique(res.spikes.pair).tolist())
    assert ax_s.get_ylim() == pytest.approx((-0.6, len(pairs) - 0.4))


def test_many_outputs_are_drawn_as_their_norm():
    n = 40
    plant, pairs, x0 = modal_plant(n, 1)
    C = np.eye(n)[: MAX_LINES + 2]  # more outputs than a legend can tell apart
    res = ns.simulate(ns.Plant(plant.A, plant.B, C), [ns.NeuronPair(0.05, 0.0, 0.01, output=0, input=0)],
                      t_final=1.0, initial_state=x0)
    fig = ns.plot_run(res)
    assert legend_texts(fig.axes[0]) == [f"max_i |y_i| ({MAX_LINES + 2} outputs)"]


def test_too_many_chosen_states_are_refused():
    plant, pairs, x0 = modal_plant(20, 1)
    res = ns.simulate(plant, pairs, t_final=0.5, initial_state=x0)
    with pytest.raises(ValueError, match="at most 5 states"):
        ns.plot_run(res, states=list(range(6)))
    with pytest.raises(ValueError, match=r"states \[99\] out of range"):
        ns.plot_run(res, states=[99])


def test_pairs_on_one_input_get_colours_of_their_own():
    """A small plant with two pairs kicking one input (the DC motor's layout): one legend entry and one
    colour per pair in the input panel."""
    plant = ns.Plant([[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]], inputs=["voltage"])
    pairs = [ns.NeuronPair(0.2, 0.5, 0.02, output=0, input=0), ns.NeuronPair(0.1, 0.5, 0.02, output=1, input=0)]
    res = ns.simulate(plant, pairs, t_final=5.0, initial_state=[1.0, 0.0])
    assert set(np.unique(res.spikes.pair)) == {0, 1}
    fig = ns.plot_run(res)
    ax_u = fig.axes[2]
    assert legend_texts(ax_u) == ["pair 0 → voltage", "pair 1 → voltage"]
    colours = {line.get_color() for line in ax_u.get_lines() if line.get_marker() == "o"}
    assert len(colours) == 2
