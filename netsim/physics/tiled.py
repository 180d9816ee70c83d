"""A tiled world: the world of e episodes seen as B*e lanes, so that B protocol variants (e.g. B
parameter sets of the tuner) run over one world computation.

Lane ``b * e + i`` is copy ``b`` of episode ``i`` (copy-major, "trial-major" in the tuner): every
copy sees exactly the gains, draws and plants of its episode, so B variants of a protocol over a
``TiledWorld`` give the same numbers as B separate runs over ``World`` (common random numbers,
docs/MODEL.md §9 "Randomness and pairing"). Only the world is shared: each network draws its own
protocol streams per lane from ``episodes``.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def tile_lanes(value, copies: int, n_lanes: int):
    """``value`` repeated ``copies`` times along its leading lane axis.

    An ndarray whose first axis has length ``n_lanes`` (R) becomes (copies * R, ...); a dataclass
    whose array fields all have that leading axis (the plants) gets each of them tiled; a list or
    tuple (the M > 1 pairs' slot layouts) gets each of its items tiled; anything else is returned as is.
    """
    if isinstance(value, np.ndarray):
        if value.ndim >= 1 and value.shape[0] == n_lanes:
            return np.tile(value, (copies,) + (1,) * (value.ndim - 1))
        return value
    if isinstance(value, (list, tuple)):
        return type(value)(tile_lanes(v, copies, n_lanes) for v in value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        arrays = {
            f.name: getattr(value, f.name)
            for f in dataclasses.fields(value)
            if isinstance(getattr(value, f.name), np.ndarray)
        }
        if arrays and all(a.ndim >= 1 and a.shape[0] == n_lanes for a in arrays.values()):
            return dataclasses.replace(value, **{k: tile_lanes(a, copies, n_lanes) for k, a in arrays.items()})
    return value


class _PerFrame:
    """A per-frame array of the inner world, tiled on first read and cached until ``advance``."""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        cache = obj._cache
        v = cache.get(self.name)
        if v is None:
            v = cache[self.name] = tile_lanes(getattr(obj.inner, self.name), obj.copies, obj.inner.R)
        return v


class TiledWorld:
    """``copies`` copies of the world ``inner`` (a :class:`netsim.physics.world.World` of e episodes)
    as one world of R = copies * e lanes; pass it to ``Simulation(..., world=TiledWorld(...))``.

    Constant attributes: ``episodes`` (list, length R: ``inner.episodes`` repeated), ``R``, ``N``,
    ``L``, ``K``, ``control_params``, ``plants`` (PlantSet of (R, N[, 4]) arrays), ``frame``.
    Per-frame arrays (tiled lazily, only those the networks read, cached until :meth:`advance`):
    ``ap``, ``sensor``, ``actuator`` (R, N, 2) m; ``gain_ul``, ``gain_dl`` (R, N, N, L, K);
    ``gain_ul_t``, ``gain_dl_t`` (R, L, K, N, N); ``own_ul_t``, ``own_dl_t`` (R, L, K, N);
    ``u_ul``, ``u_dl`` (R, N, L, K), ``u_ul_t``, ``u_dl_t`` (R, L, K, N); ``noise_u`` (R, N, 4); ``due`` (R, N) bool.
    With M > 1 pairs per subnetwork, as in :class:`netsim.physics.world.World`: axis N of the plants, ``u_ul``,
    ``u_dl``, ``noise_u`` and ``due`` is the D = N M devices', and ``pair_ul``, ``pair_dl`` are tiled too.
    """

    ap = _PerFrame()
    sensor = _PerFrame()
    actuator = _PerFrame()
    gain_ul = _PerFrame()
    gain_dl = _PerFrame()
    gain_ul_t = _PerFrame()
    gain_dl_t = _PerFrame()
    own_ul_t = _PerFrame()
    own_dl_t = _PerFrame()
    u_ul = _PerFrame()
    u_dl = _PerFrame()
    u_ul_t = _PerFrame()
    u_dl_t = _PerFrame()
    noise_u = _PerFrame()
    due = _PerFrame()
    parent_gain_ul = _PerFrame()  # (R, N, B) or None (netsim/physics/parent_link.py)
    parent_gain_dl = _PerFrame()
    pair_ul = _PerFrame()  # M > 1: M (gain_t, own_t, u) slot layouts per direction
    pair_dl = _PerFrame()

    def __init__(self, inner, copies: int):
        copies = int(copies)
        if copies < 1:
            raise ValueError(f"copies must be >= 1, not {copies}")
        self.inner, self.copies = inner, copies
        self._cache: dict[str, np.ndarray] = {}
        self.episodes = list(inner.episodes) * copies
        self.R = inner.R * copies
        self.N, self.L, self.K = inner.N, inner.L, inner.K
        self.M, self.D = inner.M, inner.D
        self.control_params = inner.control_params
        self.plants = tile_lanes(inner.plants, copies, inner.R)  # drawn once per episode
        self.frame = inner.frame

    def advance(self) -> None:
        """Advance the inner world one frame; the tiled per-frame arrays are made on next read."""
        self.inner.advance()
        self.frame = self.inner.frame
        self._cache.clear()

    def copy_lanes(self, b: int) -> slice:
        """The lanes of copy ``b``: ``slice(b * e, (b + 1) * e)``."""
        e = self.inner.R
        return slice(b * e, (b + 1) * e)
