"""The section and class base of CADIC's deployable arms (``cadic_dchi``, ``pair_guard``; docs/MODEL.md §7.10-§7.11):
CADIC's fields, with the thresholds taken from ``protocol.cadic`` unless given, so that a scenario that
sets CADIC's L - 1 thresholds for another L needs nothing more for the arms."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

from pydantic import Field, field_validator

from netsim.core.schema import increasing
from netsim.protocols.cadic import Cadic, CadicParams

if TYPE_CHECKING:
    from netsim.scenario.config import Scenario


class CadicArmParams(CadicParams):
    """CADIC's fields; ``thresholds`` None: protocol.cadic.thresholds (:func:`with_cadic_thresholds`)."""

    thresholds: tuple[float, ...] | None = Field(  # type: ignore[assignment]
        None,
        description="increasing cost thresholds z_1 .. z_{L-1} of the sub-band count g_L (default: "
        "protocol.cadic.thresholds)",
    )

    @field_validator("thresholds")
    @classmethod
    def _increasing(cls, v: tuple[float, ...] | None) -> tuple[float, ...] | None:  # type: ignore[override]
        return None if v is None else increasing(v, "thresholds")

    def check_scenario(self, scenario: Scenario, where: str) -> None:
        if self.thresholds is not None:
            super().check_scenario(scenario, where)


def with_cadic_thresholds(cfg: CadicArmParams, scenario: Scenario) -> CadicArmParams:
    """``cfg`` with protocol.cadic's thresholds where it gives none."""
    if cfg.thresholds is not None:
        return cfg
    thr = tuple(float(z) for z in scenario.protocol.cadic.thresholds)  # type: ignore[attr-defined]
    return cfg.model_copy(update={"thresholds": thr})


class CadicArm(Cadic):
    """The base of CADIC's deployable arms: outside the paper, CADIC's random streams (so an arm pairs
    with CADIC from frame 0), and the section with protocol.cadic's thresholds where it gives none."""

    max_devices = 1  # its arms (and variants) are not defined for several pairs per subnetwork yet

    in_paper = False
    stream_name = "cadic"

    @classmethod
    def resolved_params(cls, scenario: Scenario) -> CadicArmParams:
        """The section, with protocol.cadic's thresholds where it gives none (resolved once, when the
        protocol's setting is made: the arm itself never reads another section)."""
        return with_cadic_thresholds(cast(CadicArmParams, super().resolved_params(scenario)), scenario)
