"""Scenario schema: YAML in, validated :class:`Scenario` out.

The sections are the physics' own parameter classes (``DeploymentParams``, ``ChannelParams``,
``RadioParams``, ``ControlParams``) and each registered protocol's ``Params``: one definition per
field, with its default (the paper's Table "Simulation parameters", so an empty mapping is the paper's
N = 15 scenario), range, description and unit. Model and protocol names are checked against their
registries when the scenario is read. Unknown keys are rejected; errors name the dotted field.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, ClassVar, Literal

import yaml
from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from netsim.core.errors import UserError
from netsim.core.registry import Registry
from netsim.core.schema import RegistrySection, Section, field_error, first_error, section_input
from netsim.physics.channel import ChannelParams
from netsim.physics.channel.params import OLD_KEYS as OLD_CHANNEL_KEYS
from netsim.physics.control import ControlParams
from netsim.physics.deployment import DeploymentParams
from netsim.physics.radio import RadioParams


def registered_protocols() -> tuple[str, ...]:
    """The paper's protocols (``in_paper``), in registration order: the default of ``protocols``.
    Other registered protocols (the field's baselines, plugins) run only when named."""
    from netsim.protocols import PROTOCOLS

    return tuple(name for name in PROTOCOLS if PROTOCOLS.get(name).in_paper)


def protocol_sections() -> dict[str, type[BaseModel]]:
    """Section name under ``protocol.`` -> its parameter model, from the registered protocols (in
    registration order; protocols that share a section share one model)."""
    return ProtocolsConfig.sub_sections()


def _ideal_delay_default() -> int:
    """The default of ``signalling.ideal.delay_frames`` (stated once, in the ideal transport)."""
    from netsim.engine.transport import TRANSPORTS

    return TRANSPORTS.get("ideal").Params.model_fields["delay_frames"].default


def transport_sections() -> dict[str, type[BaseModel]]:
    """Section name under ``signalling.`` -> its parameter model, one per registered transport."""
    return SignallingConfig.sub_sections()


class ProtocolsConfig(RegistrySection):
    """Section ``protocol``: ``signalling_delay_frames`` and one sub-section per registered protocol
    section (``protocol.cadic``, ``protocol.sisa``, ...), each validated by its protocol's ``Params``
    (absent ones get their defaults). Read as attributes: ``sc.protocol.cadic.k0``."""

    unknown: ClassVar[str] = "unknown protocol section"

    signalling_delay_frames: int = Field(
        default_factory=lambda: _ideal_delay_default(),
        ge=0,
        description="the old name of signalling.ideal.delay_frames (accepted; always set to it when read)",
        json_schema_extra={"unit": "frames"},
    )

    @classmethod
    def registry(cls) -> Registry:
        from netsim.protocols.base import PROTOCOLS

        return PROTOCOLS


class SignallingConfig(RegistrySection):
    """Section ``signalling``: which transport carries the signalling messages (``transport`` for
    CHANNEL_REPORT, ALLOCATION and PARAMS; ``kinds`` overrides it per kind, e.g.
    ``{ALLOCATION: backhaul}``), ``ref_detection_db``, and one sub-section per registered transport
    (``signalling.ideal``, ``signalling.backhaul``, ...) validated by its ``Params`` (docs/MODEL.md §8)."""

    unknown: ClassVar[str] = "unknown signalling key or transport section"

    transport: str = Field("ideal", description="transport of every signalling kind (a registered transport)")
    kinds: dict[str, str] = Field(
        default_factory=dict, description="per-kind transport overrides: CHANNEL_REPORT, ALLOCATION or PARAMS -> name"
    )
    ref_detection_db: float = Field(
        float("-inf"),
        allow_inf_nan=True,
        description="SINR a reference signal needs at a listener to be heard (-inf: always heard, inf: never; "
        "else in [-300, 300])",
        json_schema_extra={"unit": "dB"},
    )
    ref_missed: Literal["auto", "removed", "sensed"] = Field(
        "auto",
        description="a reference signal a listener misses: its power is removed from what it senses, or still "
        "sensed (detection only tells who sent it); auto: sensed where a signalling kind is not on ideal",
    )

    @classmethod
    def registry(cls) -> Registry:
        from netsim.engine.transport import TRANSPORTS

        return TRANSPORTS

    @field_validator("ref_detection_db")
    @classmethod
    def _detection_range(cls, v: float) -> float:
        if math.isnan(v) or (math.isfinite(v) and abs(v) > 300):
            raise ValueError(f"must be -inf, inf or a number in [-300, 300], got {v}")
        return v

    @classmethod
    def prepare(cls, data: dict, sections: dict[str, type[BaseModel]]) -> dict:
        """``transport`` and every ``kinds`` entry name a registered transport; the kinds are
        upper-cased."""
        from netsim.engine.message import TRANSPORTED

        known_t = ", ".join(sections)
        if isinstance(data.get("transport"), str) and data["transport"] not in sections:
            raise field_error("transport", f"unknown transport {data['transport']!r} (known: {known_t})")
        kinds = data.get("kinds") or {}
        if not isinstance(kinds, dict):
            raise field_error("kinds", "expected a mapping of message kind to transport")
        carried = [k.value for k in TRANSPORTED]
        fixed = {}
        for kind, name in kinds.items():
            k = str(kind).upper()
            if k not in carried:
                raise field_error(f"kinds.{kind}", f"not a transported kind (known: {', '.join(carried)})")
            if not isinstance(name, str) or name not in sections:
                raise field_error(f"kinds.{kind}", f"unknown transport {name!r} (known: {known_t})")
            fixed[k] = name
        return {**data, "kinds": fixed} if "kinds" in data else data

    def missed_references_sensed(self) -> bool:
        """Whether a missed reference signal's power still reaches what the listener senses
        (``ref_missed``; ``auto``: where any transported kind is not on ``ideal``)."""
        if self.ref_missed != "auto":
            return self.ref_missed == "sensed"
        from netsim.engine.message import TRANSPORTED

        return any(self.transport_for(k.value) != "ideal" for k in TRANSPORTED)

    def transport_for(self, kind: str) -> str:
        """The transport that carries messages of ``kind`` (a Kind value)."""
        return self.kinds.get(kind, self.transport)


def _old_delay_key(data: Any) -> Any:
    """``protocol.signalling_delay_frames`` (the old key) means ``signalling.ideal.delay_frames``; the
    two are set to the one given (error if both are given and differ), or to the ideal's default."""
    if not isinstance(data, dict):
        return data
    proto, sig = data.get("protocol"), data.get("signalling")
    proto = dict(proto) if isinstance(proto, dict) else proto
    sig = dict(sig) if isinstance(sig, dict) else sig
    old = proto.get("signalling_delay_frames") if isinstance(proto, dict) else None
    ideal = sig.get("ideal") if isinstance(sig, dict) else None
    new = ideal.get("delay_frames") if isinstance(ideal, dict) else getattr(ideal, "delay_frames", None)
    if old is not None and new is not None and old != new:
        raise field_error(
            "signalling.ideal.delay_frames",
            f"{new} differs from protocol.signalling_delay_frames {old} (its old name): give one",
        )
    if isinstance(ideal, BaseModel) or (proto is not None and not isinstance(proto, dict)):
        return data
    if sig is None:
        sig = {}
    if not isinstance(sig, dict):
        return data  # pydantic reports the wrong type
    value = new if new is not None else old
    if value is None:
        value = _ideal_delay_default()
    sig["ideal"] = {**(ideal or {}), "delay_frames": value}
    proto = {} if proto is None else proto
    proto["signalling_delay_frames"] = value
    return {**data, "protocol": proto, "signalling": sig}


#: the sparse source's keys of before ``channel.sparse`` (old key in ``radio`` -> key in ``channel.sparse``)
OLD_SPARSE_KEYS = {"interference_floor_db": "floor_db", "neighbour_refresh_frames": "refresh_frames"}


def _old_floor(v: Any) -> float | None:
    """The old ``radio.interference_floor_db``: None for off (YAML 1.1 reads a bare ``off`` as false), else
    its number; an error naming it for anything else (a bare ``on``, a number above 0 dB, not finite)."""
    why = "must be off or a finite number <= 0 (dB relative to the noise)"
    if v is False or v == "off":
        return None
    try:
        number = float(v) if not isinstance(v, bool) else math.nan
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number) or number > 0:
        raise field_error("radio.interference_floor_db", f"{why}, not {v}")
    return number


def _old_sparse_keys(data: Any) -> Any:
    """The old keys of the sparse source (:data:`OLD_SPARSE_KEYS`, in ``radio``) mean those of
    ``channel.sparse``; a floor that is a number also selects the source (``model`` becomes ``sparse``).
    An error names both keys where one is given twice, differently, and the floor where it is off for
    ``channel.source: sparse``."""
    if not isinstance(data, dict) or not isinstance(data.get("radio"), dict):
        return data
    radio = dict(data["radio"])
    old = {k: radio.pop(k) for k in OLD_SPARSE_KEYS if k in radio}
    if not old:
        return data
    channel = section_input(data.get("channel"))
    channel = {} if channel is None else channel
    if not isinstance(channel, dict):
        return data  # pydantic reports the wrong type
    channel = dict(channel)
    sparse = section_input(channel.get("sparse"))
    sparse = {} if sparse is None else sparse
    if not isinstance(sparse, dict):
        return data  # the sub-section reports the wrong type
    sparse = dict(sparse)
    if "interference_floor_db" in old:
        floor = _old_floor(old.pop("interference_floor_db"))
        source = channel.get("source", ChannelParams.model_fields["source"].default)
        if floor is None and source == "sparse":
            raise field_error(
                "radio.interference_floor_db",
                "is off, but channel.source is sparse: give one (the exact path is model)",
            )
        if floor is not None:
            old["interference_floor_db"] = floor
            if source == "model":
                channel["source"] = "sparse"
    for key, value in old.items():
        new = OLD_SPARSE_KEYS[key]
        if new in sparse and sparse[new] != value:
            raise field_error(
                f"channel.sparse.{new}", f"{sparse[new]!r} differs from radio.{key} {value!r} (its old name): give one"
            )
        sparse[new] = value
    return {**data, "radio": radio, "channel": {**channel, "sparse": sparse}}


class TraceConfig(Section):
    """Section ``trace``: which lanes and message kinds the message trace records."""

    lanes: tuple[int, ...] = Field((0,), description="lanes (episode indices within the run) whose messages are traced")
    kinds: tuple[str, ...] | None = Field(None, description="message kinds to trace (None: all)")

    @field_validator("lanes")
    @classmethod
    def _non_negative(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if any(lane < 0 for lane in v):
            raise ValueError(f"lanes must be non-negative, got {list(v)}")
        return v

    @field_validator("kinds")
    @classmethod
    def _known_kinds(cls, v: tuple[str, ...] | None) -> tuple[str, ...] | None:
        if v is None:
            return v
        from netsim.engine.message import Kind

        known = [k.value for k in Kind]
        out = tuple(str(k).upper() for k in v)
        for k in out:
            if k not in known:
                raise ValueError(f"unknown message kind {k!r} (known: {', '.join(known)})")
        return out


class Scenario(Section):
    """A whole scenario: run settings, then the sections (every field has its default, so ``{}`` is
    the paper's N = 15 scenario). Validation checks every name against its registry."""

    # the run settings: what each is to a study (its "study" role: netsim/studies/identity.py)
    name: str = Field(
        "scenario", description="name of the scenario (used in outputs)", json_schema_extra={"study": "label"}
    )
    seed: int = Field(1, ge=0, description="master seed of every random stream", json_schema_extra={"study": "sample"})
    episodes: int = Field(
        64, gt=0, description="number of episodes (lanes) of the run", json_schema_extra={"study": "size"}
    )
    frames: int = Field(1000, gt=0, description="frames per episode", json_schema_extra={"unit": "frames"})
    protocols: tuple[str, ...] = Field(
        default_factory=registered_protocols,
        description="protocols to run (default: the paper's eight)",
        json_schema_extra={"study": "selection"},
    )
    batch: int = Field(
        64, gt=0, description="episodes simulated at once (lanes per batch)", json_schema_extra={"study": "split"}
    )
    deployment: DeploymentParams = DeploymentParams()
    channel: ChannelParams = Field(default_factory=ChannelParams)
    radio: RadioParams = RadioParams()
    control: ControlParams = ControlParams()
    protocol: ProtocolsConfig = Field(default_factory=ProtocolsConfig)
    signalling: SignallingConfig = Field(default_factory=SignallingConfig)
    trace: TraceConfig = Field(TraceConfig(), json_schema_extra={"study": "record"})

    @model_validator(mode="before")
    @classmethod
    def _old_keys(cls, data: Any) -> Any:
        return _old_sparse_keys(_old_delay_key(data))

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        """A name is a file name (runs/NAME, runs/sweep-NAME, ...): never a path out of runs/ or runs/ itself."""
        if not v.strip() or v in (".", "..") or any(c in v for c in "/\\") or not v.isprintable():
            raise ValueError(f"{v!r} is not a safe file name (not empty, not . or .., no / \\ or control characters)")
        return v

    @field_validator("protocols")
    @classmethod
    def _known_protocols(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        from netsim.protocols import PROTOCOLS

        if not v:
            raise ValueError("at least one protocol is needed")
        for name in v:
            PROTOCOLS.check(name)
        if len(set(v)) != len(v):
            twice = sorted({n for n in v if v.count(n) > 1})
            raise ValueError(f"protocols listed twice: {', '.join(twice)}")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        self.channel.check_scenario(self, "channel")  # a replayed gain tensor against N, L, K and frames
        self.control.check_scenario(self, "control")  # a mapping of plants against N
        self._check_devices()
        if self.radio.arithmetic == "float32" and self.channel.dtype != "float32":
            raise field_error("radio.arithmetic", f"float32 needs channel.dtype: float32, not {self.channel.dtype}")
        for name in self.run_sections():
            check = getattr(self.protocol.section(name), "check_scenario", None)
            if check is not None:  # a protocol's cross-section checks (e.g. CADIC's L - 1 thresholds)
                check(self, f"protocol.{name}")
        for name in transport_sections():
            check = getattr(self.signalling.section(name), "check_scenario", None)
            if check is not None:  # a transport's cross-section checks (e.g. the backhaul's edge list)
                check(self, f"signalling.{name}")
        bad = [lane for lane in self.trace.lanes if lane >= self.episodes]
        if bad:
            raise field_error(
                "trace.lanes", f"lane {bad[0]} is not among the run's episodes (0 .. {self.episodes - 1})"
            )
        return self

    def _check_devices(self) -> None:
        """M = ``deployment.devices_per_subnet`` against the slot (mini-slots), the sub-bands (their split)
        and what each run protocol supports (``Protocol.max_devices``)."""
        from netsim.protocols import PROTOCOLS

        M, key = self.deployment.devices_per_subnet, "deployment.devices_per_subnet"
        if M == 1:
            return
        radio = self.radio
        if radio.device_scheduling == "minislot" and M > radio.symbols_per_slot:
            raise field_error(
                key,
                f"{M} mini-slots are more than the {radio.symbols_per_slot} OFDM symbols of a slot "
                f"(radio.slot_s, radio.scs_hz)",
            )
        if radio.device_scheduling == "subband" and M > radio.n_subbands:
            raise field_error(key, f"{M} devices cannot split radio.n_subbands = {radio.n_subbands} sub-bands")
        if radio.ack and (why := radio.ack_minislots_error(M)) is not None:
            raise field_error(key, why)
        if self.channel.source not in ("model", "sparse"):  # a replayed tensor holds one link per subnetwork pair
            raise field_error(
                key, f"{M} devices per subnetwork are not run with channel.source {self.channel.source} (model, sparse)"
            )
        for name in self.protocols:
            cls = PROTOCOLS.get(name)
            if M > cls.max_devices:
                raise field_error(
                    key, f"{M} devices per subnetwork: protocol {name!r} runs at most {cls.max_devices} (not yet more)"
                )
            if cls.needs_ack is True and (why := radio.ack_minislots_error(M)) is not None:  # a class that always asks
                raise field_error(key, f"{why}: protocol {name!r} needs ACKs")

    def run_sections(self) -> list[str]:
        """The sections under ``protocol.`` that the run's protocols read (each once, in the order of
        ``protocols``): only these are checked against the rest of the scenario (e.g. CADIC's
        thresholds against L), so a section of a protocol that does not run blocks nothing."""
        from netsim.protocols import PROTOCOLS

        out: list[str] = []
        for name in self.protocols:
            section = getattr(PROTOCOLS.get(name), "section", None)
            if section is not None and section not in out:
                out.append(section)
        return out

    def to_yaml(self) -> str:
        from netsim.core import files

        return files.dump_yaml(_plain(self.model_dump(mode="json")), sort_keys=False)


def sections() -> dict[str, type[BaseModel]]:
    """Dotted section name -> its model: deployment, channel and ``channel.<source>`` for every
    registered channel source with parameters, radio, control, protocol, then
    ``protocol.<name>`` for every registered protocol section, signalling and ``signalling.<name>``
    for every registered transport, then trace (the run settings are the
    other fields of :class:`Scenario`). For ``netsim list keys``: each field's default, constraints,
    ``description`` and ``json_schema_extra["unit"]``."""
    out: dict[str, type[BaseModel]] = {}
    for name, f in Scenario.model_fields.items():
        if isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel):
            out[name] = f.annotation
            if issubclass(f.annotation, RegistrySection):
                out.update({f"{name}.{k}": v for k, v in f.annotation.sub_sections().items()})
    return out


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _format_error(err: ValidationError, source: str) -> str:
    """The first validation error as one line: ``source: dotted.field: message (and n more)``."""
    field, msg = first_error(err)
    more = f" (and {len(err.errors()) - 1} more)" if len(err.errors()) > 1 else ""
    line = f"{source}: {field}: {msg}{more}" if field else f"{source}: {msg}{more}"
    return " ".join(line.split())


def parse_value(text: str) -> Any:
    """A ``--set key=value`` value, read as YAML (numbers, booleans, lists)."""
    return yaml.safe_load(text)


#: dotted keys that were renamed (old -> new) and are still read (netsim.physics.channel.params.OLD_KEYS,
#: :func:`_old_delay_key`)
RENAMED = {f"channel.{old}": f"channel.tensor.{new}" for old, new in OLD_CHANNEL_KEYS.items()}
RENAMED["protocol.signalling_delay_frames"] = "signalling.ideal.delay_frames"
RENAMED["radio.neighbour_refresh_frames"] = "channel.sparse.refresh_frames"  # (the floor also selects the source)


def _pop(data: dict, dotted: str) -> None:
    node: Any = data
    *parents, last = dotted.split(".")
    for part in parents:
        node = node.get(part) if isinstance(node, dict) else None
    if isinstance(node, dict):
        node.pop(last, None)


def apply_overrides(data: dict, overrides: dict[str, Any]) -> dict:
    """Set dotted keys (``protocol.cadic.k0``) in a nested mapping; returns a new mapping. A renamed key
    (:data:`RENAMED`) set under either name replaces the mapping's value under the other."""
    out = copy.deepcopy(data)
    for dotted, value in overrides.items():
        for old, new in RENAMED.items():
            if dotted in (old, new):
                _pop(out, new if dotted == old else old)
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


def build(data: dict, origin: str = "scenario") -> Scenario:
    """Validate a nested mapping; UserError naming ``origin`` (the file) and the dotted field."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise UserError(_format_error(err, origin)) from None
    except (TypeError, ValueError, KeyError) as exc:  # a validator that met a value it did not expect
        raise UserError(f"{origin}: invalid scenario ({type(exc).__name__}: {exc})") from None


def load(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read, override (dotted keys) and validate a scenario file."""
    data = load_mapping(path)
    if overrides:
        data = apply_overrides(data, overrides)
    return build(data, str(path))
