"""The deployment map of one frame: the hall, each AP with its sensor and actuator, its sub-bands by
colour, and the interference graph (networkx), as a figure or an animation over frames.

Interference graph: subnetworks i and j are joined when the interference-to-signal ratio of either
onto the other exceeds a threshold, ISR[i, j] = g[i, j] / g[i, i] (``g`` rx-major: transmitter j
to receiver i, linear; the UL gains sensor j -> AP i averaged over sub-bands and blocks); the edge's
``isr_db`` is the larger of the two, and its drawn width grows with it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle, Wedge

from netsim.core import files

__all__ = ["MapFrame", "isr_db", "interference_graph", "draw_map", "write_map", "write_animation"]

_SUBBAND_COLOURS = [
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
]


@dataclass
class MapFrame:
    """One frame of one episode: ``ap`` (N, 2) m, ``sensor``, ``actuator`` (N, 2) m, or (N, M, 2) with M
    device pairs per subnetwork; ``gain`` (N, N) linear,
    rx-major; ``subbands`` (N, L) bool, the sub-bands each subnetwork used (a row of False: unknown
    or silent); ``frame`` its index."""

    ap: np.ndarray
    sensor: np.ndarray
    actuator: np.ndarray
    gain: np.ndarray
    subbands: np.ndarray
    frame: int = 0


def isr_db(gain: np.ndarray) -> np.ndarray:
    """(N, N) interference-to-signal ratio in dB, ISR[i, j] = g[i, j] / g[i, i] (-inf on the diagonal)."""
    g = np.asarray(gain, float)
    with np.errstate(divide="ignore"):
        out = 10 * np.log10(g / np.diagonal(g)[:, None])
    np.fill_diagonal(out, -np.inf)
    return out


def interference_graph(gain: np.ndarray, threshold_db: float) -> nx.Graph:
    """Nodes 0..N-1; an edge i-j where max(ISR[i, j], ISR[j, i]) > ``threshold_db``, with attributes
    ``isr_db`` (that maximum) and ``weight`` (its linear value)."""
    isr = isr_db(gain)
    n = isr.shape[0]
    g = nx.Graph()
    g.add_nodes_from(range(n))
    worst = np.maximum(isr, isr.T)
    for i, j in zip(*np.nonzero(np.triu(worst > threshold_db, k=1))):
        g.add_edge(int(i), int(j), isr_db=float(worst[i, j]), weight=float(10 ** (worst[i, j] / 10)))
    return g


def draw_map(
    ax, frame: MapFrame, threshold_db: float = -10.0, hall_m: float | None = None, protocol: str | None = None
) -> nx.Graph:
    """Draw ``frame`` on ``ax``; returns its interference graph. The graph's nodes are drawn at the
    APs (one collection, gid ``map-nodes``), its edges as one collection (gid ``map-edges``); each
    AP's sub-bands are the coloured sectors around it, its sensors (triangles) and actuators (squares)
    joined to it. The title names ``protocol`` (whose sub-bands are drawn) when given."""
    ap = np.asarray(frame.ap, float)
    n = ap.shape[0]
    graph = interference_graph(frame.gain, threshold_db)
    pos = {i: tuple(ap[i]) for i in range(n)}
    size = hall_m if hall_m else float(np.max(ap)) * 1.1 or 1.0
    if hall_m:
        ax.add_patch(Rectangle((0, 0), hall_m, hall_m, fill=False, edgecolor="0.3", linewidth=1.2))
    edges = list(graph.edges(data=True))
    if edges:
        isr = np.array([d["isr_db"] for _, _, d in edges])
        widths = 1.0 + 4.0 * (isr - threshold_db) / max(float(isr.max() - threshold_db), 1e-9)
        coll = nx.draw_networkx_edges(graph, pos, ax=ax, edgelist=[(u, v) for u, v, _ in edges], width=widths)
        coll.set_gid("map-edges")
        coll.set_color("tab:red")
        coll.set_alpha(0.6)
    nodes = nx.draw_networkx_nodes(graph, pos, ax=ax, node_size=160, node_color="white", edgecolors="black")
    nodes.set_gid("map-nodes")
    nodes.set_zorder(3)
    r = size / 45
    sub = np.asarray(frame.subbands, bool)
    for i in range(n):
        used = np.flatnonzero(sub[i]) if sub.ndim == 2 else np.zeros(0, int)
        for k, l in enumerate(used):
            span = 360 / len(used)
            colour = _SUBBAND_COLOURS[l % len(_SUBBAND_COLOURS)]
            ax.add_patch(Wedge(pos[i], r, 90 + k * span, 90 + (k + 1) * span, color=colour, zorder=4))
        for dev, marker in ((frame.sensor, "^"), (frame.actuator, "s")):
            d = np.asarray(dev, float)[i].reshape(-1, 2)  # (M, 2): the AP's devices
            for x, y in d:
                ax.plot([ap[i, 0], x], [ap[i, 1], y], color="0.5", linewidth=0.6, zorder=2)
            ax.plot(d[:, 0], d[:, 1], marker=marker, linestyle="", markersize=4, color="0.25", zorder=2)
        ax.annotate(str(i), pos[i], xytext=(6, 6), textcoords="offset points", fontsize=7, zorder=5)
    n_sub = sub.shape[1] if sub.ndim == 2 else 0
    for l in range(n_sub):
        ax.plot(
            [], [], marker="o", linestyle="", color=_SUBBAND_COLOURS[l % len(_SUBBAND_COLOURS)], label=f"sub-band {l}"
        )
    ax.plot([], [], marker="o", linestyle="", markerfacecolor="white", color="black", label="no tx this frame")
    ax.plot([], [], color="tab:red", label=f"ISR > {threshold_db:g} dB")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    ax.set_xlim(-0.02 * size, size * 1.02)
    ax.set_ylim(-0.02 * size, size * 1.02)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.tick_params(left=True, bottom=True, labelleft=True, labelbottom=True)
    title = f"frame {frame.frame}: {n} subnetworks, {graph.number_of_edges()} interference edges"
    if protocol:
        from netsim.analysis.protocol_info import display_name

        title = f"Sub-bands of {display_name(protocol)}, {title}"
    ax.set_title(title, fontsize=9)
    return graph


def _figure() -> tuple[Figure, Any]:
    fig = Figure(figsize=(6.4, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def write_map(
    path: str | Path,
    frame: MapFrame,
    threshold_db: float = -10.0,
    hall_m: float | None = None,
    protocol: str | None = None,
) -> Path:
    """:func:`draw_map` written to ``path`` (format from the suffix: .svg, .png, .pdf), atomically."""
    p = Path(path)
    fig, ax = _figure()
    draw_map(ax, frame, threshold_db, hall_m, protocol)
    with files.atomic_path(p) as tmp:
        fig.savefig(tmp, format=p.suffix.lstrip(".").lower() or "svg", dpi=120)
    return p


def write_animation(
    path: str | Path,
    frames: Sequence[MapFrame],
    threshold_db: float = -10.0,
    hall_m: float | None = None,
    fps=4,
    protocol: str | None = None,
    progress: bool = True,
) -> Path:
    """The maps of ``frames`` as an animation: a GIF (matplotlib's PillowWriter) for a .gif path,
    else a self-contained HTML player (``to_jshtml``); with ``progress`` a tqdm bar (stderr) over the
    frames drawn."""
    from matplotlib import animation
    from tqdm import tqdm

    p = Path(path)
    fig, ax = _figure()
    bar = tqdm(total=len(frames), unit="frame", desc=f"drawing {p.name}", disable=not progress, dynamic_ncols=True)
    drawn: set[int] = set()

    def show(k: int):
        ax.clear()
        draw_map(ax, frames[k], threshold_db, hall_m, protocol)
        if k not in drawn:  # matplotlib may draw the first frame more than once
            drawn.add(k)
            bar.update(1)
        return []

    anim = animation.FuncAnimation(fig, show, frames=len(frames), interval=1000 / fps, blit=False)
    try:
        with files.atomic_path(p) as tmp:
            if p.suffix.lower() == ".gif":
                gif = tmp.with_name(tmp.name + ".gif")  # Pillow picks the format from the suffix
                anim.save(str(gif), writer=animation.PillowWriter(fps=fps), dpi=80)
                os.replace(gif, tmp)
            else:
                tmp.write_text(anim.to_jshtml(fps=fps), encoding="utf-8")
    finally:
        bar.close()
    return p
