"""Theorem 1 applied to a plant and its pairs (python-control models, ``ns.Plant``, engine types)."""

from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np

from ..errors import InvalidInputError, InvalidTypeError, NotApplicableError
from .formulas import best_rho, guarantee, rho_min_of
from .records import Guarantee, fmt_value

__all__ = ["guarantee_for", "plant_matrices", "scalar_abc", "pair_tuple", "single_pair", "symmetric_params"]


# ---------------------------------------------------------------------------
# plants and pairs: ns.Plant, python-control models or the engine's types (duck typed)
# ---------------------------------------------------------------------------


def plant_matrices(plant: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not all(hasattr(plant, k) for k in ("A", "B", "C")):
        try:
            import control

            plant = control.ss(plant)
        except Exception as exc:  # pragma: no cover - depends on the input
            raise InvalidTypeError(
                f"expected an ns.Plant or a python-control model, got {type(plant).__name__}"
            ) from exc
    A = np.atleast_2d(np.asarray(plant.A, dtype=float))
    B = np.atleast_2d(np.asarray(plant.B, dtype=float))
    C = np.atleast_2d(np.asarray(plant.C, dtype=float))
    dt = getattr(plant, "dt", 0)
    if dt not in (0, None, False):
        raise NotApplicableError(
            f"Theorem 1 is for continuous-time plants, got dt = {dt!r}; no guarantee is computed"
        )
    D = getattr(plant, "D", None)
    if D is not None and np.any(np.asarray(D, dtype=float) != 0):
        raise NotApplicableError(
            "Theorem 1 requires D = 0 (no feedthrough); no guarantee is computed"
        )
    return A, B, C


def scalar_abc(plant: Any) -> Tuple[float, float, float]:
    A, B, C = plant_matrices(plant)
    if A.shape != (1, 1) or B.shape != (1, 1) or C.shape != (1, 1):
        raise NotApplicableError(
            "Theorem 1 is for scalar plants (one state, one input, one output); got "
            f"A {A.shape}, B {B.shape}, C {C.shape}; no guarantee is computed"
        )
    return float(A[0, 0]), float(B[0, 0]), float(C[0, 0])


def pair_tuple(values: Any) -> Tuple[float, float]:
    arr = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    if arr.size == 1:
        return float(arr[0]), float(arr[0])
    if arr.size != 2:
        raise InvalidInputError(f"expected a scalar or a pair of values, got {values!r}")
    return float(arr[0]), float(arr[1])


def single_pair(pair: Any) -> Any:
    if isinstance(pair, (list, tuple)):
        if len(pair) != 1:
            raise NotApplicableError(
                f"Theorem 1 is for exactly one neuron pair, got {len(pair)}; "
                "no guarantee is computed"
            )
        pair = pair[0]
    return pair


def symmetric_params(pair: Any) -> Tuple[float, float, float]:
    pair = single_pair(pair)
    out = []
    for name in ("alpha", "mu", "delta"):
        v1, v2 = pair_tuple(getattr(pair, name))
        if v1 != v2:
            raise NotApplicableError(
                f"Theorem 1 is for symmetric neurons, got {name} = ({v1!r}, {v2!r}); "
                "the asymmetric case is not analysed in the paper; no guarantee is computed"
            )
        out.append(v1)
    for name in ("output", "input"):
        idx = getattr(pair, name, 0)
        if idx not in (0, None):
            raise NotApplicableError(
                f"the pair's {name} index must be 0 for a scalar plant, got {idx!r}"
            )
    return out[0], out[1], out[2]


def guarantee_for(
    plant: Any,
    pair: Any,
    rho: Optional[float] = None,
    sigma: Optional[float] = None,
    *,
    x0: Optional[float] = None,
) -> Guarantee:
    """Evaluate Theorem 1 for an ``ns.Plant`` and an ``ns.NeuronPair``.

    Parameters
    ----------
    plant : ns.Plant or python-control model
        Must be scalar (``A``, ``B``, ``C`` all 1x1), continuous-time, with
        ``D = 0``, ``a > 0`` and ``c*b > 0``.
    pair : ns.NeuronPair or a sequence of exactly one
        Must be symmetric (same alpha, mu and delta for both neurons).
    rho : float, optional
        Defaults to :func:`best_rho`, the largest region of attraction.
    sigma : float, optional
        As in :func:`guarantee`.
    x0 : float, optional
        As in :func:`guarantee`.

    Returns
    -------
    Guarantee

    Raises
    ------
    NotApplicableError
        If the plant or the pair is outside the theorem (``n > 1``,
        ``a <= 0``, ``c*b <= 0``, ``D != 0``, discrete time, asymmetric or
        several pairs), or if ``rho`` is None and no rho in ``(0, 1)``
        satisfies ``delta <= rho*c*b*alpha/(mu+a)``.  In every case no
        guarantee is computed.  :func:`explain` gives the analysis over rho.
    """
    a, b, c = scalar_abc(plant)
    alpha, mu, delta = symmetric_params(pair)
    if rho is None:
        rho = best_rho(a, alpha, mu, delta, b, c)
        if rho is None:
            rmin = rho_min_of(a, alpha, mu, delta, b, c)
            raise NotApplicableError(
                f"no rho in (0, 1) satisfies delta <= rho*c*b*alpha/(mu+a): it needs "
                f"rho >= delta*(mu+a)/(c*b*alpha) = {fmt_value(rmin)}; the threshold delta = "
                f"{fmt_value(delta)} must be below c*b*alpha/(mu+a) = "
                f"{fmt_value(c * b * alpha / (mu + a))}; no guarantee is computed"
            )
    return guarantee(a, alpha, mu, delta, rho, sigma, b, c, x0=x0)
