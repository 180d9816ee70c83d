"""The protocol contexts: the only way a protocol reaches the radio, the backhaul and its plant.

A :class:`Setting` is what a protocol is built from (its own section and the run's sizes, never the
scenario); an :class:`APContext` acts for AP n in every lane; a :class:`ParentContext` for the
parent-network controller; a :class:`DeviceContext` for sensor n. Arrays have the leading lane axis R.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from netsim.core.schema import Section
from netsim.engine.message import BITS, Kind, Message

if TYPE_CHECKING:
    from netsim.engine.network import Network


@dataclass(frozen=True)
class Setting:
    """What a protocol knows of its run when it is built: ``params`` its own resolved section (None
    without one), ``N`` subnetworks, ``L`` sub-bands, ``K`` blocks per sub-band, ``frames`` per
    episode, ``p_max_w`` (W) and ``p_max_dbm`` (dBm), ``noise_per_block_w`` (W, sigma^2 of one block),
    ``transports`` (kind value -> the signalling transport that would carry it) and ``M`` pairs per subnetwork."""

    params: Section | None
    N: int
    L: int
    K: int
    frames: int
    p_max_w: float
    p_max_dbm: float
    noise_per_block_w: float
    transports: Mapping[str, str]
    M: int = 1  # sensor-actuator pairs per subnetwork (deployment.devices_per_subnet)

    @classmethod
    def of(cls, protocol: Any, scenario: Any) -> Setting:
        """The setting of protocol class ``protocol`` under ``scenario`` (its section resolved by
        ``protocol.resolved_params(scenario)``): the one place a protocol's view of a scenario is made."""
        radio, sig = scenario.radio, scenario.signalling
        return cls(
            params=protocol.resolved_params(scenario),
            N=int(scenario.deployment.n_subnets),
            L=int(radio.n_subbands),
            K=int(radio.blocks_per_subband),
            frames=int(scenario.frames),
            p_max_w=10 ** (radio.p_max_dbm / 10) / 1000,
            p_max_dbm=float(radio.p_max_dbm),
            noise_per_block_w=float(radio.noise_per_block_w),
            transports={k.value: sig.transport_for(k.value) for k in Kind},
            M=int(scenario.deployment.devices_per_subnet),
        )

    def deployed(self, *kinds: Kind) -> bool:
        """True where a message of one of ``kinds`` travels on a transport other than ``ideal``."""
        return any(self.transports[k.value] != "ideal" for k in kinds)


def _geometric_mean(g: np.ndarray, axis) -> np.ndarray:
    """exp(mean(log g)) over ``axis``: 0 where a block's gain is exactly 0 (its limit, without the
    divide-by-zero warning; float32 draws give such a gain at the first frame, docs/MODEL.md §4.5.1)."""
    with np.errstate(divide="ignore"):
        return np.exp(np.log(g).mean(axis=axis))


class _Base:
    """What every context has: sizes ``R`` lanes, ``N`` subnetworks, ``L`` sub-bands, ``K`` blocks per
    sub-band; ``p_max_w`` (W); ``noise_per_block_w`` (W); ``params`` (the protocol's own resolved
    section, ``Protocol.params``; None without one); ``inbox`` (messages delivered to this node and not
    yet taken); ``all_lanes`` ((R,) bool, read-only)."""

    def __init__(self, net: Network):
        self.net = net
        self.R, self.N, self.L, self.K = net.world.R, net.world.N, net.world.L, net.world.K
        self.p_max_w = net.p_max_w
        self.noise_per_block_w = float(net.radio_params.noise_per_block_w)
        self.params = net.protocol.params
        self.inbox: list[Message] = []
        self.all_lanes = net.all_lanes  # read-only

    @property
    def frame(self) -> int:
        """The running frame, 0-based."""
        return self.net.clock.frame

    @property
    def frames(self) -> int:
        """Frames in the episode."""
        return self.net.scenario.frames

    def take(self, kind: Kind) -> list[Message]:
        """Remove and return the received messages of one kind, in arrival order. Each holds in the
        lanes of its ``delivered`` mask (R,) only (``netsim.protocols.base.received``)."""
        got = [m for m in self.inbox if m.kind == kind]
        self.inbox = [m for m in self.inbox if m.kind != kind]
        return got


class APContext(_Base):
    """What the protocol at AP n sees and can do, in every lane at once.

    ``n``, ``name`` ("ap<n>"); this frame's decision ``power_w`` (R,) W, ``subbands`` (R, L) bool and
    ``active`` (R,) bool (set by :meth:`allocate`; full power on every sub-band until the protocol
    decides); ``state``: the protocol's own per-AP memory.
    """

    def __init__(self, net: Network, n: int):
        super().__init__(net)
        self.n = n
        self.name = f"ap{n}"
        self.allocate(np.full(self.R, self.p_max_w), np.ones((self.R, self.L), bool))
        self.state: dict = {}  # the protocol's own per-AP memory
        self.device_note: tuple[Any, int] | None = None  # this frame's tell_device (payload, bits)

    # ---- decisions ----------------------------------------------------------------------------
    def allocate(self, power_w: np.ndarray, subbands: np.ndarray) -> None:
        """This frame's total transmit power (R,) W and sub-bands (R, L) bool, for UL and DL.

        A lane with zero power or no sub-band does not transmit this frame.
        """
        self.power_w = np.asarray(power_w, float)
        self.subbands = np.asarray(subbands, bool)
        self.active = (self.power_w > 0) & self.subbands.any(axis=1)

    # ---- the plant, as the AP knows it --------------------------------------------------------
    def estimated_cost(self, mode: str) -> np.ndarray:
        """(R,) χ̂ of the AP's plant: ``true`` (idealised), ``predicted``, ``predicted_ack`` (the prediction
        with the force the actuator holds, learnt from its ACKs; needs ACKs) or ``received``; +inf until
        the first state is delivered (for the estimates). With M > 1 pairs per subnetwork: the largest of
        its pairs' χ̂ (+inf until every pair's first state is delivered; docs/MODEL.md §2.1)."""
        net = self.net
        if net.M == 1:
            return net.aps[self.n].estimated_cost(mode)
        return np.max([c.estimated_cost(mode) for c in net.pairs_of(self.n)], axis=0)

    # ---- the actuator's ACKs (docs/MODEL.md §8.2; on with radio.ack or a protocol's needs_ack) -----
    def last_ack(self) -> np.ndarray:
        """(R,) bool: the AP has received the ACK of the last DL it sent (False from sending a DL until
        its ACK arrives in the next UL slot, and where the ACK was lost or the DL itself was). Known
        after the UL slot (in ``after_ul``); at the frame start it is the last UL slot's news. With M > 1
        pairs: pair 0's (every pair's: :meth:`last_acks`)."""
        return self._ap_acks().ack_rx.copy()

    def last_acks(self) -> np.ndarray:
        """(R, M) bool: :meth:`last_ack` of each of the AP's M pairs (device d = n M + m), column 0 pair 0's."""
        self._ap_acks()  # refused where the actuators send no ACKs
        return np.stack([p.ack_rx for p in self.net.pairs_of(self.n)], axis=1)

    def held_force(self) -> np.ndarray:
        """(R,) N: the force the AP believes its actuator holds, learnt from the ACKs (0 N before the
        first DL; the rules of docs/MODEL.md §8.2 where no ACK came). With M > 1 pairs: pair 0's
        (every pair's: :meth:`held_forces`)."""
        return self._ap_acks().u_held.copy()

    def held_forces(self) -> np.ndarray:
        """(R, M) N: :meth:`held_force` of each of the AP's M pairs (device d = n M + m), column 0 pair 0's."""
        self._ap_acks()  # refused where the actuators send no ACKs
        return np.stack([p.u_held for p in self.net.pairs_of(self.n)], axis=1)

    def _ap_acks(self):
        ap = self.net.aps[self.n]
        if not ap.acks_on:
            raise RuntimeError("the actuators send no ACKs: set radio.ack: true (or a protocol's needs_ack)")
        return ap

    # ---- sensing ------------------------------------------------------------------------------
    def sense_rssi(self) -> np.ndarray:
        """(R, L) W interference plus noise on each sub-band at this AP in the last UL slot; L sensing
        operations. Call it after the UL slot (in ``after_ul``). With M > 1 mini-slots: its mean over
        them (the AP senses the whole slot)."""
        self.net.trace.sensed(Kind.RSSI_SENSE, self.n, self.L)
        return self.net.medium.rssi(self.n)

    def sense_links(self, db_mean: bool = False) -> np.ndarray:
        """(R, N, L) linear gain of every UL link into this AP per sub-band (own link included, it is
        known from the data); L (N - 1) CHANNEL_SENSE operations. Averaged over each sub-band's blocks
        linearly, or in dB (geometric mean) with ``db_mean`` (the authors' SISA variant). With M > 1
        pairs per subnetwork: the gain of subnetwork j is the mean over its pairs' links (the AP's
        aggregate, docs/MODEL.md §2.1); L M (N - 1) operations (every other pair's link is sensed)."""
        M = self.net.M
        self.net.trace.sensed(Kind.CHANNEL_SENSE, self.n, self.L * M * (self.N - 1))
        if M > 1:
            g = self.net.medium.pair_gains(self.n)  # (R, M, N, L, K)
            return _geometric_mean(g, (1, 4)) if db_mean else g.mean(axis=(1, 4))
        if db_mean:
            return _geometric_mean(self.net.world.gain_ul[:, self.n], 3)
        return self.net.medium.link_gains(self.n)

    def sense_received(self) -> np.ndarray:
        """(R, N, L) W received from every other subnetwork's UL device at this AP on each sub-band in
        the last UL slot (0 where it was silent; its own 0); L (N - 1) CHANNEL_SENSE operations.
        Call it after the UL slot (in ``after_ul``). With M > 1 pairs: from subnetwork j, the mean over
        the mini-slots (the slot's, with the sub-band split); L M (N - 1) operations."""
        self.net.trace.sensed(Kind.CHANNEL_SENSE, self.n, self.L * self.net.M * (self.N - 1))
        return self.net.medium.received_power(self.n)

    def sense_references(self, wideband: bool = False) -> np.ndarray:
        """(R, L) W received from the active reference signals, plus noise unless ``wideband``; L
        sensing operations. With ``signalling.ref_missed: removed`` only those this AP hears (their SINR
        above ``signalling.ref_detection_db``; all by default); with ``sensed`` all of them."""
        self.net.trace.sensed(Kind.RSSI_SENSE, self.n, self.L)
        return self.net.medium.reference_power(self.n, wideband)

    # ---- sending ------------------------------------------------------------------------------
    def send_reference(self, subbands: np.ndarray, power_w: np.ndarray) -> None:
        """Put this subnetwork's reference signal on the air until the frame ends: subbands (R, L)
        bool, power_w (R,) W split evenly over the blocks of the chosen sub-bands (REF_SIGNAL)."""
        msg = Message(
            Kind.REF_SIGNAL,
            f"sensor{self.n}",
            "*",
            self.n,
            self.all_lanes,
            bits=BITS[Kind.REF_SIGNAL],
            subbands=np.asarray(subbands, bool),
            power_w=np.asarray(power_w),
        )
        self.net.medium.send_reference(msg)

    def reference_heard(self, m: int) -> simpy.Event:
        """An event that fires when subnetwork m's reference signal of this frame is on the air, in
        every lane, whether or not this AP will hear it (see :meth:`sense_references`)."""
        return self.net.medium.reference_event(m)

    def can_bundle(self, kind: Kind) -> bool:
        """True where several messages of ``kind`` sent at once may travel as one with ``copies``
        (:meth:`report`; ``netsim.engine.medium.Medium.can_bundle``)."""
        return self.net.medium.can_bundle(kind)

    def report(
        self,
        kind: Kind,
        payload: Any,
        lanes: np.ndarray | None = None,
        bits: int | None = None,
        values: int = 1,
        copies: int = 1,
    ) -> None:
        """Send one signalling message of ``kind`` to the parent controller over the backhaul, in
        every lane or in ``lanes`` ((R,) bool). Its kind's transport (docs/MODEL.md §8.1) delivers it,
        maybe late, in some lanes only or in different frames in different lanes: the receiver reads
        each delivered copy only where its ``delivered`` mask is set. ``bits``: its size (default the
        kind's, ``BITS``); ``values``: the paper's messages it carries (a packed report: its L N gains);
        ``copies``: the messages of ``bits`` each it is counted and delivered as (only where
        :meth:`can_bundle`)."""
        lanes = self.all_lanes if lanes is None else lanes
        size = BITS[kind] if bits is None else int(bits)
        msg = Message(kind, self.name, "parent", self.n, lanes, payload, size, values=values, copies=copies)
        self.net.medium.post(msg)

    def draws(self, key: str) -> np.ndarray:
        """Pre-drawn protocol randomness of this AP (see Protocol.setup)."""
        return self.net.protocol_draws[key]

    # ---- the AP's own device (a protocol with ``device_decides``; docs/MODEL.md §7.10) ------------
    def tell_device(self, payload: Any, bits: int) -> None:
        """Carry ``payload`` to this subnetwork's sensor in this frame's GRANT (intra-subnetwork, delivered
        with it); ``bits`` are added to the GRANT's count in the trace. Call it in ``decide``."""
        self.device_note = (payload, int(bits))

    def uplink(self) -> tuple[np.ndarray, Any]:
        """This frame's UL packet as the AP received it: (delivered (R,) bool, the ``extra`` its sensor
        put in it, or None where it sent none). Call it after the UL slot (in ``after_ul``)."""
        msg = self.net.aps[self.n].ul_msg
        if msg is None:
            return np.zeros(self.R, bool), None
        return np.asarray(msg.delivered, bool), msg.extra

    def uplinks(self) -> tuple[np.ndarray, list[Any]]:
        """This frame's UL packets of the AP's M devices as it received them: (delivered (R, M) bool, the
        M ``extra`` its sensors put in them, None where one sent none). Call it in ``after_ul``. The same
        whether a pair's controller has taken its packet yet or not (the processes' order at the slot's end)."""
        frame = self.net.clock.frame
        msgs = [c.ul_msg if c.ul_read[0] != frame else c.ul_read[1] for c in self.net.pairs_of(self.n)]
        got = [np.zeros(self.R, bool) if m is None else np.asarray(m.delivered, bool) for m in msgs]
        return np.stack(got, axis=1), [None if m is None else m.extra for m in msgs]


class DeviceContext(_Base):
    """What the protocol at sensor n (the device) sees and can do, in every lane at once, when the
    protocol decides on the device (``Protocol.device_decides``): ``n``, its pair ``m`` and device
    ``d`` = n M + m, ``name`` ("sensor<n>", "sensor<n>.<m>" with M > 1), ``split`` (the pairs split the
    grant's sub-bands), ``state`` (the device's own memory); :meth:`own_cost`, :meth:`note` (what its AP
    told it in this frame's GRANT), :meth:`grant`, :meth:`allocate` its UL transmission and
    :meth:`put_in_packet`. Before the protocol allocates, ``power_w`` (R,) W and ``subbands`` (R, L) are
    the device's part of the grant (the AP's, or its share with the split)."""

    def __init__(self, net: Network, n: int, m: int = 0):
        super().__init__(net)
        self.n, self.m, self.d = n, m, n * net.M + m
        self.name = f"sensor{n}" if net.M == 1 else f"sensor{n}.{m}"
        self.split = bool(net.medium.split)
        self.state: dict = {}
        self._note: Any = None
        self.power_w: np.ndarray | None = None
        self.subbands: np.ndarray | None = None
        self.extra: Any = None

    def own_cost(self) -> np.ndarray:
        """(R,) the instantaneous cost χ of this device's plant at the frame start: the device measures
        its plant's state (docs/MODEL.md §7.10), whether or not its UL gets through. No radio cost."""
        return self.net.true_cost[:, self.d]

    def note(self) -> Any:
        """What the AP put in this frame's GRANT with ``APContext.tell_device`` (None if nothing)."""
        return self._note

    def grant(self) -> tuple[np.ndarray, np.ndarray]:
        """(power (R,) W, sub-bands (R, L) bool): this frame's GRANT of its AP, the whole subnetwork's."""
        return self.net.sensors.ap_grant(self.n)

    def allocate(self, power_w: np.ndarray, subbands: np.ndarray) -> None:
        """This frame's UL transmission of the device: total power (R,) W and sub-bands (R, L) bool (in
        place of the GRANT's); zero power or no sub-band: no UL in that lane."""
        self.power_w = np.asarray(power_w, float)
        self.subbands = np.asarray(subbands, bool)

    def put_in_packet(self, payload: Any) -> None:
        """Carry ``payload`` in this frame's UL packet (``Message.extra``; the AP reads it with
        ``APContext.uplink`` where the packet is delivered). Its size is the protocol's
        ``ul_extra_bytes``, added to every UL packet of the network (so the BLER pays for it)."""
        self.extra = payload


class ParentContext(_Base):
    """What the protocol at the parent-network controller sees and can do: its inbox of reports
    from the APs, :meth:`send` to an AP over the backhaul, and :meth:`wait_frame`."""

    name = "parent"

    def send(self, kind: Kind, n: int, payload: Any, lanes: np.ndarray | None = None) -> None:
        """Send one signalling message of ``kind`` to AP ``n`` over the backhaul, in every lane or in
        ``lanes`` ((R,) bool); carried by its kind's transport, per lane (docs/MODEL.md §8.1)."""
        lanes = self.all_lanes if lanes is None else lanes
        self.net.medium.post(Message(kind, self.name, f"ap{n}", n, lanes, payload, BITS[kind]))

    def record_gain_age(self, mean_frames: np.ndarray, max_frames: np.ndarray, lanes: np.ndarray) -> None:
        """Record that the parent allocated in ``lanes`` (R,) bool from gains ``mean_frames`` (R,) old
        on average and ``max_frames`` (R,) at most (frames since they were sensed; costs.parquet)."""
        self.net.trace.gain_age(mean_frames, max_frames, lanes)

    def wait_frame(self) -> simpy.Event:
        """An event that fires at the start of the next frame (``yield ctx.wait_frame()``)."""
        return self.net.clock.next.frame_start
