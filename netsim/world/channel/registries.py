"""The channel's registries (name -> class): the models ``LOS``, ``SHADOWING``, ``FADING`` (they
register themselves in netsim.world.channel.los, .shadowing and .fading) and the sources of the
subnetworks' gains, ``SOURCES`` (``channel.source``; netsim.world.channel.sources)."""

from __future__ import annotations

from netsim.registry import Registry

LOS = Registry("los model", builtins=("netsim.world.channel.los",))
SHADOWING = Registry("shadowing model", builtins=("netsim.world.channel.shadowing",))
FADING = Registry("fading model", builtins=("netsim.world.channel.fading",))
SOURCES = Registry(
    "channel source",
    builtins=("netsim.world.channel.composed", "netsim.world.sparse", "netsim.world.tensor"),  # model, sparse, tensor
)
