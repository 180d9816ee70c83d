"""netsim: a discrete-event protocol simulator for interference coordination in 6G in-factory subnetworks.

From Python (netsim/api.py; imported on first use, so ``import netsim`` stays cheap)::

    import netsim

    run = netsim.run("quickstart", episodes=4)   # -> netsim.Run
    run.plants, run.summary()
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from netsim.api import Run, load_scenario, open_run, run

__all__ = ["Run", "load_scenario", "open_run", "run"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from netsim import api

        return getattr(api, name)
    raise AttributeError(f"module 'netsim' has no attribute {name!r}")
