"""The ablation section of report.md, from the ablation.md of ``netsim ablate``."""

from __future__ import annotations

from pathlib import Path


def ablation_section(directory, rel: str = "") -> str:
    """ablation.md of ``netsim ablate`` with its headings moved two levels down."""
    text = (Path(directory) / "ablation.md").read_text()
    out = []
    for line in text.splitlines():
        if line.startswith("#"):
            line = "##" + line
        out.append(line)
    return "\n".join(out) + "\n"
