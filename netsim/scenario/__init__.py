"""The scenario: every section assembled into ``Scenario`` (config), the memory check (memory), the
plugins that add to the registries (plugins), and the built-in scenarios (package data, ``builtin/``)."""
