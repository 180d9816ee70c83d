"""Signalling transports: what carries the CHANNEL_REPORT, ALLOCATION and PARAMS messages between
the APs and the parent controller (docs/MODEL.md §8).

A transport is registered by name in :data:`TRANSPORTS` (``@TRANSPORTS.register("name")``, its module
in the registry's ``builtins``) with a parameter section ``Params`` (a
:class:`TransportParams`), which becomes the scenario section ``signalling.<name>``. It is built on
its network's :class:`~netsim.engine.host.TransportHost` (what it may use of the network, and
nothing else). The medium hands it every message of its kinds (:meth:`Transport.post`); at every
frame start the world process calls :meth:`Transport.step` and then :meth:`Transport.deliver`, whose
messages the host hands to their nodes (``host.hand``, which counts each delivery and its delay in
``trace.delivered``). A transport reports its losses (``trace.lost``), airtime (``trace.airtime``)
and, for the traced lanes, its ``hop`` / ``queue`` rows.

``ideal`` (this module) is the reliable backhaul of before the transports: a message is delivered
at the start of frame ``sent_frame + delay_frames`` in every lane where it exists (``delay_frames``
0: at once, when it is posted).
"""

from __future__ import annotations

from collections import defaultdict
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from pydantic import Field

from netsim.core.registry import Registry
from netsim.core.rng import lane_streams
from netsim.core.schema import Section
from netsim.engine.clock import FRAME_US
from netsim.engine.message import Kind, Message

if TYPE_CHECKING:
    from netsim.engine.host import TransportHost

# the modules that register the built-in transports (a new transport module is added here)
TRANSPORTS = Registry(
    "signalling transport", builtins=("netsim.engine.transport", "netsim.engine.backhaul", "netsim.engine.air")
)


def registry() -> Registry:
    """:data:`TRANSPORTS` (it imports its built-in modules itself before it is first read)."""
    return TRANSPORTS


class TransportParams(Section):
    """The base of a transport's scenario section ``signalling.<name>`` (no fields)."""


class Transport:
    """Carries the signalling messages of some kinds of one network (APs <-> parent controller).

    ``host``: what it uses of its network (:class:`~netsim.engine.host.TransportHost`); ``params``:
    the validated ``signalling.<name>`` section; ``kinds``: the message kinds it carries.
    """

    name: ClassVar[str] = ""
    Params: ClassVar[type[TransportParams]] = TransportParams
    # every message is delivered in every lane where it exists, in one frame: messages posted together
    # may then travel as one counted as their number (Medium.can_bundle, Message.copies)
    whole: ClassVar[bool] = False

    def __init__(self, host: TransportHost, params: TransportParams, kinds: frozenset[Kind]):
        self.host = host
        self.params = params
        self.kinds = kinds

    def post(self, msg: Message, now_us: int) -> None:
        """``msg`` is sent at absolute tick ``now_us`` (µs), in the lanes ``msg.lanes`` (R,)."""
        raise NotImplementedError

    def step(self, frame: int) -> None:
        """Called at every frame start, before :meth:`deliver` (default: nothing)."""

    def deliver(self, frame: int) -> list[Message]:
        """The messages whose delivery falls at the start of ``frame``, in posting order: each a
        Message (the posted one, or a copy sharing its payload) whose ``delivered`` (R,) bool holds
        the lanes that receive it now. A message may come back in several frames with disjoint masks;
        a lane where it was lost never gets it."""
        raise NotImplementedError


class LaneUniforms:
    """Per-lane uniform draws in [0, 1) from the "transport" stream of each lane's episode.

    Lane r consumes its own sequence, one number per :meth:`draw` in which it takes part, so the
    numbers a lane sees depend on its episode only (any batch split gives the same draws). While
    every draw involves every lane, one position serves all lanes.
    """

    CHUNK = 1024

    def __init__(self, seed: int, episodes, name: str):
        self.rngs = lane_streams(seed, episodes, "transport", name)
        R = len(self.rngs)
        self.buf = np.stack([g.random(self.CHUNK) for g in self.rngs]) if R else np.zeros((0, self.CHUNK))
        self.upos: int | None = 0  # the position of every lane, while they are in step
        self.pos = np.zeros(R, np.intp)
        self.rows = np.arange(R)

    def _refill(self, lanes) -> None:
        for r in lanes:
            self.buf[r] = self.rngs[r].random(self.CHUNK)

    def draw(self, lanes: np.ndarray, every: bool = False) -> np.ndarray:
        """(R,) uniforms; the lanes in ``lanes`` (R,) bool consume one (``every``: all lanes do); the
        values of the other lanes are meaningless."""
        if every and self.upos is not None:
            if self.upos == self.CHUNK:
                self._refill(range(len(self.rngs)))
                self.upos = 0
            self.upos += 1
            return self.buf[:, self.upos - 1]
        if self.upos is not None:
            self.pos[:] = self.upos
            self.upos = None
        if every:
            lanes = np.ones(len(self.rngs), bool)
        full = self.pos == self.CHUNK
        if full.any():
            self._refill(np.flatnonzero(full))
            self.pos[full] = 0
        u = self.buf[self.rows, self.pos]
        self.pos += lanes
        return u


def delivery_frame(sent_frame: int, arrival_us):
    """The frame at whose start a message sent in frame ``sent_frame`` and arriving at ``arrival_us``
    (µs, int or (R,) int) is delivered: the first frame start at or after the arrival, but never the
    frame it was sent in (so zero latency is one frame, as ``ideal`` with its default delay)."""
    return np.maximum(sent_frame + 1, -(-np.asarray(arrival_us) // FRAME_US))


@TRANSPORTS.register("ideal")
class Ideal(Transport):
    """Reliable, delivered at the start of frame ``sent_frame + delay_frames`` (0: at once)."""

    whole = True

    class Params(TransportParams):  # signalling.ideal
        delay_frames: int = Field(
            1,
            ge=0,
            description="frames from the frame a message is posted in to the frame start that delivers it (0: at once)",
            json_schema_extra={"unit": "frames"},
        )

    def __init__(self, host: TransportHost, params: Ideal.Params, kinds: frozenset[Kind]):
        super().__init__(host, params, kinds)
        self.delay = params.delay_frames
        self._due: dict[int, list[Message]] = defaultdict(list)

    def post(self, msg: Message, now_us: int) -> None:
        msg.delivered = msg.lanes  # reliable: every lane where it exists
        if self.delay == 0:
            self.host.hand(msg)
        else:
            self._due[self.host.frame + self.delay].append(msg)

    def deliver(self, frame: int) -> list[Message]:
        return self._due.pop(frame, [])
