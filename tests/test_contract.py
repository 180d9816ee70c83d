"""The protocol contract (netsim.testing): every built-in protocol keeps it, and each check fails on
a protocol that breaks its promise."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from pydantic import Field

from netsim.engine.context import APContext
from netsim.engine.message import BITS, Kind, Message
from netsim.protocols import PROTOCOLS, names
from netsim.protocols.base import Protocol, ProtocolParams
from netsim.testing import CHECKS, check_protocol, contract_scenario

BUILT_IN = names()


@pytest.mark.parametrize("check", list(CHECKS))
@pytest.mark.parametrize("name", BUILT_IN)
def test_every_built_in_protocol_keeps_the_contract(name, check):
    cls = PROTOCOLS.get(name)
    CHECKS[check](cls, contract_scenario(cls))


# ---- protocols that break one promise each --------------------------------------------------------
class _Base(Protocol[None]):
    display_name = short_name = "Broken"
    coordinates = False

    def decide(self, ctx):
        if ctx.frame == 0:
            ctx.allocate(np.full(ctx.R, ctx.p_max_w), np.ones((ctx.R, ctx.L), bool))


class _BadShape(_Base):
    def decide(self, ctx):
        ctx.allocate(np.full(ctx.R, ctx.p_max_w), np.ones((1, ctx.L), bool))  # broadcasts, but not (R, L)


class _TooLoud(_Base):
    def decide(self, ctx):
        ctx.allocate(np.full(ctx.R, 2 * ctx.p_max_w), np.ones((ctx.R, ctx.L), bool))


class _ReturnsList(_Base):
    def decide(self, ctx):
        super().decide(ctx)
        return []


class _PostsPastTheContext(_Base):
    def decide(self, ctx):
        super().decide(ctx)
        msg = Message(Kind.CHANNEL_REPORT, ctx.name, "parent", ctx.n, ctx.all_lanes, None, BITS[Kind.CHANNEL_REPORT])
        ctx.net.medium.post(msg)


class _GlobalRandom(_Base):
    def decide(self, ctx):
        band = np.random.randint(0, ctx.L, size=ctx.R)  # noqa: NPY002  (the broken promise)
        ctx.allocate(np.full(ctx.R, ctx.p_max_w), np.arange(ctx.L)[None, :] == band[:, None])


class _CoupledLanes(_Base):
    def setup(self, rngs, R, N, L, frames):
        return {"band": np.stack([g.integers(0, L, size=(frames, N)) for g in rngs])}

    def decide(self, ctx):
        band = np.repeat(ctx.draws("band")[:1, ctx.frame, ctx.n], ctx.R)  # lane 0's draw in every lane
        ctx.allocate(np.full(ctx.R, ctx.p_max_w), np.arange(ctx.L)[None, :] == band[:, None])


class _NegativeMemory(_Base):
    memory_per_element = -1.0


class _UndescribedParams(ProtocolParams):
    level: float = Field(1.0)


class _Undescribed(_Base):
    section = "contract_undescribed"
    Params = _UndescribedParams


@pytest.fixture
def registered() -> Iterator:
    """Register a broken class under a fresh name for one test, then unregister it."""
    done: list[str] = []

    def register(cls: type[Protocol]) -> type[Protocol]:
        name = f"contract_{cls.__name__.strip('_').lower()}"
        sub = type(cls.__name__, (cls,), {"name": name})
        PROTOCOLS.register(name)(sub)
        done.append(name)
        return sub

    yield register
    for name in done:
        PROTOCOLS.unregister(name)


@pytest.mark.parametrize(
    "broken, check, says",
    [
        (_BadShape, "decisions", "sub-bands (1, 3)"),
        (_TooLoud, "decisions", "outside [0, P_max]"),
        (_ReturnsList, "decisions", "decide returned list"),
        (_PostsPastTheContext, "messages", "posted past the contexts"),
        (_GlobalRandom, "determinism", "differ"),
        (_CoupledLanes, "determinism", "episode 1 differs"),
        (_NegativeMemory, "memory", "memory_per_element -1.0"),
        (_Undescribed, "params", "level has no description"),
    ],
)
def test_each_check_fails_on_a_protocol_that_breaks_it(registered, broken, check, says):
    cls = registered(broken)
    sc = contract_scenario(cls)
    for other in ("registration", "memory") if check != "memory" else ("registration",):
        CHECKS[other](cls, sc)  # the promises it keeps pass
    with pytest.raises(AssertionError, match=None) as err:
        CHECKS[check](cls, sc)
    assert says in str(err.value)


def test_registration_fails_for_an_unregistered_class():
    class Loose(_Base):
        name = "contract_loose"

    with pytest.raises(AssertionError, match="not registered"):
        CHECKS["registration"](Loose, contract_scenario(PROTOCOLS.get("fp")))


def test_check_protocol_runs_every_check(registered):
    check_protocol(registered(_Base))
    with pytest.raises(AssertionError, match="outside"):
        check_protocol(registered(_TooLoud))


class _ReportsBundles(_Base):
    def decide(self, ctx):
        super().decide(ctx)
        if ctx.frame == 1:
            ctx.report(Kind.CHANNEL_REPORT, None, None, 3)  # positional: 3 copies (the reordered signature below)
            ctx.report(Kind.CHANNEL_REPORT, None, copies=2, bits=8)


def test_the_message_count_binds_the_report_call_by_its_signature(registered, monkeypatch):
    """The ``messages`` check reads ``copies`` of a report by name, however it is passed and whatever the
    order of report's parameters (here ``copies`` moved before ``bits``)."""
    report = APContext.report

    def reordered(self, kind, payload, lanes=None, copies=1, bits=None, values=1):
        report(self, kind, payload, lanes, bits, values, copies)

    monkeypatch.setattr(APContext, "report", reordered)
    cls = registered(_ReportsBundles)
    CHECKS["messages"](cls, contract_scenario(cls))
