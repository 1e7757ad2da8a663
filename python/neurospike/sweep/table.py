"""The table of a sweep: one row of metrics per run, and Theorem 1's figures beside them."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..theory import formulas as _typed_formulas
from ..theory.records import REL_TOL
from ..arc import no_data, spike_rates, window_bound
from ..engine import Termination
from .base import NEURON_KEYS, SweepBase

__all__ = ["THEORY_COLUMNS", "theory_applies", "theory_columns", "theory_params", "assemble", "rate_columns"]

_DIVERGED_FACTOR = 10.0
_PANDAS_3 = int(pd.__version__.split(".")[0]) >= 3
# Theorem 1's closed forms are plain arithmetic, so they take arrays as well as the floats they
# are annotated with: one definition of each formula, evaluated on whole columns here.
formulas: Any = _typed_formulas
THEORY_COLUMNS = ("rho_min", "rho", "delta_bound", "delta_max", "psi", "region", "guaranteed_bound", "tau",
                  "theorem_holds")


def theory_applies(b: SweepBase) -> bool:
    """True if the base's structure fits Theorem 1 (scalar plant, one pair, no signals, zero potentials)."""
    pl = b.plant
    if (pl.nstates, pl.ninputs, pl.noutputs, len(b.pairs)) != (1, 1, 1, 1):
        return False
    if b.noise is not None or b.disturbance is not None:
        return False
    return b.initial_potentials is None or not np.any(np.asarray(b.initial_potentials) != 0)


def theory_columns(b: SweepBase, res: dict, rho: float | None) -> dict[str, np.ndarray]:
    """Theorem 1's columns of every row, vectorised: the values :func:`neurospike.theory.guarantee`
    (at ``rho``, or :func:`neurospike.theory.best_rho`) gives, row by row, to rounding."""
    R = res["R"]
    out: dict[str, Any] = {k: np.full(R, np.nan) for k in THEORY_COLUMNS if k != "theorem_holds"}
    if not theory_applies(b):
        out["theorem_holds"] = pd.array([pd.NA] * R, dtype="boolean")
        return out
    a_, b_, c_ = (res["mats"][M][:, 0, 0] if M in res["mats"] else np.full(R, float(getattr(b.plant, M)[0, 0]))
                  for M in ("A", "B", "C"))
    al, mu, de = (res["neuron"][q] for q in NEURON_KEYS)
    sym = (al[:, 0, 0] == al[:, 0, 1]) & (mu[:, 0, 0] == mu[:, 0, 1]) & (de[:, 0, 0] == de[:, 0, 1])
    alpha, mu_, delta, x0 = al[:, 0, 0], mu[:, 0, 0], de[:, 0, 0], res["x0"][:, 0]
    # guarantee raises (no figures) unless alpha > 0, delta > 0, mu >= 0, a > 0 and c b > 0
    ok = sym & (alpha > 0) & (delta > 0) & (mu_ >= 0) & (a_ > 0) & (c_ * b_ > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        rmin = formulas.rho_min_of(a_, alpha, mu_, delta, b_, c_)
        dmax = c_ * b_ * alpha / (mu_ + a_)
        r = np.where(rmin < 1.0, rmin, np.nan) if rho is None else np.full(R, float(rho))
        has_rho = ok & np.isfinite(r)
        amp = np.abs(b_) * alpha
        psi = amp * formulas.psi_unit(r)
        smin = formulas.sigma_min(r)
        cover = np.abs(x0) / psi
        sigma = np.where(cover < 1.0, np.maximum(smin, cover), smin)
        region = sigma * psi
        dbound = formulas.delta_bound(a_, alpha, mu_, r, b_, c_)
        tau = delta / (np.abs(c_) * (psi + 2.0 * amp))
        holds = (_leq(delta, dbound) & _leq(smin, sigma) & (sigma < 1.0) & _leq(np.abs(x0), region))
    out["rho_min"] = np.where(ok, rmin, np.nan)
    out["delta_max"] = np.where(ok, dmax, np.nan)
    for k, v in (("rho", r), ("delta_bound", dbound), ("psi", psi), ("region", region),
                 ("guaranteed_bound", 2.0 * amp), ("tau", tau)):
        out[k] = np.where(has_rho, v, np.nan)
    # no admissible rho (rho_min >= 1): the theorem does not hold; not applicable: <NA>
    out["theorem_holds"] = pd.arrays.BooleanArray(np.where(has_rho, holds, False), ~ok)
    return out


def _leq(value: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """:func:`neurospike.theory.records.leq` on arrays (``value <= bound`` up to a few ulps)."""
    return value <= bound + REL_TOL * np.maximum(np.abs(value), np.abs(bound))


def rate_columns(pairs: int, window: np.ndarray, outcome: dict) -> dict[str, Any]:
    """``spikes_window``, ``spike_rate`` and ``pair{k}.spike_rate{l}`` of every row of a chunk
    whose spike trains were all kept: :func:`neurospike.arc.spike_rates` over ``[window_start,
    t_end]``, the window of the row's ultimate bound (NaN and <NA> where the row stopped before
    it or was not run)."""
    t_end = np.asarray(outcome["t_end"], dtype=float)
    R = t_end.size
    count = pd.array([pd.NA] * R, dtype="Int64")
    total = np.full(R, np.nan)
    per = np.full((R, pairs, 2), np.nan)
    for r in range(R):
        ev = outcome["events"].get(r)
        if ev is None or not t_end[r] >= window[r]:
            continue
        total[r], per[r], count[r] = spike_rates(ev["time"], ev["pair"], ev["neuron"], pairs, (window[r], t_end[r]))
    out: dict[str, Any] = {"spikes_window": count, "spike_rate": total}
    for k in range(pairs):
        for l in (0, 1):
            out[f"pair{k}.spike_rate{l + 1}"] = per[:, k, l]
    return out


def theory_params(b: SweepBase):
    if not theory_applies(b) or not b.pairs[0].symmetric:
        return None
    p = b.pairs[0]
    return dict(a=float(b.plant.A[0, 0]), b=float(b.plant.B[0, 0]), c=float(b.plant.C[0, 0]),
                alpha=p.alpha[0], mu=p.mu[0], delta=p.delta[0], x0=float(b.initial_state[0]))


def assemble(b, names, cols, index, res, outcomes, bounds, theory_cols):
    R = res["R"]
    n = b.plant.nstates

    def cat(k):
        return np.concatenate([o[k] for o in outcomes])

    term = cat("termination")
    errors = [e for o in outcomes for e in o["error"]]
    failed = np.array([e is not None for e in errors], dtype=bool)
    codes = {int(v.value): k for k, v in Termination.__members__.items()}
    table = np.array(["ERROR"] * (max(codes) + 2), dtype=object)  # the last entry is code -1
    for c, k in codes.items():
        table[c] = k
    term_str = table[np.where(failed | (term < 0) | (term > max(codes)), -1, term)]
    t_end = cat("t_end")
    window = res["window"]
    final = np.concatenate([o["final_state"] for o in outcomes], axis=0)
    # The figures of neurospike.arc.figures, from the engine's running ones: the same values as
    # summary() of the same run, NaN for "no data".
    with np.errstate(invalid="ignore"):
        final_abs = np.max(np.abs(final), axis=1, initial=0.0)
    ub = window_bound(cat("max_abs_x_window"), final_abs, t_end, window)
    uy = cat("max_abs_y_window")
    mw = no_data(cat("min_isi_window"))
    before_window = ~(t_end >= window)  # the run stopped before its window: no steady-state figures
    uy[before_window] = np.nan
    mw[before_window] = np.nan
    data: dict[str, Any] = {nm: cols[nm] for nm in names}
    spikes = pd.array(cat("spikes"), dtype="Int64")
    steps = pd.array(cat("steps"), dtype="Int64")
    spikes[failed] = pd.NA
    steps[failed] = pd.NA
    data["spikes"] = spikes
    data["steps"] = steps
    data["termination"] = term_str
    data["flow"] = np.concatenate([o.get("flow", np.full(len(o["error"]), "", dtype=object)) for o in outcomes])
    data["t_end"] = t_end
    data["last_spike_time"] = cat("last_spike_time")
    data["min_isi"] = no_data(cat("min_isi"))
    data["min_isi_window"] = mw
    data["ultimate_bound"] = ub
    data["max_abs_y_window"] = uy
    if len(outcomes) == 1 and "rates" in outcomes[0]:  # sweep(..., spike_rates=True): a row not run has NaN
        data.update(outcomes[0]["rates"])
    for i in range(n):
        data[f"x_final_{i}"] = final[:, i]
    Bm = res["mats"]["B"] if "B" in res["mats"] else b.plant.B[None]
    inputs = [p.input for p in b.pairs]
    colmax = np.max(np.abs(Bm[:, :, inputs]), axis=1)  # (rows or 1, K): largest entry of each kicked column
    kick = np.max(colmax[:, :, None] * res["neuron"]["alpha"], axis=(1, 2))
    scale = np.maximum(np.max(np.abs(res["x0"]), axis=1), kick)
    stopped_bad = np.isin(term_str, ("STATE_BOUND", "NON_FINITE", "DIVERGED"))
    x0max = np.max(np.abs(res["x0"]), axis=1)
    with np.errstate(invalid="ignore"):
        fin = np.max(np.abs(final), axis=1)
        big = (np.fmax(ub, fin) > _DIVERGED_FACTOR * scale) | (fin > np.maximum(x0max, _DIVERGED_FACTOR * kick))
    div = pd.array(stopped_bad | np.nan_to_num(big, nan=False).astype(bool), dtype="boolean")
    div[failed] = pd.NA
    data["diverged"] = div
    # always pandas' string dtype (missing: NaN), whether or not this chunk has an error, so that
    # chunks concatenate to the dtype one chunk would give
    data["error"] = pd.array(np.array(errors, dtype=object), dtype="str") if _PANDAS_3 else np.array(errors, dtype=object)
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
