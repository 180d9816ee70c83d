"""A scripted policy as a netsim protocol (a plugin file): each AP takes its least-interfered sub-band
(two when its plant's χ̂ is high) at a power level that grows with χ̂, one level higher while its
last DL is unacknowledged.

    netsim run scenarios/quickstart.yaml --plugin examples/rl/scripted_policy.py --protocols scripted_rl,cadic,fp

``scripted`` is the policy itself, batched over lanes; ``scripted_agent.py`` runs the same function as
the agents of the PettingZoo env (the env's episode and this protocol's episode are the same run).
"""

from __future__ import annotations

import numpy as np

from netsim.protocols import PROTOCOLS
from netsim.rl import PolicyProtocol

CHI_STEPS = (1.0, 5.0, 20.0)  # χ̂ above the k-th step: power level k + 1 (capped at the highest level)


def scripted(obs: dict[str, np.ndarray], levels: int) -> dict[str, np.ndarray]:
    """Batched observation (``interference_dbm`` (R, L) dBm, ``chi_hat`` (R, 1), ``ack`` (R, 1)) ->
    batched actions (``subbands`` (R, L) {0, 1}, ``power`` (R,) indices into ``levels`` power levels,
    ascending)."""
    interference, chi, ack = obs["interference_dbm"], obs["chi_hat"][:, 0], obs["ack"][:, 0]
    L = interference.shape[1]
    rank = np.argsort(np.argsort(interference, axis=1, kind="stable"), axis=1)  # 0: least interfered
    n_bands = np.minimum(np.where(chi > CHI_STEPS[-1], 2, 1), L)
    power = np.minimum(np.searchsorted(CHI_STEPS, chi, side="right") + (ack == 0), levels - 1)
    return {"subbands": (rank < n_bands[:, None]).astype(np.int8), "power": power.astype(np.int64)}


@PROTOCOLS.register("scripted_rl")
class ScriptedPolicy(PolicyProtocol):
    """The scripted policy under ``netsim run`` (``in_paper`` False: it runs only when named)."""

    name = "scripted_rl"
    display_name = "Scripted policy (RL spaces)"
    short_name = "Scripted"

    def policy(self, obs):
        return scripted(obs, len(self.levels_w))
