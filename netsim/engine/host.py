"""What the medium and the signalling transports use of their network: the typed hosts they are built on.

A transport sees a :class:`TransportHost`, the medium (netsim/engine/medium.py and its parts) a
:class:`MediumHost`, which adds what the radio slots, the ACKs, the sensing and the reference signals
read. ``netsim.engine.network.Network.host`` is the one implementation the simulator builds; a unit test
gives a fake of these members only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from netsim.engine.message import Message

if TYPE_CHECKING:
    import simpy

    from netsim.engine.trace import Trace
    from netsim.engine.transport import TransportParams
    from netsim.physics.radio import RadioParams


class ParentGains(Protocol):
    """This frame's gains of the parent cell's links (None without a parent link: ``signalling.air`` unused)."""

    @property
    def parent_gain_ul(self) -> np.ndarray | None:
        """(R, N, B) linear power gain AP n -> parent on frequency block b."""

    @property
    def parent_gain_dl(self) -> np.ndarray | None:
        """(R, N, B) linear power gain parent -> AP n on frequency block b."""


class TransportHost(Protocol):
    """What a signalling transport uses of its network, and nothing else.

    R lanes of the episodes ``episodes`` (a lane's draws come from its episode, ``seed``); N
    subnetworks; ``label`` names the network in stream names; ``radio`` is the network's radio section
    (code rate, noise, P_max); ``factory_size_m`` the hall's side (m); ``all_lanes`` (R,) bool the mask
    shared by every all-lane message; ``trace`` counts losses, airtime, hops and queues; ``frame`` is
    the running frame; :meth:`hand` gives a delivered message (``delivered`` (R,) set) to its node now,
    counting the delivery and its delay."""

    R: int
    N: int
    episodes: Sequence[int]
    seed: int
    label: str
    radio: RadioParams
    factory_size_m: float
    all_lanes: np.ndarray
    trace: Trace

    @property
    def world(self) -> ParentGains: ...

    @property
    def frame(self) -> int: ...

    def hand(self, msg: Message) -> None: ...


class WorldGains(ParentGains, Protocol):
    """This frame's gains of the shared world the medium reads (rx-major, linear)."""

    @property
    def gain_ul(self) -> np.ndarray:
        """(R, N_rx = AP, N_tx = sensor, L, K) UL gains."""

    @property
    def gain_dl_t(self) -> np.ndarray:
        """(R, L, K, N_rx = actuator, N_tx = AP) DL gains, block-major, zero diagonal."""

    @property
    def own_dl_t(self) -> np.ndarray:
        """(R, L, K, N) DL own-link gains, block-major."""

    @property
    def pair_ul(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """M > 1: per pair m, (gain_t (R, L, K, N, N), own_t (R, L, K, N), u (R, N, L, K)) of the UL."""

    @property
    def pair_dl(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """M > 1: per pair m, (gain_t (R, L, K, N_rx = actuator, N_tx = AP), own_t (R, L, K, N), u) of the DL."""


class Signalling(Protocol):
    """The scenario's ``signalling`` section as the medium reads it."""

    ref_detection_db: float

    def transport_for(self, kind: str) -> str: ...

    def section(self, name: str) -> TransportParams: ...

    def missed_references_sensed(self) -> bool: ...


class MediumHost(TransportHost, Protocol):
    """What the medium uses of its network: the transport host's members, and L sub-bands of K blocks,
    M pairs per subnetwork, the network's radio parameters ``radio_params`` (packet sizes, noise per
    block, ACKs), the ``signalling`` section, the protocol's ``perfect_channel`` and ``needs_ack``,
    the world's gains, the time ``now_us`` (µs), new SimPy events and :meth:`deliver` of a resolved
    radio message to its node."""

    L: int
    K: int
    M: int
    radio_params: RadioParams
    signalling: Signalling
    perfect_channel: bool
    needs_ack: bool

    @property
    def world(self) -> WorldGains: ...

    @property
    def now_us(self) -> int: ...

    def event(self) -> simpy.Event: ...

    def deliver(self, msg: Message) -> None: ...
