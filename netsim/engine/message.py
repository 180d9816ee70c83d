"""Messages exchanged between nodes, and their kinds."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from netsim.core import results


class Kind(str, Enum):
    UL_DATA = "UL_DATA"  # sensor -> own AP, radio (UL slot)
    DL_CONTROL = "DL_CONTROL"  # AP -> own actuator, radio (DL slot)
    GRANT = "GRANT"  # AP -> own sensor, intra-subnetwork scheduling grant (not inter-subnetwork signalling)
    RSSI_SENSE = "RSSI_SENSE"  # a sensing operation: interference plus noise on one sub-band
    CHANNEL_SENSE = "CHANNEL_SENSE"  # a sensing operation: one interfering link on one sub-band
    REF_SIGNAL = "REF_SIGNAL"  # reference signal on a chosen sub-band (Seq Greedy)
    CHANNEL_REPORT = "CHANNEL_REPORT"  # one measured link gain on one sub-band, AP -> parent
    ALLOCATION = "ALLOCATION"  # parent -> AP: sub-band and power
    PARAMS = "PARAMS"  # tuned policy parameters, parent -> AP (resent until acknowledged where deployed)
    PARAMS_ACK = "PARAMS_ACK"  # AP -> parent: the PARAMS it now holds (CADIC's reliable configuration)
    ACK = "ACK"  # actuator -> own AP, radio (UL slot, after UL_DATA): the control it holds (intra-subnetwork)


# the groups the overhead tables count, as costs.parquet names them (netsim/core/results.py)
SENSING = tuple(Kind(k) for k in results.SENSING_KINDS)
SIGNALLING = tuple(Kind(k) for k in results.SIGNALLING_KINDS)
TRANSPORTED = (Kind.CHANNEL_REPORT, Kind.ALLOCATION, Kind.PARAMS, Kind.PARAMS_ACK)  # carried by a signalling transport
DATA = (Kind.UL_DATA, Kind.DL_CONTROL)
RADIO = (Kind.UL_DATA, Kind.DL_CONTROL, Kind.ACK)  # resolved by the medium per slot (SINR, BLER)

# Payload sizes in bits of the control-plane messages (data sizes come from the scenario).
BITS = {
    Kind.GRANT: 16,  # sub-band bitmap + power index
    Kind.REF_SIGNAL: 0,  # a known sequence, no payload
    Kind.CHANNEL_REPORT: 32,  # link id + quantised gain
    Kind.ALLOCATION: 16,  # sub-band bitmap + power index
    Kind.PARAMS: 32 * 4,  # k0, k1, z1, z2 as float32
    Kind.PARAMS_ACK: 16,  # sequence number of the PARAMS the AP holds
    Kind.ACK: 16,  # sequence number of the DL control the actuator holds
}


@dataclass(slots=True)
class Message:
    """One message, for the R lanes at once.

    lanes: (R,) bool, where the message exists. delivered: (R,) bool, set by the medium or the
    signalling transport (a transported message may come back in several frames as copies sharing
    the payload, each with the lanes that receive it then). subbands: (R, L) bool, power_w: (R,)
    total transmit power in W (radio messages only). sent_us: the absolute tick (µs) it was posted
    (signalling messages). values: how many of the paper's messages (Execution Complexity) it carries.
    """

    kind: Kind
    src: str
    dst: str
    subnet: int
    lanes: np.ndarray
    payload: Any = None
    bits: int = 0
    subbands: np.ndarray | None = None
    power_w: np.ndarray | None = None
    delivered: np.ndarray | None = None
    sinr_db: np.ndarray | None = None
    msg_id: int = -1  # assigned by the trace, in send order within a network
    sent_us: int = -1  # set by Medium.post
    extra: Any = None  # UL_DATA: what a device-side protocol put in the packet beside the sample (DeviceContext)
    values: int = 1  # the paper's signalling messages it stands for (a packed CHANNEL_REPORT: its L N gains)
    copies: int = 1  # messages of this size it is counted as, sent together (APContext.can_bundle)
    device: int = 0  # the pair m of its subnetwork a UL_DATA, DL_CONTROL or GRANT is of (deployment.devices_per_subnet)
