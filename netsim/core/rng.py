"""Per-episode random streams.

Episode e draws every model's randomness from its own stream
``SeedSequence(seed, spawn_key=(e, purpose_index[, extra]))`` so that episode e's world is the same
whether it runs alone, inside a batch of R lanes, in another process or on another machine.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np

PURPOSES = (
    "deployment",
    "mobility",
    "shadowing",
    "los",
    "fading_ul",
    "fading_dl",
    "plant_init",
    "sensor_noise",
    "block_draws",
    "protocol",
    "transport",  # signalling transports' draws (appended: the earlier streams do not change)
    "parent_los",  # the parent cell's links (netsim/physics/parent_link.py)
    "parent_fading_ul",
    "parent_fading_dl",
    "ack_draws",  # per-block success draws of the actuators' ACKs (netsim/engine/acks.py)
)


def stream(seed: int, episode: int, purpose: str, name: str | None = None) -> np.random.Generator:
    """One generator for one episode and one purpose (``name`` separates e.g. protocols)."""
    key: tuple[int, ...] = (int(episode), PURPOSES.index(purpose))
    if name is not None:
        key = key + (zlib.crc32(name.encode()),)
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=key))


def lane_streams(
    seed: int, episodes: Sequence[int], purpose: str, name: str | None = None
) -> list[np.random.Generator]:
    """One generator per lane: ``episodes`` is the (R,) list of episode indices of a batch."""
    return [stream(seed, e, purpose, name) for e in episodes]
