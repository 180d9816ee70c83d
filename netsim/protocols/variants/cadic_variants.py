"""CADIC under several parameter sets in one run: a netsim plugin (``--plugin
netsim/protocols/variants/cadic_variants.py``).

Every variant is CADIC itself (``netsim.protocols.cadic.Cadic``) under its own name and its own scenario
section ``protocol.<name>``, and draws its random streams as ``cadic`` does (``stream_name``). So one
run compares CADIC's cost estimators and parameter sets on the same worlds and the same initial
sub-bands, and each variant's numbers equal, bit for bit, those of a run of ``cadic`` with the
variant's section as ``protocol.cadic`` (tests/test_cadic_variants.py). The world is computed once
for all of them, which is what makes REPRODUCTION's estimator columns affordable at 9 000 episodes.

A variant's section defaults to the paper's N = 15 parameters with ``chi: predicted``; the run sets
what differs, e.g. ``--set protocol.cadic_ack.chi=predicted_ack`` (docs/reproduction/estimators/).
While the file is loaded every scenario carries these sections; a variant's section is checked against
the rest of the scenario only when the variant runs: one that runs with other than 3 sub-bands needs its
thresholds (n_subbands - 1 of them), as CADIC needs its own.
"""

from __future__ import annotations

from netsim.protocols.base import register_variants
from netsim.protocols.cadic import Cadic

#: name -> (display name, short label, colour: none of the registered protocols' colours)
VARIANTS: dict[str, tuple[str, str, str]] = {
    "cadic_rt": ("CADIC re-tuned", "CADIC-rt", "darkgoldenrod"),
    "cadic_pred": ("CADIC, χ̂ predicted", "CADIC-pred", "orchid"),
    "cadic_pred_rt": ("CADIC re-tuned, χ̂ predicted", "CADIC-pred-rt", "navy"),
    "cadic_ack": ("CADIC, χ̂ predicted_ack", "CADIC-ack", "salmon"),
    "cadic_ack_rt": ("CADIC re-tuned, χ̂ predicted_ack", "CADIC-ack-rt", "maroon"),
    # item 5 of netsim reproduce: the parameters tuned at N = 10, 15, 20, executed in one run per N
    "cadic_t10": ("CADIC tuned at N = 10", "CADIC-t10", "olivedrab"),
    "cadic_t15": ("CADIC tuned at N = 15", "CADIC-t15", "steelblue"),
    "cadic_t20": ("CADIC tuned at N = 20", "CADIC-t20", "chocolate"),
}


def register() -> list[str]:
    """Register every variant (again after a test unregistered them); returns their names."""
    return register_variants(Cadic, VARIANTS)


register()
