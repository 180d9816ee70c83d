"""Node processes. Each node acts for its node index n in all R lanes at once."""

from __future__ import annotations

from typing import cast

import numpy as np

from netsim import control
from netsim.engine.context import APContext, ParentContext
from netsim.engine.message import BITS, Kind, Message


class AccessPoint:
    """AP n: hosts the controller and the AP side of the protocol.

    Keeps the controller's view of its plant: the last received state x̂ (R, 4), the last control sent
    u (R,), and the state predicted frame by frame through the linearised model.
    """

    def __init__(self, net, n: int):
        self.net, self.n = net, n
        self.ctx = APContext(net, n)
        R = net.world.R
        self.x_recv = np.zeros((R, 4))
        self.x_pred = np.zeros((R, 4))
        self.u_sent = np.zeros(R)
        self.known = np.zeros(R, bool)
        self.gain = net.world.plants.gain[:, n]  # (R, 4)
        self.half_length = net.world.plants.half_length[:, n]
        self.ul_msg: Message | None = None
        self.ack = np.zeros(R, bool)

    def estimated_cost(self, mode: str) -> np.ndarray:
        if mode == "true":
            return self.net.true_cost[:, self.n]
        x = self.x_pred if mode == "predicted" else self.x_recv
        q = self.net.q_diag
        chi = (x * x * q).sum(axis=1) + self.net.r_weight * self.u_sent**2
        return np.where(self.known, chi, np.inf)

    def _predict(self) -> None:
        """Advance the predicted state by the frame that just ended (the control held is u_sent)."""
        if self.known.any():
            p = self.net.world.control_params
            xp = control.predict(self.x_pred[:, None], self.u_sent[:, None], self.half_length[:, None], p)[:, 0]
            self.x_pred = np.where(self.known[:, None], xp, self.x_pred)

    def run(self):
        net, ctx, proto = self.net, self.ctx, self.net.protocol
        clock = net.clock
        while True:
            yield clock.next.frame_start
            if clock.frame > 0 and net.track_prediction:
                self._predict()
            out = proto.decide(ctx)
            if out is not None:
                yield from out
            net.sensors[self.n].grant(ctx.power_w, ctx.subbands, self.ack, ctx.active)
            yield clock.cur.ul_end
            proto.after_ul(ctx)
            self._on_uplink()
            yield clock.cur.dl_start
            self._send_downlink()

    def _on_uplink(self) -> None:
        msg, self.ul_msg = self.ul_msg, None
        if msg is None:
            self.ack = np.zeros(self.net.world.R, bool)
            self._dl_lanes = self.ack
            return
        ok = cast(np.ndarray, msg.delivered)  # set by the medium before delivery
        self.ack = ok
        if ok.any():
            x = msg.payload
            self.x_recv = np.where(ok[:, None], x, self.x_recv)
            self.x_pred = np.where(ok[:, None], x, self.x_pred)
            u = control.control_force(self.x_recv[:, None], self.gain[:, None], self.net.world.control_params)[:, 0]
            self.u_sent = np.where(ok, u, self.u_sent)
            self.known |= ok
        self._valid = ok
        self._dl_lanes = msg.lanes if self.net.dl_from_ul_active else ok

    def _send_downlink(self) -> None:
        lanes = self._dl_lanes
        if not lanes.any():
            return
        ctx = self.ctx
        payload = (self.u_sent.copy(), self._valid.copy())
        msg = Message(
            Kind.DL_CONTROL,
            ctx.name,
            f"act{self.n}",
            self.n,
            lanes,
            payload,
            self.net.radio_params.dl_bits,
            ctx.subbands,
            ctx.power_w,
        )
        self.net.medium.transmit(msg)


class Sensor:
    """Sensor n: samples its plant every ``period`` frames (from ``offset``) and sends UL_DATA when
    its AP grants a transmission. With retransmission on, an undelivered sample is sent again in each
    following frame until it is delivered or replaced."""

    def __init__(self, net, n: int):
        self.net, self.n = net, n
        R = net.world.R
        self.buffer = np.zeros((R, 4))
        self.pending = np.zeros(R, bool)
        self._grant = None
        self.retransmit = net.scenario.radio.retransmission

    def grant(self, power_w: np.ndarray, subbands: np.ndarray, ack: np.ndarray, active: np.ndarray) -> None:
        """The AP's intra-subnetwork scheduling grant for this frame (with the ack of the last UL);
        ``active``: (R,) lanes where the grant allows a transmission."""
        msg = Message(
            Kind.GRANT,
            f"ap{self.n}",
            f"sensor{self.n}",
            self.n,
            self.net.all_lanes,
            (power_w, subbands, ack, active),
            BITS[Kind.GRANT],
        )
        self.net.trace.sent(msg)
        self._grant = msg.payload

    def run(self):
        net, clock, n = self.net, self.net.clock, self.n
        while True:
            yield clock.next.ul_start
            power_w, subbands, ack, active = self._grant
            if self.retransmit:
                self.pending &= ~ack
            else:
                self.pending[:] = False
            due = net.world.due[:, n]
            if due.any():
                reading = control.sensor_reading(net.x[:, n], net.world.noise_u[:, n])
                np.copyto(self.buffer, reading, where=due[:, None])
                self.pending |= due
            lanes = self.pending & active
            if lanes.any():
                msg = Message(
                    Kind.UL_DATA,
                    f"sensor{n}",
                    f"ap{n}",
                    n,
                    lanes,
                    self.buffer.copy(),
                    net.radio_params.ul_bits,
                    subbands,
                    power_w,
                )
                net.tx_frames[:, n] += lanes
                net.subband_tx += subbands & lanes[:, None]
                net.medium.transmit(msg)


class Actuator:
    """Actuator n: applies the newest received control (zero-order hold)."""

    def __init__(self, net, n: int):
        self.net, self.n = net, n
        self.dl_msg: Message | None = None

    def run(self):
        net, clock, n = self.net, self.net.clock, self.n
        while True:
            yield clock.next.dl_end
            msg, self.dl_msg = self.dl_msg, None
            if msg is not None:
                u, valid = msg.payload
                use = msg.delivered & valid
                net.force[:, n] = np.where(use, u, net.force[:, n])


class ParentController:
    """The parent-network controller: hosts the central side of centralised protocols."""

    def __init__(self, net):
        self.net = net
        self.ctx = ParentContext(net)

    def run(self):
        body = self.net.protocol.parent(self.ctx)
        if body is None:
            return
        yield from body
