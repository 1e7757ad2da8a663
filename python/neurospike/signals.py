"""Piecewise-linear exogenous signals: process disturbances v(t) and measurement noise w(t)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError
from .validation import finite_real, non_negative_int, positive_real

__all__ = ["PiecewiseLinear"]

_AFTER = ("hold", "zero")


@dataclass(frozen=True, eq=False)
class PiecewiseLinear:
    """A signal linear between breakpoints, one column per channel.

    Parameters
    ----------
    times : array_like, shape (m,)
        Strictly increasing, finite breakpoints.
    values : array_like, shape (m,) or (m, channels)
        Values at the breakpoints.
    after : {"hold", "zero"}, default "hold"
        After the last breakpoint the last value is held, or the signal is zero. Before the
        first breakpoint the first value is held.

    Raises
    ------
    ValueError
        On unsorted or repeated breakpoints, non-finite values, or mismatched lengths.

    Examples
    --------
    >>> import neurospike as ns
    >>> v = ns.PiecewiseLinear([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    >>> float(v(0.5)[0])
    0.5
    """

    times: np.ndarray
    values: np.ndarray
    after: str = "hold"

    def __post_init__(self):
        try:
            t = np.array(self.times, dtype=float).reshape(-1) if np.ndim(self.times) <= 1 else None
        except (TypeError, ValueError) as exc:  # numpy's own error would not say which argument
            raise InvalidInputError(f"times must be real numbers, got {self.times!r} ({exc})") from None
        if t is None:
            raise InvalidInputError(f"times must be 1-D, got shape {np.shape(self.times)}")
        if t.size == 0:
            raise InvalidInputError("times must hold at least one breakpoint")
        try:
            v = np.array(self.values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"values must be real numbers, got {self.values!r} ({exc})") from None
        if v.ndim == 1:
            v = v.reshape(-1, 1)
        if v.ndim != 2 or v.shape[0] != t.size:
            raise InvalidInputError(f"values must have shape ({t.size},) or ({t.size}, channels), got {np.shape(self.values)}")
        if v.shape[1] == 0:
            raise InvalidInputError("values must have at least one channel")
        if not np.all(np.isfinite(t)):
            raise InvalidInputError(f"times must be finite, got {t[~np.isfinite(t)][0]} at index {int(np.argmax(~np.isfinite(t)))}")
        if not np.all(np.isfinite(v)):
            i, j = (int(k) for k in np.argwhere(~np.isfinite(v))[0])
            raise InvalidInputError(f"values[{i}, {j}] is not finite ({v[i, j]})")
        d = np.diff(t)
        if np.any(d <= 0):
            k = int(np.argmax(d <= 0))
            word = "repeated" if d[k] == 0 else "unsorted"
            raise InvalidInputError(f"breakpoints must be strictly increasing ({word}): times[{k}] = {t[k]}, times[{k + 1}] = {t[k + 1]}")
        if self.after not in _AFTER:
            raise InvalidInputError(f"after must be one of {_AFTER}, got {self.after!r}")
        t.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)

    @property
    def channels(self) -> int:
        """Number of channels."""
        return self.values.shape[1]

    def __call__(self, t) -> np.ndarray:
        """Values at times ``t``: shape (channels,) for a scalar, (len(t), channels) otherwise."""
        tt = np.asarray(t, dtype=float)
        flat = tt.reshape(-1)
        out = np.empty((flat.size, self.channels))
        for c in range(self.channels):
            out[:, c] = np.interp(flat, self.times, self.values[:, c])
        if self.after == "zero":
            out[flat > self.times[-1]] = 0.0
        return out[0] if tt.ndim == 0 else out

    @classmethod
    def uniform_random(cls, t_final: float, step: float, amplitude: float, *, channels: int = 1,
                       seed=None, t_start: float = 0.0, after: str = "hold") -> "PiecewiseLinear":
        """Points drawn uniformly in [-amplitude, amplitude] every ``step`` seconds.

        This is the paper's noise and disturbance model (points every 0.01 s in [-0.1, 0.1],
        linear in between). The same ``seed`` gives the same signal.

        Parameters
        ----------
        t_final : float
            Last time covered (a breakpoint is placed at or after it).
        step : float
            Spacing of the breakpoints (> 0).
        amplitude : float
            Half-width of the uniform distribution (>= 0).
        channels : int, default 1
        seed : int or numpy.random.Generator, optional
        """
        t_final, t_start = finite_real(t_final, "t_final"), finite_real(t_start, "t_start")
        if not t_final > t_start:
            raise InvalidInputError(f"need finite t_start < t_final, got {t_start}, {t_final}")
        step = positive_real(step, "step")
        amplitude = finite_real(amplitude, "amplitude")
        if not amplitude >= 0:
            raise InvalidInputError(f"amplitude must be finite and >= 0, got {amplitude}")
        channels = non_negative_int(channels, "channels")
        count = int(np.ceil((t_final - t_start) / step - 1e-9)) + 1
        if count > 50_000_000:
            raise InvalidInputError(f"{count} breakpoints requested; use a larger step")
        times = t_start + step * np.arange(count)
        rng = np.random.default_rng(seed)
        values = rng.uniform(-amplitude, amplitude, size=(count, channels))
        return cls(times, values, after=after)

    def __repr__(self) -> str:
        return (f"PiecewiseLinear({self.times.size} breakpoints on [{self.times[0]:g}, {self.times[-1]:g}], "
                f"{self.channels} channel(s), after={self.after!r})")
