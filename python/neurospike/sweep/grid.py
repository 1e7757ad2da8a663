"""The grid of a sweep: parameter names, their values per row, and the engine systems they make."""

from __future__ import annotations

import dataclasses
import numbers
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InvalidInputError
from ..neurons import NeuronPair
from ..plant import Plant
from ..signals import PiecewiseLinear
from ..validation import finite_real
from .base import NEURON_KEYS, SIGNALS, SweepBase, as_base

__all__ = ["parameter_names", "grid_columns", "resolve", "system_specs", "build_signal", "pairs_of_spec", "unique_rows",
           "row_arguments"]


# ----------------------------------------------------------------------------------------------- names
_RE_NEURON = re.compile(r"^(alpha|mu|delta)([12])?$")
_RE_PAIR = re.compile(r"^pair(\d+)\.(alpha|mu|delta)([12])?$")
_RE_X0 = re.compile(r"^x0(?:_(\d+))?$")
_RE_MAT = re.compile(r"^([ABC])\[\s*(\d+)\s*,\s*(\d+)\s*\]$")
_RE_SIG = re.compile(r"^(noise|disturbance)\.(amplitude|step)$")


def parameter_names(base) -> list[str]:
    """The grid names a base accepts (``pair{k}``, ``x0_{i}`` and ``A[i,j]`` spelt out)."""
    b = as_base(base)
    n, m, p, K = b.plant.nstates, b.plant.ninputs, b.plant.noutputs, len(b.pairs)
    out = [f"{k}{s}" for k in NEURON_KEYS for s in ("", "1", "2")]
    out += [f"pair{k}.{q}{s}" for k in range(K) for q in NEURON_KEYS for s in ("", "1", "2")] if K > 1 else []
    out += ["x0"] + [f"x0_{i}" for i in range(n)] + ["t_final", "window_start"]
    if any(isinstance(getattr(b, s), Mapping) for s in SIGNALS):
        out.append("seed")
    out += [f"{s}.{q}" for s in SIGNALS if isinstance(getattr(b, s), Mapping) for q in ("amplitude", "step")]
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
        return ("seed", 0, None) if any(isinstance(getattr(b, s), Mapping) for s in SIGNALS) else None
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
def grid_columns(grid, b: SweepBase) -> tuple[list[str], dict[str, np.ndarray], Any]:
    """Names (in order), the per-row columns and the index of the result.

    In a list of dicts a row without a name takes the base's value of it (if it has a single one).
    """
    if isinstance(grid, pd.DataFrame):
        names = [str(c) if not isinstance(c, str) else c for c in grid.columns]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"grid has repeated columns: {names}")
        if not names or len(grid) == 0:
            raise InvalidInputError("the grid is empty: no runs to make")
        cols = {nm: _numeric(grid[c].to_numpy(), nm) for nm, c in zip(names, grid.columns)}
        return names, cols, grid.index
    if isinstance(grid, Mapping):
        if not grid:
            raise InvalidInputError("the grid is empty: no runs to make")
        names = list(grid)
        values = []
        for nm in names:
            v = grid[nm]
            if isinstance(v, (str, bytes)):
                raise InvalidInputError(f"grid[{nm!r}] must be numbers, got {v!r}")
            arr = np.atleast_1d(np.asarray(v, dtype=object) if isinstance(v, (list, tuple)) else np.asarray(v))
            if arr.dtype != object and arr.dtype.kind not in "fiub":
                arr = arr.astype(object)
            if arr.ndim != 1:
                raise InvalidInputError(f"grid[{nm!r}] must be a flat list of values, got shape {arr.shape}")
            if arr.size == 0:
                raise InvalidInputError(f"grid[{nm!r}] is empty: no runs to make")
            values.append(_numeric(arr, nm))
        shape = [v.size for v in values]
        total = int(np.prod(shape, dtype=np.int64))
        idx = np.indices(shape).reshape(len(shape), -1)  # C order: the last name varies fastest
        cols = {nm: v[idx[d]] for d, (nm, v) in enumerate(zip(names, values))}
        return names, cols, range(total)
    if isinstance(grid, Sequence) and not isinstance(grid, (str, bytes)):
        rows = list(grid)
        if not rows:
            raise InvalidInputError("the grid is empty: no runs to make")
        for i, r in enumerate(rows):
            if not isinstance(r, Mapping):
                raise InvalidInputError(f"grid rows must be dicts, row {i} is {type(r).__name__}")
        names = list(dict.fromkeys(k for r in rows for k in r))  # every key, in order of appearance
        if not names:
            raise InvalidInputError("the grid rows have no parameters")
        cols = {}
        for nm in names:
            if any(nm not in r for r in rows):
                fill = _base_value(nm, b)
                if fill is None:
                    i = next(i for i, r in enumerate(rows) if nm not in r)
                    raise InvalidInputError(f"grid row {i} has no {nm!r}, and the base has no single value of it to use")
            else:
                fill = None
            cols[nm] = _numeric(np.array([r.get(nm, fill) for r in rows], dtype=object), nm)
        return names, cols, range(len(rows))
    raise InvalidInputError(f"grid must be a mapping of names to values, a pandas DataFrame or a list of dicts, "
                     f"got {type(grid).__name__}")


def _base_value(name: str, b: SweepBase):
    """The base's value of a grid name, or None if it has none or several (or the name is unknown)."""
    pn = _parse_name(name, b)
    if pn is None:
        raise InvalidInputError(f"unknown sweep parameter {name!r}; valid names for this base: "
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
                raise InvalidInputError(f"{name}: value {i} must be a real number, got {v!r}")
    elif arr.dtype.kind not in "fiu":
        raise InvalidInputError(f"{name}: values must be real numbers, got dtype {arr.dtype}")
    out = arr.astype(float).reshape(-1)
    bad = ~np.isfinite(out)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InvalidInputError(f"{name}: value {i} is not finite ({out[i]})")
    return out


# ----------------------------------------------------------------------------------------------- rows
def resolve(b: SweepBase, names: list[str], cols: dict[str, np.ndarray]) -> dict:
    """Per-row plain data (vectorised over rows)."""
    parsed = {}
    for nm in names:
        pn = _parse_name(nm, b)
        if pn is None:
            raise InvalidInputError(f"unknown sweep parameter {nm!r}; valid names for this base: "
                             f"{', '.join(parameter_names(b))}")
        parsed[nm] = pn
    R = len(next(iter(cols.values())))
    neuron = {q: np.tile(np.array([getattr(p, q) for p in b.pairs], float), (R, 1, 1)) for q in NEURON_KEYS}
    x0 = np.tile(b.initial_state, (R, 1))
    mats = {"A": b.plant.A, "B": b.plant.B, "C": b.plant.C}
    mat_rows: dict[str, np.ndarray] = {}
    t_final = np.full(R, b.t_final)
    window = None if b.window_start is None else np.full(R, b.window_start)
    seed = None
    sig_over: dict[tuple[str, str], np.ndarray] = {}
    entries: set[tuple[str, int, int]] = set()
    swept_neuron: set[str] = set()
    for nm in sorted(names, key=lambda s: parsed[s][1]):  # stable: specific names last
        kind, _, det = parsed[nm]
        v = cols[nm]
        if kind == "neuron":
            q, ks, ls = det
            swept_neuron.add(q)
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
                raise InvalidInputError("seed: values must be non-negative integers")
            seed = v.astype(np.int64)
        elif kind == "signal":
            sig_over[det] = v
        elif kind == "matrix":
            M, i, j = det
            entries.add(det)
            if M not in mat_rows:
                mat_rows[M] = np.tile(mats[M], (R, 1, 1))
            mat_rows[M][:, i, j] = v
    if window is None:
        window = t_final / 2
    return dict(R=R, neuron=neuron, x0=x0, mats=mat_rows, t_final=t_final, window=window, seed=seed,
                sig_over=sig_over, entries=sorted(entries), swept_neuron=sorted(swept_neuron))


def _signal_spec(b: SweepBase, name: str, res: dict, r: int, channels: int):
    """Plain description of a row's signal: None, ("pl", times, values, after) or ("random", kwargs)."""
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


def unique_rows(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first row of each distinct row, code of every row), codes in order of first appearance.

    Hashes column by column (``pandas.factorize``) instead of sorting rows, which is much faster
    than ``np.unique(axis=0)`` for long grids.
    """
    R = key.shape[0]
    codes = np.zeros(R, dtype=np.int64)
    for j in range(key.shape[1]):
        col, uniq = pd.factorize(key[:, j])
        if uniq.size > 1:
            codes, _ = pd.factorize(codes * uniq.size + col)
    _, first = np.unique(codes, return_index=True)
    return first, codes.astype(np.int64)


def system_specs(b: SweepBase, res: dict) -> tuple[list[dict], np.ndarray]:
    """Unique engine systems (plain data) and each row's index into them."""
    R = res["R"]
    parts = [res["neuron"][q].reshape(R, -1) for q in NEURON_KEYS]
    parts += [res["mats"][M].reshape(R, -1) for M in sorted(res["mats"])]
    has_random = any(isinstance(getattr(b, s), Mapping) for s in SIGNALS)
    if has_random:
        parts.append(res["t_final"].reshape(R, 1))
        if res["seed"] is not None:
            parts.append(res["seed"].astype(float).reshape(R, 1))
        parts += [v.reshape(R, 1) for _, v in sorted(res["sig_over"].items())]
    key = np.hstack(parts)
    first, inverse = unique_rows(key)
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


def build_signal(spec):
    if spec is None:
        return None
    if spec[0] == "pl":
        return PiecewiseLinear(spec[1], spec[2], after=spec[3])
    kw = dict(spec[1])
    return PiecewiseLinear.uniform_random(kw.pop("t_final"), kw.pop("step"), kw.pop("amplitude"), **kw)


# ----------------------------------------------------------------------------------------------- one row
def pairs_of_spec(spec: dict) -> list[NeuronPair]:
    """The neuron pairs of a system spec (ValueError naming the pair on a bad value)."""
    pairs = []
    for k in range(len(spec["output"])):
        try:
            pairs.append(NeuronPair(alpha=tuple(spec["alpha"][k]), mu=tuple(spec["mu"][k]),
                                    delta=tuple(spec["delta"][k]), output=int(spec["output"][k]),
                                    input=int(spec["input"][k])))
        except ValueError as e:
            raise InvalidInputError(f"pair {k}: {e}") from None
    return pairs


def row_arguments(base, params: Mapping[str, float], *, window_start: float | None = None) -> dict:
    """Keyword arguments of ``ns.simulate`` reproducing the sweep's run for one row of parameters.

    ``ns.simulate(**row_arguments(base, {"delta": 0.2}), record_events=False).metrics`` matches the
    sweep's row (same signals, same window).
    """
    b = as_base(base)
    if window_start is not None:
        b = dataclasses.replace(b, window_start=finite_real(window_start, "window_start"))
    names, cols, _ = grid_columns([dict(params)] if params else [{"t_final": b.t_final}], b)
    res = resolve(b, names, cols)
    specs, idx = system_specs(b, res)
    spec = specs[int(idx[0])]
    dist = build_signal(spec["disturbance"])
    kw = dict(plant=Plant(spec["A"], spec["B"], spec["C"]), pairs=pairs_of_spec(spec), t_final=float(res["t_final"][0]),
              initial_state=res["x0"][0].copy(), max_jumps=int(b.max_jumps), state_bound=float(b.state_bound),
              window_start=float(res["window"][0]), noise=build_signal(spec["noise"]))
    if b.initial_potentials is not None:
        kw["initial_potentials"] = np.array(b.initial_potentials)
    if dist is not None:
        kw["disturbance"] = dist
        if spec["E"] is not None:
            kw["disturbance_matrix"] = spec["E"]
    return kw
