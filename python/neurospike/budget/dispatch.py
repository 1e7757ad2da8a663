"""``neurospike.design``: Theorem 1's design, the design from a gain, or the least spike rate.

The first two are :func:`neurospike.theory.design` (which reads results and runs nothing); the
least-rate design simulates its candidates, so it lives above the simulator, here, and
``ns.design`` is this dispatcher: ``minimize="spike_rate"`` goes to :func:`.rate_design`, and
every other call to :func:`neurospike.theory.design` unchanged.
"""

from __future__ import annotations

from typing import Any

from ..errors import InvalidInputError
from ..theory import gain_design
from .search import rate_design

__all__ = ["design"]

MINIMIZE = ("spike_rate",)


def design(a: Any, mu: Any = None, region: Any = None, ultimate_bound: Any = None, *, minimize: str | None = None,
           **options: Any) -> Any:
    """Pick neuron parameters: by Theorem 1, from a target gain, or for the least spike rate.

    * ``design(a, mu, region, ultimate_bound)``: Theorem 1's design for a scalar plant, and
      ``design(plant, gain=K, ultimate_bound=...)``: pairs realising ``A - B K C``
      (:func:`neurospike.theory.design`, the same arguments and results).
    * ``design(plant, ultimate_bound=b, minimize="spike_rate", ...)``: the pairs with the least
      simulated steady-state spike rate found whose certified ultimate bound is at most b
      (:func:`neurospike.rate_design`, whose keyword arguments it takes: ``gain`` is then the
      base gain whose multiplier is searched), a :class:`~neurospike.budget.RateDesign`.

    Raises
    ------
    ValueError
        For an unknown ``minimize``, or ``mu``/``region`` with ``minimize``.

    Examples
    --------
    >>> import neurospike as ns
    >>> d = ns.design(ns.Plant([[1.0]], [[1.0]], [[1.0]]), ultimate_bound=0.5, minimize="spike_rate",
    ...               initial_state=[20.0], t_final=20.0, scales=[1.0, 2.0], leaks=[0.0], rounds=1)
    >>> bool(d.bound.ultimate_inf <= 0.5)
    True
    """
    if minimize is None:
        return gain_design.design(a, mu, region, ultimate_bound, **options)
    if minimize not in MINIMIZE:
        raise InvalidInputError(f"minimize must be one of {', '.join(map(repr, MINIMIZE))}, got {minimize!r}")
    if mu is not None or region is not None:
        raise InvalidInputError("design(plant, ultimate_bound=b, minimize='spike_rate') takes no mu or region: "
                         "the leak is searched (leaks=) and initial_state= gives the states")
    if ultimate_bound is None:
        raise InvalidInputError("minimize='spike_rate' needs ultimate_bound=")
    return rate_design(a, ultimate_bound, **options)
