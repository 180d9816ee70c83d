"""The protocol contract: checks that a :class:`netsim.protocols.base.Protocol` class keeps the promises the
engine, the trace and the studies rely on (after PettingZoo's ``api_test`` and Optuna's sampler tests).

``check_protocol(cls)`` runs every check on a small scenario (2 lanes, 4 subnetworks, 12 frames; the
protocol's section at its defaults) and raises ``AssertionError`` naming the first broken promise;
``CHECKS`` holds them by name for a parametrised test::

    import pytest
    from netsim.testing import CHECKS, contract_scenario

    @pytest.mark.parametrize("check", CHECKS)
    def test_contract(check):
        CHECKS[check](MyProtocol, contract_scenario(MyProtocol))

The checks:

- ``registration``: registered under its ``name`` (the class itself), names and labels set,
  ``section`` and ``Params`` given together, ``paper_cost(n, L)`` two non-negative numbers.
- ``params``: ``Params()`` validates with its defaults and survives a dump and reload; every field
  has a description; a scenario naming the protocol builds.
- ``decisions``: ``decide`` returns None or a generator; after every frame each AP's allocation is
  power (R,) float64 W within [0, P_max] and sub-bands (R, L) bool (a device's too, with
  ``device_decides``).
- ``messages``: every signalling message and sensing operation it makes through the contexts is in
  the trace's counters, per lane and subnetwork, and the trace counts nothing more (a message posted
  past the contexts shows up here).
- ``determinism``: the same scenario and seed give the same numbers twice, and an episode gives the
  same numbers in a batch of two lanes as alone (no global random state, no coupling of lanes).
- ``memory``: ``memory_per_element`` is a finite number of bytes >= 0, and the memory estimate uses it.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np

from netsim.engine.context import APContext, ParentContext, Setting
from netsim.engine.message import DATA, SENSING, Kind
from netsim.engine.simulation import NetworkResult, Simulation
from netsim.protocols.base import PROTOCOLS, Protocol, ProtocolParams
from netsim.scenario import config, memory

SMALL = {"episodes": 2, "frames": 12, "deployment": {"n_subnets": 4}}


def contract_scenario(cls: type[Protocol], overrides: Mapping[str, Any] | None = None) -> config.Scenario:
    """The small scenario the checks run on: ``SMALL`` with only ``cls`` and dotted ``overrides``."""
    data = config.apply_overrides({**SMALL, "protocols": [cls.name]}, dict(overrides or {}))
    return config.build(data, f"contract of {cls.name}")


def _run(cls: type[Protocol], sc: config.Scenario, episodes: list[int], observers: tuple = ()) -> NetworkResult:
    proto = cls(Setting.of(cls, sc))
    sim = Simulation(sc, episodes, protocols=[], variants=[(cls.name, proto, sc)], observers=observers)
    return sim.run()[0]


# ---- the checks -------------------------------------------------------------------------------------
def check_registration(cls: type[Protocol], sc: config.Scenario) -> None:
    """Registered under its name, labelled, section and Params together, paper_cost well formed."""
    assert isinstance(cls, type) and issubclass(cls, Protocol), f"{cls!r} is not a Protocol class"
    assert cls.name, f"{cls.__name__}: no name"
    assert cls.name in PROTOCOLS, f"{cls.name}: not registered (@PROTOCOLS.register({cls.name!r}))"
    assert PROTOCOLS.get(cls.name) is cls, f"{cls.name}: the registry holds another class under this name"
    assert cls.display_name and cls.short_name, f"{cls.name}: display_name and short_name must be set"
    assert (cls.section is None) == (cls.Params is None), f"{cls.name}: section and Params go together"
    if cls.Params is not None:
        assert issubclass(cls.Params, ProtocolParams), f"{cls.name}: Params is not a ProtocolParams"
    for n in (2, 15):
        cost = cls.paper_cost(n, 3)
        assert len(cost) == 2 and all(math.isfinite(c) and c >= 0 for c in cost), (
            f"{cls.name}: paper_cost({n}, 3) = {cost!r}, expected (sensing >= 0, signalling >= 0)"
        )


def check_params(cls: type[Protocol], sc: config.Scenario) -> None:
    """The section's defaults validate, round-trip and are described; the scenario builds."""
    if cls.Params is not None:
        params = cls.Params()
        again = cls.Params.model_validate(params.model_dump(mode="json"))
        assert again == params, f"{cls.name}: Params() does not survive a dump and reload"
        for field, info in cls.Params.model_fields.items():
            assert info.description, f"{cls.name}: protocol.{cls.section}.{field} has no description"
        assert cls.section and sc.protocol.section(cls.section) is not None, f"{cls.name}: no section {cls.section!r}"
    assert cls.period_frames(sc) >= 1, f"{cls.name}: period_frames {cls.period_frames(sc)} < 1"


def _check_allocation(who: str, power: Any, subbands: Any, R: int, L: int, p_max_w: float) -> None:
    power, subbands = np.asarray(power), np.asarray(subbands)
    assert power.shape == (R,) and power.dtype == np.float64, f"{who}: power {power.shape} {power.dtype}, (R,) float64"
    assert subbands.shape == (R, L) and subbands.dtype == bool, f"{who}: sub-bands {subbands.shape}, (R, L) bool"
    assert np.all(np.isfinite(power)), f"{who}: power not finite: {power}"
    assert np.all((power >= 0) & (power <= p_max_w * (1 + 1e-9))), f"{who}: power outside [0, P_max]: {power}"


def check_decisions(cls: type[Protocol], sc: config.Scenario) -> None:
    """decide returns None or a generator; every frame's allocations have the lanes' shapes."""
    proto = cls(Setting.of(cls, sc))
    returned: list[object] = []
    decide = proto.decide

    def spy(ctx: APContext) -> Any:
        out = decide(ctx)
        returned.append(out)
        return out

    proto.decide = spy  # type: ignore[method-assign]
    frames: list[int] = []

    def observe(sim: Simulation) -> None:
        net = sim.networks[0]
        frames.append(net.clock.frame)
        R, L = net.world.R, net.world.L
        for ap in net.aps:
            ctx = ap.ctx
            _check_allocation(f"{cls.name} ap{ctx.n} frame {ctx.frame}", ctx.power_w, ctx.subbands, R, L, ctx.p_max_w)
        for dctx in net.sensors.devices or ():
            if dctx.power_w is not None:
                assert dctx.subbands is not None, f"{cls.name} sensor{dctx.n}: power without sub-bands"
                _check_allocation(f"{cls.name} sensor{dctx.n}", dctx.power_w, dctx.subbands, R, L, dctx.p_max_w)

    sim = Simulation(sc, [0, 1], protocols=[], variants=[(cls.name, proto, sc)], observers=[observe])
    sim.run()
    assert frames == list(range(sc.frames)), f"{cls.name}: the run stopped at frame {frames[-1:]}"
    assert len(returned) == sc.frames * sc.deployment.n_subnets, f"{cls.name}: decide ran {len(returned)} times"
    bad = [type(r).__name__ for r in returned if r is not None and not inspect.isgenerator(r)]
    assert not bad, f"{cls.name}: decide returned {bad[0]}, expected None or a generator"


@contextmanager
def _counting() -> Iterator[dict[tuple[int, Kind], np.ndarray]]:
    """Count, per network and kind, what the contexts are asked to send and sense: (R, N) per lane."""
    counts: dict[tuple[int, Kind], np.ndarray] = {}

    def add(ctx: Any, kind: Kind, n: int, lanes: np.ndarray | None, ops: int = 1) -> None:
        key = (id(ctx.net), kind)
        arr = counts.setdefault(key, np.zeros((ctx.R, ctx.N), np.int64))
        arr[:, n] += ops * (np.ones(ctx.R, bool) if lanes is None else np.asarray(lanes, bool))

    originals: dict[tuple[type, str], Callable[..., Any]] = {
        (APContext, "report"): APContext.report,
        (APContext, "send_reference"): APContext.send_reference,
        (APContext, "sense_rssi"): APContext.sense_rssi,
        (APContext, "sense_links"): APContext.sense_links,
        (APContext, "sense_received"): APContext.sense_received,
        (APContext, "sense_references"): APContext.sense_references,
        (ParentContext, "send"): ParentContext.send,
    }

    def arguments(key: tuple[type, str], *a: Any, **k: Any) -> dict[str, Any]:
        """The arguments of a call of the original ``key`` by name, its defaults filled in."""
        bound = inspect.signature(originals[key]).bind(*a, **k)
        bound.apply_defaults()
        return bound.arguments

    def report(self: APContext, *a: Any, **k: Any) -> None:
        arg = arguments((APContext, "report"), self, *a, **k)
        add(self, arg["kind"], self.n, arg["lanes"], arg["copies"])  # a bundle is ``copies`` messages
        originals[(APContext, "report")](self, *a, **k)

    def send_reference(self: APContext, subbands: np.ndarray, power_w: np.ndarray) -> None:
        add(self, Kind.REF_SIGNAL, self.n, None)
        originals[(APContext, "send_reference")](self, subbands, power_w)

    def sensing(name: str, kind: Kind, per_link: bool) -> Callable[..., np.ndarray]:
        def sense(self: APContext, *a: Any, **k: Any) -> np.ndarray:
            add(self, kind, self.n, None, self.L * (self.N - 1) if per_link else self.L)
            return originals[(APContext, name)](self, *a, **k)

        return sense

    def send(self: ParentContext, *a: Any, **k: Any) -> None:
        arg = arguments((ParentContext, "send"), self, *a, **k)
        add(self, arg["kind"], arg["n"], arg["lanes"])
        originals[(ParentContext, "send")](self, *a, **k)

    spies: dict[tuple[type, str], Callable[..., Any]] = {
        (APContext, "report"): report,
        (APContext, "send_reference"): send_reference,
        (APContext, "sense_rssi"): sensing("sense_rssi", Kind.RSSI_SENSE, False),
        (APContext, "sense_links"): sensing("sense_links", Kind.CHANNEL_SENSE, True),
        (APContext, "sense_received"): sensing("sense_received", Kind.CHANNEL_SENSE, True),
        (APContext, "sense_references"): sensing("sense_references", Kind.RSSI_SENSE, False),
        (ParentContext, "send"): send,
    }
    try:
        for (owner, name), fn in spies.items():
            setattr(owner, name, fn)
        yield counts
    finally:
        for (owner, name), fn in originals.items():
            setattr(owner, name, fn)


def check_messages(cls: type[Protocol], sc: config.Scenario) -> None:
    """What it sends and senses through the contexts is what the trace counts, lane by lane."""
    with _counting() as counts:
        res = _run(cls, sc, [0, 1])
    asked = {kind: arr for (_, kind), arr in counts.items()}
    own = {Kind.ACK, Kind.GRANT, *DATA}  # sent by the engine's nodes, not by the protocol
    for kind in Kind:
        if kind in own:
            continue
        got = np.asarray(res.count[kind])
        want = asked.get(kind, np.zeros_like(got))
        assert np.array_equal(got, want), (
            f"{cls.name}: the trace counts {got.sum()} {kind.value} (per lane and subnetwork {got.tolist()}), "
            f"the contexts were asked for {want.sum()} ({want.tolist()})"
            + (" operations" if kind in SENSING else " messages: is one posted past the contexts?")
        )


def _same(a: NetworkResult, b: NetworkResult, lanes_a: Any, lanes_b: Any) -> bool:
    if not (np.array_equal(a.cost[lanes_a], b.cost[lanes_b], equal_nan=True)):
        return False
    if not np.array_equal(a.tx_frames[lanes_a], b.tx_frames[lanes_b]):
        return False
    return all(np.array_equal(np.asarray(a.count[k])[lanes_a], np.asarray(b.count[k])[lanes_b]) for k in Kind)


def check_determinism(cls: type[Protocol], sc: config.Scenario) -> None:
    """Same scenario and seed, same numbers; episode 1 alone as in a batch with episode 0."""
    first, second = _run(cls, sc, [0, 1]), _run(cls, sc, [0, 1])
    assert _same(first, second, slice(None), slice(None)), f"{cls.name}: two runs of one seed differ"
    alone = _run(cls, sc, [1])
    assert _same(first, alone, slice(1, 2), slice(0, 1)), (
        f"{cls.name}: episode 1 differs run alone and in a batch of two lanes (global random state, or lanes coupled)"
    )


def check_memory(cls: type[Protocol], sc: config.Scenario) -> None:
    """memory_per_element declared (finite, >= 0) and the one the memory estimate uses."""
    per = cls.memory_per_element
    assert isinstance(per, int | float) and math.isfinite(per) and per >= 0, (
        f"{cls.name}: memory_per_element {per!r}, expected bytes per link-block element >= 0"
    )
    assert memory.per_protocol(cls.name) == float(per), f"{cls.name}: the memory estimate does not use its declaration"


CHECKS: dict[str, Callable[[type[Protocol], config.Scenario], None]] = {
    "registration": check_registration,
    "params": check_params,
    "decisions": check_decisions,
    "messages": check_messages,
    "determinism": check_determinism,
    "memory": check_memory,
}


def check_protocol(cls: type[Protocol], scenario: config.Scenario | None = None) -> None:
    """Run every check of ``CHECKS`` on ``cls`` (under ``scenario``, default :func:`contract_scenario`);
    ``AssertionError`` naming the first promise it breaks."""
    sc = contract_scenario(cls) if scenario is None else scenario
    for check in CHECKS.values():
        check(cls, sc)
