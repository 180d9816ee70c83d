"""The scenario: every section assembled into ``Scenario`` (config), the memory check (memory), the
plugins that add to the registries (plugins), and the built-in scenarios (package data, ``builtin/``)."""

from importlib.resources import files
from pathlib import Path

# the built-in scenarios, package data (the repository's scenarios/ is a link to it)
BUILTIN = Path(str(files(__name__).joinpath("builtin")))
