"""What ``netsim tune`` can minimise: the statistics of a trial and the objective names of ``--objectives``
(plain data, so that ``netsim tune --help`` imports nothing heavy)."""

from __future__ import annotations

STAT_KEYS = ("mean_cost", "max_cost", "mean_log10_cost", "max_log10_cost", "failed_fraction", "p99_cost")
# objective name (``--objectives``) -> the trial statistic it minimises
OBJECTIVES = {
    "mean": "mean_cost",
    "max": "max_cost",
    "failed": "failed_fraction",
    "p99": "p99_cost",
    "log_mean": "mean_log10_cost",
    "log_max": "max_log10_cost",
}
