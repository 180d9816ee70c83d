"""The execution overhead of each protocol of a run, counted from its message trace, beside the
paper's formulas (Paper: Execution Complexity Analysis). Used by ``netsim report`` and item 6."""

from __future__ import annotations

from collections.abc import Mapping

from netsim.analysis import protocol_info, tables
from netsim.core.timing import FRAME_S
from netsim.physics.radio import RadioParams

OVERHEAD_COLUMNS = [
    ("protocol", "Protocol"),
    ("period", "Period"),
    ("sensing_per_subnet_period", "Sensing/subnet/period"),
    ("paper_sensing", "Paper: L, L(N-1)"),
    ("signalling_per_period", "Signalling/period"),
    ("values_per_period", "Values/period (paper's count)"),
    ("paper_signalling", "Paper: 0, LN²+N, N"),
    ("sensing_per_subnet_frame", "Sensing/subnet/frame"),
    ("sensing_per_s", "Sensing/s (all subnets)"),
    ("signalling_per_subnet_frame", "Signalling/subnet/frame"),
    ("signalling_per_s", "Signalling/s (all subnets)"),
    ("signalling_bits_per_episode", "Signalling bits/episode"),
    ("signalling_delivered_per_episode", "Delivered/episode"),
    ("signalling_lost_per_episode", "Lost/episode"),
    ("signalling_delay_us_mean", "Mean delay (µs)"),
    ("signalling_airtime_us_per_episode", "Airtime (µs)/episode"),
]


def overhead_rows(run: dict, scenario: Mapping) -> list[dict]:
    """Overhead counted from the trace, per protocol of ``run`` (netsim.analysis.tables.load_run), beside
    the paper's formulas; ``scenario`` is the run's resolved scenario mapping (scenario.yaml).

    Periods and formulas come from the protocol classes. Per-period figures exclude one-off
    messages (CADIC's PARAMS and their PARAMS_ACKs): they are reported per frame and per episode. Values
    per period: the paper's count of messages (L N^2 + N for SISA), whether its reports are per gain or
    packed (costs.parquet's ``values``). Delivered and lost
    count lane-messages of the signalling kinds; the mean delay is from posting to the delivering
    frame start (docs/MODEL.md §8), NaN for a protocol that delivered no signalling. Per second: over
    all N subnetworks, so protocols of different periods compare (CADIC senses every frame, SISA
    every tenth)."""
    protocols = run["run"].get("protocols")
    n = run["run"]["n_subnets"]
    # the one key read of the recorded section, so that a run recorded under an older schema (e.g. the
    # sparse keys that moved from radio to channel.sparse) is still reported
    L = int((scenario.get("radio") or {}).get("n_subbands", RadioParams.model_fields["n_subbands"].default))
    periods = {name: protocol_info.period_frames(name, scenario) for name in protocols or []}
    rows = tables.overhead_table(run, period_frames=periods, protocols=protocols, by_kind=True)
    frames = run["run"]["frames"]
    for r in rows:
        name = r["protocol"]
        r["period"] = periods.get(name, 1)
        once = (r.get("PARAMS_per_episode", 0) or 0) + (r.get("PARAMS_ACK_per_episode", 0) or 0)
        per_period = r["signalling_per_episode"] - once
        r["signalling_per_period"] = per_period * r["period"] / frames
        once_v = (r.get("PARAMS_values_per_episode", 0) or 0) + (r.get("PARAMS_ACK_values_per_episode", 0) or 0)
        r["values_per_period"] = (r["signalling_values_per_episode"] - once_v) * r["period"] / frames
        r["paper_sensing"], r["paper_signalling"] = protocol_info.paper_cost(name, n, L)
        r["sensing_per_s"] = r["sensing_per_subnet_frame"] * n / FRAME_S
        r["signalling_per_s"] = r["signalling_per_subnet_frame"] * n / FRAME_S
    return rows
