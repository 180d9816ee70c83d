"""The scenario section ``channel`` (:class:`ChannelParams`) and what the channel models read
(:class:`ChannelSetting`: the section plus the fields of other sections the channel needs)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

from pydantic import Field

from netsim.core.registry import Registry
from netsim.core.schema import RegistrySection, field_error, section_input
from netsim.core.timing import FRAME_S
from netsim.physics.channel.closed_forms import ar1_coefficient
from netsim.physics.channel.registries import FADING, LOS, SHADOWING, SOURCES
from netsim.physics.deployment import DeploymentParams
from netsim.physics.radio import RadioParams

SPEED_OF_LIGHT_MPS = 299_792_458.0
#: the replayed tensor's keys of before ``channel.tensor`` (old key in ``channel`` -> key in ``channel.tensor``)
OLD_KEYS = {"tensor_path": "path", "tensor_layout": "layout", "tensor_hold_frames": "hold_frames"}


class ChannelParams(RegistrySection):
    """Scenario section ``channel``: InF-SL path loss, LOS state, shadowing and fading (paper's Table
    "Simulation parameters"; docs/MODEL.md §4). ``los``, ``shadowing``, ``fading`` name models in
    ``LOS``, ``SHADOWING``, ``FADING``; ``source`` a source in ``SOURCES``, and a source with
    parameters of its own (``Params``) has its sub-section ``channel.<source>`` (the replayed tensor's:
    ``channel.tensor``). The quantities of other sections the channel needs (speed, hall size, L, K)
    come with :class:`ChannelSetting`."""

    fc_ghz: float = Field(10.0, ge=0.1, le=1000, description="carrier frequency", json_schema_extra={"unit": "GHz"})
    clutter_density: float = Field(0.35, gt=0, lt=1, description="InF-SL clutter density r (LOS probability)")
    clutter_size_m: float = Field(
        10.0,
        gt=0,
        le=10_000,
        description="InF-SL clutter size d_clutter (LOS probability)",
        json_schema_extra={"unit": "m"},
    )
    min_distance_m: float = Field(
        1.0,
        gt=0,
        le=10_000,
        description="distances are clamped to at least this in the path loss",
        json_schema_extra={"unit": "m"},
    )
    pl_floor_los_1m: bool = Field(False, description="authors' floor: path loss >= PL_LOS(1 m)")
    los: Annotated[str, LOS.known] = Field("stochastic", description="LOS-state model (a name in LOS)")
    shadowing: Annotated[str, SHADOWING.known] = Field(
        "correlated", description="shadowing model (a name in SHADOWING)"
    )
    sigma_los_db: float = Field(
        4.0, ge=0, le=30, description="shadowing std on LOS links", json_schema_extra={"unit": "dB"}
    )
    sigma_nlos_db: float = Field(
        5.7, ge=0, le=30, description="shadowing std on NLOS links", json_schema_extra={"unit": "dB"}
    )
    sigma_shared_db: float = Field(
        3.38, ge=0, le=30, description="shadowing std of the authors' shared model", json_schema_extra={"unit": "dB"}
    )
    decorrelation_m: float = Field(
        10.0,
        gt=0,
        le=10_000,
        description="shadowing decorrelation distance (at most deployment.factory_size_m)",
        json_schema_extra={"unit": "m"},
    )
    grid_step_m: float = Field(
        1.0, ge=0.001, le=10_000, description="grid step of the shadowing field", json_schema_extra={"unit": "m"}
    )
    fading: Annotated[str, FADING.known] = Field("rayleigh_ar1", description="fading model (a name in FADING)")
    dtype: Literal["float32", "float64"] = Field(
        "float32", description="float type of the fading state and the gains (float32: about 2x faster)"
    )
    source: Annotated[str, SOURCES.known] = Field(
        "model",
        description="where the subnetworks' gains come from (a name in SOURCES): model (the models above), sparse "
        "(the models on the links above channel.sparse.floor_db, docs/MODEL.md §5.7), tensor (a gain tensor "
        "replayed from channel.tensor.path, docs/MODEL.md §4.6)",
    )

    @classmethod
    def registry(cls) -> Registry:
        return SOURCES

    @classmethod
    def prepare(cls, data: dict, sections: dict) -> dict:
        """The tensor keys of before the sources' sub-sections (:data:`OLD_KEYS`, flat in ``channel``)
        mean those of ``channel.tensor``; an error names both where a key is given twice, differently."""
        old = {k: data[k] for k in OLD_KEYS if k in data}
        if not old:
            return data
        tensor = section_input(data.get("tensor"))
        tensor = {} if tensor is None else tensor
        if not isinstance(tensor, dict):
            return data  # the sub-section reports the wrong type
        tensor = dict(tensor)
        for key, value in old.items():
            new = OLD_KEYS[key]
            if new in tensor and tensor[new] != value:
                why = f"{tensor[new]!r} differs from channel.{key} {value!r} (its old name): give one"
                raise field_error(f"tensor.{new}", why)
            tensor[new] = value
        return {**{k: v for k, v in data.items() if k not in OLD_KEYS}, "tensor": tensor}

    def check_scenario(self, scenario, where: str) -> None:
        """Cross-section checks of the source (its class's ``check_scenario``: e.g. a replayed tensor
        against the scenario's N, L, K and frames)."""
        SOURCES.get(self.source).check_scenario(self, scenario, where)


@dataclass(frozen=True)
class ChannelSetting:
    """What the channel models read: the ``channel`` section, plus the fields of other sections the
    channel needs (``deployment.speed_mps``, ``deployment.factory_size_m``, ``radio.n_subbands``,
    ``radio.blocks_per_subband``), each still defined once, in its own section. The channel section's
    fields read through (``setting.fc_ghz``)."""

    channel: ChannelParams = field(default_factory=ChannelParams)  # built when used: its sources register first
    deployment: DeploymentParams = DeploymentParams()
    radio: RadioParams = RadioParams()

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.channel, name)

    @property
    def speed_mps(self) -> float:
        return self.deployment.speed_mps

    @property
    def factory_size_m(self) -> float:
        return self.deployment.factory_size_m

    @property
    def n_subbands(self) -> int:
        return self.radio.n_subbands

    @property
    def blocks_per_subband(self) -> int:
        return self.radio.blocks_per_subband

    @property
    def frame_s(self) -> float:
        """Fading update period (s): one frame."""
        return FRAME_S

    @property
    def doppler_hz(self) -> float:
        """Maximum Doppler shift f_D = v f / c (Hz): 100 Hz at 3 m/s, 10 GHz."""
        return self.speed_mps * self.fc_ghz * 1e9 / SPEED_OF_LIGHT_MPS

    @property
    def rho(self) -> float:
        """Frame-to-frame AR(1) fading coefficient J0(2 pi f_D T) (about 0.904)."""
        return ar1_coefficient(self.doppler_hz, self.frame_s)

    @property
    def subband_shape(self) -> tuple[int, int]:
        """(L, K)."""
        return (self.n_subbands, self.blocks_per_subband)


def setting(params: ChannelParams | ChannelSetting) -> ChannelSetting:
    """``params`` as a :class:`ChannelSetting` (a bare channel section gets the other sections'
    defaults)."""
    return params if isinstance(params, ChannelSetting) else ChannelSetting(params)
