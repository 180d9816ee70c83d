"""Fixtures shared by the test modules."""

from __future__ import annotations

import gc

import pytest

from netsim.scenario import plugins


@pytest.fixture
def isolated():
    """:func:`netsim.scenario.plugins.restored` around one test: every registry and the loaded plugin files as
    before, after it."""
    with plugins.restored():
        yield


@pytest.fixture(scope="module")
def isolated_module():
    """:func:`netsim.scenario.plugins.restored` around a module's tests (for module-scoped fixtures that load
    plugins)."""
    with plugins.restored():
        yield


@pytest.fixture(scope="session")
def dask_cluster():
    """Two Dask worker processes of one thread each, started once for the tests that kill no worker
    (a test that kills one starts its own cluster)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


@pytest.fixture(scope="module", autouse=True)
def _frozen_heap():
    """What the earlier modules left alive goes to gc's permanent generation (``gc.freeze``): in one
    pytest process the imported libraries are most of the heap, and the runner's ``gc.collect()``
    around every batch would scan them again (0.2 s or more per collection)."""
    gc.collect()
    gc.freeze()
    yield
