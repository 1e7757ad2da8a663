"""The package's house rules, checked on its source: layers import downwards only, there is no
import cycle, only the engine adapter imports neurospike_cpp, no module reads another's private
names, no module is much past 600 lines (ARCHITECTURE.md). Imports are read with `ast`, so
imports inside functions count as much as those at the top."""

from __future__ import annotations

import ast
import pickle
from pathlib import Path

import numpy as np
import pytest

import neurospike as ns

PACKAGE = Path(ns.__file__).parent

# Layer of every module or subpackage, lowest first (ARCHITECTURE.md). A module may import
# its own layer (when that makes no cycle) and those below it.
LAYERS = [
    {"errors", "validation", "progress", "tomlfile", "version"},
    {"plant", "neurons", "signals"},
    {"engine"},
    {"arc", "arc_sampling", "result"},
    {"storage"},
    {"theory", "viz"},
    {"simulation"},
    {"scenarios"},
    {"sweep", "budget"},
    {"cli"},
]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
MAX_LINES = 600


def _modules() -> dict[str, Path]:
    return {".".join(p.relative_to(PACKAGE).with_suffix("").parts): p for p in PACKAGE.rglob("*.py")}


def _unit(module: str) -> str:
    """The layered unit of a module: its top-level name inside the package."""
    return module.split(".")[0]


def _imports(module: str, path: Path) -> list[tuple[str, list[str]]]:
    """(absolute module imported, names taken from it) for every import in the file."""
    tree = ast.parse(path.read_text(), str(path))
    package = module.split(".")[:-1]  # the package the file is in ("sweep" for sweep.base and sweep.__init__)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ["neurospike", *package][: len(package) + 2 - node.level]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((target, [a.name for a in node.names]))
    return out


def _edges() -> dict[str, set[str]]:
    """Internal imports: module -> modules of neurospike it imports (submodule names resolved)."""
    mods = _modules()
    full = {"neurospike" + ("" if m == "__init__" else "." + m.removesuffix(".__init__")): m for m in mods}
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, path in mods.items():
        for target, names in _imports(m, path):
            if not target.startswith("neurospike") or target.startswith("neurospike_cpp"):
                continue
            submodules = [f"{target}.{n}" for n in names if f"{target}.{n}" in full]
            if len(submodules) < len(names) or not names:  # some names are attributes of the target itself
                submodules.append(target)
            graph[m].update(full[t] for t in submodules if t in full and full[t] != m)
    return graph


def test_only_the_engine_adapter_imports_neurospike_cpp():
    importers = {m for m, p in _modules().items() for t, _ in _imports(m, p) if t.split(".")[0] == "neurospike_cpp"}
    assert importers == {"engine"}


def test_layers_import_downwards_only():
    bad = []
    for m, targets in _edges().items():
        if m == "__init__":  # the package's face re-exports from every layer
            continue
        for t in targets:
            if t == "__init__":
                bad.append(f"{m} imports the package itself")
            elif _unit(t) != _unit(m) and RANK[_unit(t)] > RANK[_unit(m)]:
                bad.append(f"{m} (layer {RANK[_unit(m)]}) imports {t} (layer {RANK[_unit(t)]})")
    assert not bad, "\n".join(bad)


def test_every_module_has_a_layer():
    assert {_unit(m) for m in _modules()} - {"__init__"} == set(RANK)


def test_no_import_cycle():
    graph = _edges()
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path + [m, t]))
            if t not in state:
                visit(t, path + [m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


def test_no_private_name_is_imported_from_another_module():
    bad = [f"{m}: from {t} import {n}" for m, p in _modules().items() for t, names in _imports(m, p)
           if t.startswith("neurospike") for n in names if n.startswith("_") and n != "__version__"]
    assert not bad, "\n".join(bad)


def test_modules_stay_small():
    big = {m: n for m, p in _modules().items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not big


def test_sweep_is_the_module_and_runs_a_sweep_when_called():
    import neurospike.sweep as m

    assert m is ns.sweep and m.__name__ == "neurospike.sweep" and m.sweep is not m
    base = ns.SweepBase(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(0.5, 0.5, 0.1), initial_state=[20.0],
                        t_final=5.0)
    assert list(ns.sweep(base, {"delta": [0.1]})["spikes"]) == list(m.sweep(base, {"delta": [0.1]})["spikes"])


@pytest.mark.parametrize("record", [True, False])
def test_results_pickle(record):
    plant = ns.Plant([[1.0]], [[1.0]], [[1.0]])
    noise = ns.PiecewiseLinear.uniform_random(t_final=20.0, step=0.01, amplitude=0.1, seed=1)
    res = ns.simulate(plant, ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), 20.0, [20.0], noise=noise,
                      record_events=record)
    back = pickle.loads(pickle.dumps(res))
    assert back.termination is res.termination and back.t_end == res.t_end
    assert dict(back.metrics) == dict(res.metrics)
    for name in ("time", "pair", "neuron", "jump", "state_before", "state_after", "potentials_after"):
        np.testing.assert_array_equal(getattr(back.spikes, name), getattr(res.spikes, name))
    np.testing.assert_array_equal(back.final_state, res.final_state)
    np.testing.assert_array_equal(back.noise.values, res.noise.values)
    assert back.recorded == res.recorded
    if record:
        t = np.linspace(0.0, res.t_end, 101)
        np.testing.assert_array_equal(back.sample(t).states, res.sample(t).states)
        assert back.summary() == res.summary()
