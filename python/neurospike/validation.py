"""Checks of arguments, one definition each: finite reals, counts, vectors and matrices.

Every check raises :class:`~neurospike.errors.InvalidInputError` (a :class:`ValueError`) with the
argument's name and the offending value, and
returns the value converted (a float, an int, a private float64 array). The fast paths for
the common types come first: these run on every call of :func:`neurospike.simulate`.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import InvalidInputError

__all__ = ["finite_real", "positive_real", "positive_bound", "non_negative_int", "positive_int", "real_vector",
           "real_matrix", "rows_matrix", "potential_array", "neuron_values"]


def finite_real(value: Any, name: str) -> float:
    """``value`` as a finite float (anything ``float()`` converts, except bools)."""
    if type(value) is float and math.isfinite(value):
        return value
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInputError(f"{name} must be a real number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a real number, got {value!r} ({exc})") from None
    if not math.isfinite(out):
        raise InvalidInputError(f"{name} must be finite, got {out}")
    return out


def positive_real(value: Any, name: str) -> float:
    """``value`` as a finite float > 0 (a real number: strings are refused)."""
    if type(value) is float and math.isfinite(value) and value > 0:
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if not (math.isfinite(out) and out > 0):
        raise InvalidInputError(f"{name} must be finite and > 0, got {out}")
    return out


def positive_bound(value: Any, name: str) -> float:
    """``value`` as a float > 0 where ``inf`` means "no bound" (anything ``float()`` converts,
    except bools)."""
    if type(value) is float and value > 0:
        return value
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInputError(f"{name} must be a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from None
    if not out > 0:
        raise InvalidInputError(f"{name} must be > 0, got {out}")
    return out


def non_negative_int(value: Any, name: str) -> int:
    """``value`` as an int >= 0 (bools and floats are refused)."""
    if type(value) is int and value >= 0:
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise InvalidInputError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def positive_int(value: Any, name: str) -> int:
    """``value`` as an int >= 1."""
    if type(value) is int and value >= 1:
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise InvalidInputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def real_vector(value: Any, n: int, name: str) -> np.ndarray:
    """``value`` as a private, finite float64 vector of length ``n`` (a row or column is flattened)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
        # The common case, checked without the general conversion's copies (and, for the
        # short vectors of a state, without a ufunc and a reduction: a quarter of the cost).
        if not (all(map(math.isfinite, value.tolist())) if n <= 16 else np.isfinite(value).all()):
            raise InvalidInputError(f"{name}[{int(np.argmax(~np.isfinite(value)))}] is not finite")
        return value.copy()
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a real vector of length {n}, got {value!r}") from None
    if v.ndim == 0:
        v = v.reshape(1)
    v = v.reshape(-1) if v.ndim == 2 and 1 in v.shape else v
    if v.shape != (n,):
        raise InvalidInputError(f"{name} must have {n} entries, got shape {np.shape(value)}")
    if not np.all(np.isfinite(v)):
        raise InvalidInputError(f"{name}[{int(np.argmax(~np.isfinite(v)))}] is not finite")
    return v


def real_matrix(value: Any, name: str) -> np.ndarray:
    """``value`` as a private, read-only, finite, non-empty float64 matrix (a scalar is 1 x 1)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 2 and value.size:
        m = value.copy()
    else:
        try:
            m = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"{name} must be a real matrix: {exc}") from None
        if m.ndim == 0:
            m = m.reshape(1, 1)
        if m.ndim != 2:
            raise InvalidInputError(f"{name} must be 2-D, got an array of shape {m.shape}")
        if m.size == 0:
            raise InvalidInputError(f"{name} must not be empty, got shape {m.shape}")
    if not np.isfinite(m).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(m))[0])
        raise InvalidInputError(f"{name}{list(bad)} is not finite ({m[bad]})")
    m.setflags(write=False)
    return m


def rows_matrix(value: Any, rows: int, name: str) -> np.ndarray:
    """``value`` as a finite float64 matrix with ``rows`` rows (a vector of that length is one
    column): a matrix that multiplies a signal, such as the disturbance matrix E."""
    try:
        m = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a real matrix") from None
    if m.ndim == 1 and m.size == rows:
        m = m.reshape(-1, 1)
    if m.ndim != 2 or m.shape[0] != rows:
        raise InvalidInputError(f"{name} must have {rows} rows, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise InvalidInputError(f"{name} must be finite")
    return m


def potential_array(value: Any, K: int, name: str = "initial_potentials") -> np.ndarray:
    """``value`` as the (K, 2) potentials of K pairs (finite, >= 0); None gives zeros, and one
    pair's (2,) is accepted for K = 1."""
    if value is None:
        return np.zeros((K, 2))
    try:
        xi0 = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a real (K, 2) array") from None
    if xi0.shape == (2,) and K == 1:
        xi0 = xi0.reshape(1, 2)
    if xi0.shape != (K, 2):
        raise InvalidInputError(f"{name} must have shape ({K}, 2), got {xi0.shape}")
    if not np.all(np.isfinite(xi0)) or np.any(xi0 < 0):
        raise InvalidInputError(f"{name} must be finite and >= 0")
    return xi0


def neuron_values(value: Any, name: str, *, positive: bool) -> tuple[float, float]:
    """``value`` as (neuron 1, neuron 2) of a pair: one number for both, or two; finite, and
    > 0 with ``positive`` (alpha, delta), else >= 0 (mu)."""
    # Plain floats first: the abstract-base-class checks below cost more than the rest.
    if type(value) is float and math.isfinite(value) and (value > 0 if positive else value >= 0):
        return (value, value)
    if type(value) is tuple and len(value) == 2 and type(value[0]) is float and type(value[1]) is float:
        a, b = value
        if math.isfinite(a) and math.isfinite(b) and (min(a, b) > 0 if positive else min(a, b) >= 0):
            return value
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        items: tuple = (value, value)
    else:
        try:
            items = tuple(value)
        except TypeError:
            raise InvalidInputError(f"{name} must be a number or a pair (neuron 1, neuron 2), got {value!r}") from None
        if len(items) != 2:
            raise InvalidInputError(f"{name} must be a number or a pair (neuron 1, neuron 2), got {len(items)} values")
    out = []
    for i, v in enumerate(items):
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise InvalidInputError(f"{name} for neuron {i + 1} must be a real number, got {v!r}") from None
        if not math.isfinite(f):
            raise InvalidInputError(f"{name} for neuron {i + 1} must be finite, got {f}")
        if positive and not f > 0:
            raise InvalidInputError(f"{name} for neuron {i + 1} must be > 0, got {f}")
        if not positive and f < 0:
            raise InvalidInputError(f"{name} for neuron {i + 1} must be >= 0, got {f}")
        out.append(f)
    return (out[0], out[1])
