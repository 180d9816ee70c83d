"""RRM protocols, registered by name (``PROTOCOLS.get(name)``), in the default order of a scenario's
``protocols``: ideal, fp, random, seq_greedy, sisa, sisa_pc, cadic, cadic_m (import order below), then the
baselines outside the paper: cgc, greedy, nnca, wmmse, and the deployable CADIC arms cadic_dchi and
pair_guard (``in_paper = False``)."""

from netsim.protocols import baseline, seq_greedy, sisa, cadic  # noqa: I001  (each module registers its protocols, in this order)
from netsim.protocols import cgc, greedy, nnca, wmmse  # noqa: I001  (after the paper's eight)
from netsim.protocols import cadic_dchi, pair_guard  # noqa: I001  (the deployable CADIC arms, issue #22)
from netsim.protocols.base import PROTOCOLS, Protocol, ProtocolParams


def info(name: str) -> type[Protocol]:
    """The registered protocol class ``name`` (its ``display_name``, ``short_name``, ``coordinates``,
    ``colour``, ``section``, ``Params``, ``period_frames(scenario)``, ``paper_cost(n, L)``); KeyError
    listing the known names otherwise."""
    return PROTOCOLS.get(name)


def names() -> list[str]:
    """Registered protocol names in registration order."""
    return PROTOCOLS.ordered()


__all__ = [
    "PROTOCOLS",
    "Protocol",
    "ProtocolParams",
    "baseline",
    "cadic",
    "cadic_dchi",
    "cgc",
    "greedy",
    "info",
    "names",
    "nnca",
    "pair_guard",
    "seq_greedy",
    "sisa",
    "wmmse",
]
