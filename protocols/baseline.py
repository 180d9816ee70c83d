"""Benchmarks without coordination (Paper: Benchmarks; docs/MODEL.md §7.1): Ideal, FP and Random."""

from __future__ import annotations

import numpy as np

from protocols.base import PROTOCOLS, Protocol, one_hot


class _AllBands(Protocol):
    """All L sub-bands at P_max, every frame."""

    in_paper = True

    coordinates = False

    def decide(self, ctx):
        if ctx.frame == 0:
            ctx.allocate(np.full(ctx.R, ctx.p_max_w), np.ones((ctx.R, ctx.L), bool))


@PROTOCOLS.register("ideal")
class Ideal(_AllBands):
    """Every transmission succeeds: the upper bound on control performance."""

    display_name = "Ideal"
    colour = "black"
    short_name = "Ideal"
    perfect_channel = True


@PROTOCOLS.register("fp")
class FixedPower(_AllBands):
    """All L sub-bands at P_max, every frame."""

    display_name = "FP"
    colour = "tab:red"
    short_name = "FP"


@PROTOCOLS.register("random")
class RandomSubband(Protocol):
    """One uniformly random sub-band each frame, at P_max."""

    in_paper = True

    display_name = "Random"
    colour = "tab:orange"
    short_name = "Random"
    coordinates = False

    def setup(self, rngs, R, N, L, frames):
        return {"subband": np.stack([g.integers(0, L, size=(frames, N)) for g in rngs])}  # (R, T, N)

    def decide(self, ctx):
        pick = ctx.draws("subband")[:, ctx.frame, ctx.n]
        ctx.allocate(np.full(ctx.R, ctx.p_max_w), one_hot(pick, ctx.L))
