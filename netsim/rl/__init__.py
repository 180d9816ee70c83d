"""netsim for learning agents (the ``rl`` extra: ``pip install -e '.[rl]'``; docs/MODEL.md §14).

:func:`parallel_env` builds a PettingZoo ``ParallelEnv`` over netsim's engine and world, one agent per
AP; :class:`PolicyProtocol` runs a policy over the same spaces as a protocol under ``netsim run``.
"""

from __future__ import annotations

from typing import Any

from netsim.errors import UserError
from netsim.rl.policy import AgentProtocol, PolicyParams, PolicyProtocol
from netsim.rl.spaces import EnvParams, SpaceParams


def parallel_env(scenario: Any, **overrides: Any):
    """A PettingZoo ``ParallelEnv`` (:class:`netsim.rl.env.NetsimParallelEnv`) over ``scenario`` (a
    path, a name in scenarios/ or a Scenario) with dotted ``overrides`` like ``--set`` (pass them as
    ``**{"deployment.n_subnets": 3}``); keys ``rl.<field>`` set the env's :class:`EnvParams`
    (``rl.reward``, ``rl.power_levels_dbm``, ...). UserError naming the key on bad input."""
    try:
        from netsim.rl.env import NetsimParallelEnv, load_scenario
    except ImportError as exc:
        raise UserError(f"netsim.rl.parallel_env: install the rl extra (pip install -e '.[rl]'): {exc}") from None
    sc, params = load_scenario(scenario, overrides)
    return NetsimParallelEnv(sc, params)


__all__ = ["AgentProtocol", "EnvParams", "PolicyParams", "PolicyProtocol", "SpaceParams", "parallel_env"]
