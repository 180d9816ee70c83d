"""The protocol-independent world of R lanes: deployment, mobility, channel, plant draws, sensor noise
and per-block success draws. Computed once per frame and read by every protocol's network (common
random numbers)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from netsim import control, radio
from netsim.rng import lane_streams
from netsim.world.channel import Channel, ChannelParams
from netsim.world.deployment import MOBILITY, DeploymentParams, drop


def deployment_params(sc) -> DeploymentParams:
    d = sc.deployment
    return DeploymentParams(
        n_subnets=d.n_subnets, factory_size_m=d.factory_size_m, subnet_radius_m=d.subnet_radius_m,
        device_distance_m=tuple(d.device_distance_m), speed_mps=d.speed_mps,
        waypoint_range_m=tuple(d.waypoint_range_m),
    )


def channel_params(sc) -> ChannelParams:
    c, r = sc.channel, sc.radio
    return ChannelParams(
        fc_ghz=c.fc_ghz, clutter_density=c.clutter_density, clutter_size_m=c.clutter_size_m,
        min_distance_m=c.min_distance_m, sigma_los_db=c.sigma_los_db, sigma_nlos_db=c.sigma_nlos_db,
        sigma_shared_db=c.sigma_shared_db, decorrelation_m=c.decorrelation_m,
        speed_mps=sc.deployment.speed_mps, n_subbands=r.n_subbands, blocks_per_subband=r.blocks_per_subband,
        factory_size_m=sc.deployment.factory_size_m, grid_step_m=c.grid_step_m,
        pl_floor_los_1m=c.pl_floor_los_1m,
    )


def radio_params(sc) -> radio.RadioParams:
    r = sc.radio
    return radio.RadioParams(
        n_subbands=r.n_subbands, blocks_per_subband=r.blocks_per_subband,
        subcarriers_per_block=r.subcarriers_per_block, scs_hz=r.scs_hz, noise_figure_db=r.noise_figure_db,
        p_max_dbm=r.p_max_dbm, code_rate=r.code_rate, slot_s=r.slot_s, ul_bits=8 * r.ul_bytes,
        dl_bits=8 * r.dl_bytes,
    )


def control_params(sc) -> control.ControlParams:
    c = sc.control
    return control.ControlParams(
        half_lengths=tuple(c.half_lengths_m), sample_periods=tuple(c.sample_periods_frames),
        q_diag=tuple(c.q_diag), r=c.r, init_range=c.init_range, sensor_noise=c.sensor_noise,
        plant1_probability=c.plant1_probability,
    )


class World:
    """State of R lanes for the current frame.

    ap, sensor, actuator: (R, N, 2) m. gain_ul[r, i, j]: sensor j -> AP i, gain_dl[r, i, j]: AP j ->
    actuator i, both (R, N, N, L, K) linear. noise_u: (R, N, 4) sensor noise of this frame's samples.
    u_ul, u_dl: (R, N, L, K) uniforms for the per-block success draws. plants: PlantSet (types, x0, ...).
    own_ul_t, own_dl_t: (R, L, K, N) own-link gains; gain_ul_t, gain_dl_t: (R, L, K, N, N) zero-diagonal
    copies in the layout of radio.interference_plus_noise_fast (block-major, used by the medium). due: (R, N) bool, sensors that sample this frame.
    """

    def __init__(self, sc, episodes: Sequence[int]):
        self.episodes = [int(e) for e in episodes]
        self.R = len(self.episodes)
        self.N = sc.deployment.n_subnets
        self.L, self.K = sc.radio.n_subbands, sc.radio.blocks_per_subband
        seed = sc.seed

        def rngs(purpose: str):
            return lane_streams(seed, self.episodes, purpose)

        self.deployment_params = deployment_params(sc)
        dep = drop(self.deployment_params, rngs("deployment"))
        self._dep = dep
        self.mobility = MOBILITY.get(sc.deployment.mobility)(self.deployment_params, dep, rngs("mobility"))
        self.channel = Channel(
            channel_params(sc), self.N,
            {p: rngs(p) for p in ("shadowing", "los", "fading_ul", "fading_dl")},
            los=sc.channel.los, shadowing=sc.channel.shadowing, fading=sc.channel.fading,
        )
        self.control_params = control_params(sc)
        self.plants = control.draw_plants(self.control_params, self.N, rngs("plant_init"))
        self._noise_rngs = rngs("sensor_noise")
        self._block_rngs = rngs("block_draws")
        self.noise_u = np.empty((self.R, self.N, 4))
        self._u = np.empty((self.R, 2, self.N, self.L, self.K))
        self.u_ul, self.u_dl = self._u[:, 0], self._u[:, 1]
        self.frame = -1

    def advance(self) -> None:
        """Move to the next frame: positions, gains, sensor noise and block draws."""
        self.frame += 1
        ap = self.mobility.ap if self.frame == 0 else self.mobility.step()
        self.ap = ap
        self.sensor = ap + self._dep.sensor_offset
        self.actuator = ap + self._dep.actuator_offset
        self.gain_ul, self.gain_dl = self.channel.step(self.ap, self.sensor, self.actuator)
        self.own_ul_t = np.diagonal(self.gain_ul, axis1=1, axis2=2).copy()
        self.own_dl_t = np.diagonal(self.gain_dl, axis1=1, axis2=2).copy()
        self.gain_ul_t = radio.interference_layout(self.gain_ul)
        self.gain_dl_t = radio.interference_layout(self.gain_dl)
        self.due = self.plants.due(self.frame)
        control.draw_sensor_noise(self._noise_rngs, self.N, self.control_params, out=self.noise_u)
        for r, g in enumerate(self._block_rngs):
            g.random(out=self._u[r])
