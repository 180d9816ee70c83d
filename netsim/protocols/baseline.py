"""Benchmarks without coordination (Paper: Benchmarks; docs/MODEL.md §7.1): Ideal, FP and Random."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from netsim.protocols.base import PROTOCOLS, Protocol, one_hot

if TYPE_CHECKING:
    from netsim.engine.context import APContext


class _AllBands(Protocol[None]):
    """All L sub-bands at P_max, every frame."""

    in_paper = True

    coordinates = False
    max_devices = 64  # the allocation is the AP's; its devices follow it (docs/MODEL.md §2.1)

    def decide(self, ctx: APContext) -> None:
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
class RandomSubband(Protocol[None]):
    """One uniformly random sub-band each frame, at P_max."""

    in_paper = True

    display_name = "Random"
    colour = "tab:orange"
    short_name = "Random"
    coordinates = False
    max_devices = 64

    def setup(self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int) -> dict[str, np.ndarray]:
        return {"subband": np.stack([g.integers(0, L, size=(frames, N)) for g in rngs])}  # (R, T, N)

    def decide(self, ctx: APContext) -> None:
        pick = ctx.draws("subband")[:, ctx.frame, ctx.n]
        ctx.allocate(np.full(ctx.R, ctx.p_max_w), one_hot(pick, ctx.L))
