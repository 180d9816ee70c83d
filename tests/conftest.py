"""Fixtures shared by the test modules."""

from __future__ import annotations

import gc
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from netsim import plugins
from protocols import PROTOCOLS


@contextmanager
def registry_restored() -> Iterator[None]:
    """Whatever is loaded inside is unregistered afterwards: the protocol registry, the loaded plugin
    files and their modules as before (a protocol left registered adds its section to every scenario)."""
    names, files = PROTOCOLS.ordered(), dict(plugins._files)
    try:
        yield
    finally:
        for name in PROTOCOLS.ordered():
            if name not in names:
                PROTOCOLS.unregister(name)
        plugins._files.clear()
        plugins._files.update(files)
        for mod in [m for m in sys.modules if m.startswith("netsim_plugin_")]:
            del sys.modules[mod]


@pytest.fixture
def isolated():
    """:func:`registry_restored` around one test."""
    with registry_restored():
        yield


@pytest.fixture(scope="module")
def isolated_module():
    """:func:`registry_restored` around a module's tests (for module-scoped fixtures that load plugins)."""
    with registry_restored():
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
