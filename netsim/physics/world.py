"""The protocol-independent world of R lanes: deployment, mobility, channel, plant draws, sensor noise
and per-block success draws. Computed once per frame and read by every protocol's network (common
random numbers)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from netsim.core.rng import LaneUniforms, lane_streams
from netsim.physics import control, radio
from netsim.physics.channel import ChannelSetting, make_channel
from netsim.physics.deployment import MOBILITY, drop
from netsim.physics.parent_link import PURPOSES as PARENT_PURPOSES
from netsim.physics.parent_link import ParentLink, air_section, parent_position


class World:
    """State of R lanes for the current frame.

    ap, sensor, actuator: (R, N, 2) m. gain_ul[r, i, j]: sensor j -> AP i, gain_dl[r, i, j]: AP j ->
    actuator i, both (R, N, N, L, K) linear (0 on the links left out by channel.sparse.floor_db,
    docs/MODEL.md §5.7). noise_u: (R, N, 4) sensor noise of this frame's samples.
    u_ul, u_dl: (R, N, L, K) uniforms for the per-block success draws; u_ul_t, u_dl_t: their (R, L, K, N)
    block-major copies (M = 1; read by every network's medium). plants: PlantSet (types, x0, ...).
    own_ul_t, own_dl_t: (R, L, K, N) own-link gains; gain_ul_t, gain_dl_t: (R, L, K, N, N) zero-diagonal
    copies in the layout of radio.interference_plus_noise_fast (block-major, used by the medium).
    due: (R, N) bool, sensors that sample this frame.
    parent_gain_ul, parent_gain_dl: (R, N, C) linear gains AP n -> parent and parent -> AP n on each of
    the C frequency blocks of the parent cell (netsim/physics/parent_link.py); None unless the scenario
    uses the ``air`` transport.
    ``channel`` False: no network reads a gain (every one has a perfect channel, Ideal's): the channel is
    not stepped and every gain is 0; nothing else drawn changes (each purpose has its own streams).
    With M = ``deployment.devices_per_subnet`` > 1 pairs (docs/MODEL.md §2.1): ``D`` = N M devices, the
    plants, noise_u, u_ul, u_dl and due per device d = n M + m (axis N becomes D); the arrays above are
    pair 0's links, ``pair_ul`` / ``pair_dl`` every pair's (:meth:`_advance_pairs`).
    """

    def __init__(self, sc, episodes: Sequence[int], channel: bool = True):
        self.episodes = [int(e) for e in episodes]
        self.R = len(self.episodes)
        self.N = sc.deployment.n_subnets
        self.L, self.K = sc.radio.n_subbands, sc.radio.blocks_per_subband
        seed = sc.seed

        def rngs(purpose: str, name: str | None = None):
            return lane_streams(seed, self.episodes, purpose, name)

        self.deployment_params = sc.deployment
        dep = drop(self.deployment_params, rngs("deployment"))
        self._dep = dep
        self.mobility = MOBILITY.get(sc.deployment.mobility)(self.deployment_params, dep, rngs("mobility"))
        self.channel = make_channel(  # the models, or a replayed gain tensor (channel.source)
            ChannelSetting(sc.channel, sc.deployment, sc.radio),
            self.N,
            {p: rngs(p) for p in ("shadowing", "los", "fading_ul", "fading_dl")},
            self.episodes,
        )
        self.M = M = sc.deployment.devices_per_subnet
        self.D = D = self.N * M
        # pair m >= 1 of every subnetwork: its own links' LOS and fading (the stream named "device<m>"),
        # the shadowing field the same (the unnamed stream: one field per episode)
        self.device_channels = [self.channel] + [
            make_channel(
                ChannelSetting(sc.channel, sc.deployment, sc.radio),
                self.N,
                {
                    p: rngs(p, None if p == "shadowing" else f"device{m}")
                    for p in ("shadowing", "los", "fading_ul", "fading_dl")
                },
                self.episodes,
            )
            for m in range(1, M)
        ]
        self.control_params = sc.control
        self.plants = control.draw_plants(self.control_params, D, rngs("plant_init"))
        # per-lane draws, several frames ahead per generator call (the same numbers: LaneUniforms)
        self._noise_draws = LaneUniforms(rngs("sensor_noise"), (D, 4))
        self._block_draws = LaneUniforms(rngs("block_draws"), (2, D, self.L, self.K))
        self.frame = -1
        self.steps_channel = channel or air_section(sc) is not None  # the parent link reads the channel
        if not self.steps_channel:
            zero = np.zeros((self.R, self.N, self.N, self.L, self.K), np.dtype(sc.channel.dtype))
            self.gain_ul = self.gain_dl = zero
            self.own_ul_t = self.own_dl_t = np.zeros((self.R, self.L, self.K, self.N), zero.dtype)
            self.gain_ul_t = self.gain_dl_t = radio.interference_layout(zero)
        air = air_section(sc)
        self.parent_link: ParentLink | None = None
        self.parent_gain_ul: np.ndarray | None = None
        self.parent_gain_dl: np.ndarray | None = None
        if air is not None:
            position = parent_position(air.position_m, sc.deployment.factory_size_m)
            streams = {p: rngs(p) for p in PARENT_PURPOSES}
            self.parent_link = ParentLink(self.channel, position, air.fading_blocks, streams)

    def advance(self) -> None:
        """Move to the next frame: positions, gains, sensor noise and block draws."""
        self.frame += 1
        ap = self.mobility.ap if self.frame == 0 else self.mobility.step()
        self.ap = ap
        self.sensor = ap + self._dep.sensor_offset
        self.actuator = ap + self._dep.actuator_offset
        if self.steps_channel:
            self.gain_ul, self.gain_dl = self.channel.step(self.ap, self.sensor, self.actuator)
            self.own_ul_t = np.diagonal(self.gain_ul, axis1=1, axis2=2).copy()
            self.own_dl_t = np.diagonal(self.gain_dl, axis1=1, axis2=2).copy()
            self.gain_ul_t = radio.interference_layout(self.gain_ul)
            self.gain_dl_t = radio.interference_layout(self.gain_dl)
        u = self._block_draws.next()  # before the pairs' slot layouts, which hold views of it
        self.u_ul, self.u_dl = u[:, 0], u[:, 1]
        if self.M > 1:
            self._advance_pairs(ap)
        self.due = self.plants.due(self.frame)
        self.noise_u = control.sensor_noise_from_uniforms(self._noise_draws.next(), self.control_params)
        if self.plants.noise_scale is not None:  # library plants: each its own noise (control_library)
            self.noise_u *= self.plants.noise_scale
        if self.M == 1:
            self.u_ul_t = self.u_ul.transpose(0, 2, 3, 1).copy()
            self.u_dl_t = self.u_dl.transpose(0, 2, 3, 1).copy()
        if self.parent_link is not None:
            self.parent_gain_ul, self.parent_gain_dl = self.parent_link.step(self.ap)

    def devices(self) -> tuple[np.ndarray, np.ndarray]:
        """(sensors, actuators), each (R, N, M, 2) m: every pair's positions now (pair 0: ``sensor``, ``actuator``)."""
        return self._dep.sensors(self.ap), self._dep.actuators(self.ap)

    def _advance_pairs(self, ap: np.ndarray) -> None:
        """M > 1: every pair's gains of this frame, one (UL, DL) slot layout per pair index m, ``pair_ul``
        and ``pair_dl``: lists of M (gain_t (R, L, K, N, N), own_t (R, L, K, N), u (R, N, L, K)), pair m of
        every subnetwork (device d = n M + m); pair 0's are ``gain_ul_t``, ``own_ul_t``, ... as with M = 1."""
        M = self.M
        sensors, actuators = self._dep.sensors(ap), self._dep.actuators(ap)  # (R, N, M, 2)
        ul = [(self.gain_ul_t, self.own_ul_t, self.u_ul[:, 0::M])]
        dl = [(self.gain_dl_t, self.own_dl_t, self.u_dl[:, 0::M])]
        for m in range(1, M):
            if self.steps_channel:
                g_ul, g_dl = self.device_channels[m].step(ap, sensors[:, :, m], actuators[:, :, m])
            else:  # no network reads a gain: pair m's are 0, as pair 0's
                g_ul = g_dl = self.gain_ul
            ul.append((radio.interference_layout(g_ul), np.diagonal(g_ul, axis1=1, axis2=2).copy(), self.u_ul[:, m::M]))
            dl.append((radio.interference_layout(g_dl), np.diagonal(g_dl, axis1=1, axis2=2).copy(), self.u_dl[:, m::M]))
        self.pair_ul, self.pair_dl = ul, dl
