"""Visualisation of results: Rerun recordings, paper-style figures, sweep heat maps, the spike-budget trade-off.

Rerun and matplotlib are imported only when a function here draws or logs something.
"""

from .figure import plot_run
from .rerun import RerunStreamer, default_blueprint, log_to_rerun
from .sweep_map import plot_sweep_map
from .tradeoff_plot import plot_tradeoff

__all__ = ["RerunStreamer", "default_blueprint", "log_to_rerun", "plot_run", "plot_sweep_map", "plot_tradeoff"]
