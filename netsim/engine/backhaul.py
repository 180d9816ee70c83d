"""The ``backhaul`` signalling transport: the parent network as a networkx graph (docs/MODEL.md §8).

Nodes "parent", "ap0" .. "ap{N-1}" (and switches "sw0", ... for ``tree``); every link has a latency
(µs), a capacity per frame and direction (bits, default unlimited) and a loss probability per message.
A message follows the shortest path by latency (ties: fewest hops) and is computed eagerly when it
is posted, hop by hop, in posting order: on each link it takes its bits from the link's budget of
the frame it reaches it in, waiting FIFO (posting order) for the budgets of the following frames
when that is used up (it leaves the link when its last bit is served, at a frame start); it then
crosses the link's latency and is lost with the link's probability (one uniform per lane and lossy
link from the lane's "transport" stream). It is delivered at the first frame start at or after its
arrival, but never in the frame it was sent in (zero latency: the next frame, as ``ideal``).
"""

from __future__ import annotations

from collections import defaultdict
from typing import TYPE_CHECKING, Literal

import networkx as nx
import numpy as np
from pydantic import Field, model_validator

from netsim.core.schema import Section, field_error
from netsim.engine.clock import FRAME_US
from netsim.engine.message import Kind, Message
from netsim.engine.transport import TRANSPORTS, LaneUniforms, Transport, TransportParams, delivery_frame

if TYPE_CHECKING:
    from netsim.engine.host import TransportHost


class EdgeParams(Section):
    """One link of ``signalling.backhaul.edges``; an absent attribute takes the section's value."""

    a: str = Field(description="one end (parent, ap<n> or any switch name)")
    b: str = Field(description="the other end")
    latency_us: int | None = Field(None, ge=0, description="latency of the link", json_schema_extra={"unit": "us"})
    capacity_bits_per_frame: int | None = Field(
        None, gt=0, description="bits per frame and direction (None: the section's)", json_schema_extra={"unit": "bit"}
    )
    loss: float | None = Field(None, ge=0, lt=1, description="probability that a message is lost on the link")


class BackhaulParams(TransportParams):
    topology: Literal["star", "line", "ring", "tree", "edges"] = Field(
        "star",
        description="star: parent-ap<n>; line: parent-ap0-ap1-...; ring: the line closed back to the parent; "
        "tree: parent-sw<j>-ap<n> with `fanout` APs per switch; edges: the list `edges`",
    )
    latency_us: int = Field(0, ge=0, description="latency of every link", json_schema_extra={"unit": "us"})
    capacity_bits_per_frame: int | None = Field(
        None, gt=0, description="bits per frame and direction of every link (None: unlimited)",
        json_schema_extra={"unit": "bit"},
    )  # fmt: skip
    loss: float = Field(0.0, ge=0, lt=1, description="probability that a message is lost on a link")
    fanout: int = Field(4, ge=1, description="APs per switch of the tree topology")
    edges: tuple[EdgeParams, ...] = Field((), description="the links of topology `edges`: {a, b, latency_us, ...}")

    @model_validator(mode="after")
    def _edges_iff_topology(self) -> BackhaulParams:
        if self.topology == "edges" and not self.edges:
            raise field_error("edges", "topology `edges` needs a non-empty list of links")
        if self.topology != "edges" and self.edges:
            raise field_error("edges", f"given, but topology is {self.topology!r} (use topology: edges)")
        return self

    def check_scenario(self, scenario, where: str) -> None:
        """The ``edges`` list against the deployment's N APs, in O(len(edges)) (star, line, ring and tree
        connect every AP by construction: nothing to build, so validation stays O(1) in N)."""
        if self.topology == "edges":
            n = scenario.deployment.n_subnets
            _check_connected(_edge_graph(self, n, f"{where}.edges"), n, f"{where}.edges")


def _node_error(name: str, n: int) -> str | None:
    """Why ``name`` is not a node of a parent network of ``n`` APs (None: it is parent, ap<i> or a switch)."""
    if name == "parent":
        return None
    lower = name.lower()
    if lower.startswith("ap") and lower[2:].isdigit():
        i = int(lower[2:])
        if i >= n:
            return f"{name} is not an AP of the deployment (ap0 .. ap{n - 1})"
        return None if name == f"ap{i}" else f"{name!r} is not a node name (write ap{i})"
    if lower == "parent":
        return f"{name!r} is not a node name (write parent)"
    return None


def _edge_graph(p: BackhaulParams, n: int, where: str, g: nx.Graph | None = None) -> nx.Graph:
    """``g`` (default a new graph) with the links of ``p.edges``; a field error naming ``where`` for an
    unknown node, a self-loop or a switch (a name other than parent and ap<i>) on one link only."""
    g = nx.Graph() if g is None else g
    for e in p.edges:
        for end in (e.a, e.b):
            why = _node_error(end, n)
            if why:
                raise field_error(where, why)
        if e.a == e.b:
            raise field_error(where, f"link {e.a}-{e.b} joins a node to itself")
        g.add_edge(
            e.a,
            e.b,
            latency_us=p.latency_us if e.latency_us is None else e.latency_us,
            capacity=p.capacity_bits_per_frame if e.capacity_bits_per_frame is None else e.capacity_bits_per_frame,
            loss=p.loss if e.loss is None else e.loss,
        )
    for node, degree in g.degree:
        if degree == 1 and node != "parent" and not _is_ap(node):
            raise field_error(
                where, f"{node} is on one link only, a dead end no message crosses (a misspelt node name?)"
            )
    return g


def _is_ap(name: str) -> bool:
    return name.startswith("ap") and name[2:].isdigit()


def _check_connected(g: nx.Graph, n: int, where: str) -> None:
    """A field error naming ``where`` and the first AP of ap0 .. ap{n-1} not connected to the parent
    (O(nodes of g): the APs beyond g's nodes are not connected)."""
    reach = nx.node_connected_component(g, "parent") if "parent" in g else set()
    aps_in = sum(1 for node in reach if _is_ap(node))
    if aps_in == n:
        return
    missing = next(i for i in range(n) if f"ap{i}" not in reach)  # at most aps_in + 1 steps
    raise field_error(where, f"ap{missing} is not connected to the parent")


def graph(p: BackhaulParams, n: int, where: str = "signalling.backhaul") -> nx.Graph:
    """The parent network of ``n`` APs: edges with ``latency_us``, ``capacity`` (int or None), ``loss``.
    Raises a field error when an AP is not connected to the parent."""
    g = nx.Graph()
    g.add_nodes_from(["parent", *(f"ap{i}" for i in range(n))])
    if p.topology == "edges":
        _edge_graph(p, n, f"{where}.edges", g)
        _check_connected(g, n, f"{where}.edges")
        return g
    aps = [f"ap{i}" for i in range(n)]
    if p.topology == "star":
        pairs = [("parent", a) for a in aps]
    elif p.topology in ("line", "ring"):
        chain = ["parent", *aps]
        pairs = list(zip(chain, chain[1:]))
        if p.topology == "ring" and n > 1:
            pairs.append((aps[-1], "parent"))
    else:  # tree
        pairs = [("parent", f"sw{j}") for j in range(-(-n // p.fanout))]
        pairs += [(f"sw{i // p.fanout}", a) for i, a in enumerate(aps)]
    for a, b in pairs:
        g.add_edge(a, b, latency_us=p.latency_us, capacity=p.capacity_bits_per_frame, loss=p.loss)
    return g


def paths(g: nx.Graph, n: int) -> list[list[str]]:
    """For every AP, its shortest path to the parent by latency (ties: fewest hops), as node names."""
    hop = 1e-6  # a tie-breaker far below 1 µs
    dist = nx.single_source_dijkstra_path(g, "parent", weight=lambda u, v, d: d["latency_us"] + hop)
    return [list(reversed(dist[f"ap{i}"])) for i in range(n)]


class Link:
    """One direction of a link and its per-lane capacity budget: the frame whose budget is being
    used and the bits left in it, per lane. While every lane has carried the same messages the
    budget is one (frame, left) pair of ints for all lanes (``uniform``); else (R,) arrays."""

    def __init__(self, name: str, latency_us: int, capacity: int | None, loss: float, R: int):
        self.name, self.latency_us, self.capacity, self.loss, self.R = name, latency_us, capacity, loss, R
        self.uniform = True
        self.u_frame, self.u_left = -1, 0
        self.frame = np.empty(0, np.int64)  # (R,) once not uniform
        self.left = np.empty(0, np.int64)

    def serve_uniform(self, t: int, bits: int) -> int:
        """µs at which a message of ``bits`` entering at ``t`` µs in every lane has left the link."""
        cap = int(self.capacity or 0)
        fa = t // FRAME_US
        if fa > self.u_frame:
            self.u_frame, self.u_left = fa, cap
        k = -(-max(bits - self.u_left, 0) // cap)  # further frames whose budgets it needs
        self.u_frame += k
        self.u_left += k * cap - bits
        return max(t, self.u_frame * FRAME_US)

    def serve(self, t: np.ndarray, bits: int, lanes: np.ndarray) -> np.ndarray:
        """(R,) µs at which a message of ``bits`` entering at ``t`` (R,) µs has left the link, in
        ``lanes`` (R,) bool (the budgets of the other lanes are untouched)."""
        if self.uniform:
            self.frame = np.full(self.R, self.u_frame, np.int64)
            self.left = np.full(self.R, self.u_left, np.int64)
            self.uniform = False
        cap = int(self.capacity or 0)
        fa = t // FRAME_US
        fresh = lanes & (fa > self.frame)
        self.frame[fresh] = fa[fresh]
        self.left[fresh] = cap
        short = np.maximum(bits - self.left, 0)
        k = -(-short // cap)  # further frames whose budgets it needs
        frame = np.where(lanes, self.frame + k, self.frame)
        left = np.where(lanes, self.left + k * cap - bits, self.left)
        self.frame, self.left = frame, left
        return np.where(lanes, np.maximum(t, frame * FRAME_US), t)


@TRANSPORTS.register("backhaul")
class Backhaul(Transport):
    """The wired parent network (module docstring)."""

    Params = BackhaulParams

    def __init__(self, host: TransportHost, params: BackhaulParams, kinds: frozenset[Kind]):
        super().__init__(host, params, kinds)
        R, N = host.R, host.N
        g = graph(params, N)
        self.routes: dict[str, list[list[Link]]] = {"up": [], "down": []}
        links: dict[tuple[str, str], Link] = {}

        def link(u: str, v: str) -> Link:
            if (u, v) not in links:
                d = g.edges[u, v]
                links[u, v] = Link(f"{u}-{v}", int(d["latency_us"]), d["capacity"], float(d["loss"]), R)
            return links[u, v]

        for path in paths(g, N):
            self.routes["up"].append([link(u, v) for u, v in zip(path, path[1:])])
            down = list(reversed(path))
            self.routes["down"].append([link(u, v) for u, v in zip(down, down[1:])])
        # a route without capacity limits or loss is a fixed latency: one scalar per route
        self.fixed = {
            d: [sum(lk.latency_us for lk in r) if all(lk.capacity is None and lk.loss == 0 for lk in r) else None
                for r in routes]
            for d, routes in self.routes.items()
        }  # fmt: skip
        self.draws = LaneUniforms(host.seed, host.episodes, f"{host.label}:{self.name}")
        self._due: dict[int, list[Message]] = defaultdict(list)

    def post(self, msg: Message, now_us: int) -> None:
        d = "up" if msg.dst == "parent" else "down"
        trace, sent_frame = self.host.trace, self.host.frame
        fixed = self.fixed[d][msg.subnet]
        if fixed is not None:
            if trace.recording:
                tick = now_us
                for lk in self.routes[d][msg.subnet]:
                    tick += lk.latency_us
                    trace.hop(msg, msg.lanes, lk.name, tick)
            msg.delivered = msg.lanes
            self._due[max(sent_frame + 1, -(-(now_us + fixed) // FRAME_US))].append(msg)  # delivery_frame
            return
        # lockstep while the message exists in every lane, no lane lost it and no lane waited longer
        whole = msg.lanes is self.host.all_lanes or bool(msg.lanes.all())
        t: int | np.ndarray = now_us
        alive = msg.lanes
        for lk in self.routes[d][msg.subnet]:
            if lk.capacity is not None:
                if whole and lk.uniform and isinstance(t, int):
                    leave: int | np.ndarray = lk.serve_uniform(t, msg.bits)
                    waited = alive if leave > t else None
                else:
                    t_arr = np.broadcast_to(np.asarray(t, np.int64), alive.shape)
                    leave = lk.serve(t_arr, msg.bits, alive)
                    waited = alive & (leave > t_arr)
                if trace.recording and waited is not None:
                    trace.queued(msg, waited, lk.name, t)
                t = leave
            t = t + lk.latency_us
            if lk.loss > 0:
                lost = alive & (self.draws.draw(alive, every=whole) < lk.loss)
                if lost.any():
                    trace.lost(msg, lost, "loss", lk.name, tick=t)
                    alive = alive & ~lost
                    whole = False
            if trace.recording:
                trace.hop(msg, alive, lk.name, t)
        if isinstance(t, int) and alive is msg.lanes:
            msg.delivered = msg.lanes
            self._due[max(sent_frame + 1, -(-t // FRAME_US))].append(msg)  # delivery_frame, on ints
            return
        t = np.broadcast_to(np.asarray(t, np.int64), alive.shape)
        frame = delivery_frame(sent_frame, t)
        due = np.unique(frame[alive])
        if due.size == 1 and alive is msg.lanes:
            msg.delivered = msg.lanes
            self._due[int(due[0])].append(msg)
            return
        for f in due:
            copy = Message(
                msg.kind, msg.src, msg.dst, msg.subnet, msg.lanes, msg.payload, msg.bits,
                msg.subbands, msg.power_w, alive & (frame == f), None, msg.msg_id, msg.sent_us,
            )  # fmt: skip
            self._due[int(f)].append(copy)

    def deliver(self, frame: int) -> list[Message]:
        return self._due.pop(frame, [])
