"""Item 3: CADIC's policy curves and one plant's trace (a ``--trace`` run of one episode)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from netsim.analysis import tables
from netsim.analysis.figures import plots
from netsim.analysis.paper.common import Item, _fig, write_table
from netsim.analysis.paper.reference import MIN_POWER_DBM, P_MAX_DBM, PAPER_PARAMS
from netsim.core import results


def plant_frames(
    trace: Mapping[str, np.ndarray],
    plant_trace: Mapping[str, np.ndarray],
    subnet: int,
    frames: int,
    protocol: str = "cadic",
    lane: int = 0,
) -> dict[str, np.ndarray]:
    """Per-frame series of one plant from a ``--trace`` run: ``frame, cost`` (instantaneous, from
    plant_trace.parquet), ``power_dbm``, ``n_subbands`` (of the frame's UL_DATA transmission, NaN
    without one) and ``ul_ok`` (1 delivered, 0 lost, NaN no UL attempt) from trace.parquet."""
    f = np.arange(frames)
    cost = np.full(frames, np.nan)
    pt = plant_trace
    m = (
        (np.asarray(pt["protocol"]) == protocol)
        & (np.asarray(pt["lane"]) == lane)
        & (np.asarray(pt["subnet"]) == subnet)
    )
    fr = np.asarray(pt["frame"])[m]
    ok = fr < frames
    cost[fr[ok]] = np.asarray(pt["cost"], float)[m][ok]
    power = np.full(frames, np.nan)
    nsb = np.full(frames, np.nan)
    ul_ok = np.full(frames, np.nan)
    t = trace
    m = (
        (np.asarray(t["protocol"]) == protocol)
        & (np.asarray(t["lane"]) == lane)
        & (np.asarray(t["subnet"]) == subnet)
        & (np.asarray(t["kind"]) == "UL_DATA")
    )
    ev = np.asarray(t["event"])[m]
    tf = np.asarray(t["frame"])[m]
    pw = np.asarray(t["power_dbm"], float)[m]
    sbs = np.asarray(t["subbands"])[m]
    oks = np.asarray(t["ok"])[m]
    for e, fr_, p, s, o in zip(ev, tf, pw, sbs, oks):
        if not 0 <= fr_ < frames:
            continue
        if e == "tx":
            power[fr_] = p
            nsb[fr_] = str(s).count("1")
        elif e in ("rx", "drop"):
            good = 1.0 if (e == "rx" and (o is None or bool(o))) else 0.0
            # several UL messages in one frame: the frame counts as delivered if any got through
            ul_ok[fr_] = good if np.isnan(ul_ok[fr_]) else max(ul_ok[fr_], good)
    return {"frame": f, "cost": cost, "power_dbm": power, "n_subbands": nsb, "ul_ok": ul_ok}


def pick_trace_subnet(
    trace: Mapping[str, np.ndarray],
    plant_trace: Mapping[str, np.ndarray],
    n_subnets: int,
    frames: int,
    protocol: str = "cadic",
    lane: int = 0,
) -> int:
    """The plant whose trace shows CADIC at work best: the most distinct sub-band counts used,
    then the widest spread of its UL power (10th to 90th percentile, dB), then the highest peak
    instantaneous cost; lowest index on ties."""
    best, key = 0, None
    for n in range(n_subnets):
        s = plant_frames(trace, plant_trace, n, frames, protocol, lane)
        sb = s["n_subbands"][np.isfinite(s["n_subbands"])]
        pw = s["power_dbm"][np.isfinite(s["power_dbm"])]
        c = s["cost"][np.isfinite(s["cost"])]
        k = (
            np.unique(sb).size,
            float(np.percentile(pw, 90) - np.percentile(pw, 10)) if pw.size else 0.0,
            float(c.max()) if c.size else 0.0,
        )
        if key is None or k > key:
            best, key = n, k
    return best


def item3_cadic(
    trace_run,
    out,
    params: Mapping = PAPER_PARAMS,
    p_max_dbm: float = P_MAX_DBM,
    min_power_dbm: float = MIN_POWER_DBM,
    rel: str = "",
) -> Item:
    """The policy curves (the paper's k0, k1, z) and the trace of one plant of a ``--trace`` run
    of protocol cadic (one episode)."""
    item = Item.start(out)
    out = item.out
    item.add(
        plots.plot_policy(
            params["k0"],
            params["k1"],
            params["thresholds"],
            p_max_dbm,
            out / "cadic_policy.png",
            off_threshold_dbm=min_power_dbm,
            title="CADIC policy (k0 = {:g}, k1 = {:g}, z = {})".format(
                params["k0"], params["k1"], ", ".join(f"{z:g}" for z in params["thresholds"])
            ),
        )
    )
    d = Path(trace_run)
    run = tables.load_run(d)
    frames = int(run["run"]["frames"])
    n = int(run["run"]["n_subnets"])
    trace = tables.read_columns(d / results.TRACE)
    ptrace = tables.read_columns(d / results.PLANT_TRACE)
    subnet = pick_trace_subnet(trace, ptrace, n, frames)
    s = plant_frames(trace, ptrace, subnet, frames)
    ptypes = tables.select(run["plants"], protocol="cadic", subnet=subnet, episode=0)["plant_type"]
    ptype = int(ptypes[0]) if ptypes.size else 0
    item.add(
        plots.plot_plant_trace(
            s["frame"],
            s["cost"],
            s["power_dbm"],
            s["n_subbands"],
            s["ul_ok"],
            out / "cadic_trace.png",
            title=f"CADIC, subnetwork {subnet} (Plant {ptype}), first {frames} ms",
        )
    )
    frame_rows = [
        {
            "frame": int(f),
            "cost": c,
            "power_dbm": p,
            "n_subbands": (int(b) if np.isfinite(b) else None),
            "ul_ok": (int(o) if np.isfinite(o) else None),
        }
        for f, c, p, b, o in zip(s["frame"], s["cost"], s["power_dbm"], s["n_subbands"], s["ul_ok"])
    ]
    write_table(item, "cadic_trace_frames", frame_rows)
    tx = np.isfinite(s["power_dbm"])
    med = float(np.nanmedian(s["cost"]))
    low, high = tx & (s["cost"] <= med), tx & (s["cost"] > med)
    att = np.isfinite(s["ul_ok"])

    def per(mask):
        m = mask & att
        return float(1 - np.mean(s["ul_ok"][m])) if m.any() else math.nan

    summary = [
        {
            "subnet": subnet,
            "plant": ptype,
            "frames": frames,
            "ul_tx_frames": int(tx.sum()),
            "multi_subband_frames": int(np.sum(s["n_subbands"] > 1)),
            "power_low_cost_dbm": float(np.mean(s["power_dbm"][low])) if low.any() else math.nan,
            "power_high_cost_dbm": float(np.mean(s["power_dbm"][high])) if high.any() else math.nan,
            "ul_per_low_cost": per(low),
            "ul_per_high_cost": per(high),
            "peak_cost": float(np.nanmax(s["cost"])),
            "median_cost": med,
        }
    ]
    cols = [
        ("subnet", "Subnet"),
        ("plant", "Plant"),
        ("frames", "Frames"),
        ("ul_tx_frames", "UL tx frames"),
        ("multi_subband_frames", "Frames with >1 sub-band"),
        ("power_low_cost_dbm", "Mean power, cost ≤ median (dBm)"),
        ("power_high_cost_dbm", "Mean power, cost > median (dBm)"),
        ("ul_per_low_cost", "UL PER, cost ≤ median"),
        ("ul_per_high_cost", "UL PER, cost > median"),
        ("median_cost", "Median inst. cost"),
        ("peak_cost", "Peak inst. cost"),
    ]
    md = write_table(item, "cadic_trace_summary", summary, cols)
    item.markdown = "\n".join(
        [
            "## Item 3: CADIC policy and one plant's trace",
            "",
            _fig(
                f"{rel}cadic_policy.png",
                "CADIC policy with the paper's k0 = 0.49, k1 = 16, z1 = 100, z2 = 186: "
                "transmit power (logistic) and number of sub-bands (step) vs the instantaneous cost; the red "
                "line is CADIC (Modified)'s no-transmission level.",
            ),
            _fig(
                f"{rel}cadic_trace.png",
                f"One plant over the first {frames} ms (authors profile, CADIC, "
                f"episode 0, subnetwork {subnet}): instantaneous cost, UL transmit power, sub-bands, UL outcome.",
            ),
            "The plant shown is the one of episode 0 that used the most distinct numbers of sub-bands (then "
            "the widest spread of UL power, 10th to 90th percentile). Per-frame data: `cadic_trace_frames.csv`.",
            "",
            md,
            "The paper: low power and high BLER while the plant is stable, more power and momentarily more "
            "sub-bands when its cost rises.",
            "",
        ]
    )
    return item.finish()
