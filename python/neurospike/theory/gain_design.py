"""From the analogue controller a designer would use to spiking neuron pairs with a guarantee.

``design_from_gain(plant, K, ...)`` takes a target output (or factorable state) gain, e.g. from
``control.lqr`` or ``control.place``, and picks each pair's gain ``alpha / delta``, leak and
threshold so that the analogue closed loop of the spiking loop is ``A - B K C``; the threshold
then sets the size of the guaranteed ultimate bound (smaller thresholds, smaller bound, faster
spiking).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError, InvalidTypeError
from ..neurons import NeuronPair
from ..plant import Plant, as_plant
from . import formulas
from .analog import AnalogEquivalent, analog_equivalent
from .bound import PracticalBound, practical_bound
from .records import Design

__all__ = ["GainDesign", "design", "design_from_gain"]


@dataclass(frozen=True, eq=False)
class GainDesign:
    """Neuron pairs realising an analogue output feedback ``u = -K y``, with their bound.

    ``plant`` is the plant the pairs are for: the given one, or it with negated copies of the
    outputs that K feeds back with a negative sign appended (``negative="augment"``).
    """

    plant: Plant
    pairs: tuple
    K: np.ndarray
    analog: AnalogEquivalent
    bound: PracticalBound
    unit_bound: float  # ultimate |x|_inf bound per unit threshold (the bound is linear in delta)

    def __str__(self) -> str:
        rows = [f"  pair {k}: output {p.output} -> input {p.input}, alpha = {p.alpha[0]:.6g}, "
                f"mu = {p.mu[0]:.6g}, delta = {p.delta[0]:.6g}" for k, p in enumerate(self.pairs)]
        return "\n".join([f"spiking realisation of u = -K y ({len(self.pairs)} pairs)"] + rows + [str(self.bound)])


def _output_gain(plant: Plant, K) -> np.ndarray:
    Km = np.atleast_2d(np.asarray(K, dtype=float))
    if Km.shape == (plant.ninputs, plant.nstates) and Km.shape != (plant.ninputs, plant.noutputs):
        Ky = Km @ np.linalg.pinv(plant.C)
        if not np.allclose(Ky @ plant.C, Km, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(Km).max())):
            raise InvalidInputError("a state-feedback gain needs the states it uses to be measured: K != K_y C for any K_y")
        Km = Ky
    if Km.shape != (plant.ninputs, plant.noutputs):
        raise InvalidInputError(f"K must have shape ({plant.ninputs}, {plant.noutputs}), got {Km.shape}")
    if not np.all(np.isfinite(Km)):
        raise InvalidInputError("K must be finite")
    return Km


def design_from_gain(plant, K, *, threshold: float | None = None, ultimate_bound: float | None = None,
                     leak="optimal", negative: str = "augment", initial_state=None,
                     tol: float = 1e-12) -> GainDesign:
    """Pick symmetric neuron pairs whose analogue closed loop is ``A - B K C``.

    Every entry ``K[i, o] > 0`` becomes one pair from output o to input i with
    ``alpha / delta = K[i, o]``. A pair only realises negative feedback (alpha > 0), so an entry
    ``K[i, o] < 0`` needs the output ``-y_o``: with ``negative="augment"`` the row ``-C[o]`` is
    appended to C (returned as ``GainDesign.plant``); ``negative="raise"`` refuses instead. A
    state-feedback gain (ninputs x nstates) is accepted when it factors as ``K_y C``.

    Trade-off: the loop is homogeneous in (x, xi, alpha, delta), so every bound scales linearly
    with the threshold: a smaller delta gives a proportionally smaller ultimate bound and
    proportionally more spikes, with a proportionally shorter least inter-spike time while the
    state is large (about ``delta / max |y|``); the steady-state spike rate does not depend on
    delta. The leak does not change A_cl but enters ``G = g (A_cl + mu I) b``;
    ``leak="optimal"`` minimises the ultimate bound over mu >= 0, pair by pair.

    Parameters
    ----------
    plant : Plant or control model
    K : array_like (ninputs, noutputs) or (ninputs, nstates)
        Target gain, e.g. from :func:`control.lqr` or :func:`control.place` (``u = -K x``).
    threshold : float, optional
        The threshold delta of every neuron.
    ultimate_bound : float, optional
        Target for ``limsup |x|_inf``; sets the threshold instead (exactly, by homogeneity).
    leak : "optimal", float or sequence of float
    negative : "augment" or "raise"
    initial_state : array_like, optional
        Passed to :func:`practical_bound` for the returned bound.

    Raises
    ------
    ValueError
        If K does not factor through C, has a negative entry with ``negative="raise"``, gives
        no guarantee (A - B K C not Hurwitz), or not exactly one of threshold and
        ultimate_bound is given.

    Examples
    --------
    >>> import neurospike as ns
    >>> d = ns.theory.design_from_gain(ns.Plant([[1.0]], [[1.0]], [[1.0]]), [[5.0]], threshold=0.1, leak=0.5)
    >>> d.pairs[0].alpha, round(d.bound.ultimate_inf, 4)
    ((0.5, 0.5), 0.9375)
    """
    plant = as_plant(plant)
    if (threshold is None) == (ultimate_bound is None):
        raise InvalidInputError("give exactly one of threshold= and ultimate_bound=")
    if negative not in ("augment", "raise"):
        raise InvalidInputError(f"negative must be 'augment' or 'raise', got {negative!r}")
    Km = _output_gain(plant, K)
    Km = np.where(np.abs(Km) > tol * max(np.abs(Km).max(), 1e-300), Km, 0.0)
    links: list[tuple[int, int, float]] = []
    extra: dict[int, int] = {}
    for i, o in np.argwhere(Km != 0):
        i, o = int(i), int(o)
        if Km[i, o] > 0:
            links.append((i, o, float(Km[i, o])))
            continue
        if negative == "raise":
            raise InvalidInputError(f"K[{i}, {o}] = {Km[i, o]:.6g} < 0: a neuron pair realises only negative feedback "
                             f"(alpha > 0); use negative='augment' or add the output -C[{o}] yourself")
        o2 = extra.setdefault(o, plant.noutputs + len(extra))
        links.append((i, o2, float(-Km[i, o])))
    if not links:
        raise InvalidInputError("K has no nonzero entry")
    if extra:
        plant = Plant(plant.A, plant.B, np.vstack([plant.C] + [-plant.C[o] for o in extra]))
    nl = len(links)
    if isinstance(leak, str):
        if leak != "optimal":
            raise InvalidInputError(f"leak must be 'optimal' or numbers, got {leak!r}")
        mus = None
    else:
        mus = np.broadcast_to(np.asarray(leak, dtype=float), (nl,)).copy()

    def make(mu, delta):
        return tuple(NeuronPair(alpha=g * delta, mu=float(mu[k]), delta=delta, output=o, input=i)
                     for k, (i, o, g) in enumerate(links))

    def unit(mu):
        return practical_bound(plant, make(mu, 1.0), rtol=1e-4, rigorous=False).ultimate_inf

    if mus is None:
        from scipy.optimize import minimize_scalar  # a fifth of a second to import: only here

        A_cl = analog_equivalent(plant, make(np.zeros(nl), 1.0)).A_cl
        top = 4 * max(float(np.max(np.abs(np.linalg.eigvals(A_cl)))), 1e-9)
        mus = np.zeros(nl)
        best = unit(mus)
        for _ in range(2 if nl > 1 else 1):  # coordinate descent over the leaks
            for k in range(nl):
                def f(x, k=k):
                    trial = mus.copy()
                    trial[k] = x
                    return unit(trial)
                r = minimize_scalar(f, bounds=(0.0, top), method="bounded", options={"xatol": 1e-4 * top})
                if r.fun < best:
                    mus[k], best = r.x, r.fun
    ub1 = unit(mus)
    if not math.isfinite(ub1):
        raise InvalidInputError(f"the target gain gives no guarantee: {practical_bound(plant, make(mus, 1.0)).reason}")
    if threshold is None and ultimate_bound is None:
        raise InvalidInputError("give threshold= or ultimate_bound=")
    delta = float(threshold) if threshold is not None else float(ultimate_bound) / ub1  # type: ignore[arg-type]
    if not (math.isfinite(delta) and delta > 0):
        raise InvalidInputError(f"the threshold must be finite and > 0, got {delta}")
    pairs = make(mus, delta)
    bound = practical_bound(plant, pairs, initial_state)
    if ultimate_bound is not None and bound.ultimate_inf > ultimate_bound:
        # The search ran on the floating-point norms; the rigorous bound may sit a hair above
        # the target. The bound is linear in delta: scale once more, with room for the
        # enclosure's own width.
        delta *= float(ultimate_bound) / bound.ultimate_inf * (1 - 1e-5)
        pairs = make(mus, delta)
        bound = practical_bound(plant, pairs, initial_state)
    return GainDesign(plant=plant, pairs=pairs, K=Km, analog=bound.analog, bound=bound, unit_bound=ub1)


def design(a, mu=None, region=None, ultimate_bound=None, *, b: float = 1.0, c: float = 1.0, gain=None,
           threshold: float | None = None, initial_state=None, leak="optimal") -> Design | GainDesign:
    """Pick neuron parameters: by Theorem 1 for a scalar plant, or from a target analogue gain.

    ``design(a, mu, region, ultimate_bound)`` is Theorem 1's design for the scalar plant
    ``x' = a x + b u`` (:func:`neurospike.theory.formulas.design`, a :class:`Design`).

    ``design(plant, gain=K, ultimate_bound=...)`` (or ``threshold=...``) starts from the analogue
    controller ``u = -K y`` (or a state gain that factors through C) that a designer would use,
    for instance from ``control.lqr`` or ``control.place``: it returns a :class:`GainDesign`
    whose pairs give the spiking loop the analogue closed loop ``A - B K C`` and a global
    practical bound (:func:`design_from_gain`).

    >>> import control as ct, neurospike as ns
    >>> plant = ns.Plant([[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]])
    >>> K, _, _ = ct.lqr(plant.A, plant.B, [[1, 0], [0, 1]], [[1]])
    >>> d = ns.design(plant, gain=K, ultimate_bound=0.1)
    >>> bool(d.bound.covered) and d.bound.ultimate_inf <= 0.1 * (1 + 1e-9)
    True
    """
    if gain is not None:
        if mu is not None or region is not None:
            raise InvalidInputError("design(plant, gain=K, ...) takes ultimate_bound= or threshold=, not mu or region")
        return design_from_gain(a, gain, threshold=threshold, ultimate_bound=ultimate_bound,
                                initial_state=initial_state, leak=leak)
    if mu is None or region is None or ultimate_bound is None:
        raise InvalidTypeError("design(a, mu, region, ultimate_bound) needs all four, or design(plant, gain=K, ...)")
    return formulas.design(a, mu, region, ultimate_bound, b=b, c=c)
