"""The mpmath reference spike times every tool is compared with.

The oracle lives with the tests (``tests/python/reference.py``, 40 significant digits, written
independently of the engine); this is the one place the benchmarks load it from.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
import time
from pathlib import Path
from typing import Callable

from .problems import Problem, Spikes

REFERENCE_DIR = Path(__file__).resolve().parents[2] / "tests" / "python"
REFERENCE_PATH = REFERENCE_DIR / "reference.py"
MODAL_REFERENCE_PATH = REFERENCE_DIR / "reference_modal.py"
BLOCK_REFERENCE_PATH = REFERENCE_DIR / "reference_block.py"
# the event rules the modal and block oracles share; they import it by this name
EVENTS_PATH = REFERENCE_DIR / "reference_events.py"


def _load(name: str, path: Path):
    if name in sys.modules:
        return sys.modules[name]
    if not path.exists():
        raise FileNotFoundError(f"mpmath reference not found at {path}")
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def load_reference() -> Callable:
    """``reference_spikes`` of the grid oracle (any plant; its step is 1/(4 ||M||))."""
    _load("reference_events", EVENTS_PATH)  # it shares the event rules too
    return _load("neurospike_reference", REFERENCE_PATH).reference_spikes


def load_modal_reference() -> Callable:
    """``reference_spikes`` of the modal oracle: exact flows of a diagonalisable plant at any
    stiffness (raises ValueError for a defective or ill-conditioned one)."""
    _load("reference_events", EVENTS_PATH)  # outside pytest tests/python is not on the path
    return _load("neurospike_reference_modal", MODAL_REFERENCE_PATH).reference_spikes


def load_block_reference() -> Callable:
    """``reference_spikes`` of the block oracle: closed-form flows of any plant, Jordan blocks and
    clusters of eigenvalues included (raises ValueError when its clusters cannot be decoupled)."""
    _load("reference_events", EVENTS_PATH)
    return _load("neurospike_reference_block", BLOCK_REFERENCE_PATH).reference_spikes


@dataclasses.dataclass(frozen=True)
class Reference:
    spikes: Spikes  # the compared spikes
    horizon: float  # every tool simulates [0, horizon]
    seconds: float  # time the reference took


def compute_reference(problem: Problem, n_compare: int, reference_spikes: Callable | None = None) -> Reference:
    """First `n_compare` true spikes; the horizon ends halfway to the next one."""
    if reference_spikes is None:
        reference_spikes = load_reference()
    t0 = time.perf_counter()
    rows = reference_spikes(problem.A, problem.B, problem.C, list(problem.pairs), problem.x0, problem.t_final,
                            max_spikes=n_compare + 1)
    seconds = time.perf_counter() - t0
    spikes = Spikes.from_list([(float(t), int(k), int(l)) for t, k, l in rows])
    if len(spikes) > n_compare:
        horizon = 0.5 * (spikes.time[n_compare - 1] + spikes.time[n_compare])
        spikes = spikes.head(n_compare)
    else:
        horizon = problem.t_final
    return Reference(spikes, float(horizon), seconds)
