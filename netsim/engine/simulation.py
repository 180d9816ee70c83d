"""One batch: R episodes in lockstep, every protocol's network in one SimPy environment over one
shared world process (common random numbers: the world is computed once per frame)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import simpy

from netsim.engine.clock import DL_END_US, DL_START_US, FRAME_US, UL_END_US, UL_START_US, Clock
from netsim.engine.context import Setting
from netsim.engine.network import Network
from netsim.engine.trace import plant_table
from netsim.physics.world import World


@dataclass
class NetworkResult:
    """Per-lane, per-subnetwork outcome of one protocol (arrays (R, N) unless noted)."""

    protocol: str
    episodes: list[int]
    plant_type: np.ndarray
    cost: np.ndarray
    failed: np.ndarray
    tx_frames: np.ndarray
    count: dict  # Kind -> (R, N) int64
    bits: dict
    fail: dict
    rows: object  # pyarrow Table of trace rows (possibly empty)
    transport: dict  # Kind -> {delivered, lost, delay_sum_us, delay_max_us, airtime_us}: (R,) arrays (Trace.transport)
    subband_tx: np.ndarray  # (R, L) UL transmissions per sub-band
    plant_rows: object  # pyarrow Table of per-frame plant rows of the traced lanes (possibly empty)
    gain_age: tuple | None = None  # (R,) mean and (R,) max age in frames of the gains a parent allocated from
    held: np.ndarray | None = None  # (R, N) samples an event-triggered sensor kept (Trace.held)
    devices: int = 1  # M pairs per subnetwork: the (R, N) arrays are then (R, N M), device d = n M + m


class Simulation:
    """``protocols``: names to run (default: the scenario's). ``variants``: extra networks as
    (label, protocol name or instance, scenario) triples, e.g. CADIC with other parameters, sharing
    this world (the variant scenarios may differ from ``scenario`` only in protocol settings).
    ``world``: a ready world for ``episodes`` (default: ``World(scenario, episodes)``), e.g. a
    :class:`netsim.physics.tiled.TiledWorld` that runs B variants of a protocol as B copies of every
    episode's lanes over one world computation; ``episodes`` must then be ``world.episodes``."""

    def __init__(
        self,
        scenario,
        episodes: Sequence[int],
        protocols: Sequence[str] | None = None,
        trace: bool = False,
        observers: Sequence = (),
        variants: Sequence[tuple] = (),
        world=None,
    ):
        from netsim.protocols import PROTOCOLS

        self.scenario = scenario
        self.env = simpy.Environment()
        self.clock = Clock(self.env)
        rp = scenario.radio
        if protocols is None:
            names = [] if variants else list(scenario.protocols)
        else:
            names = list(protocols)
        specs = [(name, name, scenario) for name in names] + list(variants)
        built = []
        for label, protocol, sc in specs:
            if isinstance(protocol, str):
                cls = PROTOCOLS.get(protocol)
                protocol = cls(Setting.of(cls, sc))
            built.append((label, protocol, sc))
        if world is None:  # the channel only if a network reads it (a traced one records its SINR)
            reads = trace or bool(observers) or any(not p.perfect_channel for _, p, _ in built)
            world = World(scenario, episodes, channel=reads)
        elif list(episodes) != list(world.episodes):
            raise ValueError("Simulation: episodes differ from the given world's episodes")
        self.world = world
        lanes = scenario.trace.lanes if trace else ()
        self.networks = []
        for label, protocol, sc in built:
            self.networks.append(
                Network(self.env, self.clock, self.world, sc, protocol, rp, lanes, scenario.trace.kinds, label=label)
            )
        self.observers = list(observers)
        self.env.process(self._world_process())

    def _world_process(self):
        env, clock, world, nets = self.env, self.clock, self.world, self.networks
        for _ in range(self.scenario.frames):
            world.advance()
            ph = clock.begin_frame()
            for net in nets:  # every transport steps, then delivers the signalling due this frame
                net.medium.deliver_backhaul(ph.frame)
            ph.frame_start.succeed()
            yield env.timeout(UL_START_US)
            ph.ul_start.succeed()
            yield env.timeout(UL_END_US - UL_START_US)
            for net in nets:
                if world.M > 1:  # mini-slots or a split of the sub-bands (radio.device_scheduling)
                    net.medium.ul_ipn_slots = net.medium.resolve_pairs(world.pair_ul, net.radio_params.ul_bits)
                    net.medium.ul_ipn_t = net.medium.ul_ipn_slots[0]
                    continue
                net.medium.ul_ipn_t = net.medium.resolve(
                    world.gain_ul_t, world.own_ul_t, world.u_ul, net.radio_params.ul_bits, lazy=True, u_t=world.u_ul_t
                )
            ph.ul_end.succeed()
            yield env.timeout(DL_START_US - UL_END_US)
            ph.dl_start.succeed()
            yield env.timeout(DL_END_US - DL_START_US)
            for net in nets:
                if world.M > 1:
                    net.medium.resolve_pairs(world.pair_dl, net.radio_params.dl_bits, keep_ipn=False)
                    continue
                net.medium.resolve(
                    world.gain_dl_t,
                    world.own_dl_t,
                    world.u_dl,
                    net.radio_params.dl_bits,
                    keep_ipn=False,
                    u_t=world.u_dl_t,
                )
            ph.dl_end.succeed()
            yield env.timeout(FRAME_US - DL_END_US)
            for net in nets:
                net.integrate()
                net.medium.end_frame()
            for obs in self.observers:
                obs(self)

    def run(self) -> list[NetworkResult]:
        self.env.run(until=self.scenario.frames * FRAME_US + 1)
        T = self.scenario.frames
        out = []
        for net in self.networks:
            t = net.trace
            count, bits, fail = t.count, t.bits, t.fail
            out.append(
                NetworkResult(
                    protocol=net.label,
                    episodes=self.world.episodes,
                    plant_type=self.world.plants.plant_type + 1,
                    cost=net.cost_sum / T,
                    failed=net.failed.copy(),
                    tx_frames=net.tx_frames.copy(),
                    held=t.held.copy(),
                    count=count,
                    bits=bits,
                    fail=fail,
                    rows=t.row_table(),
                    transport=t.transport,
                    subband_tx=net.subband_tx.copy(),
                    plant_rows=plant_table(net.plant_rows),
                    gain_age=t.ages,
                    devices=self.world.M,
                )
            )
        return out
