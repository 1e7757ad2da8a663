"""Neuron pairs: the spiking controller's parameters."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .errors import InvalidInputError
from .validation import neuron_values, non_negative_int

__all__ = ["NeuronPair", "as_pairs"]


@dataclass(frozen=True, init=False)
class NeuronPair:
    """Two leaky integrate-and-fire neurons watching one output and kicking one input.

    Neuron 1 integrates ``max(0, y)`` and, when its potential reaches ``delta[0]``, fires a
    negative spike ``x+ = x - B[:, input] alpha[0]``; neuron 2 integrates ``max(0, -y)`` and
    fires ``x+ = x + B[:, input] alpha[1]``. Between spikes
    ``xi_l' = -mu[l] xi_l + max(0, +-y)`` (the paper's eq. (2)).

    Parameters
    ----------
    alpha : float or (float, float)
        Spike amplitudes (> 0); one number sets both neurons.
    mu : float or (float, float)
        Leak rates (>= 0).
    delta : float or (float, float)
        Firing thresholds (> 0).
    output : int, default 0
        Row of C the pair listens to.
    input : int, default 0
        Column of B the pair kicks.

    Raises
    ------
    ValueError
        On a non-finite, non-positive alpha or delta, a negative mu, or a negative index.
    """

    alpha: tuple[float, float]
    mu: tuple[float, float]
    delta: tuple[float, float]
    output: int = 0
    input: int = 0
    _hash: int = field(default=0, init=False, repr=False, compare=False)

    def __init__(self, alpha: float | tuple[float, float], mu: float | tuple[float, float],
                 delta: float | tuple[float, float], output: int = 0, input: int = 0) -> None:
        object.__setattr__(self, "alpha", neuron_values(alpha, "alpha", positive=True))
        object.__setattr__(self, "mu", neuron_values(mu, "mu", positive=False))
        object.__setattr__(self, "delta", neuron_values(delta, "delta", positive=True))
        object.__setattr__(self, "output", non_negative_int(output, "output"))
        object.__setattr__(self, "input", non_negative_int(input, "input"))
        # Pairs key the cache of engine systems on every run: hash the fields once.
        object.__setattr__(self, "_hash", hash((self.alpha, self.mu, self.delta, self.output, self.input)))

    def __hash__(self) -> int:
        return self._hash

    @property
    def symmetric(self) -> bool:
        """True when both neurons share alpha, mu and delta (the paper's Theorem 1 setting)."""
        return self.alpha[0] == self.alpha[1] and self.mu[0] == self.mu[1] and self.delta[0] == self.delta[1]


def as_pairs(pairs: Any) -> tuple[NeuronPair, ...]:
    """A :class:`NeuronPair` or a non-empty sequence of them, as a tuple: the one check of a
    ``pairs`` argument, for runs, sweeps and bounds alike.

    Raises
    ------
    ValueError
        If ``pairs`` is empty, not a sequence, or holds anything but a :class:`NeuronPair`.
    """
    if isinstance(pairs, NeuronPair):
        return (pairs,)
    try:
        out = tuple(pairs)
    except TypeError:
        raise InvalidInputError(f"pairs must be a NeuronPair or a sequence of them, got {type(pairs).__name__}") from None
    if not out:
        raise InvalidInputError("at least one NeuronPair is required")
    for i, p in enumerate(out):
        if not isinstance(p, NeuronPair):
            raise InvalidInputError(f"pairs[{i}] must be a NeuronPair, got {type(p).__name__}")
    return out
