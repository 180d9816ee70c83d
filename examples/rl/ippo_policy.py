"""The trained IPPO policy (``train_ippo.py``) as a netsim protocol (a plugin file), numpy inference
from the committed weights ``ippo_weights.npz`` (no torch needed):

    netsim run scenarios/quickstart.yaml --plugin examples/rl/ippo_policy.py --protocols ippo,random,greedy

Every AP runs the same policy on its flat observation (``netsim.rl.flat``, as in the batched env)
and draws its action from the trained distribution (one sub-band and a power level,
``netsim.rl.shared.one_band``) with uniforms of the protocol's own random streams (``setup``: the
same numbers for the same seed and episode). The most likely action (``sample = False``) makes the
APs that see alike pick alike: they crowd one sub-band and fail far more (docs/RL.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np

from netsim.core.errors import UserError
from netsim.protocols import PROTOCOLS
from netsim.rl import FlatPolicyProtocol
from netsim.rl.shared import NumpyPolicy, one_band

WEIGHTS = Path(__file__).with_name("ippo_weights.npz")


@PROTOCOLS.register("ippo")
class IppoPolicy(FlatPolicyProtocol):
    """The trained shared-parameter policy under ``netsim run`` (``in_paper`` False: it runs only when named)."""

    name = "ippo"
    display_name = "IPPO (trained)"
    short_name = "IPPO"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.net = NumpyPolicy.load(WEIGHTS)
        L, levels = self.setting.L, len(self.levels_w)
        if self.net.obs_size != 2 * L + 3 or list(self.net.nvec) != [L, levels]:
            have = f"{self.net.nvec[0]} sub-bands and {self.net.nvec[-1]} power levels"
            raise UserError(f"protocol ippo: {WEIGHTS.name} is for {have}; the run has {L} and {levels}")

    sample: ClassVar[bool] = True  # draw from the policy's distribution (False: its most likely action)

    def setup(self, rngs, R, N, L, frames):
        super().setup(rngs, R, N, L, frames)
        return {"u": np.stack([g.random((frames, N, 2)) for g in rngs])}  # (R, T, N, 2) uniforms

    def flat_policy(self, obs, ctx):
        choice = self.net.sample(obs, ctx.draws("u")[:, ctx.frame, ctx.n]) if self.sample else self.net(obs)
        return one_band(choice, self.setting.L)
