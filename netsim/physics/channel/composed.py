"""The composed channel: path loss by LOS state, shadowing and fading of every UL and DL link of
N subnetworks in R lanes, from the models named in the scenario."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

from netsim.core.schema import Section, field_error
from netsim.physics.channel.closed_forms import (
    LN10_OVER_10,
    link_distance,
    pathloss_los_db,
    pathloss_los_lg_db,
    pathloss_nlos_lg_db,
)
from netsim.physics.channel.params import ChannelParams, ChannelSetting, setting
from netsim.physics.channel.registries import FADING, LOS, SHADOWING, SOURCES


@SOURCES.register("model")
class Channel:
    """UL and DL channel of N subnetworks in R lanes, composed from named model variants.

    ``params``: a :class:`ChannelSetting` (or a bare ``ChannelParams``, with the other sections'
    defaults). ``rngs``: dict with keys "shadowing", "los", "fading_ul", "fading_dl", each a list of
    R generators (``netsim.core.rng.lane_streams``). ``los``, ``shadowing``, ``fading``: names in ``LOS``,
    ``SHADOWING``, ``FADING``; None (default) takes the channel section's.

    ``step(ap, sensor, actuator)`` with this frame's positions (R, N, 2) m returns
    ``(gain_ul, gain_dl)``, each (R, N, N, L, K) linear power gain (``params.dtype``, new arrays
    each frame), rx-major: 10^(-(PL + S) / 10) x fading factor, PL by each link's LOS state.
    After a step, diagnostics (R, N, N): ``loss_ul_db``, ``loss_dl_db`` (PL + S, dB),
    ``d_ul``, ``d_dl`` (m), ``los_ul``, ``los_dl`` (bool).

    As the source ``model`` (``SOURCES``, netsim.physics.channel.sources): ``Params`` (None: no
    sub-section; its parameters are the channel section's fields), :meth:`build` and
    :meth:`check_scenario`, which a source class overrides.
    """

    name: ClassVar[str] = ""
    Params: ClassVar[type[Section] | None] = None

    @classmethod
    def build(
        cls,
        params: ChannelSetting,
        n_subnets: int,
        rngs: Mapping[str, Sequence[np.random.Generator]],
        episodes: Sequence[int],
    ) -> Channel:
        """The source's channel of ``n_subnets`` subnetworks in the lanes of ``episodes`` (R,), drawing
        from ``rngs`` (each purpose's R generators)."""
        return cls(params, n_subnets, rngs)

    @classmethod
    def check_scenario(cls, channel: ChannelParams, scenario, where: str) -> None:
        """Cross-section checks when the scenario selects this source (``where``: "channel"). The
        models': with a shadowing field (correlated, shared), ``decorrelation_m`` at most the hall's
        side (beyond it the field is nearly constant over the hall and its circulant embedding may not
        exist)."""
        from netsim.physics.channel.shadowing import _FieldShadowing

        hall = scenario.deployment.factory_size_m
        if issubclass(SHADOWING.get(channel.shadowing), _FieldShadowing) and channel.decorrelation_m > hall:
            raise field_error(
                f"{where}.decorrelation_m",
                f"{channel.decorrelation_m} m is beyond the hall's side (deployment.factory_size_m = {hall} m)",
            )

    def __init__(
        self,
        params: ChannelParams | ChannelSetting,
        n_subnets: int,
        rngs: Mapping[str, Sequence[np.random.Generator]],
        los: str | None = None,
        shadowing: str | None = None,
        fading: str | None = None,
    ):
        self.params = params = setting(params)
        los = params.los if los is None else los
        shadowing = params.shadowing if shadowing is None else shadowing
        fading = params.fading if fading is None else fading
        self.n_subnets = n = int(n_subnets)
        self.n_lanes = n_lanes = len(rngs["fading_ul"])
        for key in ("shadowing", "los", "fading_dl"):
            if len(rngs[key]) != n_lanes:
                raise ValueError(f"rngs[{key!r}] has {len(rngs[key])} generators, not {n_lanes}")
        self.dtype = np.dtype(params.dtype)
        self.link_shape = (n_lanes, n, n)
        self.gain_shape = (n_lanes, n, n, *params.subband_shape)
        self.los_model = LOS.get(los)(params, self.link_shape, rngs["los"])
        self.shadowing_model = SHADOWING.get(shadowing)(params, n_lanes, rngs["shadowing"])
        self._pl_floor = float(pathloss_los_db(1.0, params.fc_ghz, 1.0))
        self._make_fading(FADING.get(fading), rngs)

    def _make_fading(self, fading_cls, rngs: Mapping[str, Sequence[np.random.Generator]]) -> None:
        """The UL and DL fading of every link, (R, N, N, L, K) each."""
        self.fading_ul = fading_cls(self.params, self.gain_shape, rngs["fading_ul"])
        self.fading_dl = fading_cls(self.params, self.gain_shape, rngs["fading_dl"])

    def pathloss_db(self, d: np.ndarray, los: np.ndarray) -> np.ndarray:
        """Path loss (R, Nrx, Ntx) dB: PL_LOS on LOS links, PL_NLOS elsewhere (one log10)."""
        p = self.params
        lg = np.log10(np.maximum(d, p.min_distance_m))
        pl_los = pathloss_los_lg_db(lg, p.fc_ghz)
        pl_nlos = pathloss_nlos_lg_db(lg, p.fc_ghz)
        np.maximum(pl_nlos, pl_los, out=pl_nlos)
        pl = np.where(los, pl_los, pl_nlos)
        if p.pl_floor_los_1m:
            np.maximum(pl, self._pl_floor, out=pl)
        return pl

    def _large_scale(self, d, los, f_rx, f_tx) -> tuple[np.ndarray, np.ndarray]:
        """(loss dB float64, linear gain in self.dtype), each (R, Nrx, Ntx)."""
        loss = self.pathloss_db(d, los) + self.shadowing_model.link_db(f_rx, f_tx, d, los)
        return loss, np.exp(loss * -LN10_OVER_10).astype(self.dtype)

    def step(self, ap: np.ndarray, sensor: np.ndarray, actuator: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This frame's (gain_ul, gain_dl), each (R, N, N, L, K) linear, from positions (m)."""
        n = self.n_subnets
        self.d_ul = link_distance(ap, sensor)  # rx AP i, tx sensor j
        self.d_dl = link_distance(actuator, ap)  # rx actuator i, tx AP j
        self.los_ul, self.los_dl = self.los_model(self.d_ul, self.d_dl)
        f = self.shadowing_model.field_at(np.concatenate([ap, sensor, actuator], axis=1))
        f_ap, f_sensor, f_actuator = f[:, :n], f[:, n : 2 * n], f[:, 2 * n :]
        self.loss_ul_db, g_ul = self._large_scale(self.d_ul, self.los_ul, f_ap, f_sensor)
        self.loss_dl_db, g_dl = self._large_scale(self.d_dl, self.los_dl, f_actuator, f_ap)
        gain_ul = self.fading_ul.step(out=np.empty(self.gain_shape, self.dtype))
        gain_ul *= g_ul[..., None, None]
        gain_dl = self.fading_dl.step(out=np.empty(self.gain_shape, self.dtype))
        gain_dl *= g_dl[..., None, None]
        return gain_ul, gain_dl
