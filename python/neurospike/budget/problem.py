"""What a spike-budget design is asked: the plant, the gain it starts from, the signals, the
initial states and the horizon, checked once (:func:`problem`), before any search.

The gain's structure (which output feeds which input, and with what gain ``g_k = alpha_k /
delta_k``) comes from :func:`neurospike.theory.design_from_gain`, so that the spiking loop of
every candidate has the analogue closed loop ``A - s B K C`` for its gain multiplier ``s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ..errors import InvalidInputError
from ..neurons import NeuronPair
from ..plant import Plant, as_plant
from ..signals import PiecewiseLinear
from ..theory.bound import signal_bound
from ..theory.gain_design import design_from_gain
from ..validation import finite_real

__all__ = ["Problem", "problem", "pairs_of"]


@dataclass(frozen=True, eq=False)
class Problem:
    """A checked design problem (:func:`problem`).

    ``plant`` is the plant the pairs are for (the given one, with negated outputs appended
    where the gain has negative entries); ``links`` holds ``(input, output, g)`` per pair at
    gain multiplier 1; ``disturbance``/``noise`` are the simulated signals and ``vbar``/``wbar``
    the sups the certificate assumes.
    """

    plant: Plant
    links: tuple[tuple[int, int, float], ...]
    K: np.ndarray
    ultimate_bound: float
    initial_states: np.ndarray  # as given, (N, n)
    run_states: np.ndarray  # the states every candidate runs from: each given one, scaled by 1 and 1 -/+ spread
    t_final: float
    window_start: float
    disturbance: Optional[PiecewiseLinear]
    disturbance_matrix: Optional[np.ndarray]
    vbar: Optional[np.ndarray]
    noise: Optional[PiecewiseLinear]
    wbar: Optional[np.ndarray]
    omega: float  # the base closed loop's fastest rate: the scale of the leaks searched

    @property
    def signals(self) -> bool:
        return self.vbar is not None or self.wbar is not None


def pairs_of(p: Problem, scale: float, leak: float, threshold: float) -> tuple[NeuronPair, ...]:
    """The pairs of one candidate: gain ``scale * g_k``, leak ``leak`` and threshold ``threshold``
    for every pair, so ``alpha_k = scale g_k threshold``."""
    return tuple(NeuronPair(alpha=scale * g * threshold, mu=leak, delta=threshold, output=o, input=i)
                 for i, o, g in p.links)


def _default_gain(plant: Plant) -> np.ndarray:
    if np.linalg.matrix_rank(plant.C) < plant.nstates:
        raise InvalidInputError("without gain=, the design starts from an LQR state feedback, which needs every state "
                         "measured (C of full column rank); give gain=K (e.g. from control.place)")
    import control

    K, _, _ = control.lqr(plant.A, plant.B, np.eye(plant.nstates), np.eye(plant.ninputs))
    return np.asarray(K, dtype=float)


def _signal(value: Any, channels: int, name: str, t_final: float, step: float, seed: int, stream: int):
    """(simulated PiecewiseLinear, per-channel sup) of a disturbance or noise given as a bound or a signal."""
    if value is None:
        return None, None
    if isinstance(value, PiecewiseLinear):
        if value.channels not in (1, channels):
            raise InvalidInputError(f"{name} has {value.channels} channel(s), the plant needs {channels}")
        if value.channels == 1 and channels > 1:
            value = PiecewiseLinear(value.times, np.repeat(value.values, channels, axis=1), value.after)
        return value, signal_bound(value, channels, name)
    amp = finite_real(value, name)
    if not amp >= 0:
        raise InvalidInputError(f"{name} must be a bound >= 0 or a neurospike.PiecewiseLinear, got {value!r}")
    sig = PiecewiseLinear.uniform_random(t_final=t_final, step=step, amplitude=amp, channels=channels,
                                         seed=[seed, stream])
    return sig, np.full(channels, amp)


def problem(plant: Any, ultimate_bound: Any, *, gain: Any = None, initial_state: Any = None, disturbance: Any = None,
            disturbance_matrix: Any = None, noise: Any = None, t_final: Any = None, window_start: Any = None,
            signal_step: float = 0.01, seed: int = 0, negative: str = "augment", spread: float = 0.05) -> Problem:
    """Check a spike-budget design problem (the arguments of :func:`neurospike.rate_design`).

    Raises
    ------
    ValueError
        For a bound that is not finite and > 0, a gain whose closed loop is not Hurwitz or
        that does not factor through C, initial states of the wrong shape, bad signals or a
        window outside ``[0, t_final)``.
    """
    plant = as_plant(plant)
    b = finite_real(ultimate_bound, "ultimate_bound")
    if not b > 0:
        raise InvalidInputError(f"ultimate_bound must be > 0, got {b}")
    K = _default_gain(plant) if gain is None else gain
    base = design_from_gain(plant, K, threshold=1.0, leak=0.0, negative=negative)
    aug = base.plant
    links = tuple((p.input, p.output, float(p.alpha[0])) for p in base.pairs)
    n = plant.nstates
    X0 = (np.full((1, n), b) if initial_state is None else np.atleast_2d(np.asarray(initial_state, dtype=float)))
    if X0.ndim != 2 or X0.shape[1] != n or not np.all(np.isfinite(X0)) or X0.shape[0] == 0:
        raise InvalidInputError(f"initial_state must be {n} finite numbers, or rows of them (a region's samples), "
                         f"got shape {np.shape(initial_state)}")
    spread = finite_real(spread, "spread")
    if not 0 <= spread < 1:
        raise InvalidInputError(f"spread must be in [0, 1), got {spread}")
    factors = [1.0] if spread == 0 else [1.0, 1.0 - spread, 1.0 + spread]
    runs = np.vstack([f * X0 for f in factors])
    A_cl = base.analog.A_cl
    abscissa = float(np.max(np.linalg.eigvals(A_cl).real))
    omega = float(np.max(np.abs(np.linalg.eigvals(A_cl))))
    T = 40.0 / -abscissa if t_final is None else finite_real(t_final, "t_final")
    if not (T > 0 and math.isfinite(T)):
        raise InvalidInputError(f"t_final must be finite and > 0, got {T}")
    t0 = 0.5 * T if window_start is None else finite_real(window_start, "window_start")
    if not 0 <= t0 < T:
        raise InvalidInputError(f"window_start must be in [0, t_final = {T:g}), got {t0}")
    step = finite_real(signal_step, "signal_step")
    if not step > 0:
        raise InvalidInputError(f"signal_step must be > 0, got {step}")
    E = None
    if disturbance is not None:
        E = plant.B if disturbance_matrix is None else np.asarray(disturbance_matrix, dtype=float).reshape(n, -1)
    elif disturbance_matrix is not None:
        raise InvalidInputError("disturbance_matrix given without a disturbance")
    v, vbar = _signal(disturbance, 0 if E is None else E.shape[1], "disturbance", T, step, int(seed), 0)
    w, wbar = _signal(noise, plant.noutputs, "noise", T, step, int(seed), 1)
    if w is not None and aug.noutputs > plant.noutputs:
        # an appended output -C[o] x is measured as -(y_o + w_o): its noise is -w_o
        src = [int(np.flatnonzero(np.all(aug.C[j] == -plant.C, axis=1))[0]) for j in range(plant.noutputs, aug.noutputs)]
        w = PiecewiseLinear(w.times, np.hstack([w.values, -w.values[:, src]]), w.after)
        assert wbar is not None
        wbar = np.concatenate([wbar, wbar[src]])
    return Problem(plant=aug, links=links, K=base.K, ultimate_bound=b, initial_states=X0, run_states=runs,
                   t_final=float(T),
                   window_start=float(t0), disturbance=v, disturbance_matrix=E, vbar=vbar, noise=w, wbar=wbar,
                   omega=omega)
