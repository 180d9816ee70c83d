"""Tests of the example protocol (docs/PROTOCOLS.md, "Testing it"): its counted costs equal its
formula, its decision rule on made-up measurements, and its parameter section. They run from the
repository's suite (pytest's testpaths) and in the package's own directory, installed or not."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

from netsim.core.errors import UserError
from netsim.engine.message import SENSING, SIGNALLING, Kind
from netsim.engine.simulation import Simulation
from netsim.protocols import PROTOCOLS
from netsim.scenario import config
from netsim.testing import CHECKS, contract_scenario

HERE = str(Path(__file__).parents[1])


@pytest.fixture(scope="module")
def lbt():
    """The module netsim_lbt (the installed package or the file beside this test), registered for
    these tests only."""
    known = "lbt" in PROTOCOLS
    sys.path.insert(0, HERE)
    try:
        yield importlib.import_module("netsim_lbt")
    finally:
        sys.path.remove(HERE)
        if not known:  # leave the registry as it was for the rest of the suite
            PROTOCOLS.unregister("lbt")
            sys.modules.pop("netsim_lbt", None)


def _scenario(**over):
    data = {"protocols": ["lbt"], "episodes": 2, "frames": 23, "deployment": {"n_subnets": 4}}
    return config.build(config.apply_overrides(data, over))


@pytest.mark.parametrize("period", [1, 5, 10])
def test_counted_costs_equal_the_formula(lbt, period):
    """L sensing operations per AP per period (paper_cost), none of the other kinds, no signalling."""
    sc = _scenario(**{"protocol.lbt.period_frames": period})
    res = Simulation(sc, [0, 1]).run()[0]
    L, T = sc.radio.n_subbands, sc.frames
    assert lbt.Lbt.paper_cost(4, L) == (L, 0) and lbt.Lbt.period_frames(sc) == period
    assert np.all(res.count[Kind.RSSI_SENSE] == L * (T // period))  # (R, N): every AP of every lane
    assert all(res.count[k].sum() == 0 for k in (*SENSING, *SIGNALLING) if k != Kind.RSSI_SENSE)


class FakeContext:
    """The part of APContext the protocol uses, for AP 0 in R = 3 lanes, L = 3 sub-bands."""

    R, L, n, p_max_w = 3, 3, 0, 0.1

    def __init__(self, frame: int, ipn_dbm, first):
        self.frame, self.state = frame, {}
        self._ipn = 10 ** (np.asarray(ipn_dbm, float) / 10) / 1000
        self._first = np.asarray(first)[:, None]
        self.allocated = None

    def draws(self, key):
        return self._first

    def sense_rssi(self):
        return self._ipn

    def allocate(self, power_w, subbands):
        self.allocated = (power_w, subbands)


def test_it_leaves_a_loud_sub_band_for_the_quietest(lbt):
    proto = lbt.Lbt(_scenario(**{"protocol.lbt.period_frames": 5, "protocol.lbt.threshold_dbm": -85}))
    ipn = [[-80, -90, -95], [-90, -80, -95], [-84, -96, -97]]  # dBm on sub-bands 0, 1, 2, per lane
    ctx = FakeContext(0, ipn, first=[0, 0, 1])
    proto.decide(ctx)
    np.testing.assert_array_equal(ctx.allocated[1], [[1, 0, 0], [1, 0, 0], [0, 1, 0]])
    ctx.frame = 3
    proto.after_ul(ctx)  # not the last frame of the period: nothing sensed
    assert "ipn" not in ctx.state
    ctx.frame = 4
    proto.after_ul(ctx)
    ctx.frame, ctx.allocated = 5, None
    proto.decide(ctx)
    # lane 0: -80 dBm > -85 -> quietest (2); lane 1: -90 dBm stays on 0; lane 2: -96 dBm stays on 1
    np.testing.assert_array_equal(ctx.allocated[1], [[0, 0, 1], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(ctx.allocated[0], np.full(3, 0.1))
    ctx.frame, ctx.allocated = 6, None
    proto.decide(ctx)
    assert ctx.allocated is None  # within a period the allocation is kept


def test_its_section_is_validated(lbt):
    with pytest.raises(UserError, match="protocol.lbt.period_frames"):
        _scenario(**{"protocol.lbt.period_frames": 0})
    assert _scenario().protocol.section("lbt").threshold_dbm == -85.0


@pytest.mark.parametrize("check", list(CHECKS))
def test_it_keeps_the_protocol_contract(lbt, check):
    """netsim.testing's contract: registration, section defaults, shapes over lanes, counted messages,
    determinism, declared memory."""
    CHECKS[check](lbt.Lbt, contract_scenario(lbt.Lbt))
