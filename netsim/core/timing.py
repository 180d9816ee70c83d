"""The TDD frame's timeline in integer microseconds, the one place the frame length is stated.

A frame is 1 ms: decisions at t = 0, the UL slot [UL_START_US, UL_END_US), processing, the DL slot
[DL_START_US, DL_END_US), and the plants' update at the frame end (docs/MODEL.md §1). The physics
reads ``FRAME_S``; the engine's clock (netsim/engine/clock.py) runs on these instants.
"""

from __future__ import annotations

FRAME_US = 1000
FRAME_S = FRAME_US / 1_000_000  # the frame length in seconds (1 ms)
UL_START_US = 50
UL_END_US = UL_START_US + 100  # UL air time 0.1 ms
DL_START_US = 850
DL_END_US = DL_START_US + 100  # DL air time 0.1 ms
