"""The channel's model registries: ``LOS``, ``SHADOWING``, ``FADING`` (name -> class). The models
register themselves in netsim.world.channel.los, .shadowing and .fading."""

from __future__ import annotations

from netsim.registry import Registry

LOS = Registry("los model")
SHADOWING = Registry("shadowing model")
FADING = Registry("fading model")
