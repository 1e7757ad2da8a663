"""Comparison of a spike train with the reference, timing, and the settings of every tool."""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from typing import Callable

import numpy as np

from .fixed_step import fixed_step, fixed_step_loop
from .heyoka_taylor import HeyokaLoop
from .neurospike_run import neurospike_model, simulate_neurospike
from .problems import PROBLEMS, ClosedLoop, Problem, Spikes
from .scipy_ivp import simulate_solve_ivp

HEYOKA_TOLS_QUICK = (1e-6, 1e-15)
HEYOKA_TOLS = (1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-14, 1e-16)


def fmt_time(s: float) -> str:
    """A duration in the unit that suits it."""
    if s < 1e-6:
        return f"{s * 1e9:.0f} ns"
    if s < 1e-3:
        return f"{s * 1e6:.1f} µs"
    if s < 1:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


@dataclasses.dataclass(frozen=True)
class Comparison:
    max_error: float  # max |t - t_ref| over matched spikes (nan if none matched)
    matched: int
    missed: int  # reference spikes without a partner
    extra: int  # tool spikes without a partner
    sequence_ok: bool  # identical (pair, neuron) sequence, nothing missed or extra


def compare(ref: Spikes, got: Spikes) -> Comparison:
    """Pair tool spikes with reference spikes, in time order.

    A tool spike is the partner of reference spike i when it has the same (pair, neuron)
    and lies closer to t_i than half the gap to the neighbouring reference spikes (so it
    cannot be taken for one of them).  Both trains are walked once; what is left unpaired
    counts as missed (reference) or extra (tool).
    """
    tr, tg = ref.time, got.time
    N, M = len(tr), len(tg)
    if N == 0:
        return Comparison(math.nan, 0, 0, M, M == 0)
    # Gaps to the neighbouring distinct instants (simultaneous spikes share one instant).
    instants = np.unique(tr)
    gaps = np.diff(instants)
    at = np.searchsorted(instants, tr)
    left = np.concatenate(([np.inf], gaps))[at]
    right = np.concatenate((gaps, [np.inf]))[at]
    window = 0.5 * np.minimum(left, right)
    i = j = matched = missed = extra = 0
    err = 0.0
    while i < N and j < M:
        d = tg[j] - tr[i]
        if abs(d) < window[i] and got.pair[j] == ref.pair[i] and got.neuron[j] == ref.neuron[i]:
            err = max(err, abs(d))
            matched += 1
            i += 1
            j += 1
        elif tg[j] < tr[i]:
            extra += 1
            j += 1
        else:
            missed += 1
            i += 1
    missed += N - i
    extra += M - j
    return Comparison(err if matched else math.nan, matched, missed, extra, missed == 0 and extra == 0)


def time_call(fn: Callable[[], Spikes], repeats: int, min_sample: float = 0.05) -> tuple[list, Spikes]:
    """Wall-time samples (seconds per call) of `repeats` samples; a sample of a fast call
    averages enough calls (timeit's autorange idea) to last at least `min_sample` seconds."""
    t0 = time.perf_counter()
    result = fn()
    first = time.perf_counter() - t0
    inner = 1 if first >= min_sample else int(min(10**5, math.ceil(min_sample / max(first, 1e-7))))
    samples = [first] if inner == 1 else []
    if first > 1.0:
        repeats = min(repeats, 3)  # long runs: three samples are enough for a median
    while len(samples) < repeats:
        t0 = time.perf_counter()
        for _ in range(inner):
            result = fn()
        samples.append((time.perf_counter() - t0) / inner)
    return samples, result


@dataclasses.dataclass(frozen=True)
class Setting:
    tool: str  # "neurospike", "heyoka", "RK45", "DOP853", "LSODA", "Euler", "RK4"
    label: str  # e.g. "rtol=1e-06"
    param: float  # tol, rtol or dt (nan for neurospike)
    run: Callable[[Problem, float], Spikes]
    build_seconds: float = math.nan  # building the tool's model (heyoka: compiling it), untimed


def _heyoka_settings(problem: Problem, loop: ClosedLoop, tols) -> list:
    out = []
    for tol in tols:
        t0 = time.perf_counter()
        h = HeyokaLoop(problem.A, problem.B, problem.C, problem.pairs, tol=tol, loop=loop)
        out.append(Setting("heyoka", f"tol={tol:.0e}", tol, lambda p, T, h=h: h.simulate(p.x0, T),
                           time.perf_counter() - t0))
    return out


def settings(quick: bool, horizon_by_problem: dict, step_budget: float, with_heyoka: bool = True,
             problems=PROBLEMS) -> dict:
    """Tool settings per problem key."""
    rtols = [1e-6, 1e-10] if quick else [10.0**-e for e in range(3, 13)]
    dts = [1e-3, 1e-4] if quick else [10.0**-e for e in range(2, 7)]
    out = {}
    for problem in problems:
        # Every tool's model (neurospike's Plant and NeuronPairs, the peers' matrices) is built
        # once per problem, outside the timed calls: a user defines the model once.
        model = neurospike_model(problem.A, problem.B, problem.C, problem.pairs)
        loop = ClosedLoop(problem.A, problem.B, problem.C, problem.pairs)
        s = [Setting("neurospike", "", math.nan,
                     lambda p, T, m=model: simulate_neurospike(p.A, p.B, p.C, p.pairs, p.x0, T, model=m))]
        if with_heyoka:
            s += _heyoka_settings(problem, loop, HEYOKA_TOLS_QUICK if quick else HEYOKA_TOLS)
        for method in ("RK45", "DOP853", "LSODA"):
            for rtol in rtols:
                s.append(Setting(method, f"rtol={rtol:.0e}", rtol,
                                 lambda p, T, m=method, r=rtol, lp=loop: simulate_solve_ivp(
                                     p.A, p.B, p.C, p.pairs, p.x0, T, method=m, rtol=r, loop=lp)))
        for scheme, name in (("euler", "Euler"), ("rk4", "RK4")):
            for dt in dts:
                if horizon_by_problem[problem.key] / dt > step_budget:
                    continue  # keeps the full run under 10 minutes; reported as skipped
                s.append(Setting(name, f"dt={dt:.0e}", dt,
                                 lambda p, T, sc=scheme, h=dt, lp=loop: fixed_step(p.A, p.B, p.C, p.pairs, p.x0, T,
                                                                                   scheme=sc, dt=h, loop=lp)))
        out[problem.key] = s
    return out


@dataclasses.dataclass(frozen=True)
class Row:
    problem: str
    tool: str
    label: str
    param: float
    seconds: float  # median wall time of one simulation of the horizon
    per_spike: float  # seconds / reference spikes in the horizon
    cmp: Comparison


def why_insane(tool: str, param: float, got: Spikes, ref, K: int) -> str | None:
    """Why a peer's output is not a sane spike train for its setting, or None."""
    N = len(ref.spikes)
    t = got.time
    if len(t) and (np.any(np.diff(t) < 0) or t[0] < 0 or t[-1] > ref.horizon):
        return "spike times not sorted or outside the horizon"
    if np.any((got.pair < 0) | (got.pair >= K)) or np.any((got.neuron != 1) & (got.neuron != 2)):
        return "invalid (pair, neuron) labels"
    if not 0.5 * N <= len(got) <= 2 * N:
        return f"{len(got)} spikes where the reference has {N}"
    if tool in ("RK45", "DOP853", "LSODA") and param <= 1e-10:
        c = compare(ref.spikes, got)
        if not (c.sequence_ok and c.max_error <= 1e-6):
            return f"error {c.max_error:.1e}, missed {c.missed}, extra {c.extra} at rtol={param:g}"
    if tool == "heyoka" and param <= 1e-10:
        c = compare(ref.spikes, got)
        if not (c.sequence_ok and c.max_error <= 1e-6):
            return f"error {c.max_error:.1e}, missed {c.missed}, extra {c.extra} at tol={param:g}"
    if tool in ("Euler", "RK4") and N and len(got):
        # A clock-driven spike lands on the first grid point at or after the crossing.
        err = got.time[0] - ref.spikes.time[0]
        same = got.pair[0] == ref.spikes.pair[0] and got.neuron[0] == ref.spikes.neuron[0]
        if N > 1 and ref.spikes.time[1] - ref.spikes.time[0] <= 2 * param:
            same = True  # the first two spikes may share a grid step and fire there in pair order
        if not (same and -1e-9 <= err <= 2 * param):
            return f"first spike off by {err:.1e} (or wrong neuron) at dt={param:g}"
    return None


def loop_cost_note() -> str:
    """Cost per step of the per-step Python loop vs. the vectorised one (scalar problem)."""
    p = PROBLEMS[0]
    T_loop, dt_loop, T_vec, dt_vec = 1.0, 1e-4, p.t_final, 1e-5
    out = []
    for scheme, name in (("euler", "Euler"), ("rk4", "RK4")):
        loop, _ = time_call(lambda: fixed_step_loop(p.A, p.B, p.C, p.pairs, p.x0, T_loop, scheme=scheme,
                                                    dt=dt_loop), 3)
        vec, _ = time_call(lambda: fixed_step(p.A, p.B, p.C, p.pairs, p.x0, T_vec, scheme=scheme, dt=dt_vec), 3)
        lp, vp = statistics.median(loop) / (T_loop / dt_loop), statistics.median(vec) / (T_vec / dt_vec)
        out.append(f"{name} {fmt_time(lp)}/step as a per-step loop vs. {fmt_time(vp)}/step vectorised "
                   f"({lp / vp:.0f}x)")
    return "Fixed-step cost (scalar problem, dt = 1e-5): " + "; ".join(out) + "."


def call_overhead_note(rows: list) -> str:
    """neurospike's fixed cost per call, measured as a run over a horizon too short for a spike."""
    out = []
    for problem in PROBLEMS:
        model = neurospike_model(problem.A, problem.B, problem.C, problem.pairs)
        empty, got = time_call(lambda: simulate_neurospike(problem.A, problem.B, problem.C, problem.pairs, problem.x0,
                                                            1e-9, model=model), 5)
        assert len(got) == 0
        total = next(r.seconds for r in rows if r.problem == problem.key and r.tool == "neurospike")
        out.append(f"{problem.key} {fmt_time(statistics.median(empty))} of {fmt_time(total)}")
    return ("neurospike's fixed cost per call (a run too short for any spike: validation, the engine call, "
            "building the result), of the whole call: " + "; ".join(out) + ".")
