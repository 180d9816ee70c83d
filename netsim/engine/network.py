"""One protocol's network: its nodes, medium, trace and plants, over the shared world."""

from __future__ import annotations

from typing import cast

import numpy as np

from netsim.core.rng import lane_streams
from netsim.engine.medium import Medium
from netsim.engine.message import Kind, Message
from netsim.engine.nodes import AccessPoint, Actuators, FramePredictions, ParentController, Sensors
from netsim.engine.trace import Trace


class NetworkHost:
    """The network as its medium and transports see it: :class:`netsim.engine.host.MediumHost` (and so
    :class:`~netsim.engine.host.TransportHost`), read from the network ``net``."""

    def __init__(self, net: Network):
        w, sc = net.world, net.scenario
        self._net = net
        self.R, self.N, self.L, self.K, self.M = w.R, w.N, w.L, w.K, w.M
        self.episodes = w.episodes
        self.seed = sc.seed
        self.label = net.label
        self.radio = sc.radio
        self.radio_params = net.radio_params
        self.factory_size_m = sc.deployment.factory_size_m
        self.signalling = sc.signalling
        self.perfect_channel = bool(net.protocol.perfect_channel)
        self.needs_ack = bool(getattr(net.protocol, "needs_ack", False))
        self.all_lanes = net.all_lanes
        self.trace = net.trace

    @property
    def world(self):
        """The shared world (this frame's gains)."""
        return self._net.world

    @property
    def frame(self) -> int:
        return self._net.clock.frame

    @property
    def now_us(self) -> int:
        return int(self._net.env.now)

    def event(self):
        """A new SimPy event of the network's environment."""
        return self._net.env.event()

    def deliver(self, msg: Message) -> None:
        """A resolved radio message to its node."""
        self._net.deliver(msg)

    def hand(self, msg: Message) -> None:
        """Give a delivered signalling message (``msg.delivered`` (R,) set) to its node now; the
        trace counts the delivery and its delay (now minus the posting tick)."""
        self.trace.delivered(msg, cast(np.ndarray, msg.delivered), self.now_us - msg.sent_us)
        self._net.deliver(msg)


class Network:
    """Protocol ``protocol`` (an instance) run on ``world`` inside the SimPy ``env``.

    x: (R, N, 4) true plant states; force: (R, N) N the force the actuators hold; cost_sum: (R, N)
    running sum of the instantaneous cost; failed: (R, N) bool, ever failed. With M > 1 pairs per
    subnetwork (``world.M``) each of these is per device, (R, D = N M), device d = n M + m.
    """

    def __init__(
        self,
        env,
        clock,
        world,
        scenario,
        protocol,
        radio_params,
        trace_lanes=(),
        trace_kinds=None,
        label: str | None = None,
    ):
        self.env, self.clock, self.world, self.scenario = env, clock, world, scenario
        self.label = label or protocol.name
        self.protocol = protocol
        extra = int(getattr(protocol, "ul_extra_bytes", 0))  # what a device-side protocol adds to the UL packet
        if extra:
            radio_params = radio_params.model_copy(update={"ul_bytes": radio_params.ul_bytes + extra})
        self.radio_params = radio_params
        R, N, M = world.R, world.N, world.M
        self.M, self.D = M, world.D
        self.all_lanes = np.ones(R, bool)
        self.all_lanes.flags.writeable = False  # shared by every all-lane message
        self.p_max_w = 10 ** (scenario.radio.p_max_dbm / 10) / 1000
        cp = world.control_params
        self.q_diag = np.asarray(cp.q_diag, float)
        self.r_weight = cp.r
        self.dl_from_ul_active = scenario.radio.dl_interference == "ul_active"
        self.track_prediction = getattr(protocol, "needs_prediction", False)
        self.trace = Trace(self.label, R, N, world.episodes, trace_lanes, trace_kinds, self.all_lanes, M)
        self.trace.now = lambda: int(env.now)
        self.x = world.plants.x0.copy()
        self.force = np.zeros((R, world.D))
        self.true_cost = world.plants.cost(self.x, self.force, cp)
        self.cost_sum = np.zeros((R, world.D))
        self.failed = world.plants.failing(self.x, cp)
        self.tx_frames = np.zeros((R, world.D), np.int64)
        self.subband_tx = np.zeros((R, world.L), np.int64)  # UL transmissions per sub-band
        self.plant_rows: list[tuple] = []  # per-frame plant state of the traced lanes
        rngs = lane_streams(scenario.seed, world.episodes, "protocol", protocol.stream_name or protocol.name)
        self.protocol_draws = protocol.setup(rngs, R, N, world.L, scenario.frames) or {}
        self.host = NetworkHost(self)
        self.medium = Medium(self.host)
        self.aps = [AccessPoint(self, n) for n in range(N)]  # each also the controller of its pair 0
        # the controller of every pair, by device d = n M + m (pairs m >= 1 share their AP's context)
        self.pairs = (
            self.aps
            if M == 1
            else [self.aps[d // M] if d % M == 0 else AccessPoint(self, d // M, d % M) for d in range(world.D)]
        )
        # the APs' frame-start predictions, for every AP at once where it applies
        self.predictions = FramePredictions(self) if self.track_prediction and FramePredictions.applies(self) else None
        self.sensors = Sensors(self)  # all N sensors in one process, as all N actuators
        self.actuators = Actuators(self)
        self.parent = ParentController(self)
        nodes: list[ParentController | AccessPoint | Sensors | Actuators] = [
            self.parent,
            *self.aps,
            *(c for c in self.pairs if c.m > 0),
            self.sensors,
            self.actuators,
        ]
        for node in nodes:
            env.process(node.run())

    def pairs_of(self, n: int) -> list[AccessPoint]:
        """The controllers of subnetwork n's M pairs (pair 0's is its AP), by pair m."""
        return self.pairs[n * self.M : (n + 1) * self.M]

    def deliver(self, msg: Message) -> None:
        """Hand a resolved message to its destination node."""
        kind = msg.kind
        if kind is Kind.UL_DATA:  # sensor n -> AP n
            self.pairs[msg.subnet * self.M + msg.device].ul_msg = msg
            return
        if kind is Kind.DL_CONTROL:  # AP n -> actuator n
            self.actuators.dl_msgs[msg.subnet * self.M + msg.device] = msg
            return
        dst = msg.dst
        if dst == "parent":
            self.parent.ctx.inbox.append(msg)
        elif dst.startswith("ap"):
            ap = self.aps[msg.subnet]
            if msg.kind.value == "UL_DATA":
                ap.ul_msg = msg
            else:
                ap.ctx.inbox.append(msg)
        elif dst.startswith("act"):
            self.actuators.dl_msgs[msg.subnet] = msg
        else:
            raise ValueError(f"no node {dst!r}")

    def integrate(self) -> None:
        """End of frame: plants move 1 ms under the held forces; costs accumulate."""
        cp, plants = self.world.control_params, self.world.plants
        self.x = plants.advance(self.x, self.force, cp)
        self.true_cost = plants.cost(self.x, self.force, cp)
        self.cost_sum += self.true_cost
        self.failed |= plants.failing(self.x, cp)
        if self.trace.recording:
            frame = self.clock.frame
            interference, power = self._link_state()
            ap = self.world.ap
            M = self.M
            for lane, episode in self.trace.row_lanes:
                for d in range(self.D):
                    x = self.x[lane, d]
                    n = d // M
                    self.plant_rows.append(
                        (
                            self.label,
                            episode,
                            frame,
                            n,
                            float(self.true_cost[lane, d]),
                            float(self.force[lane, d]),
                            float(x[0]),
                            float(x[2]),
                            float(interference[lane, d]),
                            float(power[lane, n]),
                            float(ap[lane, n, 0]),
                            float(ap[lane, n, 1]),
                            d % M,
                        )
                    )

    def _link_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, N) W each AP's UL interference this frame, the mean per block over the blocks of the
        sub-bands it holds (noise excluded; NaN where it holds none), and (R, N) W the transmit power
        its allocation sets this frame (its DL power; the UL's too unless the device sets its own).
        With M > 1 pairs the interference is per device, (R, N M), in its pair's mini-slot.
        Read for the plant trace only."""
        if self.M > 1:
            slots = self.medium.ul_ipn_slots
            per_pair = [self._interference(None if slots is None else slots[m]) for m in range(self.M)]
            interference = np.stack([i for i, _ in per_pair], axis=2).reshape(self.world.R, self.D)
            return interference, per_pair[0][1]
        return self._interference(self.medium.ul_ipn_t)

    def _interference(self, ipn: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_link_state` of one slot's interference plus noise ``ipn`` (R, L, K, N) W (None: none)."""
        R, L = self.world.R, self.world.L
        held = np.stack([np.broadcast_to(ap.ctx.subbands, (R, L)) for ap in self.aps], axis=2)  # (R, L, N) bool
        power = np.stack([np.broadcast_to(ap.ctx.power_w, (R,)) for ap in self.aps], axis=1)  # (R, N) W
        if ipn is None:
            return np.full(power.shape, np.nan), power
        blocks = held.sum(axis=1) * ipn.shape[2]  # (R, N)
        total = np.einsum("rlkn,rln->rn", ipn - self.medium.noise_w, held)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(blocks > 0, total / blocks, np.nan), power
