"""Parameter sweeps and Monte Carlo runs on the C++ batch runner (threads, or Dask workers).

>>> import neurospike as ns
>>> from neurospike.sweep import SweepBase, sweep
>>> base = SweepBase(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ns.NeuronPair(0.5, 0.5, 0.1),
...                  initial_state=[20.0], t_final=20.0)
>>> df = sweep(base, {"delta": [0.05, 0.1], "alpha": [0.5, 1.0]})
>>> df[["delta", "alpha", "spikes", "termination"]].shape
(4, 4)

Grid
----
``grid`` is either

* a mapping ``name -> values`` (a scalar counts as one value): the full Cartesian product,
  in the order of ``itertools.product`` (the *last* name varies fastest), or
* a :class:`pandas.DataFrame` or a list of dicts: one run per row (Monte Carlo; e.g.
  ``[{"seed": s, "x0": x} for ...]``). A dict without some name takes the base's value of it.

Parameter names (every value must be a finite real number):

==========================  ====================================================================
``alpha``, ``mu``, ``delta``  both neurons of every pair
``alpha1`` ... ``delta2``   neuron 1 or neuron 2 of every pair
``pair{k}.alpha`` ...       both neurons of pair ``k`` (``pair{k}.alpha1`` etc.: one neuron)
``x0``, ``x0_{i}``          every component of the initial state / component ``i``
``t_final``                 horizon of the run
``window_start``            start of the metrics window (default ``t_final / 2``)
``seed``                    seed of the random noise / disturbance (needs a ``dict`` signal in the
                            base): the disturbance is drawn with ``seed=[s, 0]`` and the noise with
                            ``seed=[s, 1]`` (:meth:`PiecewiseLinear.uniform_random`), so the two
                            are independent and no two rows share a realisation
``noise.amplitude``, ...    ``noise.step``, ``disturbance.amplitude``, ``disturbance.step``
``a``, ``b``, ``c``         the entry of a 1x1 ``A`` (``B``, ``C``)
``A[i,j]``, ``B[i,j]``      one matrix entry (``C[i,j]`` too)
==========================  ====================================================================

When several names touch the same value, the more specific one wins
(``alpha`` < ``alpha1`` < ``pair0.alpha`` < ``pair0.alpha1``; ``x0`` < ``x0_0``; ``a`` < ``A[0,0]``).

Results
-------
One row per run, in grid order: the swept values, then

``spikes``, ``steps``, ``termination`` (a :class:`neurospike.Termination` name, or ``"ERROR"``),
``t_end``, ``last_spike_time``, ``min_isi``, ``min_isi_window``, ``ultimate_bound`` (max |x_i| over
the window ``[window_start, t_end]``, NaN if the run stopped before the window), ``max_abs_y_window``,
``x_final_0 ...``, ``diverged``, ``error`` (missing, or why the run could not be made), and the
Theorem 1 figures (:mod:`neurospike.theory`) ``rho_min``, ``rho``, ``delta_bound``, ``delta_max``,
``psi``, ``region``, ``guaranteed_bound``, ``tau``, ``theorem_holds``.

The Theorem 1 columns are filled for scalar plants (1 state, input, output) with one symmetric
pair, ``a > 0``, ``c b > 0``, zero initial potentials and no noise or disturbance, and are NaN
(``theorem_holds``: ``<NA>``) otherwise. ``rho`` is the ``rho`` argument of :func:`sweep`, or by
default the best one (:func:`neurospike.theory.best_rho`, the largest region of attraction);
``delta_bound = rho c b alpha / (mu + a)`` (at the best rho it equals ``delta``),
``delta_max = c b alpha / (mu + a)`` (the limit rho -> 1), ``psi`` = Psi(rho), ``region`` = sigma Psi
with the smallest admissible sigma covering ``|x0|``, or ``sigma_min`` if none does
(:func:`neurospike.theory.guarantee`),
``guaranteed_bound = 2 |b| alpha``, ``tau`` the dwell time, and ``theorem_holds`` whether every
hypothesis holds for this run (including ``|x0| <= sigma Psi``). With no admissible rho
(``rho_min >= 1``) the rho-dependent figures are NaN and ``theorem_holds`` is False.

``diverged`` is a heuristic (max-norms; ``kick`` = largest spike amplitude times its column of ``B``):
the run stopped on ``STATE_BOUND`` or ``NON_FINITE``, or its ultimate bound or final state exceeds
``10 * max(|x0|, kick)``, or its final state exceeds both ``|x0|`` and ``10 * kick`` (it grew and
is far above the spike scale).

``df.attrs`` holds ``"events"`` (``{row: {"time", "pair", "neuron"}}`` for the rows in ``keep_events``),
``"interrupted"`` (Ctrl-C stopped the runs not yet finished), ``"elapsed"`` (seconds) and
``"theory_params"`` (the base's scalar a, b, c, alpha, mu, delta, x0 used by
:func:`neurospike.sweep_plot.plot_sweep_map`, or None).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
import re
import time
from collections.abc import Mapping, Sequence
from typing import Any, Callable

import numpy as np

__all__ = ["SweepBase", "sweep", "row_arguments", "local_client", "parameter_names"]

_NEURON_KEYS = ("alpha", "mu", "delta")
_SIGNALS = ("noise", "disturbance")
_SIGNAL_KEYS = {"step", "amplitude", "seed", "channels", "t_start", "after", "t_final"}
_DIVERGED_FACTOR = 10.0
_METRIC_COLUMNS = ("spikes", "steps", "termination", "t_end", "last_spike_time", "min_isi",
                   "min_isi_window", "ultimate_bound", "max_abs_y_window")
THEORY_COLUMNS = ("rho_min", "rho", "delta_bound", "delta_max", "psi", "region", "guaranteed_bound", "tau",
                  "theorem_holds")


# ----------------------------------------------------------------------------------------------- base
@dataclasses.dataclass(frozen=True, eq=False)
class SweepBase:
    """The run every grid row modifies.

    Parameters
    ----------
    plant : ns.Plant or python-control model
    pairs : NeuronPair or sequence of NeuronPair
    initial_state : array_like, shape (n,)
    t_final : float
    initial_potentials : array_like, shape (K, 2), optional
    max_jumps : int, default 10**6
    state_bound : float, default 1e150
    window_start : float, optional
        Start of the metrics window; default ``t_final / 2`` of each row.
    noise, disturbance : dict or ns.PiecewiseLinear, optional
        A dict is passed to :meth:`ns.PiecewiseLinear.uniform_random` (keys ``step``,
        ``amplitude``, and optionally ``seed``, ``channels``, ``t_start``, ``after``,
        ``t_final`` -- default the row's ``t_final``); only dict signals can be re-seeded by a
        ``seed`` column. Noise has one channel per output by default, a disturbance one per
        column of the disturbance matrix.
    disturbance_matrix : array_like, shape (n, channels), optional
        Default ``B``.
    """

    plant: Any
    pairs: Any
    initial_state: Any
    t_final: float
    initial_potentials: Any = None
    max_jumps: int = 10**6
    state_bound: float = 1e150
    window_start: float | None = None
    noise: Any = None
    disturbance: Any = None
    disturbance_matrix: Any = None

    def __post_init__(self):
        from .neurons import NeuronPair
        from .plant import as_plant
        from .signals import PiecewiseLinear

        plant = as_plant(self.plant)
        object.__setattr__(self, "plant", plant)
        pairs = (self.pairs,) if isinstance(self.pairs, NeuronPair) else tuple(self.pairs)
        if not pairs or not all(isinstance(p, NeuronPair) for p in pairs):
            raise ValueError("pairs must be a NeuronPair or a non-empty sequence of them")
        object.__setattr__(self, "pairs", pairs)
        x0 = np.array(self.initial_state, dtype=float).reshape(-1)
        if x0.shape != (plant.nstates,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"initial_state must hold {plant.nstates} finite value(s), got {self.initial_state!r}")
        object.__setattr__(self, "initial_state", x0)
        object.__setattr__(self, "t_final", _real(self.t_final, "t_final"))
        if self.initial_potentials is not None:
            xi0 = np.array(self.initial_potentials, dtype=float).reshape(len(pairs), 2)
            if not np.all(np.isfinite(xi0)) or np.any(xi0 < 0):
                raise ValueError("initial_potentials must be finite and >= 0")
            object.__setattr__(self, "initial_potentials", xi0)
        if isinstance(self.max_jumps, bool) or not isinstance(self.max_jumps, numbers.Integral) or self.max_jumps < 0:
            raise ValueError(f"max_jumps must be a non-negative integer, got {self.max_jumps!r}")
        if not float(self.state_bound) > 0:
            raise ValueError(f"state_bound must be > 0, got {self.state_bound!r}")
        if self.window_start is not None:
            object.__setattr__(self, "window_start", _real(self.window_start, "window_start"))
        for name in _SIGNALS:
            sig = getattr(self, name)
            if sig is None or isinstance(sig, PiecewiseLinear):
                continue
            if not isinstance(sig, Mapping):
                raise ValueError(f"{name} must be a dict of PiecewiseLinear.uniform_random arguments or a "
                                 f"PiecewiseLinear, got {type(sig).__name__}")
            unknown = sorted(set(sig) - _SIGNAL_KEYS)
            if unknown or not {"step", "amplitude"} <= set(sig):
                raise ValueError(f"{name}: a random signal needs 'step' and 'amplitude' (optional: seed, channels, "
                                 f"t_start, after, t_final), got keys {sorted(sig)}")
            object.__setattr__(self, name, dict(sig))
        if self.disturbance_matrix is not None:
            if self.disturbance is None:
                raise ValueError("disturbance_matrix given without a disturbance")
            E = np.array(self.disturbance_matrix, dtype=float)
            if E.ndim == 1 and E.size == plant.nstates:
                E = E.reshape(-1, 1)
            if E.ndim != 2 or E.shape[0] != plant.nstates or not np.all(np.isfinite(E)):
                raise ValueError(f"disturbance_matrix must be a finite matrix with {plant.nstates} rows")
            object.__setattr__(self, "disturbance_matrix", E)

    @classmethod
    def from_scenario(cls, scenario, **changes) -> "SweepBase":
        """A base from a :class:`neurospike.scenarios.Scenario` (its signals are kept as they are)."""
        kw = dict(plant=scenario.plant, pairs=tuple(scenario.pairs), initial_state=scenario.x0(),
                  t_final=float(scenario.t_final), initial_potentials=scenario.initial_potentials,
                  max_jumps=int(scenario.max_jumps), state_bound=float(scenario.state_bound),
                  window_start=scenario.steady_state_start, noise=scenario.noise,
                  disturbance=scenario.disturbance, disturbance_matrix=scenario.disturbance_matrix)
        kw.update(changes)
        return cls(**kw)


def _as_base(base) -> SweepBase:
    if isinstance(base, SweepBase):
        return base
    if hasattr(base, "simulate_kwargs") and hasattr(base, "plant") and hasattr(base, "pairs"):
        return SweepBase.from_scenario(base)
    raise ValueError(f"base must be a SweepBase or a neurospike.scenarios.Scenario, got {type(base).__name__}")


def _real(v, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {v!r}")
    f = float(v)
    if not math.isfinite(f):
        raise ValueError(f"{name} must be finite, got {f}")
    return f


# ----------------------------------------------------------------------------------------------- names
_RE_NEURON = re.compile(r"^(alpha|mu|delta)([12])?$")
_RE_PAIR = re.compile(r"^pair(\d+)\.(alpha|mu|delta)([12])?$")
_RE_X0 = re.compile(r"^x0(?:_(\d+))?$")
_RE_MAT = re.compile(r"^([ABC])\[\s*(\d+)\s*,\s*(\d+)\s*\]$")
_RE_SIG = re.compile(r"^(noise|disturbance)\.(amplitude|step)$")


def parameter_names(base) -> list[str]:
    """The grid names a base accepts (``pair{k}``, ``x0_{i}`` and ``A[i,j]`` spelt out)."""
    b = _as_base(base)
    n, m, p, K = b.plant.nstates, b.plant.ninputs, b.plant.noutputs, len(b.pairs)
    out = [f"{k}{s}" for k in _NEURON_KEYS for s in ("", "1", "2")]
    out += [f"pair{k}.{q}{s}" for k in range(K) for q in _NEURON_KEYS for s in ("", "1", "2")] if K > 1 else []
    out += ["x0"] + [f"x0_{i}" for i in range(n)] + ["t_final", "window_start"]
    if any(isinstance(getattr(b, s), Mapping) for s in _SIGNALS):
        out.append("seed")
    out += [f"{s}.{q}" for s in _SIGNALS if isinstance(getattr(b, s), Mapping) for q in ("amplitude", "step")]
    if n == 1:
        out.append("a")
    if n == 1 and m == 1:
        out.append("b")
    if n == 1 and p == 1:
        out.append("c")
    out += [f"A[{i},{j}]" for i in range(n) for j in range(n)]
    out += [f"B[{i},{j}]" for i in range(n) for j in range(m)]
    out += [f"C[{i},{j}]" for i in range(p) for j in range(n)]
    return out


def _parse_name(name: str, b: SweepBase):
    """(kind, priority, detail) for a grid name, or None if the base does not accept it."""
    n, m, p, K = b.plant.nstates, b.plant.ninputs, b.plant.noutputs, len(b.pairs)
    if not isinstance(name, str):
        return None
    mt = _RE_NEURON.match(name)
    if mt:
        neurons = (0, 1) if mt.group(2) is None else (int(mt.group(2)) - 1,)
        return ("neuron", 0 if mt.group(2) is None else 1, (mt.group(1), tuple(range(K)), neurons))
    mt = _RE_PAIR.match(name)
    if mt:
        k = int(mt.group(1))
        if k >= K:
            return None
        neurons = (0, 1) if mt.group(3) is None else (int(mt.group(3)) - 1,)
        return ("neuron", 2 if mt.group(3) is None else 3, (mt.group(2), (k,), neurons))
    mt = _RE_X0.match(name)
    if mt:
        if mt.group(1) is None:
            return ("x0", 0, tuple(range(n)))
        i = int(mt.group(1))
        return ("x0", 1, (i,)) if i < n else None
    if name in ("t_final", "window_start"):
        return (name, 0, None)
    if name == "seed":
        return ("seed", 0, None) if any(isinstance(getattr(b, s), Mapping) for s in _SIGNALS) else None
    mt = _RE_SIG.match(name)
    if mt:
        return ("signal", 0, (mt.group(1), mt.group(2))) if isinstance(getattr(b, mt.group(1)), Mapping) else None
    shapes = {"A": (n, n), "B": (n, m), "C": (p, n)}
    if name in ("a", "b", "c"):
        M = name.upper()
        return ("matrix", 0, (M, 0, 0)) if shapes[M] == (1, 1) else None
    mt = _RE_MAT.match(name)
    if mt:
        M, i, j = mt.group(1), int(mt.group(2)), int(mt.group(3))
        r, c = shapes[M]
        return ("matrix", 1, (M, i, j)) if (i < r and j < c) else None
    return None


# ----------------------------------------------------------------------------------------------- grid
def _grid_columns(grid, b: SweepBase) -> tuple[list[str], dict[str, np.ndarray], Any]:
    """Names (in order), the per-row columns and the index of the result.

    In a list of dicts a row without a name takes the base's value of it (if it has a single one).
    """
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover
        pd = None
    if pd is not None and isinstance(grid, pd.DataFrame):
        names = [str(c) if not isinstance(c, str) else c for c in grid.columns]
        if len(set(names)) != len(names):
            raise ValueError(f"grid has repeated columns: {names}")
        if not names or len(grid) == 0:
            raise ValueError("the grid is empty: no runs to make")
        cols = {nm: _numeric(grid[c].to_numpy(), nm) for nm, c in zip(names, grid.columns)}
        return names, cols, grid.index
    if isinstance(grid, Mapping):
        if not grid:
            raise ValueError("the grid is empty: no runs to make")
        names = list(grid)
        values = []
        for nm in names:
            v = grid[nm]
            if isinstance(v, (str, bytes)):
                raise ValueError(f"grid[{nm!r}] must be numbers, got {v!r}")
            arr = np.atleast_1d(np.asarray(v, dtype=object) if isinstance(v, (list, tuple)) else np.asarray(v))
            if arr.dtype != object and arr.dtype.kind not in "fiub":
                arr = arr.astype(object)
            if arr.ndim != 1:
                raise ValueError(f"grid[{nm!r}] must be a flat list of values, got shape {arr.shape}")
            if arr.size == 0:
                raise ValueError(f"grid[{nm!r}] is empty: no runs to make")
            values.append(_numeric(arr, nm))
        shape = [v.size for v in values]
        total = int(np.prod(shape, dtype=np.int64))
        idx = np.indices(shape).reshape(len(shape), -1)  # C order: the last name varies fastest
        cols = {nm: v[idx[d]] for d, (nm, v) in enumerate(zip(names, values))}
        return names, cols, range(total)
    if isinstance(grid, Sequence) and not isinstance(grid, (str, bytes)):
        rows = list(grid)
        if not rows:
            raise ValueError("the grid is empty: no runs to make")
        for i, r in enumerate(rows):
            if not isinstance(r, Mapping):
                raise ValueError(f"grid rows must be dicts, row {i} is {type(r).__name__}")
        names = list(dict.fromkeys(k for r in rows for k in r))  # every key, in order of appearance
        if not names:
            raise ValueError("the grid rows have no parameters")
        cols = {}
        for nm in names:
            if any(nm not in r for r in rows):
                fill = _base_value(nm, b)
                if fill is None:
                    i = next(i for i, r in enumerate(rows) if nm not in r)
                    raise ValueError(f"grid row {i} has no {nm!r}, and the base has no single value of it to use")
            else:
                fill = None
            cols[nm] = _numeric(np.array([r.get(nm, fill) for r in rows], dtype=object), nm)
        return names, cols, range(len(rows))
    raise ValueError(f"grid must be a mapping of names to values, a pandas DataFrame or a list of dicts, "
                     f"got {type(grid).__name__}")


def _base_value(name: str, b: SweepBase):
    """The base's value of a grid name, or None if it has none or several (or the name is unknown)."""
    pn = _parse_name(name, b)
    if pn is None:
        raise ValueError(f"unknown sweep parameter {name!r}; valid names for this base: "
                         f"{', '.join(parameter_names(b))}")
    kind, _, det = pn
    if kind == "neuron":
        q, ks, ls = det
        vals = {getattr(b.pairs[k], q)[l] for k in ks for l in ls}
    elif kind == "x0":
        vals = {float(b.initial_state[i]) for i in det}
    elif kind == "t_final":
        vals = {b.t_final}
    elif kind == "window_start":
        vals = set() if b.window_start is None else {b.window_start}
    elif kind == "signal":
        vals = {float(getattr(b, det[0])[det[1]])}
    elif kind == "matrix":
        vals = {float(getattr(b.plant, det[0])[det[1], det[2]])}
    else:  # seed
        vals = set()
    return vals.pop() if len(vals) == 1 else None


def _numeric(arr: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.dtype == object and arr.size:
        try:  # plain numbers: check them in bulk
            natural = np.array(arr.tolist())
        except (TypeError, ValueError):
            natural = arr
        if natural.dtype.kind in "fiu" and not any(type(v) in (bool, np.bool_) for v in arr.reshape(-1)):
            arr = natural
    if arr.dtype == object or arr.dtype.kind == "b":
        for i, v in enumerate(arr.reshape(-1)):
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.floating, np.integer)):
                raise ValueError(f"{name}: value {i} must be a real number, got {v!r}")
    elif arr.dtype.kind not in "fiu":
        raise ValueError(f"{name}: values must be real numbers, got dtype {arr.dtype}")
    out = arr.astype(float).reshape(-1)
    bad = ~np.isfinite(out)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(f"{name}: value {i} is not finite ({out[i]})")
    return out


# ----------------------------------------------------------------------------------------------- rows
def _resolve(b: SweepBase, names: list[str], cols: dict[str, np.ndarray]) -> dict:
    """Per-row plain data (vectorised over rows)."""
    parsed = {}
    for nm in names:
        pn = _parse_name(nm, b)
        if pn is None:
            raise ValueError(f"unknown sweep parameter {nm!r}; valid names for this base: "
                             f"{', '.join(parameter_names(b))}")
        parsed[nm] = pn
    R = len(next(iter(cols.values())))
    n, K = b.plant.nstates, len(b.pairs)
    neuron = {q: np.tile(np.array([getattr(p, q) for p in b.pairs], float), (R, 1, 1)) for q in _NEURON_KEYS}
    x0 = np.tile(b.initial_state, (R, 1))
    mats = {"A": b.plant.A, "B": b.plant.B, "C": b.plant.C}
    mat_rows: dict[str, np.ndarray] = {}
    t_final = np.full(R, b.t_final)
    window = None if b.window_start is None else np.full(R, b.window_start)
    seed = None
    sig_over: dict[tuple[str, str], np.ndarray] = {}
    for nm in sorted(names, key=lambda s: parsed[s][1]):  # stable: specific names last
        kind, _, det = parsed[nm]
        v = cols[nm]
        if kind == "neuron":
            q, ks, ls = det
            for k in ks:
                for l in ls:
                    neuron[q][:, k, l] = v
        elif kind == "x0":
            for i in det:
                x0[:, i] = v
        elif kind == "t_final":
            t_final = v.copy()
        elif kind == "window_start":
            window = v.copy()
        elif kind == "seed":
            if np.any(v != np.floor(v)) or np.any(v < 0) or np.any(v >= 2**63):
                raise ValueError("seed: values must be non-negative integers")
            seed = v.astype(np.int64)
        elif kind == "signal":
            sig_over[det] = v
        elif kind == "matrix":
            M, i, j = det
            if M not in mat_rows:
                mat_rows[M] = np.tile(mats[M], (R, 1, 1))
            mat_rows[M][:, i, j] = v
    if window is None:
        window = t_final / 2
    return dict(R=R, neuron=neuron, x0=x0, mats=mat_rows, t_final=t_final, window=window, seed=seed,
                sig_over=sig_over)


def _signal_spec(b: SweepBase, name: str, res: dict, r: int, channels: int):
    """Plain description of a row's signal: None, ("pl", times, values, after) or ("random", kwargs)."""
    from .signals import PiecewiseLinear

    sig = getattr(b, name)
    if sig is None:
        return None
    if isinstance(sig, PiecewiseLinear):
        return ("pl", sig.times, sig.values, sig.after)
    kw = dict(sig)
    kw.setdefault("t_final", float(res["t_final"][r]))
    kw.setdefault("channels", channels)
    for (s, q), v in res["sig_over"].items():
        if s == name:
            kw[q] = float(v[r])
    if res["seed"] is not None:
        kw["seed"] = [int(res["seed"][r]), 0 if name == "disturbance" else 1]
    return ("random", kw)


def _unique_rows(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first row of each distinct row, code of every row), codes in order of first appearance.

    Hashes column by column (``pandas.factorize``) instead of sorting rows, which is much faster
    than ``np.unique(axis=0)`` for long grids.
    """
    import pandas as pd

    R = key.shape[0]
    codes = np.zeros(R, dtype=np.int64)
    for j in range(key.shape[1]):
        col, uniq = pd.factorize(key[:, j])
        if uniq.size > 1:
            codes, _ = pd.factorize(codes * uniq.size + col)
    _, first = np.unique(codes, return_index=True)
    return first, codes.astype(np.int64)


def _system_specs(b: SweepBase, res: dict) -> tuple[list[dict], np.ndarray]:
    """Unique engine systems (plain data) and each row's index into them."""
    R = res["R"]
    parts = [res["neuron"][q].reshape(R, -1) for q in _NEURON_KEYS]
    parts += [res["mats"][M].reshape(R, -1) for M in sorted(res["mats"])]
    has_random = any(isinstance(getattr(b, s), Mapping) for s in _SIGNALS)
    if has_random:
        parts.append(res["t_final"].reshape(R, 1))
        if res["seed"] is not None:
            parts.append(res["seed"].astype(float).reshape(R, 1))
        parts += [v.reshape(R, 1) for _, v in sorted(res["sig_over"].items())]
    key = np.hstack(parts)
    first, inverse = _unique_rows(key)
    E = b.disturbance_matrix if b.disturbance_matrix is not None else None
    dch = (E.shape[1] if E is not None else b.plant.ninputs)
    specs = []
    for r in first:
        A = res["mats"]["A"][r] if "A" in res["mats"] else b.plant.A
        B = res["mats"]["B"][r] if "B" in res["mats"] else b.plant.B
        C = res["mats"]["C"][r] if "C" in res["mats"] else b.plant.C
        specs.append(dict(
            A=np.array(A), B=np.array(B), C=np.array(C),
            alpha=res["neuron"]["alpha"][r].copy(), mu=res["neuron"]["mu"][r].copy(),
            delta=res["neuron"]["delta"][r].copy(),
            output=[p.output for p in b.pairs], input=[p.input for p in b.pairs],
            E=None if E is None else np.array(E),
            noise=_signal_spec(b, "noise", res, int(r), b.plant.noutputs),
            disturbance=_signal_spec(b, "disturbance", res, int(r), dch)))
    return specs, inverse


def _build_signal(spec):
    from .signals import PiecewiseLinear

    if spec is None:
        return None
    if spec[0] == "pl":
        return PiecewiseLinear(spec[1], spec[2], after=spec[3])
    kw = dict(spec[1])
    return PiecewiseLinear.uniform_random(kw.pop("t_final"), kw.pop("step"), kw.pop("amplitude"), **kw)


def _build_engine_system(spec: dict):
    from .neurons import NeuronPair
    from .plant import Plant
    from .simulate import build_system

    plant = Plant(spec["A"], spec["B"], spec["C"])
    pairs = []
    for k in range(len(spec["output"])):
        try:
            pairs.append(NeuronPair(alpha=tuple(spec["alpha"][k]), mu=tuple(spec["mu"][k]),
                                    delta=tuple(spec["delta"][k]), output=int(spec["output"][k]),
                                    input=int(spec["input"][k])))
        except ValueError as e:
            raise ValueError(f"pair {k}: {e}") from None
    dist = _build_signal(spec["disturbance"])
    return build_system(plant, pairs, disturbance=dist, disturbance_matrix=spec["E"] if dist is not None else None,
                        noise=_build_signal(spec["noise"]))[0]


def _run_chunk(task: dict, progress: Callable | None = None) -> dict:
    """Run one chunk of rows: plain data in, plain data out (module level, so Dask can ship it)."""
    import neurospike_cpp as cpp

    systems = []
    sys_err = []
    for spec in task["systems"]:
        try:
            systems.append(_build_engine_system(spec))
            sys_err.append(None)
        except (ValueError, TypeError, RuntimeError) as e:
            systems.append(None)
            sys_err.append(" ".join(str(e).split()) or type(e).__name__)
    idx = np.asarray(task["sys_index"], dtype=np.int64)
    R = idx.size
    n = int(task["x0"].shape[1])
    ok = np.array([systems[i] is not None for i in idx], dtype=bool)
    run_rows = np.flatnonzero(ok)
    out = dict(
        termination=np.full(R, -1, dtype=np.int64), spikes=np.zeros(R, np.int64), steps=np.zeros(R, np.int64),
        t_end=np.full(R, np.nan), last_spike_time=np.full(R, np.nan), min_isi=np.full(R, np.nan),
        min_isi_window=np.full(R, np.nan), max_abs_x_window=np.full(R, np.nan),
        max_abs_y_window=np.full(R, np.nan), final_state=np.full((R, n), np.nan),
        error=[None if ok[r] else sys_err[idx[r]] for r in range(R)], events={}, interrupted=False)
    if run_rows.size == 0:
        return out
    keep_local = {int(k) for k in task.get("keep", ())}
    keep = sorted(int(np.searchsorted(run_rows, k)) for k in keep_local if ok[k]) if keep_local else []
    xi0 = task.get("xi0")
    res = cpp.run_batch(
        [systems[i] for i in idx[run_rows]], np.asfortranarray(task["x0"][run_rows], dtype=float),
        initial_potentials=None if xi0 is None else np.ascontiguousarray(xi0[run_rows], dtype=float),
        t_final=np.ascontiguousarray(task["t_final"][run_rows], dtype=float), max_jumps=int(task["max_jumps"]),
        state_bound=float(task["state_bound"]),
        window_start=np.ascontiguousarray(task["window_start"][run_rows], dtype=float),
        workers=int(task["workers"]), keep_events=keep, progress=progress)
    for k in ("termination", "spikes", "steps", "t_end", "last_spike_time", "min_isi", "min_isi_window",
              "max_abs_x_window", "max_abs_y_window"):
        out[k][run_rows] = res[k]
    finals = res["final_state"]
    bad = [q for q, e in enumerate(res["error"]) if e is not None]
    if not bad and all(f.shape == (n,) for f in finals):
        out["final_state"][run_rows] = np.array(finals, dtype=float).reshape(-1, n)
    else:
        for q, r in enumerate(run_rows):
            if res["error"][q] is None and np.size(finals[q]) == n:
                out["final_state"][r] = np.asarray(finals[q], dtype=float)
    for q in bad:  # the engine could not make this run (t_final <= 0, ...)
        r = run_rows[q]
        out["error"][r] = res["error"][q]
        out["termination"][r] = -1
        for k in ("t_end", "last_spike_time", "min_isi", "min_isi_window", "max_abs_x_window", "max_abs_y_window"):
            out[k][r] = np.nan
    for ev in res["events"]:
        r = int(run_rows[int(ev["run"])])
        out["events"][r] = {"time": np.asarray(ev["time"]), "pair": np.asarray(ev["pair"]),
                            "neuron": np.asarray(ev["neuron"])}
    out["interrupted"] = bool(res["interrupted"])
    return out


# ----------------------------------------------------------------------------------------------- theory
def _theory_applies(b: SweepBase) -> bool:
    """True if the base's structure fits Theorem 1 (scalar plant, one pair, no signals, zero potentials)."""
    pl = b.plant
    if (pl.nstates, pl.ninputs, pl.noutputs, len(b.pairs)) != (1, 1, 1, 1):
        return False
    if b.noise is not None or b.disturbance is not None:
        return False
    return b.initial_potentials is None or not np.any(np.asarray(b.initial_potentials) != 0)


def _theory_columns(b: SweepBase, res: dict, rho: float | None) -> dict[str, np.ndarray]:
    import pandas as pd

    from . import theory

    R = res["R"]
    out = {k: np.full(R, np.nan) for k in THEORY_COLUMNS if k != "theorem_holds"}
    holds = pd.array([pd.NA] * R, dtype="boolean")
    if not _theory_applies(b):
        out["theorem_holds"] = holds
        return out
    abc = [res["mats"][M][:, 0, 0] if M in res["mats"] else np.full(R, float(getattr(b.plant, M)[0, 0]))
           for M in ("A", "B", "C")]
    al, mu, de = (res["neuron"][q] for q in _NEURON_KEYS)
    sym = (al[:, 0, 0] == al[:, 0, 1]) & (mu[:, 0, 0] == mu[:, 0, 1]) & (de[:, 0, 0] == de[:, 0, 1])
    key = np.column_stack(abc + [al[:, 0, 0], mu[:, 0, 0], de[:, 0, 0], res["x0"][:, 0], sym.astype(float)])
    first, inverse = _unique_rows(key)
    uniq = key[first]
    vals = np.full((uniq.shape[0], len(THEORY_COLUMNS)), np.nan)
    for u, (a_, b_, c_, alpha, mu_, delta, x0, s) in enumerate(uniq):
        if not s:
            continue
        try:
            r = theory.best_rho(a_, alpha, mu_, delta, b_, c_) if rho is None else rho
            rmin = delta * (mu_ + a_) / (c_ * b_ * alpha)
            dmax = c_ * b_ * alpha / (mu_ + a_)
            if r is None:
                vals[u, :4] = (rmin, np.nan, np.nan, dmax)
                vals[u, -1] = 0.0
                continue
            g = theory.guarantee(a_, alpha, mu_, delta, r, b=b_, c=c_, x0=x0)
        except ValueError:  # NotApplicableError (a <= 0, cb <= 0) or an invalid row (delta <= 0, ...)
            continue
        vals[u] = (g.rho_min, g.rho, g.delta_bound, dmax, g.psi, g.region, g.ultimate_bound, g.tau,
                   1.0 if g.holds else 0.0)
    full = vals[inverse]
    for q, k in enumerate(THEORY_COLUMNS):
        if k != "theorem_holds":
            out[k] = full[:, q]
    h = full[:, -1]
    out["theorem_holds"] = pd.arrays.BooleanArray(h == 1.0, np.isnan(h))
    return out


# ----------------------------------------------------------------------------------------------- dask
def local_client(n_workers: int = 2, threads_per_worker: int = 1, processes: bool = True, **kwargs):
    """A ``dask.distributed.Client`` on a new ``LocalCluster`` (closed with the client's ``close()``)."""
    from distributed import Client

    kwargs.setdefault("dashboard_address", None)
    return Client(n_workers=n_workers, threads_per_worker=threads_per_worker, processes=processes, **kwargs)


def _client(client):
    if client is None:
        return None, False
    if isinstance(client, str):
        if client == "local":
            return local_client(), True
        from distributed import Client

        try:
            return Client(client, timeout="10s"), True
        except (OSError, TimeoutError) as e:
            raise ValueError(f"cannot connect to the Dask scheduler at {client!r}: {e}") from None
    if not hasattr(client, "map") or not hasattr(client, "gather"):
        raise ValueError(f"client must be a dask.distributed.Client, 'local' or a scheduler address, "
                         f"got {type(client).__name__}")
    return client, False


def _dask_threads(client) -> int:
    try:
        return max(1, sum(int(v) for v in client.nthreads().values()))
    except Exception:  # pragma: no cover - exotic clients
        return 1


# ----------------------------------------------------------------------------------------------- sweep
def _slice_task(common: dict, res: dict, specs: list, sys_index: np.ndarray, lo: int, hi: int,
                keep: Sequence[int]) -> dict:
    idx = sys_index[lo:hi]
    used, local = np.unique(idx, return_inverse=True)
    return dict(common, systems=[specs[i] for i in used], sys_index=np.asarray(local).reshape(-1),
                x0=res["x0"][lo:hi], xi0=None if common["xi0"] is None else common["xi0"][lo:hi],
                t_final=res["t_final"][lo:hi], window_start=res["window"][lo:hi],
                keep=[k - lo for k in keep if lo <= k < hi])


def _empty_outcome(R: int, n: int, msg: str) -> dict:
    return dict(termination=np.full(R, -1, np.int64), spikes=np.zeros(R, np.int64), steps=np.zeros(R, np.int64),
                t_end=np.full(R, np.nan), last_spike_time=np.full(R, np.nan), min_isi=np.full(R, np.nan),
                min_isi_window=np.full(R, np.nan), max_abs_x_window=np.full(R, np.nan),
                max_abs_y_window=np.full(R, np.nan), final_state=np.full((R, n), np.nan), error=[msg] * R,
                events={}, interrupted=False)


def _progress_bar(progress, total: int):
    """(callback(done, total), close) or (None, None)."""
    if not progress:
        return None, None
    if callable(progress):
        return progress, None
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"), TimeElapsedColumn(),
                   TimeRemainingColumn(), transient=True)
    task = bar.add_task("sweep", total=total)
    bar.start()
    return (lambda done, tot: bar.update(task, completed=done, total=tot)), bar.stop


def sweep(base, grid, *, workers: int | None = None, client=None, chunk_size: int | None = None,
          progress: bool | Callable = False, keep_events: Sequence[int] = (), window_start: float | None = None,
          rho: float | None = None):
    """Run a parameter sweep or Monte Carlo set of runs and tabulate their metrics.

    Parameters
    ----------
    base : SweepBase or neurospike.scenarios.Scenario
        The run every row modifies.
    grid : mapping, pandas.DataFrame or list of dicts
        Mapping of names to value lists (full Cartesian product, last name fastest), or one row
        per run. See the module docstring for the names.
    workers : int, optional
        C++ threads per ``run_batch`` call (None or 0: all cores; with a Dask client: 1 per chunk).
    client : dask.distributed.Client, "local" or str, optional
        Run the chunks on Dask workers: a client, ``"local"`` (a new 2-worker ``LocalCluster``,
        closed afterwards) or a scheduler address (connected to, and disconnected afterwards).
    chunk_size : int, optional
        Rows per ``run_batch`` call (default: all rows locally; about 4 chunks per Dask thread).
    progress : bool or callable
        True: a rich progress bar; a callable is called as ``progress(done, total)``.
    keep_events : sequence of int
        Row positions whose spike trains are kept in ``df.attrs["events"]``.
    window_start : float, optional
        Overrides the base's metrics window start (a ``window_start`` column overrides both).
    rho : float, optional
        rho for the Theorem 1 columns (default: the best rho of each row).

    Returns
    -------
    pandas.DataFrame
        One row per run in grid order (module docstring).

    Raises
    ------
    ValueError
        Before any run, for an unknown name, an empty grid, a non-numeric or non-finite value,
        or bad options. A row that cannot be run (``delta <= 0``, say) is not an error: its
        message goes in the ``error`` column and the other rows run.
    """
    import pandas as pd

    t_start = time.perf_counter()
    b = _as_base(base)
    if window_start is not None:
        b = dataclasses.replace(b, window_start=_real(window_start, "window_start"))
    if rho is not None:
        rho = _real(rho, "rho")
        if not 0 < rho < 1:
            raise ValueError(f"rho must be in (0, 1), got {rho}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 0):
        raise ValueError(f"workers must be a non-negative integer or None, got {workers!r}")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, numbers.Integral)
                                   or chunk_size < 1):
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    names, cols, index = _grid_columns(grid, b)
    res = _resolve(b, names, cols)
    R = res["R"]
    keep = sorted({int(k) for k in keep_events})
    if any(k < 0 or k >= R for k in keep):
        raise ValueError(f"keep_events must be row positions in [0, {R}), got {list(keep_events)}")
    specs, sys_index = _system_specs(b, res)
    n = b.plant.nstates
    xi0 = None if b.initial_potentials is None else np.tile(b.initial_potentials, (R, 1, 1))
    state_bound = float(b.state_bound)
    common = dict(max_jumps=int(b.max_jumps), state_bound=state_bound, xi0=xi0)
    theory_cols = _theory_columns(b, res, rho)

    cl, owned = _client(client)
    outcomes: list[dict] = []
    report, close_bar = _progress_bar(progress, R)
    try:
        if cl is None:
            common["workers"] = 0 if workers is None else int(workers)
            size = R if chunk_size is None else int(chunk_size)
            bounds = [(lo, min(R, lo + size)) for lo in range(0, R, size)]
            done = 0
            for lo, hi in bounds:
                cb = None
                if report is not None:
                    cb = (lambda d, t, _off=done: report(_off + int(d), R))
                outcomes.append(_run_chunk(_slice_task(common, res, specs, sys_index, lo, hi, keep), cb))
                done = hi
                if outcomes[-1]["interrupted"]:
                    for lo2, hi2 in bounds[len(outcomes):]:
                        o = _empty_outcome(hi2 - lo2, n, "interrupted")
                        o["termination"][:] = 5
                        o["error"] = [None] * (hi2 - lo2)
                        o["interrupted"] = True
                        outcomes.append(o)
                    break
        else:
            from distributed import as_completed

            common["workers"] = 1 if workers is None else int(workers)
            size = chunk_size or max(1, math.ceil(R / (4 * _dask_threads(cl))))
            bounds = [(lo, min(R, lo + size)) for lo in range(0, R, size)]
            tasks = [_slice_task(common, res, specs, sys_index, lo, hi, keep) for lo, hi in bounds]
            # scatter the inputs first: a graph with the data embedded would be large for big sweeps
            futures = cl.map(_run_chunk, cl.scatter(tasks), pure=False)
            where = {f.key: q for q, f in enumerate(futures)}
            done = 0
            results: list[dict | None] = [None] * len(futures)
            for fut in as_completed(futures):
                q = where[fut.key]
                lo, hi = bounds[q]
                try:
                    results[q] = fut.result()
                except Exception as e:  # a worker died or the chunk raised: its rows get the message
                    results[q] = _empty_outcome(hi - lo, n, f"chunk failed on the Dask worker: "
                                                            f"{' '.join(str(e).split()) or type(e).__name__}")
                done += hi - lo
                if report is not None:
                    report(done, R)
            outcomes = results  # type: ignore[assignment]
    finally:
        if close_bar is not None:
            close_bar()
        if owned:
            cl.close()

    df = _assemble(b, names, cols, index, res, outcomes, bounds, theory_cols)
    df.attrs["interrupted"] = any(o["interrupted"] for o in outcomes)
    df.attrs["elapsed"] = time.perf_counter() - t_start
    df.attrs["theory_params"] = _attrs_theory(b)
    return df


def _attrs_theory(b: SweepBase):
    if not _theory_applies(b) or not b.pairs[0].symmetric:
        return None
    p = b.pairs[0]
    return dict(a=float(b.plant.A[0, 0]), b=float(b.plant.B[0, 0]), c=float(b.plant.C[0, 0]),
                alpha=p.alpha[0], mu=p.mu[0], delta=p.delta[0], x0=float(b.initial_state[0]))


def _assemble(b, names, cols, index, res, outcomes, bounds, theory_cols):
    import neurospike_cpp as cpp
    import pandas as pd

    R = res["R"]
    n = b.plant.nstates

    def cat(k):
        return np.concatenate([o[k] for o in outcomes])

    term = cat("termination")
    errors = [e for o in outcomes for e in o["error"]]
    failed = np.array([e is not None for e in errors], dtype=bool)
    codes = {int(v.value): k for k, v in cpp.Termination.__members__.items()}
    table = np.array(["ERROR"] * (max(codes) + 2), dtype=object)  # the last entry is code -1
    for c, k in codes.items():
        table[c] = k
    term_str = table[np.where(failed | (term < 0) | (term > max(codes)), -1, term)]
    t_end = cat("t_end")
    window = res["window"]
    ub = cat("max_abs_x_window")
    uy = cat("max_abs_y_window")
    mw = cat("min_isi_window")
    before_window = ~(t_end >= window)  # the run stopped before its window: no steady-state figures
    ub[before_window] = np.nan
    uy[before_window] = np.nan
    mw[before_window] = np.nan
    final = np.concatenate([o["final_state"] for o in outcomes], axis=0)
    data: dict[str, Any] = {nm: cols[nm] for nm in names}
    spikes = pd.array(cat("spikes"), dtype="Int64")
    steps = pd.array(cat("steps"), dtype="Int64")
    spikes[failed] = pd.NA
    steps[failed] = pd.NA
    data["spikes"] = spikes
    data["steps"] = steps
    data["termination"] = term_str
    data["t_end"] = t_end
    data["last_spike_time"] = cat("last_spike_time")
    data["min_isi"] = cat("min_isi")
    data["min_isi_window"] = mw
    data["ultimate_bound"] = ub
    data["max_abs_y_window"] = uy
    for i in range(n):
        data[f"x_final_{i}"] = final[:, i]
    Bm = res["mats"]["B"] if "B" in res["mats"] else b.plant.B[None]
    inputs = [p.input for p in b.pairs]
    colmax = np.max(np.abs(Bm[:, :, inputs]), axis=1)  # (rows or 1, K): largest entry of each kicked column
    kick = np.max(colmax[:, :, None] * res["neuron"]["alpha"], axis=(1, 2))
    scale = np.maximum(np.max(np.abs(res["x0"]), axis=1), kick)
    stopped_bad = np.isin(term_str, ("STATE_BOUND", "NON_FINITE"))
    x0max = np.max(np.abs(res["x0"]), axis=1)
    with np.errstate(invalid="ignore"):
        fin = np.max(np.abs(final), axis=1)
        big = (np.fmax(ub, fin) > _DIVERGED_FACTOR * scale) | (fin > np.maximum(x0max, _DIVERGED_FACTOR * kick))
    div = pd.array(stopped_bad | np.nan_to_num(big, nan=False).astype(bool), dtype="boolean")
    div[failed] = pd.NA
    data["diverged"] = div
    data["error"] = np.array(errors, dtype=object)
    for k, v in theory_cols.items():  # no figures for a row that could not be made
        v = v.copy()
        v[failed] = pd.NA if k == "theorem_holds" else np.nan
        data[k] = v
    df = pd.DataFrame(data, index=index if not isinstance(index, range) else None)
    if isinstance(index, range):
        df.index = pd.RangeIndex(R)
    events = {}
    for o, (lo, _) in zip(outcomes, bounds):
        for r, ev in o["events"].items():
            events[lo + int(r)] = ev
    df.attrs["events"] = events
    return df


# ----------------------------------------------------------------------------------------------- one row
def row_arguments(base, params: Mapping[str, float], *, window_start: float | None = None) -> dict:
    """Keyword arguments of ``ns.simulate`` reproducing the sweep's run for one row of parameters.

    ``ns.simulate(**row_arguments(base, {"delta": 0.2}), record_events=False).metrics`` matches the
    sweep's row (same signals, same window).
    """
    b = _as_base(base)
    if window_start is not None:
        b = dataclasses.replace(b, window_start=_real(window_start, "window_start"))
    names, cols, _ = _grid_columns([dict(params)] if params else [{"t_final": b.t_final}], b)
    res = _resolve(b, names, cols)
    specs, idx = _system_specs(b, res)
    spec = specs[int(idx[0])]
    from .neurons import NeuronPair
    from .plant import Plant

    pairs = [NeuronPair(alpha=tuple(spec["alpha"][k]), mu=tuple(spec["mu"][k]), delta=tuple(spec["delta"][k]),
                        output=spec["output"][k], input=spec["input"][k]) for k in range(len(spec["output"]))]
    dist = _build_signal(spec["disturbance"])
    kw = dict(plant=Plant(spec["A"], spec["B"], spec["C"]), pairs=pairs, t_final=float(res["t_final"][0]),
              initial_state=res["x0"][0].copy(), max_jumps=int(b.max_jumps), state_bound=float(b.state_bound),
              window_start=float(res["window"][0]), noise=_build_signal(spec["noise"]))
    if b.initial_potentials is not None:
        kw["initial_potentials"] = np.array(b.initial_potentials)
    if dist is not None:
        kw["disturbance"] = dist
        if spec["E"] is not None:
            kw["disturbance_matrix"] = spec["E"]
    return kw
