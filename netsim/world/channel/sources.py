"""Where the subnetworks' gains come from (``channel.source``): the models, their sparse form, or a
replayed tensor."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from netsim.world.channel.composed import Channel
from netsim.world.channel.params import ChannelParams, ChannelSetting, setting


def make_channel(
    params: ChannelParams | ChannelSetting,
    n_subnets: int,
    rngs: Mapping[str, Sequence[np.random.Generator]],
    episodes: Sequence[int],
) -> Channel:
    """The channel of ``channel.source``: :class:`Channel` (the models, ``model``) or
    :class:`netsim.world.tensor.TensorChannel` (``tensor``: the gains of ``episodes`` replayed from
    ``channel.tensor_path``), or with ``radio.interference_floor_db`` set, the models on the kept links only
    (:class:`netsim.world.sparse.SparseChannel`). Same interface:
    ``step(ap, sensor, actuator) -> (gain_ul, gain_dl)``."""
    params = setting(params)
    if params.channel.source == "tensor":
        from netsim.world.tensor import TensorChannel

        return TensorChannel(params, n_subnets, rngs, episodes)
    if params.radio.sparse:
        from netsim.world.sparse import SparseChannel

        return SparseChannel(params, n_subnets, rngs)
    return Channel(params, n_subnets, rngs)
