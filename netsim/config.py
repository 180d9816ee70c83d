"""Scenario schema: YAML in, validated :class:`Scenario` out.

Every section has the paper's defaults (Table "Simulation parameters"), so an empty YAML file is the
paper's N = 15 paper-text scenario. Unknown keys are rejected; errors name the dotted field.
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from netsim.errors import UserError

ALL_PROTOCOLS = ("ideal", "fp", "random", "seq_greedy", "sisa", "sisa_pc", "cadic", "cadic_m")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class DeploymentConfig(_Strict):
    n_subnets: int = Field(15, gt=0)
    factory_size_m: float = Field(30.0, gt=0)
    subnet_radius_m: float = Field(2.0, gt=0)
    device_distance_m: tuple[float, float] = (1.0, 2.0)
    speed_mps: float = Field(3.0, ge=0)
    waypoint_range_m: tuple[float, float] = (2.0, 28.0)
    mobility: str = "rrwp"


class ChannelConfig(_Strict):
    fc_ghz: float = Field(10.0, gt=0)
    clutter_density: float = Field(0.35, gt=0, lt=1)
    clutter_size_m: float = Field(10.0, gt=0)
    min_distance_m: float = Field(1.0, gt=0)
    pl_floor_los_1m: bool = False
    los: str = "stochastic"
    shadowing: str = "correlated"
    sigma_los_db: float = Field(4.0, ge=0)
    sigma_nlos_db: float = Field(5.7, ge=0)
    sigma_shared_db: float = Field(3.38, ge=0)
    decorrelation_m: float = Field(10.0, gt=0)
    grid_step_m: float = Field(1.0, gt=0)
    fading: str = "rayleigh_ar1"


class RadioConfig(_Strict):
    n_subbands: int = Field(3, gt=0)
    blocks_per_subband: int = Field(3, gt=0)
    subcarriers_per_block: int = Field(12, gt=0)
    scs_hz: float = Field(480e3, gt=0)
    noise_figure_db: float = 10.0
    p_max_dbm: float = 0.0
    code_rate: float = Field(0.5, gt=0, le=1)
    slot_s: float = Field(1e-4, gt=0)
    ul_bytes: int = Field(64, gt=0)
    dl_bytes: int = Field(32, gt=0)
    success: str = "per_block"
    retransmission: bool = False
    dl_interference: Literal["delivered_ul", "ul_active"] = "delivered_ul"


class ControlConfig(_Strict):
    half_lengths_m: tuple[float, float] = (0.05, 0.1)
    sample_periods_frames: tuple[int, int] = (1, 3)
    plant1_probability: float = Field(0.5, ge=0, le=1)
    q_diag: tuple[float, float, float, float] = (1.0, 10.0, 10.0, 100.0)
    r: float = Field(0.1, gt=0)
    init_range: float = Field(0.2, ge=0)
    sensor_noise: float = Field(0.05, ge=0)

    @field_validator("sample_periods_frames")
    @classmethod
    def _positive_periods(cls, v: tuple[int, int]) -> tuple[int, int]:
        if min(v) <= 0:
            raise ValueError("sample periods must be positive")
        return v


class CadicConfig(_Strict):
    k0: float = Field(0.49, ge=0)
    k1: float = 16.0
    thresholds: tuple[float, ...] = (100.0, 186.0)
    chi: Literal["true", "predicted", "received"] = "predicted"
    min_power_dbm: float = -25.0

    @field_validator("chi", mode="before")
    @classmethod
    def _yaml_true(cls, v):
        return "true" if v is True else v  # `chi: true` (unquoted) reads as a YAML boolean

    @field_validator("thresholds")
    @classmethod
    def _increasing(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError("thresholds must be strictly increasing")
        return v


class SisaConfig(_Strict):
    period_frames: int = Field(10, gt=0)
    sweeps: int = Field(10, gt=0)
    ratio: Literal["victim", "transmitter"] = "victim"
    power_control_frames: Literal["period", "first"] = "period"
    pc_solver: Literal["batched", "slsqp"] = "batched"
    pc_noise: Literal["split", "unsplit"] = "split"  # unsplit: the authors' sigma^2 without the power split


class SeqGreedyConfig(_Strict):
    period_frames: int = Field(10, gt=0)
    interference: Literal["per_subband", "wideband"] = "per_subband"


class ProtocolsConfig(_Strict):
    cadic: CadicConfig = CadicConfig()
    sisa: SisaConfig = SisaConfig()
    seq_greedy: SeqGreedyConfig = SeqGreedyConfig()
    signalling_delay_frames: int = Field(1, ge=0)


class TraceConfig(_Strict):
    lanes: tuple[int, ...] = (0,)
    kinds: tuple[str, ...] | None = None


class Scenario(_Strict):
    name: str = "scenario"
    seed: int = 1
    episodes: int = Field(64, gt=0)
    frames: int = Field(1000, gt=0)
    protocols: tuple[str, ...] = ALL_PROTOCOLS
    batch: int = Field(64, gt=0)
    deployment: DeploymentConfig = DeploymentConfig()
    channel: ChannelConfig = ChannelConfig()
    radio: RadioConfig = RadioConfig()
    control: ControlConfig = ControlConfig()
    protocol: ProtocolsConfig = ProtocolsConfig()
    trace: TraceConfig = TraceConfig()

    @field_validator("protocols")
    @classmethod
    def _known_protocols(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        from protocols import PROTOCOLS

        if not v:
            raise ValueError("at least one protocol is needed")
        for name in v:
            if name not in PROTOCOLS:
                raise ValueError(f"unknown protocol {name!r} (known: {', '.join(PROTOCOLS.names())})")
        if len(set(v)) != len(v):
            raise ValueError("protocols listed twice")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "Scenario":
        n_thr = len(self.protocol.cadic.thresholds)
        if n_thr != self.radio.n_subbands - 1:
            raise ValueError(
                f"protocol.cadic.thresholds: {n_thr} given, n_subbands - 1 = {self.radio.n_subbands - 1} needed"
            )
        return self

    def to_yaml(self) -> str:
        return yaml.safe_dump(_plain(self.model_dump(mode="json")), sort_keys=False)


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _format_error(err: ValidationError, source: str) -> str:
    """The first validation error as one line: ``source: dotted.field: message (and n more)``."""
    errors = err.errors()
    first = errors[0]
    field = ".".join(str(p) for p in first["loc"]) or "(top level)"
    msg = first["msg"]
    if first["type"] == "extra_forbidden":
        msg = "unknown key"
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return " ".join(f"{source}: {field}: {msg}{more}".split())


def parse_value(text: str) -> Any:
    """A ``--set key=value`` value, read as YAML (numbers, booleans, lists)."""
    return yaml.safe_load(text)


def apply_overrides(data: dict, overrides: dict[str, Any]) -> dict:
    """Set dotted keys (``protocol.cadic.k0``) in a nested mapping; returns a new mapping."""
    out = copy.deepcopy(data)
    for dotted, value in overrides.items():
        node = out
        parts = dotted.split(".")
        for part in parts[:-1]:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise UserError(f"--set {dotted}: {part} is not a section")
            node = child
        node[parts[-1]] = value
    return out


def command_line_overrides(set_items=None, set_files=None) -> dict:
    """Dotted-key overrides from ``--set-file`` mappings, then ``--set key=value`` items."""
    out: dict = {}
    for path in set_files or []:
        for k, v in load_mapping(path).items():
            out[str(k)] = v
    for item in set_items or []:
        if "=" not in item:
            raise UserError(f"--set {item}: expected dotted.key=value")
        key, value = item.split("=", 1)
        out[key.strip()] = parse_value(value)
    return out


def _read_text(p: Path) -> str:
    """The text of a scenario (or --set-file) file; UserError naming the file if it is not one."""
    if p.is_dir():
        raise UserError(f"{p}: is a directory, not a scenario file")
    if not p.exists():
        raise UserError(f"{p}: no such file")
    if not p.is_file():
        raise UserError(f"{p}: not a regular file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise UserError(f"{p}: cannot read ({exc.strerror})") from None
    if not raw.strip():
        raise UserError(f"{p}: the file is empty (a scenario names at least one key, e.g. `name: my-run`)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UserError(f"{p}: not a text file (byte {exc.start} is not UTF-8); a scenario is YAML") from None


def load_mapping(path: str | Path) -> dict:
    """A YAML file that must hold a mapping of keys to values (a scenario or a --set-file)."""
    p = Path(path)
    text = _read_text(p)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or getattr(exc, "reason", None) or type(exc).__name__
        raise UserError(f"{p}:{where} malformed YAML ({' '.join(str(problem).split())})") from None
    except RecursionError:
        raise UserError(f"{p}: malformed YAML (nested too deeply)") from None
    if data is None:
        raise UserError(f"{p}: the file holds no keys (only comments); a scenario names at least one key")
    if not isinstance(data, dict):
        raise UserError(f"{p}: the scenario must be a mapping of keys to values, not a {type(data).__name__}")
    bad = [k for k in data if not isinstance(k, str)]
    if bad:
        raise UserError(f"{p}: key {bad[0]!r} is not a name (keys are words like `episodes`)")
    return data


def build(data: dict, source: str = "scenario") -> Scenario:
    """Validate a nested mapping; UserError naming ``source`` and the dotted field."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise UserError(_format_error(err, source)) from None
    except (TypeError, ValueError, KeyError) as exc:  # a validator that met a value it did not expect
        raise UserError(f"{source}: invalid scenario ({type(exc).__name__}: {exc})") from None


def load(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read, override (dotted keys) and validate a scenario file."""
    data = load_mapping(path)
    if overrides:
        data = apply_overrides(data, overrides)
    return build(data, str(path))
