"""Failure timing of docs/VERDICT.md ("Failure timing: cascade or close pair", pre-registered): for each
episode of an arm in which two or more plants failed, from the plant trace of a traced re-run of exactly
those episodes (``python -m netsim.studies.rerun``; its per-frame rows hold each plant's state, its AP's UL
interference and transmit power and the AP's position):

- the frames between consecutive failures (a plant fails in the first frame it is outside the failure
  box, netsim.physics.control.failed; failures ordered by frame, then subnetwork);
- the distance between the first two failing APs at the frame of the second failure;
- whether the second failing subnetwork's mean UL interference, and its AP's mean transmit power, over
  the ``window`` frames before its failure exceed their means over the ``window`` frames before the
  first failure (frames [f - window, f), clipped at frame 0).

A **close pair**: those two APs within ``close_pair_m``; a **cascade**: the second failure at most
``cascade_frames`` after the first, with the interference risen. An episode can be both.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from netsim.physics.control import ControlParams, failed

#: the per-episode columns of timing.csv after point and arm
EPISODE_COLUMNS = (
    "protocol",
    "episode",
    "n_failed",
    "gaps_frames",
    "first_subnet",
    "first_frame",
    "second_subnet",
    "second_frame",
    "distance_m",
    "interference_before_first_w",
    "interference_before_second_w",
    "interference_rose",
    "power_before_first_w",
    "power_before_second_w",
    "power_rose",
    "close_pair",
    "cascade",
)


def multi_failure_episodes(plants: Mapping[str, np.ndarray], protocol: str, at_least: int = 2) -> list[int]:
    """The episodes (sorted) in which ``protocol`` failed ``at_least`` plants, from a plants table."""
    sel = np.asarray(plants["protocol"]) == protocol
    episodes = np.asarray(plants["episode"])[sel]
    fails = np.asarray(plants["failed"], bool)[sel]
    ep, counts = np.unique(episodes[fails], return_counts=True)
    return [int(e) for e in ep[counts >= at_least]]


def episode_matrices(trace: Mapping[str, np.ndarray], protocol: str, episode: int) -> dict[str, np.ndarray]:
    """The plant trace of one protocol's episode as (T, N) matrices (frames 0..T-1, subnetworks 0..N-1)
    of each column but the keys; ap: (T, N, 2) m."""
    sel = (np.asarray(trace["protocol"]) == protocol) & (np.asarray(trace["lane"]) == episode)
    if not sel.any():
        raise KeyError(f"no plant trace of {protocol} episode {episode}")
    frame, subnet = np.asarray(trace["frame"])[sel], np.asarray(trace["subnet"])[sel]
    T, N = int(frame.max()) + 1, int(subnet.max()) + 1
    out = {}
    for col in ("x", "theta", "interference_w", "power_w", "ap_x", "ap_y"):
        m = np.full((T, N), np.nan)
        m[frame, subnet] = np.asarray(trace[col], float)[sel]
        out[col] = m
    out["ap"] = np.stack([out.pop("ap_x"), out.pop("ap_y")], axis=-1)
    return out


def _window_mean(series: np.ndarray, frame: int, window: int) -> float:
    """Mean of ``series`` (T,) over frames [frame - window, frame) clipped at 0, NaN values left out
    (NaN when none is left)."""
    part = series[max(0, frame - window) : frame]
    part = part[~np.isnan(part)]
    return float(part.mean()) if part.size else float("nan")


def episode_row(
    m: Mapping[str, np.ndarray], control: ControlParams, close_pair_m: float, cascade_frames: int, window: int
) -> dict[str, Any]:
    """The timing of one episode from its matrices (:func:`episode_matrices`); needs >= 2 failures."""
    T, N = m["x"].shape
    state = np.zeros((T, N, 4))
    state[..., 0], state[..., 2] = m["x"], m["theta"]
    out = failed(state, control)  # (T, N)
    first = np.where(out.any(axis=0), out.argmax(axis=0), -1)  # (N,) first frame outside the box
    order = sorted((int(first[n]), n) for n in range(N) if first[n] >= 0)
    if len(order) < 2:
        raise ValueError(f"{len(order)} failed plant(s) in the trace: the timing needs two")
    (f1, s1), (f2, s2) = order[0], order[1]
    d = float(np.hypot(*(m["ap"][f2, s1] - m["ap"][f2, s2])))
    i1, i2 = (_window_mean(m["interference_w"][:, s2], f, window) for f in (f1, f2))
    p1, p2 = (_window_mean(m["power_w"][:, s2], f, window) for f in (f1, f2))
    i_rose, p_rose = bool(i2 > i1), bool(p2 > p1)  # False where a window is empty (NaN)
    return {
        "n_failed": len(order),
        "gaps_frames": " ".join(str(b[0] - a[0]) for a, b in zip(order, order[1:])),
        "first_subnet": s1,
        "first_frame": f1,
        "second_subnet": s2,
        "second_frame": f2,
        "distance_m": d,
        "interference_before_first_w": i1,
        "interference_before_second_w": i2,
        "interference_rose": i_rose,
        "power_before_first_w": p1,
        "power_before_second_w": p2,
        "power_rose": p_rose,
        "close_pair": d <= close_pair_m,
        "cascade": (f2 - f1) <= cascade_frames and i_rose,
    }


def episode_rows(
    trace: Mapping[str, np.ndarray], protocol: str, episodes: list[int], control: ControlParams, rules: Mapping
) -> list[dict[str, Any]]:
    """One row per episode of ``episodes`` (columns EPISODE_COLUMNS); ``rules`` the plan's failure_timing
    (close_pair_m, cascade_frames, window_frames)."""
    rows = []
    for e in episodes:
        m = episode_matrices(trace, protocol, e)
        row = episode_row(m, control, float(rules["close_pair_m"]), int(rules["cascade_frames"]),
                          int(rules["window_frames"]))  # fmt: skip
        rows.append({"protocol": protocol, "episode": e, **row})
    return rows


def counts(rows: list[dict[str, Any]], multi: int) -> dict[str, Any]:
    """The counts of one arm at one point: ``multi`` episodes with >= 2 failures, how many were traced,
    close pairs, cascades, both, neither, risen interference and power; median gap and distance."""
    cp = np.array([r["close_pair"] for r in rows], bool)
    ca = np.array([r["cascade"] for r in rows], bool)
    gaps = [int(r["gaps_frames"].split()[0]) for r in rows]
    return {
        "multi_failure_episodes": multi,
        "traced": len(rows),
        "close_pair": int(cp.sum()),
        "cascade": int(ca.sum()),
        "both": int((cp & ca).sum()),
        "neither": int((~cp & ~ca).sum()),
        "interference_rose": sum(bool(r["interference_rose"]) for r in rows),
        "power_rose": sum(bool(r["power_rose"]) for r in rows),
        "median_gap_frames": float(np.median(gaps)) if gaps else float("nan"),
        "median_distance_m": float(np.median([r["distance_m"] for r in rows])) if rows else float("nan"),
    }
