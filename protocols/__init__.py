"""RRM protocols, registered by name (``PROTOCOLS.get(name)``)."""
from protocols import baseline, cadic, seq_greedy, sisa  # each module registers its protocols
from protocols.base import PROTOCOLS, Protocol

__all__ = ["PROTOCOLS", "Protocol", "baseline", "cadic", "seq_greedy", "sisa"]
