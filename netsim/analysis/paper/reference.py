"""The paper's own numbers (*Goal-Oriented Interference Coordination in 6G In-Factory
Subnetworks*), each with where the paper states it. They appear only in columns, lines or text
marked "paper", beside ours; none of ours is taken from them (docs/MODEL.md §7.5 quotes the CADIC ones)."""

from __future__ import annotations

# Section "Main Results", the tuned CADIC parameters (k0, k1, z1, z2 = 0.49, 16, 100, 186).
PAPER_PARAMS = {"k0": 0.49, "k1": 16.0, "thresholds": [100.0, 186.0]}
# Table "sensitivity": train N -> (k0, k1, z1, z2) and the 99.9% cost at execution N.
PAPER_SENSITIVITY = {
    10: ((0.4, 20, 96, 146), {10: 17.00, 15: 17.60, 20: 18.10}),
    15: ((0.49, 16, 100, 186), {10: 17.04, 15: 17.64, 20: 20.74}),
    20: ((0.66, 14, 130, 246), {10: 17.60, 15: 17.00, 20: 18.00}),
}
# Table of the simulation settings: P_max = 0 dBm. Section "Main Results": "subnetworks allocated
# transmit power less than -25dBm are forced to not transmit" (CADIC (Modified)'s muting level).
P_MAX_DBM, MIN_POWER_DBM = 0.0, -25.0
# Figure "interarrival" (caption): Plant 1 needs closed-loop control at least every 2 ms, Plant 2
# at least every 4 ms. {plant: longest inter-arrival time in ms}.
PAPER_INTERARRIVAL_MS = {1: 2, 2: 4}
# Section "Main Results", sub-band usage: CADIC's sub-band shares at N = 20 differ by less than 3%.
PAPER_SPREAD_MAX = 0.03
# Section "Main Results": CADIC (Modified) transmits in about 60% of the frames SISA does.
PAPER_TX_REL_CADIC_M = 0.60
# Section on the execution complexity: computation per subnetwork and allocation period.
COMPUTE = {"cadic": "O(1)", "cadic_m": "O(1)", "seq_greedy": "O(1)", "sisa": "O(N)", "sisa_pc": "O(N)"}
