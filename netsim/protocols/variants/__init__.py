"""Protocol variants that are plugins, not built-ins: each file is loaded with ``--plugin FILE``
(importing this package registers nothing)."""
