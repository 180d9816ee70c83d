"""The channel's registries (name -> class): the models ``LOS``, ``SHADOWING``, ``FADING`` (they
register themselves in netsim.physics.channel.los, .shadowing and .fading) and the sources of the
subnetworks' gains, ``SOURCES`` (``channel.source``; netsim.physics.channel.sources)."""

from __future__ import annotations

from netsim.core.registry import Registry

LOS = Registry("los model", builtins=("netsim.physics.channel.los",))
SHADOWING = Registry("shadowing model", builtins=("netsim.physics.channel.shadowing",))
FADING = Registry("fading model", builtins=("netsim.physics.channel.fading",))
SOURCES = Registry(
    "channel source",
    builtins=(
        "netsim.physics.channel.composed",
        "netsim.physics.sparse",
        "netsim.physics.tensor",
    ),  # model, sparse, tensor
)
