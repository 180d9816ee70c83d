"""Where the subnetworks' gains come from (``channel.source``, a name in ``SOURCES``): the models
(``model``, :class:`~netsim.physics.channel.composed.Channel`), the models on the kept links
(``sparse``, :class:`netsim.physics.sparse.SparseChannel`) or a replayed gain tensor (``tensor``,
:class:`netsim.physics.tensor.TensorChannel`).

A new source (measured, ray-traced) is one class registered with ``@SOURCES.register("name")``
(a :class:`Channel` subclass, or any class with the same class methods): ``build(params, n_subnets,
rngs, episodes)`` returns an object whose ``step(ap, sensor, actuator)`` gives this frame's
``(gain_ul, gain_dl)``, each (R, N, N, L, K) linear power gain, rx-major; ``check_scenario(channel,
scenario, where)`` refuses a scenario it cannot serve (``netsim.core.schema.field_error``); ``Params``, a
section model or None, becomes the sub-section ``channel.<name>`` (read as ``setting.channel.<name>``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from netsim.physics.channel.composed import Channel
from netsim.physics.channel.params import ChannelParams, ChannelSetting, setting
from netsim.physics.channel.registries import SOURCES


def make_channel(
    params: ChannelParams | ChannelSetting,
    n_subnets: int,
    rngs: Mapping[str, Sequence[np.random.Generator]],
    episodes: Sequence[int],
) -> Channel:
    """The channel of the scenario's source (``channel.source``), built for the lanes of ``episodes``. Same
    interface for all: ``step(ap, sensor, actuator) -> (gain_ul, gain_dl)``."""
    params = setting(params)
    return SOURCES.get(params.channel.source).build(params, n_subnets, rngs, episodes)
