"""The protocol interface.

A protocol is a class registered by name. The engine calls, for AP n in all lanes at once:
``decide(ctx)`` at the start of every frame (a plain function, or a generator that may wait on
events, e.g. another subnetwork's reference signal), then ``after_ul(ctx)`` after the UL slot. A
centralised protocol also provides ``parent(pctx)``, the generator body of the parent-controller
process. A protocol sees only its context (``netsim.engine.context``): never the medium or world.
"""
from __future__ import annotations

import numpy as np

from netsim.registry import Registry

PROTOCOLS = Registry("protocol")


class Protocol:
    name = ""
    perfect_channel = False  # Ideal: every transmission succeeds
    centralised = False  # runs a parent-controller process
    needs_prediction = False  # the APs keep a model-based prediction of their plant's state

    def __init__(self, scenario):
        self.scenario = scenario
        self.params: dict = {}

    def setup(self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int) -> dict | None:
        """Draw the protocol's own randomness up front (one generator per lane); returns named arrays
        that the APs read through ``ctx.draws(name)``."""
        return None

    def decide(self, ctx):
        """This frame's allocation for AP ctx.n (call ctx.allocate); default: keep the last one."""
        return None

    def after_ul(self, ctx) -> None:
        """After the UL slot: sensing results of the slot are available."""

    def parent(self, pctx):
        """Generator body of the parent-controller process (centralised protocols only)."""
        return None


def one_hot(index: np.ndarray, L: int) -> np.ndarray:
    """(R,) sub-band indices -> (R, L) bool masks."""
    return np.arange(L)[None, :] == np.asarray(index)[:, None]
