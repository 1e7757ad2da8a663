"""Spiking controllers for a spike budget: the least spike rate for a certified ultimate bound.

* :func:`rate_design` (also ``ns.design(..., minimize="spike_rate")``) and :class:`RateDesign`
  (:mod:`.search`; the problem's checks in :mod:`.problem`, the exact threshold in
  :mod:`.threshold`);
* :func:`tradeoff`: the least rate per bound, as a table (:mod:`.curve`);
* :func:`design`: the dispatcher that ``ns.design`` is (:mod:`.dispatch`).
"""

from .dispatch import design
from .search import RateDesign, rate_design
from .curve import tradeoff

__all__ = ["RateDesign", "design", "rate_design", "tradeoff"]
