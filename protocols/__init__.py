"""RRM protocols, registered by name (``PROTOCOLS.get(name)``)."""
from protocols.base import PROTOCOLS, Protocol  # noqa: F401
from protocols import baseline, cadic, seq_greedy, sisa  # noqa: F401  (each registers its protocols)
