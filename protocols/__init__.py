"""RRM protocols, registered by name (``PROTOCOLS.get(name)``)."""
from protocols.base import PROTOCOLS, Protocol  # noqa: F401
from protocols import baseline  # noqa: F401  (registers ideal, fp, random)

for _optional in ("cadic", "seq_greedy", "sisa"):
    try:
        __import__(f"protocols.{_optional}")
    except ModuleNotFoundError as exc:  # not written yet
        if exc.name != f"protocols.{_optional}":
            raise
