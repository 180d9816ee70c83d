"""CGC: centralised graph colouring (docs/MODEL.md §7.6).

Follows the centralised graph-colouring baseline common in the in-X subnetwork literature: the
parent builds an interference graph from the reported gains, colours it, and gives each colour a
sub-band. Signalling and sensing are SISA's report cycle (``netsim.protocols.reports``): per period
N L (N - 1) CHANNEL_SENSE operations and L N^2 + N messages.

From the held gains g (R, N_rx, N_tx, L), per lane:

1. weights: the interference-to-signal ratio w[n, m] = mean_l g[n, m, l] / g[n, n, l] that
   transmitter m causes at receiver n, and the mutual ratio s[n, m] = w[n, m] + w[m, n];
2. graph (networkx, nodes 0..N-1): ``graph: threshold`` joins n and m where 10 log10 s[n, m] exceeds
   ``isr_threshold_db``; ``graph: knn`` joins n to its ``k`` strongest interferers (largest w[n, m]) and
   keeps the union of those edges;
3. colouring: ``networkx.greedy_color(graph, strategy)`` (``DSATUR`` is networkx's
   ``saturation_largest_first``);
4. merging: while there are more colour classes than L, the two classes a < b with the smallest
   total mutual ratio between them, sum_{n in a, m in b} s[n, m] (ties: the lowest (a, b)), become
   one (its label a): the weakest conflicts are the ones given up;
5. sub-bands: the classes get distinct sub-bands minimising the total in-class ISR on the sub-band
   each gets, sum_{n < m in class} (g[n, m, l] / g[n, n, l] + g[m, n, l] / g[m, m, l])
   (``scipy.optimize.linear_sum_assignment``); P_max on that one sub-band.

So whenever the graph needs at most L colours (and the strategy finds such a colouring) no edge joins
two subnetworks on one sub-band.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal

import networkx as nx
import numpy as np
from pydantic import Field
from scipy.optimize import linear_sum_assignment

from netsim.protocols.base import PROTOCOLS
from netsim.protocols.report_cycle import ReportParams
from netsim.protocols.reports import ReportingProtocol
from netsim.protocols.sisa import isr_weights

if TYPE_CHECKING:
    from netsim.engine.context import Setting

STRATEGIES = {
    "largest_first": "largest_first",
    "smallest_last": "smallest_last",
    "independent_set": "independent_set",
    "connected_sequential_bfs": "connected_sequential_bfs",
    "connected_sequential_dfs": "connected_sequential_dfs",
    "saturation_largest_first": "saturation_largest_first",
    "DSATUR": "saturation_largest_first",
}


class CgcParams(ReportParams):
    """Section ``protocol.cgc`` (docs/MODEL.md §7.6)."""

    period_frames: int = Field(10, gt=0, description="allocation period", json_schema_extra={"unit": "frames"})
    graph: Literal["threshold", "knn"] = Field(
        "threshold", description="interference graph: mutual ISR above isr_threshold_db, or each AP's k strongest"
    )
    isr_threshold_db: float = Field(
        -10.0, description="edge where the mutual ISR exceeds this (graph: threshold)", json_schema_extra={"unit": "dB"}
    )
    k: int = Field(2, gt=0, description="strongest interferers each AP keeps (graph: knn)")
    strategy: Literal[
        "largest_first",
        "smallest_last",
        "independent_set",
        "connected_sequential_bfs",
        "connected_sequential_dfs",
        "saturation_largest_first",
        "DSATUR",
    ] = Field("largest_first", description="networkx greedy_color strategy (DSATUR: saturation_largest_first)")

    def period(self) -> int:
        return self.period_frames


def interference_graph(G: np.ndarray, graph: str, isr_threshold_db: float, k: int) -> tuple[nx.Graph, np.ndarray]:
    """One lane's graph from gains G (N_rx, N_tx, L) linear, and its mutual ratios s (N, N)."""
    N = G.shape[0]
    own = np.diagonal(G, axis1=0, axis2=1).T  # (N, L)
    w = (G / own[:, None, :]).mean(axis=2)  # w[n, m]: m's interference at n over n's signal
    np.fill_diagonal(w, 0.0)
    s = w + w.T
    g = nx.Graph()
    g.add_nodes_from(range(N))
    if graph == "threshold":
        with np.errstate(divide="ignore"):
            strong = 10 * np.log10(s) > isr_threshold_db
        g.add_edges_from((int(n), int(m)) for n, m in zip(*np.nonzero(np.triu(strong, 1))))
    elif graph == "knn":
        order = np.argsort(-w, axis=1, kind="stable")  # strongest first; n itself (w = 0) last
        for n in range(N):
            g.add_edges_from((n, int(m)) for m in order[n, : min(k, N - 1)])
    else:
        raise ValueError(f"unknown CGC graph {graph!r}")
    return g, s


def merge_classes(colour: np.ndarray, s: np.ndarray, L: int) -> np.ndarray:
    """(N,) class labels 0..C-1 (C <= L) from colours (N,): merge the weakest pair while C > L."""
    labels = np.unique(colour, return_inverse=True)[1]
    while labels.max() + 1 > L:
        C = labels.max() + 1
        A = (labels[:, None] == np.arange(C)).astype(float)  # (N, C)
        between = A.T @ s @ A  # (C, C) total mutual ratio between classes
        between[np.tril_indices(C)] = np.inf
        a, b = np.unravel_index(np.argmin(between), between.shape)  # first minimum: lowest (a, b)
        labels = np.where(labels == b, a, labels)
        labels = np.unique(labels, return_inverse=True)[1]
    return labels


def classes_to_subbands(labels: np.ndarray, G: np.ndarray) -> np.ndarray:
    """(N,) sub-bands: distinct per class, minimising the in-class ISR summed over the classes."""
    S = isr_weights(G[None], "victim")[0]  # (N, N, L), zero diagonal
    C = labels.max() + 1
    A = (labels[:, None] == np.arange(C)).astype(float)  # (N, C)
    cost = 0.5 * np.einsum("nml,nc,mc->cl", S, A, A)  # (C, L)
    rows, cols = linear_sum_assignment(cost)
    band = np.empty(C, np.intp)
    band[rows] = cols
    return band[labels]


def colour_subbands(G: np.ndarray, graph: str, isr_threshold_db: float, k: int, strategy: str) -> np.ndarray:
    """CGC for all lanes: gains G (R, N_rx, N_tx, L) -> sub-bands (R, N) int."""
    R, N, _, L = G.shape
    out = np.empty((R, N), np.intp)
    for r in range(R):  # graph colouring is sequential per graph
        g, s = interference_graph(G[r], graph, isr_threshold_db, k)
        col = nx.greedy_color(g, strategy=STRATEGIES[strategy])
        colour = np.array([col[n] for n in range(N)])
        out[r] = classes_to_subbands(merge_classes(colour, s, L), G[r])
    return out


@PROTOCOLS.register("cgc")
class Cgc(ReportingProtocol[CgcParams]):
    """CGC: every ``period_frames`` frames the parent colours the interference graph; P_max, one sub-band."""

    max_devices = 64  # the AP's sensing aggregates its pairs (docs/MODEL.md §2.1)

    display_name = "CGC"
    short_name = "CGC"
    colour = "tab:olive"
    section = "cgc"
    Params = CgcParams
    memory_per_element = 12  # its gain copies (netsim.scenario.memory)

    def __init__(self, setting: Setting, lane_params: Mapping[str, Any] | None = None):
        super().__init__(setting, lane_params)
        self.period = self.params.period_frames

    def assign(self, G: np.ndarray, lanes: np.ndarray, k: np.ndarray, p_max_w: float) -> tuple[np.ndarray, np.ndarray]:
        c = self.params
        band = colour_subbands(G, c.graph, c.isr_threshold_db, c.k, c.strategy)
        L = G.shape[3]
        return band[:, :, None] == np.arange(L), np.full(band.shape, p_max_w)
