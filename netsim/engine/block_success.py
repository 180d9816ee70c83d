"""Per-block success of one slot's packets: a packet is received iff none of its used blocks is lost
(docs/MODEL.md §5; :func:`netsim.physics.radio.success_per_block`), evaluated on the used blocks only."""

from __future__ import annotations

from typing import cast

import numpy as np

from netsim.physics import radio


def per_block_ok(
    own_t: np.ndarray,
    p_sub: np.ndarray,
    ipn_t: np.ndarray | None,
    used_t: np.ndarray,
    bits: np.ndarray,
    channel_uses: float,
    u: np.ndarray,
    index: np.ndarray | None = None,
    ipn_used: np.ndarray | None = None,
    u_t: np.ndarray | None = None,
    precision: np.dtype | type = np.float64,
) -> np.ndarray:
    """(R, N) bool: no used block of the packet is lost, by :func:`netsim.physics.radio.success_per_block`'s
    rule (a used block is received iff its draw is below 1 - eps, eps of :func:`netsim.physics.radio.bler_fast`),
    evaluated on the used blocks only with the same float operations (so the same booleans). AND it
    with "a block is used" to get ``success_per_block``.

    own_t, ipn_t, used_t (bool): (R, L, K, N); p_sub: (R, L, N) W; bits: (R, N); u: (R, N, L, K) draws.
    Given by a caller that has them: ``index`` the flat (r, l, k, n) indices of the used blocks
    (``np.flatnonzero(used_t)``), ``ipn_used`` the interference plus noise at them (then ``ipn_t`` may be
    None), ``u_t`` the draws' block-major copy (R, L, K, N) (the world's ``u_ul_t``, shared by every
    network). Only the used blocks are gathered: no full-size copy. ``precision``: the BLER's arithmetic
    (``radio.arithmetic``).
    """
    R, L, K, N = used_t.shape
    idx = np.flatnonzero(used_t) if index is None else index  # flat (r, l, k, n) of the used blocks
    if ipn_used is None:
        ipn_used = np.take(cast(np.ndarray, ipn_t).ravel(), idx)
    n = idx % N
    rl = idx // (K * N)  # r L + l
    signal = np.take(own_t.ravel(), idx) * np.take(np.ascontiguousarray(p_sub).ravel(), rl * N + n)
    if u_t is None:
        u_t = u.transpose(0, 2, 3, 1)  # block-major (ravel copies it)
    bits_used = np.take(bits.ravel(), rl // L * N + n)
    lost = idx[
        radio.block_lost(signal / ipn_used, bits_used, channel_uses, np.take(u_t.ravel(), idx), precision)
    ]  # the few
    ok = np.ones((R, N), bool)
    ok[lost // (L * K * N), lost % N] = False
    return ok
