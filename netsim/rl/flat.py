"""The flat variant of the agents' spaces (``rl.spaces: flat``) and the global state, for libraries
and wrappers that want bounded Box observations and MultiDiscrete actions (SuperSuit, SB3,
centralised critics; docs/RL.md).

Flat observation of AP n, ``Box(0, 1, (2L + 3,), float32)``:

- ``[0, L)``: the sensed interference plus noise on each sub-band in dB above the sub-band's thermal
  noise (K blocks' worth), divided by ``flat_db_max`` and clipped to [0, 1];
- ``L``: log χ̂, ln(1 + min(χ̂, chi_cap)) / ln(1 + chi_cap) (1 before a state has come);
- ``L + 1``: the last ACK (0 or 1);
- ``[L + 2, 2L + 2)``: the AP's own sub-bands of the last frame (0 or 1);
- ``2L + 2``: the AP's own power of the last frame, p / P_max (0 if it was silent).

Flat action: ``MultiDiscrete([2] * L + [levels])``: the sub-band bits, then the power level index.

State (``state()``): ``Box(0, 1, (N (2L + 3) + 2D,), float32)``, every AP's flat observation in the
order of n, then each plant's true log χ (normalised as χ̂) and its failed flag, D = N M plants in the
order of device d = n M + m (D = N with one pair per subnetwork).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from netsim.rl.spaces import EnvParams, SpaceParams


def flat_size(L: int) -> int:
    """The length of one AP's flat observation."""
    return 2 * L + 3


def noise_subband_dbm(noise_per_block_w: float, K: int) -> float:
    """The thermal noise of one sub-band of K blocks, dBm (the zero of the flat interference)."""
    return float(10 * np.log10(noise_per_block_w * 1000) + 10 * np.log10(K))


def log_chi(chi: np.ndarray, params: SpaceParams) -> np.ndarray:
    """χ (any shape, +inf allowed) -> ln(1 + min(χ, chi_cap)) / ln(1 + chi_cap) in [0, 1]."""
    cap = params.chi_cap
    return np.log1p(np.minimum(np.asarray(chi, float), cap)) / np.log1p(cap)


def flat_observation(
    obs: dict[str, np.ndarray],
    subbands: np.ndarray,
    power_frac: np.ndarray,
    noise_subband_dbm: float,
    params: EnvParams,
) -> np.ndarray:
    """A batched Dict observation (``netsim.rl.spaces``: ``interference_dbm`` (R, L), ``chi_hat`` (R, 1),
    ``ack`` (R, 1)), the AP's last sub-bands (R, L) bool and power p / P_max (R,) -> (R, 2L + 3) float32;
    any leading shape in place of (R,), e.g. (R, N) for every AP at once."""
    db = (obs["interference_dbm"].astype(float) - noise_subband_dbm) / params.flat_db_max
    parts = [
        np.clip(db, 0.0, 1.0),
        log_chi(obs["chi_hat"].astype(float), params),
        obs["ack"].astype(float),
        np.asarray(subbands, float),
        np.clip(np.asarray(power_frac, float), 0.0, 1.0)[..., None],
    ]
    return np.concatenate(parts, axis=-1).astype(np.float32)


def observation_space(L: int):
    """The gymnasium Box of one AP's flat observation."""
    from gymnasium import spaces

    return spaces.Box(0.0, 1.0, (flat_size(L),), np.float32)


def action_space(L: int, levels: int):
    """The gymnasium MultiDiscrete of one AP's flat action."""
    from gymnasium import spaces

    return spaces.MultiDiscrete([2] * L + [levels])


def state_space(N: int, L: int, M: int = 1):
    """The gymnasium Box of the global state (M pairs per subnetwork)."""
    from gymnasium import spaces

    return spaces.Box(0.0, 1.0, (N * flat_size(L) + 2 * N * M,), np.float32)


def action_dict(action: Any, L: int) -> dict[str, np.ndarray]:
    """One AP's flat action (L + 1,) -> the Dict action ``{"subbands": (L,), "power": ()}``; ValueError
    if its shape is not (L + 1,)."""
    a = np.asarray(action)
    if a.shape != (L + 1,):
        raise ValueError(f"flat action of shape {a.shape}; expected ({L + 1},)")
    return {"subbands": a[:L], "power": a[L]}


def batched_action_dict(actions: np.ndarray, L: int) -> dict[str, np.ndarray]:
    """Batched flat actions (R, L + 1) -> the batched Dict action ``{"subbands": (R, L), "power": (R,)}``."""
    a = np.asarray(actions)
    if a.ndim != 2 or a.shape[1] != L + 1:
        raise ValueError(f"flat actions of shape {a.shape}; expected (R, {L + 1})")
    return {"subbands": a[:, :L], "power": a[:, L]}
