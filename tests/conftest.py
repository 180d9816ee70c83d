"""Fixtures shared by the test modules."""

from __future__ import annotations

import sys

import pytest

from netsim import plugins
from protocols import PROTOCOLS


@pytest.fixture
def isolated():
    """Whatever a test loads is unregistered afterwards (the registry and the loaded files as before)."""
    names, files = PROTOCOLS.ordered(), dict(plugins._files)
    yield
    for name in PROTOCOLS.ordered():
        if name not in names:
            PROTOCOLS.unregister(name)
    plugins._files.clear()
    plugins._files.update(files)
    for mod in [m for m in sys.modules if m.startswith("netsim_plugin_")]:
        del sys.modules[mod]
