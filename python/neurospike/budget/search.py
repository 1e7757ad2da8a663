r"""A spiking controller for a spike budget: the least steady-state spike rate whose certified
ultimate bound is at most ``b``.

What is optimised, and how
--------------------------
Every pair ``k`` gets gain ``alpha_k / delta = s g_k`` (``g`` from a base gain ``K``, by
default an LQR state feedback, through :func:`neurospike.theory.design_from_gain`), one leak
``mu`` shared by every pair and one threshold ``delta`` shared by every pair. Three facts shape
the search:

* **Homogeneity.** Scaling ``(x, xi, delta, alpha)`` by ``c > 0`` maps solutions to solutions
  with the same spike times (flows are linear, thresholds and kicks scale). Without
  disturbance and noise, the steady-state rate at fixed ``(s, mu)`` therefore does not depend
  on ``delta``, hence not on ``b``; only the transient from a given initial state does.
* **The bound is affine in delta** at fixed ``(s, mu)`` (:mod:`.threshold`): the largest
  certified ``delta`` is computed *exactly* from ``b`` (no bisection). It is the choice here:
  with signals a larger threshold makes the noise relatively smaller, and from a given state
  a larger kick ``alpha = s g delta`` needs fewer spikes to bring it in.
* **The rate depends on (s, mu)** in ways no formula gives: it is *searched*, on a grid in
  ``log s`` and in the relative leak ``nu = mu / sigma(s)`` (``sigma`` the decay rate of
  ``A - s B K C``; the least rates lie along ``mu ~ sigma``), refined round by round around
  the three best points, each round's candidates simulated in one call of the C++ batch engine
  (``engine.run_batch``). The search's bounds are floating-point ones; loops damped less than
  2% are skipped.

The objective is the simulated steady-state spike rate (:func:`neurospike.arc.spike_rates` over
``[window_start, t_final]``, all neurons), the largest over the initial states (the given ones,
which may sample a region, and their ``spread`` copies), ties broken by the most spikes of a
whole run. A candidate whose run does not reach ``t_final`` (it diverged or hit ``max_jumps``)
is rejected. So: ``delta`` is optimal given ``(s, mu)`` for the certificate; ``(s, mu)`` is the
best point found on the searched grids, not a proved optimum; the certified bound (rigorous,
Arb, with the first initial state) is at most ``b`` for the design returned, always.

Without signals the least rate can be 0: for a scalar plant, the leak ``mu = g - a`` cancels
the analogue closed-loop pole (``G = 0``), each kick leaves a residual smaller than the last by
``e^{-mu T}``, the quiet time between spikes grows, and in floating point the state lands on 0,
an equilibrium. It is a property of the noise-free model, not a robust design: with a bounded
disturbance or noise the search meets the real trade-off.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
import pandas as pd

from .. import engine
from ..errors import InfeasibleDesignError, InvalidInputError
from ..arc import spike_rates
from ..neurons import NeuronPair
from ..plant import Plant
from ..signals import PiecewiseLinear
from ..theory.bound import PracticalBound
from ..theory.rate import RateBound, rate_bound
from .problem import Problem, pairs_of, problem
from .threshold import Thresholds, certified

__all__ = ["RateDesign", "rate_design"]

_SCALES = np.geomspace(0.25, 8.0, 9)    # gain multipliers of the first round (of the base gain)
_LEAKS = np.geomspace(0.1, 10.0, 7)     # leaks of the first round, times the loop's decay rate
_STARTS = 3                             # the best points found so far, each refined in the next round
_CERTIFY_TRIES = 5                      # candidates tried, best first, for the rigorous certificate


def _spacing(values: list[float]) -> float:
    """Ratio of neighbours of a geometric grid (2 for fewer than two values)."""
    v = sorted(values)
    return (v[-1] / v[0]) ** (1 / (len(v) - 1)) if len(v) > 1 and v[0] > 0 else 2.0


@dataclass(frozen=True, eq=False)
class RateDesign:
    """A spiking controller with the least spike rate found for a certified ultimate bound.

    Attributes
    ----------
    plant : Plant
        The plant the pairs are for (negated outputs appended where the gain needs them).
    pairs : tuple of NeuronPair
    gain : ndarray
        The analogue output gain realised: ``gain_scale`` times the base gain.
    gain_scale, leak, threshold : float
        ``s``, ``mu`` and ``delta`` of every pair (module docstring).
    ultimate_bound : float
        The budget b.
    bound : PracticalBound
        The certificate (rigorous; ``bound.ultimate_inf <= ultimate_bound``), from the first
        initial state.
    rate_bound : RateBound
        Certified spike-rate bounds: eventually, and over the window (the largest over the
        initial states).
    spike_rate : float
        Simulated steady-state rate (spikes per second over the window; the largest over the
        initial states); ``spike_rate_per_neuron`` (m, 2) of that run.
    spikes_window : int
        Spikes counted in that run's window.
    window : (float, float)
    initial_states : ndarray (N, n)
        The states the runs start from: the given ones and their ``spread`` copies.
    disturbance, noise : PiecewiseLinear or None
        The signals every run was simulated with (``disturbance_matrix``: E), so that
        ``ns.simulate(d.plant, d.pairs, d.window[1], x0, disturbance=d.disturbance,
        disturbance_matrix=d.disturbance_matrix, noise=d.noise)`` repeats a run.
    candidates : pandas.DataFrame
        Every candidate simulated: ``round``, ``gain_scale``, ``leak``, ``threshold``,
        ``spike_rate`` (inf: rejected), ``spikes_window``, ``spikes`` (whole run: the tie-breaker) and
        ``t_final``.
    bounds_computed, batches : int
        Practical bounds computed and engine batch calls made by the search.
    elapsed : float
        Seconds the design took.
    """

    plant: Plant
    pairs: tuple[NeuronPair, ...]
    gain: np.ndarray
    gain_scale: float
    leak: float
    threshold: float
    ultimate_bound: float
    bound: PracticalBound
    rate_bound: RateBound
    spike_rate: float
    spike_rate_per_neuron: np.ndarray
    spikes_window: int
    window: tuple[float, float]
    initial_states: np.ndarray
    disturbance: Optional[PiecewiseLinear]
    disturbance_matrix: Optional[np.ndarray]
    noise: Optional[PiecewiseLinear]
    candidates: pd.DataFrame
    bounds_computed: int
    batches: int
    elapsed: float

    def __str__(self) -> str:
        rows = [f"  pair {k}: output {p.output} -> input {p.input}, alpha = {p.alpha[0]:.6g}, mu = {p.mu[0]:.6g}, "
                f"delta = {p.delta[0]:.6g}" for k, p in enumerate(self.pairs)]
        t0, t1 = self.window
        return "\n".join([f"least-rate design for ultimate bound {self.ultimate_bound:g} ({len(self.pairs)} pairs): "
                          f"gain x {self.gain_scale:.4g}, leak {self.leak:.4g}, threshold {self.threshold:.6g}"]
                         + rows + [f"  certified ultimate bound {self.bound.ultimate_inf:.6g} <= {self.ultimate_bound:g}",
                                   f"  simulated spike rate {self.spike_rate:.6g} /s over t in [{t0:g}, {t1:g}] "
                                   f"({self.spikes_window} spikes)", "  " + str(self.rate_bound),
                                   f"  search: {len(self.candidates)} candidates, {self.batches} batches, "
                                   f"{self.bounds_computed} bounds, {self.elapsed:.3g} s"])


def _evaluate(p: Problem, cands: list[tuple[float, float, float]], max_jumps: int, workers: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One batch: every candidate from every initial state. Per candidate: the worst rate (inf:
    rejected), the spikes counted in that run's window, its per-neuron rates, and the most
    spikes of a whole run (transient included: the tie-breaker)."""
    N, m = p.run_states.shape[0], len(p.links)
    systems = [engine.build_system(p.plant, pairs_of(p, s, mu, d), disturbance_matrix=p.disturbance_matrix,
                                   disturbance=p.disturbance, noise=p.noise) for s, mu, d in cands]
    R = len(cands) * N
    res = engine.run_batch([sy for sy in systems for _ in range(N)], np.tile(p.run_states, (len(cands), 1)),
                           initial_potentials=None, t_final=np.full(R, p.t_final), max_jumps=max_jumps,
                           state_bound=1e6 * max(float(np.abs(p.run_states).max()), p.ultimate_bound),
                           window_start=np.full(R, p.window_start), workers=workers, keep_events=list(range(R)),
                           progress=None)
    worst = np.full(len(cands), -1.0)
    count = np.zeros(len(cands), dtype=np.int64)
    per = np.full((len(cands), m, 2), math.nan)
    total = np.zeros(len(cands), dtype=np.int64)
    t_final_code = engine.Termination.T_FINAL.value
    for r in range(R):
        c = r // N
        o = res[r]
        if int(res.termination[r]) != t_final_code or res.error[r] is not None:
            worst[c] = math.inf
            continue
        total[c] = max(total[c], int(res.spikes[r]))
        rate, pr, k = spike_rates(o.spike_times, o.spike_pairs, o.spike_neurons, m, (p.window_start, p.t_final))
        if rate > worst[c]:
            worst[c], count[c], per[c] = rate, k, pr
    return worst, count, per, total


def _refined(points: list[tuple[float, float]], width: float, step: float) -> list[tuple[float, float]]:
    """Candidates around each of ``points = [(s, nu)]``: s times ``width^{-1, 0, 1}`` and nu times
    ``step^{-1, 0, 1}`` (nu = 0 stays 0, beside the smallest nu searched)."""
    out = []
    for s, nu in points:
        nus = [0.0] if nu == 0 else list(nu * step ** np.array([-1.0, 0.0, 1.0]))
        out += [(float(s * w), float(v)) for w in width ** np.array([-1.0, 0.0, 1.0]) for v in nus]
    return out


def rate_design(plant: Any, ultimate_bound: Any, *, gain: Any = None, initial_state: Any = None,
                disturbance: Any = None, disturbance_matrix: Any = None, noise: Any = None, t_final: Any = None,
                window_start: Any = None, signal_step: float = 0.01, seed: int = 0, rounds: int = 3,
                scales: Any = None, leaks: Any = None, spread: float = 0.05, min_spikes: int = 40,
                max_jumps: int = 200_000, workers: int = 0, negative: str = "augment") -> RateDesign:
    """Neuron pairs with the least simulated steady-state spike rate found whose certified
    ultimate bound is at most ``ultimate_bound`` (module docstring: what is exact and what is
    searched).

    Parameters
    ----------
    plant : Plant or control model
    ultimate_bound : float
        The budget b for ``limsup |x|_inf`` (the certificate of
        :func:`neurospike.theory.practical_bound`, with the signals' sups).
    gain : array_like, optional
        The base analogue gain ``u = -K y`` or a state feedback that factors through C (e.g.
        :func:`control.lqr`, :func:`control.place`); default ``control.lqr(A, B, I, I)``, which
        needs every state measured. Its multiplier ``s`` is searched.
    initial_state : array_like (n,) or (N, n), optional
        Where the runs start; several rows sample a region. Default: every state at b.
    spread : float
        Every candidate also runs from each initial state scaled by ``1 - spread`` and
        ``1 + spread``, and the worst rate of all counts. By homogeneity this is the same run
        at thresholds ``1 -/+ spread`` apart: it keeps the search off orbits that only a
        threshold tuned to the last digit gives (a kick that lands the state next to an
        unstable equilibrium, then a long quiet time), which no device would reproduce.
        0: the given states only.
    disturbance, noise : float or PiecewiseLinear, optional
        A bound (then simulated as :meth:`PiecewiseLinear.uniform_random` of that amplitude,
        ``signal_step`` apart, seeds ``[seed, 0]`` and ``[seed, 1]``) or the signal itself (the
        certificate takes its sup). ``disturbance_matrix`` is E (default B).
    t_final, window_start : float, optional
        Horizon of the runs and start of the counting window (default ``t_final / 2``: the
        window of the ultimate bound). By default ``t_final`` is 40 time constants of the
        base closed loop, lengthened after the first round until the best candidate counts
        about ``min_spikes`` spikes in its window (a rate is a count: it needs spikes to
        resolve).
    rounds : int
        Search rounds: one coarse grid, then grids refined around the best point.
    scales, leaks : array_like, optional
        The first round's gain multipliers ``s`` and *relative* leaks ``nu`` (defaults: 9
        multipliers from 0.25 to 8; 0 and 7 values from 0.1 to 10). A candidate's leak is
        ``mu = nu sigma(s)``, with ``sigma(s)`` the decay rate (minus the spectral abscissa) of
        ``A - s B K C``: the least rate lies along ``mu ~ sigma`` (for a scalar plant, where the
        leak cancels the closed-loop pole), a valley that a grid in absolute leaks cuts
        across.
    max_jumps : int
        A run with more spikes is rejected (it spikes too fast to be the least).
    workers : int
        C++ threads of the batch engine (0: all cores).
    negative : "augment" or "raise"
        As :func:`neurospike.theory.design_from_gain`.

    Returns
    -------
    RateDesign

    Raises
    ------
    neurospike.theory.InfeasibleDesignError
        When no candidate meets the budget (the signals alone exceed it, or every run failed).
    ValueError
        For bad input (:func:`neurospike.budget.problem.problem`), before any run.

    Examples
    --------
    >>> import neurospike as ns
    >>> d = ns.rate_design(ns.Plant([[1.0]], [[1.0]], [[1.0]]), 0.5, initial_state=[20.0], t_final=20.0,
    ...                    scales=[0.5, 1.0, 2.0], leaks=[0.0, 1.0], rounds=1)
    >>> bool(d.bound.ultimate_inf <= 0.5), bool(d.spike_rate <= d.rate_bound.total_window)
    (True, True)
    """
    t_start = time.perf_counter()
    def ask(T: Any) -> Problem:
        return problem(plant, ultimate_bound, gain=gain, initial_state=initial_state, disturbance=disturbance,
                       disturbance_matrix=disturbance_matrix, noise=noise, t_final=T, window_start=window_start,
                       signal_step=signal_step, seed=seed, negative=negative, spread=spread)

    p = ask(t_final)
    if int(rounds) < 1:
        raise InvalidInputError(f"rounds must be >= 1, got {rounds}")
    th = Thresholds(p)
    first_scales = _SCALES if scales is None else np.ravel(np.asarray(scales, dtype=float))
    first_nus = [0.0] + list(_LEAKS) if leaks is None else [float(v) for v in np.ravel(leaks)]
    if (any(not (v >= 0 and math.isfinite(v)) for v in first_nus) or first_scales.size == 0
            or not np.all(np.isfinite(first_scales) & (first_scales > 0))):
        raise InvalidInputError("scales must be finite and > 0, leaks finite and >= 0")
    # the first round's spacings (ratio of neighbours); each later round halves them (in log)
    width = _spacing(list(first_scales))
    step = _spacing([v for v in first_nus if v > 0])
    rows: list[dict] = []
    scored: dict[tuple[float, float], tuple[float, int, float]] = {}  # (s, nu) -> (rate, spikes, delta)
    grid = [(float(s), nu) for s in first_scales for nu in first_nus]
    batches = rnd = 0
    while rnd < int(rounds):
        cands, keys = [], []
        for s, nu in grid:
            key = (round(s, 12), round(nu, 12))
            if key in scored or key in keys:
                continue
            mu = nu * th.decay(s)
            d = th.threshold(s, mu)
            if math.isfinite(d) and d > 0:
                cands.append((s, mu, d))
                keys.append(key)
        if cands:
            rate, count, _, spikes = _evaluate(p, cands, int(max_jumps), int(workers))
            batches += 1
            for key, (s, mu, d), r, k, n in zip(keys, cands, rate, count, spikes):
                rows.append(dict(round=rnd, gain_scale=s, leak=mu, relative_leak=key[1], threshold=d,
                                 spike_rate=float(r), spikes_window=int(k), spikes=int(n), t_final=p.t_final))
                scored[key] = (float(r), int(n), d)
        ranked = sorted((v[:2], key) for key, v in scored.items() if math.isfinite(v[0]))
        if not ranked:
            break
        counted = next(r["spikes_window"] for r in rows[::-1] if (round(r["gain_scale"], 12),
                                                                  round(r["relative_leak"], 12)) == ranked[0][1])
        if rnd == 0 and t_final is None and 0 < counted < int(min_spikes):
            # too few spikes to tell rates apart: the same round again, on a longer horizon
            p = ask(p.t_final * math.ceil(1.25 * int(min_spikes) / counted))
            scored.clear()
            t_final = p.t_final
            continue
        grid = _refined([key for _, key in ranked[:_STARTS]], width, step)
        width, step = math.sqrt(width), math.sqrt(step)
        rnd += 1
    ranked = sorted((v[:2], key) for key, v in scored.items() if math.isfinite(v[0]))
    if not ranked:
        raise InfeasibleDesignError(
            f"no candidate meets the ultimate bound {p.ultimate_bound:g}: "
            + ("the signals' share of the certified bound alone exceeds it at every gain searched"
               if p.signals else "every candidate's run diverged or spiked past max_jumps"))
    # the best candidate whose rigorous bound meets the budget (near a repeated eigenvalue of
    # A_cl the Arb enclosure can be too wide for any threshold the affine law gives)
    for _, key in ranked[:_CERTIFY_TRIES]:
        s, nu = key
        mu = nu * th.decay(s)
        d, bound = certified(p, s, mu, scored[key][2], p.initial_states[0])
        if bound.covered and bound.ultimate_inf <= p.ultimate_bound:
            break
    else:
        raise InfeasibleDesignError(f"no candidate's rigorous bound meets {p.ultimate_bound:g} (the {_CERTIFY_TRIES} "
                                    "best tried: their enclosures are too wide)")
    rate, count, per, _ = _evaluate(p, [(s, mu, d)], int(max_jumps), int(workers))
    batches += 1
    window = (p.window_start, p.t_final)
    rb = rate_bound(bound, window)
    for x0 in p.run_states[1:]:  # the window bound from each initial state: the largest
        other = rate_bound(certified(p, s, mu, d, x0)[1], window)
        if other.total_window > rb.total_window:
            rb = other
    pairs = pairs_of(p, s, mu, d)
    return RateDesign(plant=p.plant, pairs=pairs, gain=s * p.K, gain_scale=s, leak=mu, threshold=d,
                      ultimate_bound=p.ultimate_bound, bound=bound, rate_bound=rb, spike_rate=float(rate[0]),
                      spike_rate_per_neuron=per[0], spikes_window=int(count[0]), window=window,
                      initial_states=p.run_states, disturbance=p.disturbance,
                      disturbance_matrix=p.disturbance_matrix, noise=p.noise, candidates=pd.DataFrame(rows),
                      bounds_computed=th.bounds, batches=batches, elapsed=time.perf_counter() - t_start)
