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


class LaneUniforms:
    """Per-lane U[0, 1) float64 draws of one ``shape`` per call of :meth:`next`, lane r from
    ``rngs[r]`` only: (R, *shape), each call's block after the last one's in every stream. Several
    calls are drawn ahead in one generator call per lane (at most ``budget_bytes`` of them, up to 16):
    the same numbers in the same order, since a generator's doubles do not depend on how its calls
    are split. The block returned is a view of the buffer, valid until the buffer is drawn again
    (``ahead`` calls later)."""

    def __init__(self, rngs: Sequence[np.random.Generator], shape: tuple[int, ...], budget_bytes: int = 4 << 20):
        self.rngs = list(rngs)
        per_call = max(1, len(self.rngs) * int(np.prod(shape)) * 8)
        self.ahead = int(max(1, min(16, budget_bytes // per_call)))
        self._buf = np.empty((len(self.rngs), self.ahead, *shape))
        self._i = self.ahead

    def next(self) -> np.ndarray:
        """The next (R, *shape) block of draws."""
        if self._i == self.ahead:
            for r, g in enumerate(self.rngs):
                g.random(out=self._buf[r])
            self._i = 0
        out = self._buf[:, self._i]
        self._i += 1
        return out
