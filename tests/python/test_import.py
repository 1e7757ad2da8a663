"""`import neurospike` and `neurospike --version` stay light: what they import is checked in a fresh
interpreter (sys.modules), not timed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.metadata import version

import pytest

import neurospike

HEAVY = ("matplotlib", "rerun", "pandas", "control", "scipy", "pyarrow", "dask")


def imported_after(code: str) -> set[str]:
    """The top-level modules loaded by ``code`` in a fresh interpreter (this one's path)."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True).stdout
    return set(json.loads(out.strip().splitlines()[-1]))


def test_import_neurospike_loads_no_heavy_module():
    loaded = imported_after("import neurospike")
    assert not loaded & {*HEAVY, "numpy", "neurospike_cpp"}, loaded & {*HEAVY, "numpy", "neurospike_cpp"}


def test_a_simulation_loads_neither_plots_nor_rerun_nor_tables():
    loaded = imported_after("import neurospike as ns\n"
                            "r = ns.simulate(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(0.5, 0.5, 0.1),"
                            " t_final=20.0, initial_state=[20.0])\nassert len(r.spikes) == 84")
    assert {"numpy", "neurospike_cpp"} <= loaded
    assert not loaded & {"matplotlib", "rerun", "pandas", "pyarrow", "dask"}, loaded


def test_version_command_loads_nothing_of_the_simulator():
    loaded = imported_after("import sys\nfrom neurospike.cli import main\nassert main(['--version']) == 0")
    assert not loaded & {*HEAVY, "numpy", "neurospike_cpp"}, loaded & {*HEAVY, "numpy", "neurospike_cpp"}


def test_lazy_names_are_the_real_ones():
    import neurospike.simulation as simulation
    import neurospike.budget as budget
    import neurospike.theory as theory

    assert neurospike.simulate is simulation.simulate
    assert neurospike.design is budget.design  # theory.design and the least-rate design behind one name
    assert neurospike.rate_design is budget.rate_design
    assert neurospike.theory is theory
    assert set(neurospike.__all__) <= set(dir(neurospike))
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        neurospike.simulat  # noqa: B018


def test_version_is_the_installed_one():
    assert neurospike.__version__ == version("neurospike")


def test_start_up_benchmark_reports_every_command(capsys):
    """tools/bench_import.py times each command in a fresh interpreter; each one must succeed (the first
    simulation asserts its 84 spikes) and get a row."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "tools" / "bench_import.py"
    spec = importlib.util.spec_from_file_location("bench_import", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--repeat", "1"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ") and "median" not in line]
    assert [r.split("|")[1].strip() for r in rows] == list(bench.commands())
    assert all(float(r.split("|")[2]) > 0 for r in rows)
    with pytest.raises(SystemExit):
        bench.main(["--repeat", "0"])
