"""python-control's state, input and output names travel: control.ss -> Plant -> the run, its Rerun
series, its saved file and back to control (to_control of the plant and of the response)."""

from __future__ import annotations

import pickle

import control as ct
import numpy as np
import pytest

import neurospike as ns

PAPER = dict(t_final=20.0, initial_state=[20.0])
PAIR = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)


def named_sys():
    return ct.ss([[1.0, 0.0], [0.0, -2.0]], [[1.0], [0.5]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]],
                 states=["level", "temperature"], inputs=["pump"], outputs=["level_sensor", "thermometer"])


def test_names_of_a_control_model_round_trip():
    sys = named_sys()
    plant = ns.as_plant(sys)
    assert plant.state_labels == ("level", "temperature")
    assert plant.input_labels == ("pump",)
    assert plant.output_labels == ("level_sensor", "thermometer")
    back = plant.to_control()
    assert back.state_labels == sys.state_labels
    assert back.input_labels == sys.input_labels
    assert back.output_labels == sys.output_labels
    np.testing.assert_array_equal(back.A, sys.A)


def test_generated_names_stay_generated():
    # python-control's own defaults x[0], u[0], y[0] are not names a user gave: our plots keep x0, u0, y0,
    # and to_control() lets python-control generate its defaults again
    plant = ns.as_plant(ct.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]]))
    assert (plant.state_labels, plant.input_labels, plant.output_labels) == (("x0",), ("u0",), ("y0",))
    assert plant.named() == {}
    back = plant.to_control()
    assert (back.state_labels, back.input_labels, back.output_labels) == (["x[0]"], ["u[0]"], ["y[0]"])


def test_a_run_keeps_the_names(tmp_path):
    sys = ct.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]], states=["x_tank"], inputs=["valve"], outputs=["level"])
    res = ns.simulate(sys, PAIR, **PAPER)
    data = res.to_control()
    assert data.state_labels == ["x_tank"] and data.output_labels == ["level"]
    ns.save(res, tmp_path / "run.npz")
    again = ns.load(tmp_path / "run.npz")
    assert again.plant.named() == {"states": ("x_tank",), "inputs": ("valve",), "outputs": ("level",)}
    np.testing.assert_array_equal(again.spikes.time, res.spikes.time)
    assert pickle.loads(pickle.dumps(res)).plant.state_labels == ("x_tank",)  # the way to Dask workers


def test_rerun_series_are_named_after_the_plant(tmp_path):
    from test_rerun import read_rrd, write_rrd

    res = ns.simulate(named_sys(), [ns.NeuronPair(0.5, 0.5, 0.1, output=0, input=0)], t_final=5.0,
                      initial_state=[2.0, 1.0])
    path = tmp_path / "named.rrd"
    write_rrd(path, lambda rec: ns.log_to_rerun(res, rec))
    data, static = read_rrd(path)
    assert static["/x/level"]["SeriesLines:names"] == [["level"]]
    assert static["/x/temperature"]["SeriesLines:names"] == [["temperature"]]
    assert static["/y/thermometer"]["SeriesLines:names"] == [["thermometer"]]
    assert static["/u/pump"]["SeriesPoints:names"] == [["pump spikes"]]
    assert static["/u/pump/stem"]["SeriesLines:names"] == [["pump"]]
    texts = [t[0] for t in data["/spikes"]["TextLog:text"]]
    assert len(texts) == len(res.spikes) and all(": pump " in t for t in texts)  # the spike log names the input


def _entities(path):
    import rerun.chunk as rrc

    return {ch.entity_path for ch in rrc.RrdReader(str(path)).store().stream()}


def _blueprint_queries(path):
    import rerun.chunk as rrc

    reader = rrc.RrdReader(str(path))
    out = []
    for ch in reader.store(store=reader.blueprints()[0]).stream():
        rb = ch.to_record_batch()
        if "ViewContents:query" in rb.schema.names:
            out += [q for row in rb.column("ViewContents:query").to_pylist() if row for q in row]
    return out


def test_rerun_entity_paths_are_the_plant_names(tmp_path):
    """A named control.ss is recorded under its names, escaped as Rerun escapes them (a space, a slash
    and brackets), with the layout's spike panel listing the same paths; the data is all there."""
    from test_rerun import read_rrd, write_rrd

    sys = ct.ss([[1.0, 0.0], [0.0, -2.0]], [[1.0], [0.5]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]],
                states=["position", "tank level"], inputs=["pump/valve"], outputs=["y[0]", "speed"])
    res = ns.simulate(sys, PAIR, t_final=5.0, initial_state=[2.0, 1.0])
    path = tmp_path / "named.rrd"
    write_rrd(path, lambda rec: ns.log_to_rerun(res, rec))
    ents = _entities(path)
    assert {"/x/position", "/x/tank\\ level", "/y/y\\[0\\]", "/y/speed", "/u/pump\\/valve",
            "/u/pump\\/valve/stem"} <= ents
    assert not any(e.startswith(("/x/0", "/x/1", "/y/0", "/u/0")) for e in ents)  # no index paths left
    data, static = read_rrd(path)
    assert static["/x/tank\\ level"]["SeriesLines:names"] == [["tank level"]]
    assert len(data["/u/pump\\/valve"]["value"]) == len(res.spikes)
    queries = _blueprint_queries(path)
    assert "+ /u/pump\\/valve" in queries and "+ /u/pump\\/valve/stem" in queries
    assert not any("/u/0" in q for q in queries)


def test_unnamed_plants_keep_index_paths(tmp_path):
    from test_rerun import write_rrd

    res = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), PAIR, **PAPER)
    path = tmp_path / "bare.rrd"
    write_rrd(path, lambda rec: ns.log_to_rerun(res, rec))
    assert {"/x/0", "/y/0", "/u/0", "/u/0/stem"} <= _entities(path)
    assert "+ /u/0" in _blueprint_queries(path)


def test_entity_path_parts_stay_distinct():
    from neurospike.viz.rerun_layout import entity_parts, unique_parts

    # names that escape to one part (only the given names are distinct, so the escaped parts are fed in)
    assert unique_parts(["a", "a", "a_1", "b", "a"]) == ["a", "a_1", "a_1_2", "b", "a_4"]
    plant = ns.Plant(np.eye(3), np.ones((3, 1)), np.ones((1, 3)), states=["p q", "p\\ q", "p"])
    parts = entity_parts(plant)
    assert parts == {"x": ["p\\ q", "p\\\\\\ q", "p"], "u": ["0"], "y": ["0"]}
    assert len(set(parts["x"])) == 3


@pytest.mark.parametrize("kwargs, match", [
    (dict(states=["a", "b"]), "states must hold 1 names, got 2"),
    (dict(inputs="pump"), "inputs must be a list of 1 names, got the string 'pump'"),
    (dict(outputs=[""]), "outputs must be non-empty strings"),
    (dict(states=[3]), "states must be non-empty strings, got 3"),
])
def test_bad_names_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ns.Plant([[1.0]], [[1.0]], [[1.0]], **kwargs)


def test_repeated_names_are_refused():
    with pytest.raises(ValueError, match="states must be distinct"):
        ns.Plant(np.eye(2), [[1.0], [0.0]], [[1.0, 0.0]], states=["p", "p"])
