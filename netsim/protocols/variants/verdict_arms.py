"""The verdict's SISA+PC under a section of its own: a netsim plugin (``--plugin
netsim/protocols/variants/verdict_arms.py``).

SISA and SISA+PC both read ``protocol.sisa``, so one run cannot hold separately tuned parameters for
both (docs/VERDICT.md, "Deviations"). ``sisa_pc_rt`` is SISA+PC itself (``netsim.protocols.sisa.SisaPC``)
under its own name and section ``protocol.sisa_pc_rt`` (SISA's fields, ``netsim.protocols.sisa.SisaParams``),
and draws its random streams as ``sisa_pc`` does (``stream_name``). Its numbers equal, bit for bit,
those of a run of ``sisa_pc`` with the variant's section as ``protocol.sisa`` (tests/test_verdict_arms.py),
and ``netsim tune --protocol sisa_pc_rt --plugin netsim/protocols/variants/verdict_arms.py`` writes its picks under
``protocol.sisa_pc_rt`` (docs/verdict/tune.sh). The section defaults to SISA's.

The backhaul's loss draws are keyed by the network's label (the protocol's name), as for the CADIC
variants of netsim/protocols/variants/cadic_variants.py: on a lossy backhaul the variant loses other messages than
``sisa_pc`` would.
"""

from __future__ import annotations

from netsim.protocols.base import register_variants
from netsim.protocols.sisa import SisaPC

#: name -> (display name, short label, colour: none of the registered protocols' colours)
VARIANTS: dict[str, tuple[str, str, str]] = {
    "sisa_pc_rt": ("SISA+PC re-tuned", "SISA+PC-rt", "darkcyan"),
}


register_variants(SisaPC, VARIANTS)
