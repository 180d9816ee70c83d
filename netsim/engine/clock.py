"""Integer-microsecond TDD frame clock.

A frame is 1 ms: decisions at t = 0, the UL slot [UL_START, UL_END), processing, the DL slot
[DL_START, DL_END), and the plants' update at the frame end. All nodes wait on one shared event per
phase; the events of frame f + 1 exist from the start of frame f, so a node that has finished its
work can wait for the next frame's phase.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from netsim.core.timing import DL_END_US, DL_START_US, FRAME_S, FRAME_US, UL_END_US, UL_START_US

if TYPE_CHECKING:
    import simpy

__all__ = ["DL_END_US", "DL_START_US", "FRAME_S", "FRAME_US", "UL_END_US", "UL_START_US", "Clock", "Phases"]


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
