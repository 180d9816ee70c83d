"""Node processes. Each node acts for its node index n in all R lanes at once. With M > 1 pairs per
subnetwork (``deployment.devices_per_subnet``) the sensors, actuators and controllers act per device
d = n M + m (named ``sensor<n>.<m>``, ``act<n>.<m>``); the AP's protocol decides once per subnetwork."""

from __future__ import annotations

from typing import cast

import numpy as np

from netsim.engine.context import APContext, DeviceContext, ParentContext
from netsim.engine.message import BITS, Kind, Message
from netsim.physics import control, radio


def pair_shares(
    power_w: np.ndarray, subbands: np.ndarray, active: np.ndarray, M: int, offset: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sub-band split of one AP's grant (power_w (R,) W, subbands (R, L), active (R,)) among its M
    pairs in the turn ``offset``: per pair (power (R, M) W: P L_m / L of the AP's, sub-bands (R, M, L),
    granted (R, M): the grant is active and the pair holds a sub-band)."""
    share = radio.split_subbands(subbands, M, offset)  # (R, M, L), in turns
    total = np.broadcast_to(np.asarray(subbands, bool).sum(axis=-1), (active.size,))  # (R,)
    power = np.broadcast_to(np.asarray(power_w, float), total.shape)[:, None] * share.sum(axis=2)
    power = power / np.maximum(total, 1)[:, None]  # each pair's share of the AP's power: P L_m / L
    return power, share, active[:, None] & share.any(axis=2)


def device_name(node: str, n: int, m: int, M: int) -> str:
    """The name of pair m's ``node`` ("sensor", "act") in subnetwork n: ``sensor3`` with M = 1, else
    ``sensor3.1``."""
    return f"{node}{n}" if M == 1 else f"{node}{n}.{m}"


class AccessPoint:
    """AP n: hosts the controller and the AP side of the protocol.

    Keeps the controller's view of its plant: the last received state x̂ (R, 4), the last control sent
    u (R,), and the state predicted frame by frame through the linearised model. With ACKs on
    (``Medium.ack``, docs/MODEL.md §8.2) also: ``ack_rx`` (R,) bool, the ACK of its last DL has come
    (False from the DL's sending until its ACK arrives); ``u_held`` (R,) N, the force it believes the
    actuator holds; and, when it predicts, a second prediction ``x_ack`` (R, 4) made with the force
    ``u_model`` (R,) N the actuator held (``predicted_ack``).
    """

    def __init__(self, net, n: int, m: int = 0):
        self.net, self.n, self.m = net, n, m
        self.d = d = n * net.M + m  # the device (pair) whose loop this controller closes
        # pair m >= 1: the controller of another of the AP's loops, deciding nothing (the AP's context)
        self.ctx = APContext(net, n) if m == 0 else net.aps[n].ctx
        R = net.world.R
        self.x_recv = np.zeros((R, 4))
        self.x_pred = np.zeros((R, 4))
        self.u_sent = np.zeros(R)
        self.known = np.zeros(R, bool)
        plants = net.world.plants
        self.gain = plants.gain[:, d]  # (R, 4)
        self.half_length = plants.half_length[:, d]
        self._coefficients: tuple | None = None  # control.linear_coefficients of half_length
        self._model = plants.model(d)  # a library plant (netsim/physics/control_library.py), None for a cart-pole
        self._limit = None if self._model is None else self._model.spec.u_limit
        self.q_diag = net.q_diag if plants.q is None else plants.q[:, d]  # (4,) or (R, 4)
        self.r_weight = net.r_weight if plants.r is None else plants.r[:, d]
        self.ul_msg: Message | None = None
        self.ul_read: tuple[int, Message | None] = (-1, None)  # (frame, its UL) once _on_uplink has taken it
        self.ack = np.zeros(R, bool)  # the UL of the last frame was delivered (sent back in the GRANT)
        self.acks_on = net.medium.ack
        # event-triggered traffic: a due sample not sent under the grant says the state is near x_recv
        self._silence_informs = net.world.control_params.trigger == "event" and not net.protocol.device_decides
        if self.acks_on:
            self.ack_rx = np.zeros(R, bool)
            self.u_held = np.zeros(R)  # the actuator holds 0 N until its first DL
            self._dl_sent = np.zeros(R, bool)  # a DL went out last frame: its ACK is due in this UL slot
            self._dl_u = np.zeros(R)
            self._dl_valid = np.zeros(R, bool)
            self.x_ack = np.zeros((R, 4))
            self._x_ack_before = np.zeros((R, 4))  # x_ack before the frame-start step
            self.u_model = np.zeros(R)  # the force of the last step of x_ack
            self._ack_frame = -1  # the frame whose ACK news _on_ack has read

    def estimated_cost(self, mode: str) -> np.ndarray:
        if mode == "true":
            return self.net.true_cost[:, self.d]
        u = self.u_sent
        if mode == "predicted":
            x = self.x_pred
        elif mode == "predicted_ack":
            if not (self.acks_on and self.net.track_prediction):
                raise RuntimeError("estimated_cost('predicted_ack') needs ACKs (radio.ack) and a predicting protocol")
            x, u = self.x_ack, self.u_model
        else:
            x = self.x_recv
        q = self.q_diag
        chi = (x * x * q).sum(axis=1) + self.r_weight * u**2
        return np.where(self.known, chi, np.inf)

    def _predict(self) -> None:
        """Advance the predicted state by the frame that just ended (the control held is u_sent). With
        ACKs, ``x_ack`` too, with the force the actuator held: the DL of that frame's control if one went
        out (its ACK comes only in the next UL slot: until then the DL is taken as delivered, as
        ``predicted`` does), else the force learnt from the ACKs."""
        known = self.known
        if known.any():
            every = known.all()
            batch = self.net.predictions
            if batch is not None:  # every AP's steps of this frame at once
                xp, xa, u = batch.of(self.n)
            else:
                xp = self._step_model(self.x_pred, self.u_sent)
            self.x_pred = xp if every else np.where(known[:, None], xp, self.x_pred)
            if self.acks_on:
                if batch is None:
                    u = np.where(self._dl_sent & self._dl_valid, self._dl_u, self.u_held)
                    xa = self._step_model(self.x_ack, u)
                self._x_ack_before = self.x_ack
                self.x_ack = xa if every else np.where(known[:, None], xa, self.x_ack)
                self.u_model = u

    def _step_model(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The AP's model of its plant one frame on: (R, 4) states under (R,) forces (the cart-pole's
        linearisation by Euler, a library plant's exact linear step)."""
        if self._model is not None:
            return self._model.predict(x, u)
        p = self.net.world.control_params
        if self._coefficients is None:  # the AP's linearisation, (R,) each: fixed for the episode
            self._coefficients = control.linear_coefficients(self.half_length, p)
        return control.predict(x, u, self.half_length, p, self._coefficients)

    def _on_ack(self) -> None:
        """After the UL slot: what the ACK of the last DL says (``ack_rx``, ``u_held``), and x_ack's last
        step redone where the force the actuator held differs from the one assumed at the frame start.

        Where a DL went out last frame: its ACK delivered -> the actuator holds the force the ACK names;
        no ACK although the actuator had this frame's resources to send it -> the DL is taken as lost
        (the actuator holds what it held before; an ACK lost after a delivered DL is mistaken for this);
        no ACK because the AP's allocation left no resources (zero power or no sub-band) -> no news:
        the DL is taken as delivered (``predicted``'s assumption). With ``radio.ack_nack`` every DL is
        answered, so no answer is always no news. With M > 1 pairs, each pair's controller reads its own
        actuator's ACK (device d); the AP has every pair's read before its protocol's ``after_ul``, so
        once per frame: whichever of the AP and the pair's controller resumes first after the slot reads it."""
        if self._ack_frame == self.net.clock.frame:
            return
        self._ack_frame = self.net.clock.frame
        msg = self.net.medium.resolve_acks()[self.d]
        got = np.zeros(self.net.world.R, bool) if msg is None else cast(np.ndarray, msg.delivered)
        nack = self.net.medium.ack_nack
        if nack and msg is not None:  # an answer naming an older control is a NACK
            self.ack_rx = self.ack_rx | (got & (msg.payload[0] == self.net.clock.frame - 1))
        else:
            self.ack_rx = self.ack_rx | got
        due = self._dl_sent
        if not due.any():
            return
        # no answer: with NACKs the answer was lost; without, the DL too may have been
        # the pair's ACK resources of the frame: the AP's grant, or with the sub-band split its share of it
        active = self.ctx.active if self.net.M == 1 else self.net.actuators.ack_granted[:, self.d]
        no_news = due & ~got & (self.net.medium.ack_nack | ~active)
        u_old = self.u_held
        u = np.where(no_news & self._dl_valid, self._dl_u, u_old)
        if msg is not None:
            u = np.where(got, msg.payload[1], u)
        self.u_held = u
        if self.net.track_prediction:
            redo = due & self.known & (u != self.u_model)
            if redo.any():
                xa = self._step_model(self._x_ack_before, u)
                self.x_ack = np.where(redo[:, None], xa, self.x_ack)
                self.u_model = np.where(redo, u, self.u_model)
        self._dl_sent = np.zeros(self.net.world.R, bool)

    def run(self):
        if self.m > 0:
            yield from self._run_pair()
            return
        net, ctx, proto = self.net, self.ctx, self.net.protocol
        clock = net.clock
        while True:
            yield clock.next.frame_start
            if clock.frame > 0 and net.track_prediction:  # pair 0's and its pairs m >= 1's, before it decides
                for pair in net.pairs_of(self.n):
                    pair._predict()
            ctx.device_note = None
            out = proto.decide(ctx)
            if out is not None:
                yield from out
            ack = self.ack
            if net.M > 1:  # the ACK of every pair's last UL, (R, M)
                ack = np.stack([c.ack for c in net.pairs_of(self.n)], axis=1)
            net.sensors.grant(self.n, ctx.power_w, ctx.subbands, ack, ctx.active, ctx.device_note)
            if self.acks_on:  # the actuator hears the same grant: its ACK uses the frame's resources
                net.actuators.grant(self.n, ctx.power_w, ctx.subbands, ctx.active)
            yield clock.cur.ul_end
            if self.acks_on:  # pair 0's and its pairs m >= 1's ACK news, before the protocol reads them
                for pair in net.pairs_of(self.n):
                    pair._on_ack()
            proto.after_ul(ctx)
            self._on_uplink()
            yield clock.cur.dl_start
            self._send_downlink()

    def _run_pair(self):
        """The frame of pair m >= 1's controller: its ACK, its UL and its DL (its prediction, stepped before the AP's
        decision, the grant and the protocol are the AP's, run by the controller of pair 0)."""
        clock = self.net.clock
        while True:
            yield clock.next.frame_start
            yield clock.cur.ul_end
            if self.acks_on:
                self._on_ack()
            self._on_uplink()
            yield clock.cur.dl_start
            self._send_downlink()

    def _on_uplink(self) -> None:
        msg, self.ul_msg = self.ul_msg, None
        self.ul_read = (self.net.clock.frame, msg)  # what uplinks() reads once this controller has taken it
        if self._silence_informs:
            self._on_silence(msg)
        if msg is None:
            self.ack = np.zeros(self.net.world.R, bool)
            self._dl_lanes = self.ack
            return
        ok = cast(np.ndarray, msg.delivered)  # set by the medium before delivery
        self.ack = ok
        if ok.all():  # the states are only ever replaced, never written into: they may share the payload
            x = msg.payload
            self.x_recv = self.x_pred = x
            u = control.control_force(x, self.gain, self.net.world.control_params, self._limit)
            self.u_sent = u
            if self.acks_on:  # the control about to go out: taken as delivered until its ACK is due
                self.x_ack, self.u_model = x, u
            self.known = ok.copy()
        elif ok.any():
            x = msg.payload
            self.x_recv = np.where(ok[:, None], x, self.x_recv)
            self.x_pred = np.where(ok[:, None], x, self.x_pred)
            u = control.control_force(self.x_recv, self.gain, self.net.world.control_params, self._limit)
            self.u_sent = np.where(ok, u, self.u_sent)
            if self.acks_on:  # the control about to go out: taken as delivered until its ACK is due
                self.x_ack = np.where(ok[:, None], x, self.x_ack)
                self.u_model = np.where(ok, u, self.u_model)
            self.known |= ok
        self._valid = ok
        self._dl_lanes = msg.lanes if self.net.dl_from_ul_active else ok

    def _on_silence(self, msg: Message | None) -> None:
        """Event-triggered traffic: where the sensor was due and granted but sent nothing, its state is
        within the trigger's threshold of the last sample the AP received: the predictions restart
        from it (a lost UL is no silence: the AP saw the transmission fail)."""
        sent = np.zeros(self.net.world.R, bool) if msg is None else msg.lanes
        granted = self.ctx.active if self.net.M == 1 else self.net.sensors.granted(self.d)
        silent = self.net.world.due[:, self.d] & granted & ~sent & self.known
        if not silent.any():
            return
        self.x_pred = np.where(silent[:, None], self.x_recv, self.x_pred)
        if self.acks_on and self.net.track_prediction:
            self.x_ack = np.where(silent[:, None], self.x_recv, self.x_ack)

    def _send_downlink(self) -> None:
        lanes = self._dl_lanes
        if self.acks_on:
            self._dl_sent = lanes.copy()
            if lanes.any():
                self._dl_u, self._dl_valid = self.u_sent.copy(), self._valid & lanes
                self.ack_rx = self.ack_rx & ~lanes  # a new DL: not acknowledged yet
        if not lanes.any():
            return
        ctx = self.ctx
        power_w, subbands = ctx.power_w, ctx.subbands
        if self.net.M > 1:
            power_w, subbands = self.net.sensors.resources(self.n, self.m)
        payload = (self.u_sent.copy(), self._valid.copy())
        msg = Message(
            Kind.DL_CONTROL,
            ctx.name,
            device_name("act", self.n, self.m, self.net.M),
            self.n,
            lanes,
            payload,
            self.net.radio_params.dl_bits,
            subbands,
            power_w,
            device=self.m,
        )
        self.net.medium.transmit(msg)


class FramePredictions:
    """The frame-start steps of :meth:`AccessPoint._predict` of every AP at once (M = 1, cart-poles only):
    ``control.predict`` over (R, N, 4), elementwise, so each AP gets the numbers of its own call. Computed
    at the first ``_predict`` of a frame: an AP's inputs (``x_pred``, ``u_sent``, ``x_ack`` and its ACK
    state) change only in its UL and DL handling, never while the APs start a frame."""

    def __init__(self, net):
        self.net, self.frame = net, -1
        self.half_length = np.stack([ap.half_length for ap in net.aps], axis=1)  # (R, N)
        self.coefficients = control.linear_coefficients(self.half_length, net.world.control_params)

    @staticmethod
    def applies(net) -> bool:
        """True where every controller is an AP's (M = 1) over a cart-pole (``_step_model``'s Euler step)."""
        return net.M == 1 and all(ap._model is None for ap in net.aps)

    def of(self, n: int) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """AP n's (x_pred stepped (R, 4); with ACKs x_ack stepped (R, 4) and the force of that step (R,),
        else None, None) this frame."""
        net = self.net
        if self.frame != net.clock.frame:
            self.frame = net.clock.frame
            aps, p = net.aps, net.world.control_params

            def stacked(name: str) -> np.ndarray:
                return np.stack([getattr(ap, name) for ap in aps], axis=1)

            x, u = stacked("x_pred"), stacked("u_sent")
            self._xp = control.predict(x, u, self.half_length, p, self.coefficients)
            self._xa = self._u = None
            if aps[0].acks_on:
                sent = stacked("_dl_sent") & stacked("_dl_valid")
                self._u = np.where(sent, stacked("_dl_u"), stacked("u_held"))
                self._xa = control.predict(stacked("x_ack"), self._u, self.half_length, p, self.coefficients)
        if self._xa is None or self._u is None:
            return self._xp[:, n], None, None
        return self._xp[:, n], self._xa[:, n], self._u[:, n]


class Sensors:
    """The N sensors of a network, in one process: sensor n samples its plant every ``period`` frames
    (from ``offset``) and sends UL_DATA when its AP grants a transmission. With retransmission on, an
    undelivered sample is sent again in each following frame until it is delivered or replaced.

    One process for all N (the sensors act at the same instant, one after the other in the order
    0 .. N-1, and nothing else runs between them): the per-lane work is done on (R, N) arrays, the
    messages are still one per subnetwork, sent in the order of n. ``buffer`` (R, N, 4) the last
    sample, ``pending`` (R, N) bool a sample waits to be sent.
    """

    def __init__(self, net):
        self.net = net
        R, N, M = net.world.R, net.world.N, net.M
        self.M = M
        self._grant_bits = BITS[Kind.GRANT] + (M - 1).bit_length()  # with M > 1 the grant names the device
        N = net.D  # every array below is per device (R, N M) with M > 1
        self.buffer = np.zeros((R, N, 4))
        self.pending = np.zeros((R, N), bool)
        self._grants: list[tuple | None] = [None] * net.world.N  # per subnetwork
        self.split = net.medium.split  # radio.device_scheduling: subband
        self._shares: list[tuple | None] = [None] * net.world.N  # split: (power (R, M) W, sub-bands (R, M, L))
        self._ack = np.zeros((R, N), bool)
        self._active = np.zeros((R, N), bool)
        self.retransmit = net.scenario.radio.retransmission
        cp = net.world.control_params
        self.event = cp.trigger == "event"  # event-triggered traffic (docs/MODEL.md §6.2)
        if self.event:
            q = net.world.plants.q
            self._q = np.asarray(cp.q_diag, float) if q is None else q  # (4,) or (R, N, 4)
            self._threshold = cp.trigger_threshold
            self.at_ap = np.zeros((R, N, 4))  # the last sample the AP acknowledged
            self.ap_has = np.zeros((R, N), bool)
            self._sent = np.zeros((R, N, 4))  # the sample of the last UL, and its lanes
            self._in_flight = np.zeros((R, N), bool)
        # a protocol that decides on the device: one DeviceContext per sensor (docs/MODEL.md §7.10)
        self.devices = [DeviceContext(net, d // M, d % M) for d in range(N)] if net.protocol.device_decides else None

    def grant(
        self,
        n: int,
        power_w: np.ndarray,
        subbands: np.ndarray,
        ack: np.ndarray,
        active: np.ndarray,
        note: tuple | None = None,
    ) -> None:
        """AP n's intra-subnetwork scheduling grant for this frame (with the ack of the last UL);
        ``active``: (R,) lanes where the grant allows a transmission; ``note``: (payload, bits) the AP
        tells its device in it (``APContext.tell_device``), its bits counted with the GRANT's. With M > 1
        pairs: ``ack`` (R, M), and one GRANT per device naming it (its mini-slot: ceil(log2 M) bits more)."""
        bits = self._grant_bits + (0 if note is None else note[1])
        M = self.M
        payload = (power_w, subbands, ack, active)
        for m in range(M):
            dst = device_name("sensor", n, m, M)
            msg = Message(Kind.GRANT, f"ap{n}", dst, n, self.net.all_lanes, payload, bits, device=m)
            self.net.trace.sent(msg)
        self._grants[n] = payload
        if self.devices is not None:  # every device of the AP reads the note in its GRANT
            for dev in self.devices[n * M : (n + 1) * M]:
                dev._note = None if note is None else note[0]
        if M == 1:
            self._ack[:, n] = ack
            self._active[:, n] = active
        else:
            self._ack[:, n * M : (n + 1) * M] = ack
            granted = active[:, None]
            if self.split:  # a pair with no sub-band this frame does not send
                power, share, granted = pair_shares(power_w, subbands, active, M, self.net.clock.frame)
                self._shares[n] = (power, share)
            self._active[:, n * M : (n + 1) * M] = granted

    def resources(self, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Pair m of subnetwork n's (power (R,) W, sub-bands (R, L) bool) this frame: the AP's grant
        (mini-slots), or its share of the grant (``radio.device_scheduling: subband``)."""
        if self.split:
            power, share = cast(tuple, self._shares[n])
            return power[:, m], share[:, m]
        return self.ap_grant(n)

    def ap_grant(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """AP n's grant of this frame: (power (R,) W, sub-bands (R, L) bool), the whole subnetwork's."""
        power_w, subbands, _, _ = cast(tuple, self._grants[n])
        return power_w, subbands

    def granted(self, d: int) -> np.ndarray:
        """(R,) bool: the lanes where device d may send this frame."""
        return self._active[:, d]

    def run(self):
        net, clock = self.net, self.net.clock
        world, medium = net.world, net.medium
        bits = net.radio_params.ul_bits
        while True:
            yield clock.next.ul_start
            if self.retransmit:
                self.pending &= ~self._ack
            else:
                self.pending[:] = False
            due = world.due  # (R, N)
            if self.event:
                due = self._trigger(due)
            if due.any():
                reading = control.sensor_reading(net.x, world.noise_u)
                np.copyto(self.buffer, reading, where=due[:, :, None])
                self.pending |= due
            lanes = self.pending & self._active  # (R, N)
            if self.devices is not None:
                lanes = lanes & self._device_decisions()
            if self.event:
                np.copyto(self._sent, self.buffer, where=lanes[:, :, None])
                self._in_flight = lanes
            send = np.flatnonzero(lanes.any(axis=0))
            if not len(send):
                continue
            lanes_n = lanes.T.copy()  # (N, R): each message's lanes contiguous
            samples = self.buffer.transpose(1, 0, 2).copy()  # (N, R, 4)
            M = self.M
            for d in send.tolist():
                n, m = divmod(d, M)
                power_w, subbands = self.resources(n, m)
                extra = None
                if self.devices is not None:
                    dev = self.devices[d]
                    power_w, subbands, extra = dev.power_w, dev.subbands, dev.extra
                src = device_name("sensor", n, m, M)
                msg = Message(Kind.UL_DATA, src, f"ap{n}", n, lanes_n[d], samples[d], bits, subbands, power_w, device=m)
                msg.extra = extra
                medium.transmit(msg)
            net.tx_frames += lanes
            net.subband_tx += medium.queued_subbands()  # (R, L): the slot holds the UL data just sent

    def _trigger(self, due: np.ndarray) -> np.ndarray:
        """The event trigger: of the due samples (R, N), those to send. The GRANT's ACK tells the sensor
        what the AP holds; a sample within the threshold of it (Q-weighted squared distance) is kept and
        counted in ``trace.held``. Until the AP holds a sample, every due sample is sent."""
        got = self._ack & self._in_flight
        if got.any():
            np.copyto(self.at_ap, self._sent, where=got[:, :, None])
            self.ap_has |= got
        self._in_flight = np.zeros_like(got)
        if not due.any():
            return due
        net = self.net
        d = control.sensor_reading(net.x, net.world.noise_u) - self.at_ap
        far = (d * d * self._q).sum(axis=-1) > self._threshold
        send = due & (far | ~self.ap_has)
        net.trace.held += due & ~send
        return send

    def _device_decisions(self) -> np.ndarray:
        """Each device's own UL decision of this frame (``Protocol.device_decide``, from its part of the
        GRANT, :meth:`resources`, unless it allocates); (R, N M) bool: the lanes where it transmits."""
        proto = self.net.protocol
        can = np.zeros_like(self._active)
        for d, dev in enumerate(cast(list, self.devices)):
            dev.power_w, dev.subbands = self.resources(dev.n, dev.m)
            dev.extra = None
            proto.device_decide(dev)
            can[:, d] = (np.asarray(dev.power_w) > 0) & np.asarray(dev.subbands).any(axis=1)
        return can


class Actuators:
    """The N actuators of a network, in one process: actuator n applies the newest received control
    (zero-order hold). With ACKs on, it acknowledges every delivered DL in the next UL slot with an ACK
    naming the control it holds (``held_seq`` (R, N): the frame of that control's DL, -1 before the
    first), on the frame's resources from the GRANT; with ``radio.ack_nack`` every DL on the air, decoded
    or not (an undecoded one: a NACK, the older control). As :class:`Sensors`, the N act in the order of n.
    With M > 1 pairs, per device d = n M + m ((R, N M) arrays), each on its pair's ACK resources (:meth:`grant`)."""

    def __init__(self, net):
        self.net = net
        R, N = net.world.R, net.world.N
        self.dl_msgs: list[Message | None] = [None] * net.D  # per device
        self.held_seq = np.full((R, net.D), -1, np.int64)  # per device d = n M + m
        self.ack_due = np.zeros((R, net.D), bool)  # a DL was delivered in the last DL slot
        self._grants: list[tuple | None] = [None] * N
        # M > 1: per device, this frame's ACK resources ((R, D) W, (R, D, L), (R, D) the pair may send)
        self.split = net.M > 1 and net.medium.split
        if net.M > 1:
            self.ack_power = np.zeros((R, net.D))
            self.ack_subbands = np.zeros((R, net.D, net.world.L), bool)
            self.ack_granted = np.zeros((R, net.D), bool)

    def grant(self, n: int, power_w: np.ndarray, subbands: np.ndarray, active: np.ndarray) -> None:
        """This frame's resources of subnetwork n (heard from the AP's GRANT): power_w (R,) W,
        subbands (R, L) bool, active (R,) bool. M > 1: each pair's ACK resources, the AP's grant (in its
        mini-slot) or with the sub-band split the pair's share of it in the turn of the last frame, that of
        the DLs the ACKs answer (so that with a single granted sub-band the pair whose DL went out answers)."""
        self._grants[n] = (power_w, subbands, active)
        M = self.net.M
        if M == 1:
            return
        devices = slice(n * M, (n + 1) * M)
        if self.split:
            power, share, granted = pair_shares(power_w, subbands, active, M, self.net.clock.frame - 1)
        else:
            R, L = self.ack_subbands.shape[0], self.ack_subbands.shape[2]
            power = np.broadcast_to(np.asarray(power_w, float), (R,))[:, None]
            share, granted = np.broadcast_to(np.asarray(subbands, bool), (R, L))[:, None], active[:, None]
        self.ack_power[:, devices] = power
        self.ack_subbands[:, devices] = share
        self.ack_granted[:, devices] = granted

    def _send_acks(self) -> None:
        """The ACK of each actuator's last delivered DL, in the lanes where this frame's allocation
        lets the subnetwork transmit (elsewhere it is not sent; the next delivered DL is acknowledged
        anew)."""
        due_all, self.ack_due = self.ack_due, np.zeros_like(self.ack_due)
        if not due_all.any():
            return
        net = self.net
        if net.M > 1:
            self._send_pair_acks(due_all)
            return
        for n, grant in enumerate(self._grants):
            due = due_all[:, n]
            if grant is None or not due.any():
                continue
            power_w, subbands, active = grant
            lanes = due & active
            if not lanes.any():
                continue
            payload = (self.held_seq[:, n].copy(), net.force[:, n].copy())  # the AP maps the number to its force
            msg = Message(Kind.ACK, f"act{n}", f"ap{n}", n, lanes, payload, BITS[Kind.ACK], subbands, power_w)
            net.medium.transmit(msg)

    def _send_pair_acks(self, due_all: np.ndarray) -> None:
        """M > 1: :meth:`_send_acks` per device d = n M + m (``due_all`` (R, N M)), each on its pair's
        ACK resources of the frame (:meth:`grant`)."""
        net, M = self.net, self.net.M
        for d in np.flatnonzero(due_all.any(axis=0)).tolist():
            n, m = divmod(d, M)
            if self._grants[n] is None:
                continue
            lanes = due_all[:, d] & self.ack_granted[:, d]
            if not lanes.any():
                continue
            power_w, subbands = self.ack_power[:, d].copy(), self.ack_subbands[:, d].copy()
            payload = (self.held_seq[:, d].copy(), net.force[:, d].copy())
            src = device_name("act", n, m, M)
            msg = Message(Kind.ACK, src, f"ap{n}", n, lanes, payload, BITS[Kind.ACK], subbands, power_w, device=m)
            net.medium.transmit(msg)

    def run(self):
        net, clock = self.net, self.net.clock
        acks = net.medium.ack
        msgs = self.dl_msgs
        while True:
            if acks:
                yield clock.next.ul_start
                self._send_acks()
                yield clock.cur.dl_end
            else:
                yield clock.next.dl_end
            for n, msg in enumerate(msgs):
                if msg is None:
                    continue
                msgs[n] = None
                u, valid = msg.payload
                delivered = cast(np.ndarray, msg.delivered)
                use = delivered & valid
                if use.any():
                    net.force[:, n] = np.where(use, u, net.force[:, n])
                if acks:
                    self.held_seq[:, n] = np.where(use, clock.frame, self.held_seq[:, n])
                    # the DLs to answer: the delivered ones, or with NACKs every one on the air
                    self.ack_due[:, n] = msg.lanes if net.medium.ack_nack else delivered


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
