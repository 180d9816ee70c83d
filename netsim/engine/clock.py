"""Integer-microsecond TDD frame clock.

A frame is 1 ms: decisions at t = 0, the UL slot [UL_START, UL_END), processing, the DL slot
[DL_START, DL_END), and the plants' update at the frame end. All nodes wait on one shared event per
phase; the events of frame f + 1 exist from the start of frame f, so a node that has finished its
work can wait for the next frame's phase.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the constants below are read by the schema, which must not import simpy
    import simpy

FRAME_US = 1000
FRAME_S = FRAME_US / 1_000_000  # the frame length in seconds (1 ms): the only place it is stated
UL_START_US = 50
UL_END_US = UL_START_US + 100  # UL air time 0.1 ms
DL_START_US = 850
DL_END_US = DL_START_US + 100  # DL air time 0.1 ms


@dataclass(slots=True)
class Phases:
    frame: int
    frame_start: simpy.Event
    ul_start: simpy.Event
    ul_end: simpy.Event
    dl_start: simpy.Event
    dl_end: simpy.Event


class Clock:
    """``cur``: the phases of the running frame; ``next``: those of the frame after it."""

    def __init__(self, env: simpy.Environment):
        self.env = env
        self.cur: Phases | None = None
        self.next = self._phases(0)

    def _phases(self, frame: int) -> Phases:
        e = self.env.event
        return Phases(frame, e(), e(), e(), e(), e())

    def begin_frame(self) -> Phases:
        self.cur, self.next = self.next, self._phases(self.next.frame + 1)
        return self.cur

    @property
    def frame(self) -> int:
        return -1 if self.cur is None else self.cur.frame

    @property
    def tick(self) -> int:
        return int(self.env.now)
