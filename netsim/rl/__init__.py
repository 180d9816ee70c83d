"""netsim for learning agents (the ``rl`` extra: ``pip install -e '.[rl]'``; docs/MODEL.md §14).

:func:`parallel_env` builds a PettingZoo ``ParallelEnv`` over netsim's engine and world, one agent per
AP; :func:`vector_env` R such episodes in lockstep; :func:`central_env` a Gymnasium single-agent view;
:class:`PolicyProtocol` runs a policy over the same spaces as a protocol under ``netsim run``.
"""

from __future__ import annotations

from typing import Any

from netsim.core.errors import UserError
from netsim.rl.policy import AgentProtocol, FlatPolicyProtocol, PolicyParams, PolicyProtocol
from netsim.rl.spaces import EnvParams, SpaceParams


def parallel_env(scenario: Any, render_mode: str | None = None, **overrides: Any):
    """A PettingZoo ``ParallelEnv`` (:class:`netsim.rl.env.NetsimParallelEnv`) over ``scenario`` (a
    path, a name in scenarios/ or a Scenario) with dotted ``overrides`` like ``--set`` (pass them as
    ``**{"deployment.n_subnets": 3}``); keys ``rl.<field>`` set the env's :class:`EnvParams`
    (``rl.reward``, ``rl.spaces``, ``rl.death``, ...). ``render_mode="rgb_array"``: ``render()`` draws the
    deployment map. UserError naming the key on bad input."""
    try:
        from netsim.rl.env import NetsimParallelEnv, load_scenario
    except ImportError as exc:
        raise UserError(f"netsim.rl.parallel_env: install the rl extra (pip install -e '.[rl]'): {exc}") from None
    sc, params = load_scenario(scenario, overrides)
    return NetsimParallelEnv(sc, params, render_mode)


def vector_env(scenario: Any, num_envs: int = 1, **overrides: Any):
    """The batched env (:class:`netsim.rl.vector.NetsimVectorEnv`): ``num_envs`` = R episodes in lockstep
    on the engine's lanes, arrays (R, N, ...), automatic reset; arguments as :func:`parallel_env`
    (``rl.death`` must stay ``continue``). Lane r of a batch starting at episode e is episode e + r of
    ``netsim run --seed s``."""
    try:
        from netsim.rl.env import load_scenario
        from netsim.rl.vector import NetsimVectorEnv
    except ImportError as exc:
        raise UserError(f"netsim.rl.vector_env: install the rl extra (pip install -e '.[rl]'): {exc}") from None
    sc, params = load_scenario(scenario, overrides)
    return NetsimVectorEnv(sc, params, num_envs)


def central_env(scenario: Any, render_mode: str | None = None, **overrides: Any):
    """A Gymnasium single-agent env (:class:`netsim.rl.central.CentralEnv`) for centralised control:
    every AP's flat observation and action as one, the sum of the rewards; arguments as
    :func:`parallel_env` (the spaces are flat; ``rl.death`` must stay ``continue``)."""
    if overrides.get("rl.spaces", "flat") != "flat":
        raise UserError("rl.spaces: the single-agent view uses the flat spaces")
    if overrides.get("rl.death", "continue") != "continue":
        raise UserError("rl.death: the single-agent view keeps failed plants (continue)")
    env = parallel_env(scenario, render_mode, **{**overrides, "rl.spaces": "flat"})
    from netsim.rl.central import CentralEnv

    return CentralEnv(env)


__all__ = [
    "AgentProtocol",
    "EnvParams",
    "FlatPolicyProtocol",
    "PolicyParams",
    "PolicyProtocol",
    "SpaceParams",
    "central_env",
    "parallel_env",
    "vector_env",
]
