"""InF-SL channel: path loss, LOS state, correlated shadowing and time-correlated fading.

Paper: Simulation Settings / Channel model and radio parameters; docs/MODEL.md §4 (paper text) and §11
(the authors'-code variants). Pure numpy/scipy.

Conventions: a leading replication axis R ("lanes"); lane r draws only from its own generator.
Gains are rx-major: ``gain[r, i, j, l, k]`` is the linear power gain from transmitter j to receiver
i on sub-band l, channel block k. UL: transmitter = sensor j, receiver = AP i. DL: transmitter =
AP j, receiver = actuator i. The own link is the diagonal i == j. Distances are 2-D, in metres.

Model variants are chosen by name from three registries:
- ``LOS``: "stochastic" (paper) or "median" (authors).
- ``SHADOWING``: "correlated" (paper, sigma by LOS state) or "shared" (authors, one sigma).
- ``FADING``: "rayleigh_ar1" (paper) or "db_ar1" (authors).

and the source of the gains from ``SOURCES`` (``channel.source``): "model", "sparse" or "tensor".

Modules: ``params`` (the section and its setting), ``closed_forms`` (path loss, LOS probability,
AR(1) coefficient, distances), ``registries``, ``los``, ``shadowing``, ``fading`` (the models),
``composed`` (:class:`Channel`) and ``sources`` (:func:`make_channel`). Every public name is
re-exported here.
"""

from __future__ import annotations

from netsim.physics.channel.closed_forms import (
    ar1_coefficient,
    link_distance,
    los_probability,
    pathloss_los_db,
    pathloss_los_lg_db,
    pathloss_nlos_db,
    pathloss_nlos_lg_db,
)
from netsim.physics.channel.composed import Channel
from netsim.physics.channel.fading import DbAR1, RayleighAR1
from netsim.physics.channel.los import MedianLos, StochasticLos
from netsim.physics.channel.params import SPEED_OF_LIGHT_MPS, ChannelParams, ChannelSetting, setting
from netsim.physics.channel.registries import FADING, LOS, SHADOWING, SOURCES
from netsim.physics.channel.shadowing import CorrelatedShadowing, SharedShadowing, circulant_embedding, grid_points
from netsim.physics.channel.sources import make_channel

__all__ = [
    "SPEED_OF_LIGHT_MPS",
    "ChannelParams",
    "ChannelSetting",
    "pathloss_los_db",
    "pathloss_nlos_db",
    "los_probability",
    "ar1_coefficient",
    "LOS",
    "StochasticLos",
    "MedianLos",
    "SHADOWING",
    "CorrelatedShadowing",
    "SharedShadowing",
    "circulant_embedding",
    "grid_points",
    "link_distance",
    "FADING",
    "RayleighAR1",
    "DbAR1",
    "Channel",
    "make_channel",
    "SOURCES",
    "pathloss_los_lg_db",
    "pathloss_nlos_lg_db",
    "setting",
]
