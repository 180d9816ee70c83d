"""The message sequence chart of a trace (SVG or PNG, matplotlib, no pyplot global state).

Time runs downward (µs), one lifeline per node (``sensor<n>``, ``ap<n>``, ``act<n>`` of each chosen
subnetwork, then ``parent`` and any other node a message names). Each message of the trace rows
(docs/MODEL.md §8: ``tx``, ``rx``, ``drop`` rows sharing a ``msg_id``) is one arrow from its source at
its ``tx`` tick to its destination at its ``rx`` tick, labelled with its kind; a lost one (``drop``)
ends in a cross (at the destination for a radio loss; for a transport link's loss half a lifeline
from the destination when the link reaches it, else from the source); a
message that is never resolved (GRANT, a reference signal) is drawn dashed at its send tick (a
broadcast, ``dst`` ``*``, across the chart); one still on its way when the run ended runs to the
chart's bottom. Sensing operations (``sense`` rows) are marks on the AP's lifeline; frame boundaries
are solid rules and the UL and DL slots shaded bands (netsim/core/timing.py). The time axis is piecewise
linear within a frame (ticks in true µs), and items leaving one tick are spread a little downwards in
their order, so zero-time exchanges stay readable. In the SVG every arrow has the id
``msg-<msg_id>``, every cross ``lost-<msg_id>`` and every sensing mark ``sense-<i>``, so a reader (or
a test) can find and count them.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch
from matplotlib.ticker import NullLocator

from netsim.core import files
from netsim.core.timing import DL_END_US, DL_START_US, FRAME_US, UL_END_US, UL_START_US

__all__ = ["Arrow", "arrows", "lifelines", "draw_chart", "write_chart"]

_INSTANT = {"GRANT", "REF_SIGNAL"}  # never resolved by the medium: drawn at their send tick
_KIND_COLOUR = {
    "UL_DATA": "tab:blue",
    "DL_CONTROL": "tab:green",
    "GRANT": "tab:gray",
    "REF_SIGNAL": "tab:purple",
    "CHANNEL_REPORT": "tab:orange",
    "ALLOCATION": "tab:red",
    "PARAMS": "tab:brown",
    "PARAMS_ACK": "tab:olive",
}


@dataclass
class Arrow:
    """One message: ``t0``/``t1`` µs (send, arrival or loss), ``outcome`` one of delivered, lost,
    instant, pending; ``link`` the transport link it was lost on ("" on the air or when not lost)."""

    msg_id: int
    kind: str
    src: str
    dst: str
    t0: int
    t1: int
    outcome: str
    link: str = ""


def arrows(rows: Iterable[Mapping]) -> list[Arrow]:
    """The messages of trace rows (one protocol and one lane), one :class:`Arrow` per ``msg_id``
    that has a ``tx`` row, in sending order."""
    by_id: dict[int, dict] = {}
    for r in rows:
        if r["event"] not in ("tx", "rx", "drop") or r["msg_id"] is None or r["msg_id"] < 0:
            continue
        by_id.setdefault(int(r["msg_id"]), {})[r["event"]] = r
    out = []
    for mid, ev in by_id.items():
        tx = ev.get("tx")
        if tx is None:
            continue
        end = ev.get("drop") or ev.get("rx")
        if end is not None:
            outcome = "lost" if "drop" in ev else "delivered"
            t1 = int(end["tick"])
        else:
            outcome = "instant" if tx["kind"] in _INSTANT or tx["dst"] == "*" else "pending"
            t1 = int(tx["tick"])
        link = (ev["drop"].get("link") or "") if "drop" in ev else ""
        out.append(Arrow(mid, tx["kind"], tx["src"], tx["dst"], int(tx["tick"]), t1, outcome, link))
    out.sort(key=lambda a: (a.t0, a.msg_id))
    return out


def lifelines(subnets: Sequence[int], names: Iterable[str] = (), parent: bool = False) -> list[str]:
    """Lifeline names left to right: sensor, AP, actuator of each subnetwork, then the parent (when
    ``parent`` or named) and any other node in ``names`` (``*``, a broadcast, is not a node)."""
    out = [f"{role}{n}" for n in subnets for role in ("sensor", "ap", "act")]
    extra = [x for x in dict.fromkeys(names) if x and x != "*" and x not in out]
    if parent or "parent" in extra:
        out.append("parent")
    return out + [x for x in extra if x != "parent"]


# The time axis is drawn piecewise linear within each frame (its ticks give the true µs): the decision
# phase [0, UL_START_US), where the protocols' zero-time exchanges happen, gets as much height as the
# long processing gap between the slots.
_KNOTS_US = np.array([0, UL_START_US, UL_END_US, DL_START_US, DL_END_US, FRAME_US], float)
_KNOTS_DRAWN = np.array([0.0, 0.3, 0.45, 0.75, 0.9, 1.0])  # in frames of drawn height
_STAGGER = 0.015  # drawn height (frames) between messages or marks leaving one tick


def _drawn(t):
    """Time (µs) -> drawn position (frames); works on arrays."""
    t = np.asarray(t, float)
    f = np.floor(t / FRAME_US)
    return f + np.interp(t - f * FRAME_US, _KNOTS_US, _KNOTS_DRAWN)


def _time(d):
    """Drawn position (frames) -> time (µs), the inverse of :func:`_drawn`."""
    d = np.asarray(d, float)
    f = np.floor(d)
    return f * FRAME_US + np.interp(d - f, _KNOTS_DRAWN, _KNOTS_US)


def _staggered(t: float, k: int, n: int) -> float:
    """The time drawn for the k-th of n items at tick ``t``: spread downwards, within t's phase."""
    if k == 0:
        return float(t)
    r = t % FRAME_US
    nxt = t - r + _KNOTS_US[np.searchsorted(_KNOTS_US, r, side="right")]
    room = float(_drawn(nxt) - _drawn(t)) * 0.8
    return float(_time(_drawn(t) + k * min(_STAGGER, room / max(n, 1))))


def _clip(x0: float, y0: float, x1: float, y1: float, top: float, bottom: float) -> tuple[float, ...]:
    """The segment (x0, y0) -> (x1, y1) clipped to top <= y <= bottom (y is time)."""

    def at(y: float) -> float:
        return x0 if y1 == y0 else x0 + (x1 - x0) * (y - y0) / (y1 - y0)

    ya, yb = max(y0, top), min(y1, bottom)
    return at(ya), ya, at(yb), yb


def _axes(names: list[str], a: int, b: int, title: str):
    """The figure and its axes: lifelines, frame rules, slot bands, a piecewise-linear time axis."""
    top, bottom = a * FRAME_US, b * FRAME_US
    fig = Figure(figsize=(1.4 * len(names) + 2.0, min(2.0 + 7.0 * (b - a), 40.0)), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_yscale("function", functions=(_drawn, _time))
    ax.set_xlim(-0.6, len(names) - 0.4)
    ax.set_ylim(float(_time(_drawn(bottom) + 0.01)), float(_time(_drawn(top) - 0.01)))  # time downward
    ticks = [f * FRAME_US + int(k) for f in range(a, b) for k in _KNOTS_US[:-1]] + [bottom]
    ax.set_yticks(ticks, [str(t) for t in ticks], fontsize=7)
    ax.yaxis.set_minor_locator(NullLocator())
    ax.set_xticks(range(len(names)), names)
    ax.xaxis.tick_top()
    ax.set_ylabel("time (µs), not to scale within a frame")
    if title:
        ax.set_title(title)
    for i in range(len(names)):
        ax.axvline(i, color="0.6", linewidth=0.8, zorder=1)
    for f in range(a, b + 1):
        t = f * FRAME_US
        ax.axhline(t, color="black", linewidth=1.0, zorder=1)
        if f < b:
            ax.text(-0.55, t + 2, f"frame {f}", fontsize=7, va="top")
            for lo, hi, name in ((UL_START_US, UL_END_US, "UL"), (DL_START_US, DL_END_US, "DL")):
                ax.axhspan(t + lo, t + hi, color="tab:cyan" if name == "UL" else "tab:olive", alpha=0.12, zorder=0)
                ax.text(-0.55, t + lo + 2, f"{name} slot", fontsize=6, va="top", color="0.3")
    return fig, ax


def draw_chart(
    rows: Sequence[Mapping], subnets: Sequence[int], frames: tuple[int, int], title: str = "", parent: bool = False
) -> Figure:
    """The chart of ``rows`` (trace rows of one protocol and one lane) for frames [A, B): the
    messages with a row in those frames, and the sensing operations in them. ``parent``: draw the
    parent controller's lifeline even if no message names it."""
    a, b = frames
    top, bottom = a * FRAME_US, b * FRAME_US
    in_window = {int(r["msg_id"]) for r in rows if a <= r["frame"] < b and r["event"] in ("tx", "rx", "drop")}
    msgs = [m for m in arrows(rows) if m.msg_id in in_window]
    senses = [r for r in rows if r["event"] == "sense" and a <= r["frame"] < b]
    names = lifelines(subnets, [n for m in msgs for n in (m.src, m.dst)] + [r["src"] for r in senses], parent)
    x = {name: i for i, name in enumerate(names)}
    fig, ax = _axes(names, a, b, title)
    order = {id(r): n for n, r in enumerate(rows)}  # the trace's rows are in event order
    sent = {int(r["msg_id"]): order[id(r)] for r in rows if r["event"] == "tx"}
    items = sorted(
        [(m.t0, sent[m.msg_id], 0, i) for i, m in enumerate(msgs)]
        + [(int(r["tick"]), order[id(r)], 1, i) for i, r in enumerate(senses)]
    )
    n_at: dict[int, int] = {}
    for t, *_ in items:
        n_at[t] = n_at.get(t, 0) + 1
    seen: dict[int, int] = {}
    labelled: set[tuple[int, str, str, str]] = set()
    burst = Counter((m.t0, m.src, m.dst, m.kind) for m in msgs)
    for t, _, what, i in items:  # in the trace's order
        k = seen.get(t, 0)
        seen[t] = k + 1
        y_start = _staggered(t, k, n_at[t])
        if what == 1:
            r = senses[i]
            if r["src"] in x:
                ax.plot(
                    [x[r["src"]]], [y_start], marker="D", markersize=5, color="tab:purple", zorder=4, gid=f"sense-{i}"
                )
                ax.text(x[r["src"]] + 0.06, y_start, r["kind"], fontsize=6, color="tab:purple", va="center")
            continue
        m = msgs[i]
        xs = x[m.src]
        if m.dst in x:
            xd: float = x[m.dst]
        else:  # a broadcast ("*"): across the chart, away from its source
            xd = len(names) - 1 if xs < (len(names) - 1) / 2 else 0
        if m.outcome == "lost" and m.link and xd != xs:  # between two lifelines: near the link's end
            side = 1.0 if xd > xs else -1.0
            xd = xd - side / 2 if m.dst in m.link.split("-") else xs + side / 2
        if m.outcome == "instant":
            y_end = float(_time(_drawn(y_start) + _STAGGER))
        elif m.outcome == "pending":
            y_end = bottom
        else:
            if m.t1 > m.t0:  # a spread start stays in the first quarter of the arrow (it leaves before it arrives)
                y_start = min(y_start, float(_time(_drawn(m.t0) + 0.25 * (_drawn(m.t1) - _drawn(m.t0)))))
            y_end = max(_staggered(m.t1, min(k, n_at.get(m.t1, 1)), n_at.get(m.t1, 1)), y_start)
        x0, y0, x1, y1 = _clip(xs, y_start, xd, y_end, top, bottom)
        colour = _KIND_COLOUR.get(m.kind, "black")
        style = "-" if m.outcome in ("delivered", "lost") else "--"
        arrow = FancyArrowPatch(
            (x0, y0), (x1, y1), arrowstyle="-|>", mutation_scale=8, color=colour, linewidth=0.9, linestyle=style
        )
        arrow.set_gid(f"msg-{m.msg_id}")
        ax.add_patch(arrow)
        if m.outcome == "lost" and m.t1 <= bottom:
            ax.plot([x1], [y1], marker="x", markersize=9, color="red", mew=2, zorder=4, gid=f"lost-{m.msg_id}")
        key = (m.t0, m.src, m.dst, m.kind)
        if key not in labelled:  # one label for a burst of one kind between two nodes
            labelled.add(key)
            label = m.kind + (" (broadcast)" if m.dst == "*" else "") + (f" ×{burst[key]}" if burst[key] > 1 else "")
            ax.text((x0 + x1) / 2, (y0 + y1) / 2, label, fontsize=6, color=colour, ha="center", va="bottom")
    return fig


def write_chart(
    rows: Sequence[Mapping],
    path: str | Path,
    subnets: Sequence[int],
    frames: tuple[int, int],
    title: str = "",
    parent: bool = False,
) -> Path:
    """:func:`draw_chart` written to ``path`` (format from its suffix: .svg, .png, .pdf), atomically."""
    p = Path(path)
    fig = draw_chart(rows, subnets, frames, title, parent)
    with files.atomic_path(p) as tmp:
        fig.savefig(tmp, format=p.suffix.lstrip(".").lower() or "svg", dpi=120)
    return p
