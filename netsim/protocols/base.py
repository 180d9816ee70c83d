"""The protocol interface.

A protocol is a class registered by name (``@PROTOCOLS.register("name")``), in one file: it declares
its names, its parameter section, its period, whether it coordinates and the paper's cost formula,
and nothing else in netsim needs editing (docs/MODEL.md §7). Registration order is the default order
of a scenario's ``protocols``.

The engine calls, for AP n in all R lanes at once: ``decide(ctx)`` at the start of every frame (a
plain function, or a generator that may wait on events, e.g. another subnetwork's reference signal),
then ``after_ul(ctx)`` after the UL slot. A centralised protocol also provides ``parent(pctx)``, the
generator body of the parent-controller process. A protocol sees only its contexts, never the medium
or the world (``netsim.engine.context``; arrays have the leading lane axis R):

A protocol is built from a :class:`netsim.engine.context.Setting` (``Protocol(setting, lane_params)``;
``Protocol(scenario)`` reduces the scenario to its setting at once): ``self.params`` is its own resolved
section (the one place its parameters are read, also ``ctx.params``), ``self.setting`` the run's sizes
(``N``, ``L``, ``K``, ``frames``), ``p_max_w``, ``noise_per_block_w`` and which transport carries each
kind (``setting.deployed(kind, ...)``). It never holds the scenario.

Both contexts: ``frame`` (int, from 0), ``frames`` (per episode), ``R``, ``N``, ``L``, ``K``,
``p_max_w`` (W), ``noise_per_block_w`` (W), ``params`` (the protocol's own section), ``inbox`` (received
messages), ``take(kind) -> list[Message]`` (removes them), ``all_lanes`` ((R,) bool, read-only). A signalling message
arrives in some lanes only (its transport may lose it, or bring it in another frame in other lanes):
read it only where :func:`received` (its ``delivered`` mask) is set.

``APContext`` (AP ``n``): ``allocate(power_w (R,) W, subbands (R, L) bool)`` this frame's
allocation (zero power or no sub-band: no transmission); ``power_w``, ``subbands``, ``active`` the
current one; ``state`` (dict, the protocol's per-AP memory); ``estimated_cost(mode) -> (R,)`` χ̂
("true", "predicted", "predicted_ack", "received"); with ACKs on, ``last_ack() -> (R,) bool`` and
``held_force() -> (R,) N`` (pair 0's with M > 1 pairs; every pair's: ``last_acks() -> (R, M) bool``,
``held_forces() -> (R, M) N``); ``sense_rssi() -> (R, L) W`` (L sensing operations, after the UL
slot); ``sense_links(db_mean=False) -> (R, N, L)`` linear UL gains into this AP (L (N - 1)
operations); ``sense_received() -> (R, N, L) W`` received from every other UL device in the last UL
slot (L (N - 1) operations); ``sense_references(wideband=False) -> (R, L) W``; ``send_reference(subbands (R, L),
power_w (R,))``; ``reference_heard(m) -> event``; ``report(kind, payload, lanes=None)`` to the
parent over the backhaul; ``draws(key) -> array`` from :meth:`Protocol.setup`.

``ParentContext``: ``send(kind, n, payload, lanes=None)`` to AP n over the backhaul;
``wait_frame() -> event`` (the next frame's start).
"""

from __future__ import annotations

from collections.abc import Generator, Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar, cast

import numpy as np

from netsim.core.registry import Registry
from netsim.core.schema import Section
from netsim.engine.context import Setting

if TYPE_CHECKING:
    from netsim.engine.context import APContext, DeviceContext, ParentContext
    from netsim.engine.message import Message
    from netsim.scenario.config import Scenario

PROTOCOLS = Registry(
    "protocol",
    builtins=(  # their order is the default order of a scenario's ``protocols``
        "netsim.protocols.baseline",  # ideal, fp, random
        "netsim.protocols.seq_greedy",
        "netsim.protocols.sisa",  # sisa, sisa_pc
        "netsim.protocols.cadic",  # cadic, cadic_m
        "netsim.protocols.cgc",  # the baselines outside the paper
        "netsim.protocols.greedy",
        "netsim.protocols.nnca",
        "netsim.protocols.wmmse",
        "netsim.protocols.cadic_dchi",  # the deployable CADIC arms (issue #22)
        "netsim.protocols.pair_guard",
    ),
)


class ProtocolParams(Section):
    """Base of a protocol's parameter section (``protocol.<section>`` of the scenario)."""

    def period(self) -> int:
        """Allocation period in frames (1: the protocol decides every frame)."""
        return 1

    def check_scenario(self, scenario: Scenario, where: str) -> None:
        """Cross-section checks against the whole scenario; raise ``netsim.core.schema.field_error``
        naming ``where`` + the field. Default: none."""

    @classmethod
    def search_space(cls, scenario: Scenario) -> tuple:
        """The fields ``netsim tune --protocol`` searches under ``scenario``: a tuple of
        :class:`netsim.protocols.space.Dim` in sampling order (docs/TUNING.md). Default: none (not tunable)."""
        return ()


P = TypeVar("P", bound=ProtocolParams | None)


class Protocol(Generic[P]):
    """Base class of every protocol. Class attributes (override them):

    name: the registry name ("cadic"), set by ``@PROTOCOLS.register("cadic")``. display_name: the
    paper's figure name ("CADIC (Proposed)").
    short_name: the short label of crowded axes ("CADIC"). section: the scenario section under
    ``protocol.`` the protocol reads (None: no parameters); protocols may share one (cadic and cadic_m
    read ``protocol.cadic``). Params: its pydantic model (a :class:`ProtocolParams`). coordinates:
    whether subnetworks coordinate (sense, signal or get allocations) rather than transmit blindly.
    colour: plot colour (None: automatic). perfect_channel: every transmission succeeds (Ideal).
    centralised: runs a parent-controller process. needs_prediction: the APs keep a model-based
    prediction of their plant's state. needs_ack: the actuators acknowledge each DL (as ``radio.ack``).
    lane_param_shapes: names of the parameters that may be given per lane (see ``__init__``) -> their
    shape, in "R" and "L-1". stream_name: the name its random streams are drawn under (None: ``name``);
    a variant of another protocol that names it draws what that protocol draws, so the two differ only
    in their parameters. device_decides: the sensor makes its own UL decision (:meth:`device_decide`,
    through a ``DeviceContext``); ul_extra_bytes: what it adds to every UL packet. max_devices: the
    most sensor-actuator pairs per subnetwork (``deployment.devices_per_subnet``) it runs with.
    """

    name: ClassVar[str] = ""
    display_name: ClassVar[str] = ""
    short_name: ClassVar[str] = ""
    section: ClassVar[str | None] = None
    Params: ClassVar[type[ProtocolParams] | None] = None
    coordinates: ClassVar[bool] = True
    colour: ClassVar[str | None] = None
    perfect_channel: ClassVar[bool] = False
    centralised: ClassVar[bool] = False
    needs_prediction: bool = False
    needs_ack: bool = False
    lane_param_shapes: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    in_paper: ClassVar[bool] = False
    stream_name: ClassVar[str | None] = None
    device_decides: ClassVar[bool] = False
    ul_extra_bytes: int = 0
    memory_per_element: ClassVar[float] = 0.5
    max_devices: ClassVar[int] = 1

    def __init__(self, setting: Setting | Scenario, lane_params: Mapping[str, Any] | None = None):
        """``setting``: what the protocol knows of its run (a Scenario is reduced to
        ``Setting.of(type(self), scenario)`` here and not kept). ``lane_params``: per-lane values of
        some of the protocol's parameters (names in the class's ``lane_param_shapes``, each an array
        with the leading lane axis R of the run, e.g. k0 (R,), thresholds (R, L-1)), kept in
        ``self.lane_values``; they replace the section's values where the protocol reads them. Shapes
        are checked here, R against the run's lanes in :meth:`setup`."""
        if not isinstance(setting, Setting):
            setting = Setting.of(type(self), setting)
        self.setting = setting
        self.params: P = cast(P, setting.params)
        self.lane_values = self._check_lane_params(lane_params or {})

    # ---- declared facts -----------------------------------------------------------------------
    @classmethod
    def resolved_params(cls, scenario: Scenario) -> ProtocolParams | None:
        """The protocol's validated section of ``scenario`` (None without parameters)."""
        if cls.section is None:
            return None
        return cast(ProtocolParams, scenario.protocol.section(cls.section))  # validated by cls.Params

    @classmethod
    def period_frames(cls, scenario: Scenario) -> int:
        """Allocation period in frames under ``scenario`` (1 for per-frame protocols)."""
        params = cls.resolved_params(scenario)
        return 1 if params is None else params.period()

    @staticmethod
    def paper_cost(n: int, L: int) -> tuple[float, float]:
        """The paper's execution complexity per allocation period (Paper: Execution Complexity
        Analysis): (sensing operations per subnetwork, signalling messages), for N = n subnetworks
        and L sub-bands. Default: (0, 0), no coordination."""
        return (0, 0)

    # ---- per-lane parameters ------------------------------------------------------------------
    def _check_lane_params(self, given: Mapping[str, Any]) -> dict[str, np.ndarray]:
        unknown = sorted(set(given) - set(self.lane_param_shapes))
        if unknown:
            known = ", ".join(self.lane_param_shapes) or "none"
            raise ValueError(f"{self.name}: no per-lane parameter {unknown[0]!r} (known: {known})")
        L = self.setting.L
        out: dict[str, np.ndarray] = {}
        lanes: int | None = None
        for key, value in given.items():
            arr = np.asarray(value, float)
            want = tuple(L - 1 if d == "L-1" else None for d in self.lane_param_shapes[key])  # None: R
            if arr.ndim != len(want) or any(w is not None and s != w for s, w in zip(arr.shape, want)):
                shape = ", ".join(self.lane_param_shapes[key])
                raise ValueError(f"{self.name}: lane parameter {key!r} has shape {arr.shape}, expected ({shape},)")
            if lanes is not None and arr.shape[0] != lanes:
                raise ValueError(f"{self.name}: lane parameter {key!r} has {arr.shape[0]} lanes, others {lanes}")
            lanes = arr.shape[0]
            out[key] = arr
        return out

    def _check_lanes(self, R: int) -> None:
        for key, arr in self.lane_values.items():
            if arr.shape[0] != R:
                raise ValueError(f"{self.name}: lane parameter {key!r} has {arr.shape[0]} lanes, the run has {R}")

    # ---- the engine's calls -------------------------------------------------------------------
    def setup(
        self, rngs: list[np.random.Generator], R: int, N: int, L: int, frames: int
    ) -> dict[str, np.ndarray] | None:
        """Draw the protocol's own randomness up front (one generator per lane, ``rngs[r]``); returns
        named arrays (leading axis R) that the APs read through ``ctx.draws(name)``. Subclasses that
        override it call ``self._check_lanes(R)`` when they take per-lane parameters."""
        self._check_lanes(R)
        return None

    def decide(self, ctx: APContext) -> Generator | None:
        """This frame's allocation for AP ctx.n (call ``ctx.allocate(power (R,) W, subbands (R, L)
        bool)``); default: keep the last one. May be a generator that yields events."""
        return None

    def after_ul(self, ctx: APContext) -> None:
        """After the UL slot: sensing results of the slot are available."""

    def parent(self, pctx: ParentContext) -> Generator | None:
        """Generator body of the parent-controller process (centralised protocols only)."""
        return None

    def device_decide(self, dctx: DeviceContext) -> None:
        """At the UL slot's start, for sensor dctx.n in all lanes (only with ``device_decides``): the
        device's own UL decision (``dctx.allocate``; default: the GRANT's) and what it puts in its
        packet (``dctx.put_in_packet``, ``ul_extra_bytes`` long)."""


def received(msg: Message) -> np.ndarray:
    """(R,) bool: the lanes in which ``msg`` was delivered this time (its ``delivered`` mask, within its
    ``lanes``; a message not yet resolved counts as delivered where it exists)."""
    if msg.delivered is None:
        return msg.lanes
    if msg.delivered is msg.lanes:
        return msg.lanes
    return msg.delivered & msg.lanes


def one_hot(index: np.ndarray, L: int) -> np.ndarray:
    """(R,) sub-band indices -> (R, L) bool masks."""
    return np.arange(L)[None, :] == np.asarray(index)[:, None]


def register_variants(base: type[Protocol], variants: Mapping[str, tuple[str, str, str]]) -> list[str]:
    """Register ``base`` under each name of ``variants`` (name -> (display name, short label, colour))
    with its own section ``protocol.<name>`` (of ``base``'s Params) and ``base``'s random streams, so
    that one run compares parameter sets of one protocol on the same worlds
    (netsim/protocols/variants/cadic_variants.py,
    netsim/protocols/variants/verdict_arms.py); an earlier registration of a name (the same file imported as a module
    and loaded as a plugin) is replaced. Returns the names."""
    for name, (display, short, colour) in variants.items():
        if name in PROTOCOLS:
            PROTOCOLS.unregister(name)
        attrs = {
            "name": name,
            "display_name": display,
            "short_name": short,
            "colour": colour,
            "section": name,
            "Params": base.Params,
            "in_paper": False,
            "stream_name": base.stream_name or base.name,
            "__doc__": f"{base.display_name} under section protocol.{name}.",
        }
        PROTOCOLS.register(name)(type(f"{base.__name__}_{name}", (base,), attrs))
    return list(variants)
