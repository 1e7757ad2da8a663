"""The base run of a sweep: the run every grid row modifies."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from ..errors import InvalidInputError
from ..neurons import as_pairs
from ..plant import as_plant
from ..scenarios import Scenario
from ..signals import PiecewiseLinear
from ..validation import (finite_real, non_negative_int, positive_bound, positive_real, potential_array, real_vector,
                          rows_matrix)

__all__ = ["SweepBase", "as_base", "NEURON_KEYS", "SIGNALS"]

NEURON_KEYS = ("alpha", "mu", "delta")
SIGNALS = ("noise", "disturbance")
_SIGNAL_KEYS = {"step", "amplitude", "seed", "channels", "t_start", "after", "t_final"}


@dataclasses.dataclass(frozen=True, eq=False)
class SweepBase:
    """The run every grid row modifies.

    Parameters
    ----------
    plant : ns.Plant or python-control model
    pairs : NeuronPair or sequence of NeuronPair
    initial_state : array_like, shape (n,)
    t_final : float
    initial_potentials : array_like, shape (K, 2), optional
    max_jumps : int, default 10**6
    state_bound : float, default 1e150
    window_start : float, optional
        Start of the metrics window; default ``t_final / 2`` of each row.
    noise, disturbance : dict or ns.PiecewiseLinear, optional
        A dict is passed to :meth:`ns.PiecewiseLinear.uniform_random` (keys ``step``,
        ``amplitude``, and optionally ``seed``, ``channels``, ``t_start``, ``after``,
        ``t_final`` -- default the row's ``t_final``); only dict signals can be re-seeded by a
        ``seed`` column. Noise has one channel per output by default, a disturbance one per
        column of the disturbance matrix.
    disturbance_matrix : array_like, shape (n, channels), optional
        Default ``B``.
    """

    plant: Any
    pairs: Any
    initial_state: Any
    t_final: float
    initial_potentials: Any = None
    max_jumps: int = 10**6
    state_bound: float = 1e150
    window_start: float | None = None
    noise: Any = None
    disturbance: Any = None
    disturbance_matrix: Any = None

    def __post_init__(self):
        plant = as_plant(self.plant)
        object.__setattr__(self, "plant", plant)
        pairs = as_pairs(self.pairs)
        object.__setattr__(self, "pairs", pairs)
        object.__setattr__(self, "initial_state", real_vector(self.initial_state, plant.nstates, "initial_state"))
        object.__setattr__(self, "t_final", positive_real(self.t_final, "t_final"))
        if self.initial_potentials is not None:
            object.__setattr__(self, "initial_potentials", potential_array(self.initial_potentials, len(pairs)))
        object.__setattr__(self, "max_jumps", non_negative_int(self.max_jumps, "max_jumps"))
        object.__setattr__(self, "state_bound", positive_bound(self.state_bound, "state_bound"))
        if self.window_start is not None:
            object.__setattr__(self, "window_start", finite_real(self.window_start, "window_start"))
        for name in SIGNALS:
            sig = getattr(self, name)
            if sig is None or isinstance(sig, PiecewiseLinear):
                continue
            if not isinstance(sig, Mapping):
                raise InvalidInputError(f"{name} must be a dict of PiecewiseLinear.uniform_random arguments or a "
                                 f"PiecewiseLinear, got {type(sig).__name__}")
            unknown = sorted(set(sig) - _SIGNAL_KEYS)
            if unknown or not {"step", "amplitude"} <= set(sig):
                raise InvalidInputError(f"{name}: a random signal needs 'step' and 'amplitude' (optional: seed, channels, "
                                 f"t_start, after, t_final), got keys {sorted(sig)}")
            object.__setattr__(self, name, dict(sig))
        if self.disturbance_matrix is not None:
            if self.disturbance is None:
                raise InvalidInputError("disturbance_matrix given without a disturbance")
            object.__setattr__(self, "disturbance_matrix",
                               rows_matrix(self.disturbance_matrix, plant.nstates, "disturbance_matrix"))

    @classmethod
    def from_scenario(cls, scenario: Scenario, **changes: Any) -> "SweepBase":
        """A base from a :class:`neurospike.scenarios.Scenario` (its signals are kept as they are)."""
        kw = dict(plant=scenario.plant, pairs=tuple(scenario.pairs), initial_state=scenario.x0(),
                  t_final=float(scenario.t_final), initial_potentials=scenario.initial_potentials,
                  max_jumps=int(scenario.max_jumps), state_bound=float(scenario.state_bound),
                  window_start=scenario.steady_state_start, noise=scenario.noise,
                  disturbance=scenario.disturbance, disturbance_matrix=scenario.disturbance_matrix)
        kw.update(changes)
        return cls(**kw)


def as_base(base: Any) -> SweepBase:
    """``base`` as a SweepBase (a Scenario is converted)."""
    if isinstance(base, SweepBase):
        return base
    if isinstance(base, Scenario):
        return SweepBase.from_scenario(base)
    raise InvalidInputError(f"base must be a SweepBase or a neurospike.scenarios.Scenario, got {type(base).__name__}")
