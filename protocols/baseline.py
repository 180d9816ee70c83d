"""Benchmarks without coordination (Paper: Benchmarks): Ideal, FP and Random."""
from __future__ import annotations

import numpy as np

from protocols.base import PROTOCOLS, Protocol, one_hot


@PROTOCOLS.register("fp")
class FixedPower(Protocol):
    """All L sub-bands at P_max, every frame."""

    name = "fp"

    def decide(self, ctx):
        if ctx.frame == 0:
            ctx.allocate(np.full(ctx.R, ctx.p_max_w), np.ones((ctx.R, ctx.L), bool))


@PROTOCOLS.register("ideal")
class Ideal(FixedPower):
    """Every transmission succeeds: the upper bound on control performance."""

    name = "ideal"
    perfect_channel = True


@PROTOCOLS.register("random")
class RandomSubband(Protocol):
    """One uniformly random sub-band each frame, at P_max."""

    name = "random"

    def setup(self, rngs, R, N, L, frames):
        return {"subband": np.stack([g.integers(0, L, size=(frames, N)) for g in rngs])}  # (R, T, N)

    def decide(self, ctx):
        pick = ctx.draws("subband")[:, ctx.frame, ctx.n]
        ctx.allocate(np.full(ctx.R, ctx.p_max_w), one_hot(pick, ctx.L))
