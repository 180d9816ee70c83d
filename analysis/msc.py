"""The message sequence chart of a trace (SVG or PNG, matplotlib, no pyplot global state).

Time runs downward (µs), one lifeline per node (``sensor<n>``, ``ap<n>``, ``act<n>`` of each chosen
subnetwork, then ``parent`` and any other node a message names). Each message of the trace rows
(docs/MODEL.md §8: ``tx``, ``rx``, ``drop`` rows sharing a ``msg_id``) is one arrow from its source at
its ``tx`` tick to its destination at its ``rx`` tick, labelled with its kind; a lost one (``drop``)
ends in a cross (at the destination for a radio loss, half-way for a transport link's loss); a
message that is never resolved (GRANT, a reference signal) is drawn at its send tick; one still on
its way when the run ended runs to the chart's bottom. Sensing operations (``sense`` rows) are marks
on the AP's lifeline; frame boundaries are solid rules and the UL and DL slots shaded bands
(netsim/timing.py). In the SVG every arrow has the id ``msg-<msg_id>`` and every sensing mark
``sense-<i>``, so a reader (or a test) can find and count them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch

from netsim import files
from netsim.timing import DL_END_US, DL_START_US, FRAME_US, UL_END_US, UL_START_US

__all__ = ["Arrow", "arrows", "lifelines", "draw_chart", "write_chart"]

_INSTANT = {"GRANT", "REF_SIGNAL"}  # never resolved by the medium: drawn at their send tick
_INSTANT_DRAWN_US = 20  # an instant message is drawn this slanted (µs), off the rule it starts on
_KIND_COLOUR = {
    "UL_DATA": "tab:blue",
    "DL_CONTROL": "tab:green",
    "GRANT": "tab:gray",
    "REF_SIGNAL": "tab:purple",
    "CHANNEL_REPORT": "tab:orange",
    "ALLOCATION": "tab:red",
    "PARAMS": "tab:brown",
}


@dataclass
class Arrow:
    """One message: ``t0``/``t1`` µs (send, arrival or loss), ``outcome`` one of delivered, lost,
    instant, pending; ``on_link`` True when it was lost on a transport link (not on the air)."""

    msg_id: int
    kind: str
    src: str
    dst: str
    t0: int
    t1: int
    outcome: str
    on_link: bool = False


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
        on_link = "drop" in ev and bool(ev["drop"].get("link"))
        out.append(Arrow(mid, tx["kind"], tx["src"], tx["dst"], int(tx["tick"]), t1, outcome, on_link))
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


def _clip(x0: float, y0: float, x1: float, y1: float, top: float, bottom: float) -> tuple[float, ...]:
    """The segment (x0, y0) -> (x1, y1) clipped to top <= y <= bottom (y is time)."""

    def at(y: float) -> float:
        return x0 if y1 == y0 else x0 + (x1 - x0) * (y - y0) / (y1 - y0)

    ya, yb = max(y0, top), min(y1, bottom)
    return at(ya), ya, at(yb), yb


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
    fig = Figure(figsize=(1.4 * len(names) + 2.0, min(2.0 + 6.0 * (b - a), 40.0)), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_xlim(-0.6, len(names) - 0.4)
    ax.set_ylim(bottom + 10, top - 10)  # time downward
    ax.set_xticks(range(len(names)), names)
    ax.xaxis.tick_top()
    ax.set_ylabel("time (µs)")
    if title:
        ax.set_title(title)
    for i in range(len(names)):
        ax.axvline(i, color="0.6", linewidth=0.8, zorder=1)
    for f in range(a, b + 1):
        t = f * FRAME_US
        ax.axhline(t, color="black", linewidth=1.0, zorder=1)
        if f < b:
            ax.text(-0.55, t + 8, f"frame {f}", fontsize=7, va="top")
            for lo, hi, name in ((UL_START_US, UL_END_US, "UL"), (DL_START_US, DL_END_US, "DL")):
                ax.axhspan(t + lo, t + hi, color="tab:cyan" if name == "UL" else "tab:olive", alpha=0.12, zorder=0)
                ax.text(-0.55, t + lo + 4, f"{name} slot", fontsize=6, va="top", color="0.3")
    step = (bottom - top) / 400  # stagger of messages leaving one node at one tick (µs)
    seen: dict[tuple[int, str], int] = {}
    labelled: dict[tuple[int, str, str, str], int] = {}
    for m in msgs:
        k = seen.get((m.t0, m.src), 0)
        seen[(m.t0, m.src)] = k + 1
        xs = x[m.src]
        xd: float = x[m.dst] if m.dst in x else (xs + 1 if xs + 1 < len(names) else xs - 1)
        t1 = {"pending": bottom, "instant": m.t0 + _INSTANT_DRAWN_US}.get(m.outcome, m.t1)
        if m.outcome == "lost" and m.on_link:
            xd = (xs + xd) / 2
        x0, y0, x1, y1 = _clip(xs, m.t0 + k * step, xd, t1 + k * step, top, bottom)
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
        labelled[key] = labelled.get(key, 0) + 1
        if labelled[key] == 1:
            ax.text((x0 + x1) / 2, (y0 + y1) / 2, m.kind, fontsize=6, color=colour, ha="center", va="bottom")
    for i, r in enumerate(senses):
        if r["src"] in x:
            ax.plot(
                [x[r["src"]]], [r["tick"]], marker="D", markersize=5, color="tab:purple", zorder=4, gid=f"sense-{i}"
            )
            ax.text(x[r["src"]] + 0.06, r["tick"], r["kind"], fontsize=6, color="tab:purple", va="center")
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
