"""The paper's Main Results, item by item, from finished netsim result directories.

Each ``item*`` builder reads run directories (``netsim run``), tuning directories (``netsim tune``)
or an ablation directory (``netsim ablate``), writes its PNG figures and its tables (CSV and a
Markdown rendering of each) into ``out`` and returns an :class:`Item`: the files it wrote and a
Markdown section for ``report.md`` (also written to ``out/section.md``, so a report can be stitched
again without recomputing anything). Nothing here runs the simulator.

Conventions: percentiles are numpy's linear ones (``netsim.analysis.stats``); their intervals are
percentile-bootstrap intervals resampling whole episodes (the subnetworks of an episode share one
world); comparisons between protocols are paired on common episodes (common random numbers:
every protocol, and every run of the same scenario seed, sees the same worlds) with
:func:`netsim.analysis.stats.paired_difference_ci`.

The paper (*Goal-Oriented Interference Coordination in 6G In-Factory Subnetworks*) is quoted for
the numbers it reports, in columns or lines marked "paper", beside ours; none of ours is taken
from it.

Modules: one per item (:mod:`~netsim.analysis.paper.item1_interarrival` ... :mod:`~netsim.analysis.paper.item7_usage`,
:mod:`~netsim.analysis.paper.ablation_section`), the paper's numbers (:mod:`~netsim.analysis.paper.reference`) and
the helpers they share (:mod:`~netsim.analysis.paper.common`); every public name is importable from here.
An item's module and its builder share a name (``netsim.analysis.paper.item2_n15`` is the function): import
the builders from the package, or ``from netsim.analysis.paper.item2_n15 import ...`` for a module's other names.
"""

from __future__ import annotations

from netsim.analysis.paper.ablation_section import ablation_section
from netsim.analysis.paper.common import (
    CONTROL_COLS,
    PAIRED_COLS,
    PERCENTILES,
    RETUNED,
    Item,
    display,
    merge_plants,
    paired_rows,
    params_min_mean,
    percentile_rows,
    read_params,
    write_table,
)
from netsim.analysis.paper.item1_interarrival import interarrival_limit, item1_interarrival
from netsim.analysis.paper.item2_n15 import N15_PAIRS, item2_n15, lowest_power_dbm
from netsim.analysis.paper.item3_cadic import item3_cadic, pick_trace_subnet, plant_frames
from netsim.analysis.paper.item4_density import DENSITY_PAIRS, item4_density
from netsim.analysis.paper.item5_sensitivity import item5_sensitivity
from netsim.analysis.paper.item6_execution_cost import item6_execution_cost
from netsim.analysis.paper.item7_usage import item7_usage, share_spread_ci, subband_shares
from netsim.analysis.paper.reference import (
    COMPUTE,
    MIN_POWER_DBM,
    P_MAX_DBM,
    PAPER_INTERARRIVAL_MS,
    PAPER_PARAMS,
    PAPER_SENSITIVITY,
    PAPER_SPREAD_MAX,
    PAPER_TX_REL_CADIC_M,
)

__all__ = [
    "Item",
    "display",
    "write_table",
    "merge_plants",
    "percentile_rows",
    "paired_rows",
    "subband_shares",
    "share_spread_ci",
    "plant_frames",
    "pick_trace_subnet",
    "interarrival_limit",
    "lowest_power_dbm",
    "read_params",
    "params_min_mean",
    "item1_interarrival",
    "item2_n15",
    "item3_cadic",
    "item4_density",
    "item5_sensitivity",
    "item6_execution_cost",
    "item7_usage",
    "ablation_section",
    "PAPER_PARAMS",
    "PAPER_SENSITIVITY",
    "P_MAX_DBM",
    "MIN_POWER_DBM",
    "PAPER_INTERARRIVAL_MS",
    "PAPER_SPREAD_MAX",
    "PAPER_TX_REL_CADIC_M",
    "COMPUTE",
    "CONTROL_COLS",
    "PAIRED_COLS",
    "PERCENTILES",
    "RETUNED",
    "N15_PAIRS",
    "DENSITY_PAIRS",
]
