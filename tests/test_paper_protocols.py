"""All eight protocols on the paper-text N = 15 scenario: orderings the paper's comparison rests on."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.scenario import config


@pytest.fixture(scope="module")
def results():
    sc = config.load("scenarios/paper-n15.yaml", {"episodes": 64, "frames": 300})
    return {r.protocol: r for r in Simulation(sc, list(range(64))).run()}


def test_all_eight_protocols_run(results):
    assert set(results) == {"ideal", "fp", "random", "seq_greedy", "sisa", "sisa_pc", "cadic", "cadic_m"}


def test_ideal_has_the_lowest_99th_percentile_cost(results):
    p99 = {name: np.percentile(r.cost, 99) for name, r in results.items()}
    assert min(p99, key=p99.get) == "ideal", p99


def test_sisa_fails_less_often_than_fp_on_the_uplink(results):
    def per(r):
        return r.fail[Kind.UL_DATA].sum() / r.count[Kind.UL_DATA].sum()

    assert per(results["sisa"]) < per(results["fp"])
