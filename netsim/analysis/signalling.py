"""The share of the parent cell's resources that a run's signalling occupies on the air transport
(docs/MODEL.md §8.1): airtime counted from the trace (``costs.parquet``'s ``airtime_us``) over the
pool the scenario gives the parent cell, ``resource_blocks`` x ``slot_us`` per frame."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def pool_us_per_frame(scenario: Mapping) -> float:
    """RB·µs of the parent cell's pool per frame, from a resolved scenario mapping (scenario.yaml)."""
    from netsim.engine.air import AirParams

    air = AirParams.model_validate(((scenario.get("signalling") or {}).get("air")) or {})
    return float(air.resource_blocks * air.slot_us)


def resource_share(costs: Mapping[str, np.ndarray], scenario: Mapping, frames: int) -> list[dict]:
    """Per protocol and signalling kind: the mean share of the parent cell's pool its messages
    occupied (airtime per frame / pool per frame), over the episodes of ``costs`` (columns of
    costs.parquet). Rows: protocol, kind, episodes, share (mean), share_max (the busiest episode)."""
    pool = pool_us_per_frame(scenario) * frames
    protocol = np.asarray(costs["protocol"])
    episode = np.asarray(costs["episode"])
    kind = np.asarray(costs["kind"])
    air = np.asarray(costs["airtime_us"], float)
    rows = []
    for p in dict.fromkeys(protocol.tolist()):
        mine = protocol == p
        episodes = np.unique(episode[mine])
        total = np.zeros(episodes.size)
        for k in ("CHANNEL_REPORT", "ALLOCATION", "PARAMS"):
            sel = mine & (kind == k)
            share = np.zeros(episodes.size)
            np.add.at(share, np.searchsorted(episodes, episode[sel]), air[sel] / pool)
            total += share
            if share.any():
                rows.append(
                    {
                        "protocol": p,
                        "kind": k,
                        "episodes": int(episodes.size),
                        "share": float(share.mean()),
                        "share_max": float(share.max()),
                    }
                )
        if total.any():
            rows.append(
                {
                    "protocol": p,
                    "kind": "all",
                    "episodes": int(episodes.size),
                    "share": float(total.mean()),
                    "share_max": float(total.max()),
                }
            )
    return rows
