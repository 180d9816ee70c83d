"""Channels from gain tensors: the two file layouts, their validation against a scenario, and the
memory-mapped replay (``channel.source: tensor``; docs/MODEL.md §4.6).

A gain is the linear power gain of a link, path loss x shadowing x fading, without transmit power
(what :meth:`netsim.physics.channel.Channel.step` returns). Layouts (``channel.tensor.layout``):

* ``netsim`` (written by ``netsim run --export-gains DIR``, :mod:`netsim.physics.gains_export`): a directory
  holding ``manifest.json`` and, per episode e, ``episode-{e:07d}.npy`` of shape (F, 2, N, N, L, K):
  frame, direction (0 = UL, 1 = DL), receiver i, transmitter j, sub-band l, block k, i.e. the
  rx-major ``gain[r, i, j, l, k]`` of Channel.step without the lane axis (UL: sensor j -> AP i; DL:
  AP j -> actuator i). A directory of .npy files rather than one .npz: ``np.load(mmap_mode="r")``
  memory-maps a .npy but reads a member of an .npz into memory whole (decompressing it); and one file
  per episode lets a batch open only its own episodes, however batches, processes or machines split
  the run.
* ``itu`` (the ITU AI/ML challenge's snapshots): (T, K, N, N), ``gain[t, k, i, j]`` from AP i to
  device j. Either one file (a .npy, memory-mapped, or an .npz holding one array, read into memory)
  that every episode replays, or a directory of ``episode-{e:07d}.npy`` in that layout, one per
  episode. Mapping: k -> sub-band l (K = L), the same gain on every block; device j is subnetwork j's
  sensor and actuator; UL by reciprocity, gain_ul[i, j] = gain[t, l, i, j] (sensor j -> AP i) and
  DL gain_dl[i, j] = gain[t, l, j, i] (AP j -> actuator i).

In both layouts frame f replays row (snapshot) ``f // channel.tensor.hold_frames``; rows x hold must
cover the scenario's frames. The gains are cast to ``channel.dtype`` (exact when the file has it).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Literal, cast

import numpy as np
from pydantic import Field

from netsim.core.errors import UserError
from netsim.core.schema import Section, field_error
from netsim.physics.channel import (
    SHADOWING,
    SOURCES,
    Channel,
    ChannelParams,
    ChannelSetting,
    pathloss_los_db,
    setting,
)

__all__ = [
    "MANIFEST",
    "FORMAT",
    "TensorError",
    "episode_file",
    "check",
    "open_gains",
    "TensorParams",
    "tensor_params",
    "TensorChannel",
]

MANIFEST = "manifest.json"
FORMAT = "netsim-gains/1"
NETSIM_AXES = ("frame", "direction", "rx", "tx", "subband", "block")
ITU_AXES = ("snapshot", "subband", "ap", "device")
_SCAN_ELEMENTS = 1 << 24  # values checked at a time (64 MB of float32)


class TensorError(ValueError):
    """A gain tensor that does not fit the scenario; one line naming the file and the axis."""


def episode_file(directory: str | Path, episode: int) -> Path:
    """The file of one episode's gains in a tensor directory: ``episode-0000007.npy``."""
    return Path(directory) / f"episode-{int(episode):07d}.npy"


def open_gains(path: str | Path) -> np.ndarray:
    """The array of one tensor file: a .npy memory-mapped read-only, or the one array of an .npz
    (read into memory). TensorError naming the file if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise TensorError(f"{path}: no such file")
    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                if len(z.files) != 1:
                    raise TensorError(f"{path}: an .npz tensor holds exactly one array, not {len(z.files)}")
                return z[z.files[0]]
        return np.load(path, mmap_mode="r", allow_pickle=False)
    except TensorError:
        raise
    except (OSError, ValueError, EOFError) as exc:
        raise TensorError(f"{path}: not a NumPy .npy/.npz file ({' '.join(str(exc).split())})") from None


def read_manifest(directory: Path) -> dict:
    """The manifest of a netsim-layout directory (TensorError if missing or not one)."""
    p = directory / MANIFEST
    if not p.is_file():
        raise TensorError(f"{directory}: no {MANIFEST} (a netsim-layout tensor is a directory from --export-gains)")
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise TensorError(f"{p}: not a JSON manifest ({' '.join(str(exc).split())})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise TensorError(f"{p}: not a {FORMAT} manifest")
    return data


def tensor_params(params: ChannelParams | ChannelSetting) -> TensorParams:
    """The sub-section ``channel.tensor`` of a channel section or setting."""
    channel = params.channel if isinstance(params, ChannelSetting) else params
    return cast(TensorParams, channel.section("tensor"))


def _sources(params: ChannelParams, episodes: Sequence[int]) -> list[Path]:
    """The file each episode replays, (R,) paths (the same file for every episode of a one-file ITU
    tensor). TensorError if the path does not exist or (netsim layout) is not a directory."""
    tp = tensor_params(params)
    if tp.path is None:
        raise TensorError("needed with channel.source: tensor (a directory or a .npy/.npz file)")
    path = Path(tp.path)
    if not path.exists():
        raise TensorError(f"{path}: no such file or directory")
    if tp.layout == "netsim" and not path.is_dir():
        raise TensorError(f"{path}: a netsim-layout tensor is a directory (from --export-gains), not a file")
    if path.is_dir():
        return [episode_file(path, e) for e in episodes]
    return [path] * len(episodes)


def expected_shape(params: ChannelSetting, n_subnets: int, frames: int) -> tuple[tuple[int | None, ...], int]:
    """(shape with None where any length is allowed, the rows needed to cover ``frames``) of one
    episode's tensor in ``channel.tensor.layout``."""
    L, K = params.subband_shape
    tp = tensor_params(params)
    rows = math.ceil(frames / tp.hold_frames)
    if tp.layout == "itu":
        return (None, L, n_subnets, n_subnets), rows
    return (None, 2, n_subnets, n_subnets, L, K), rows


def _axis_names(params: ChannelSetting) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(axis names, what each length must equal) of the layout."""
    n = "deployment.n_subnets"
    if tensor_params(params).layout == "itu":
        return ITU_AXES, ("", "radio.n_subbands", n, n)
    return NETSIM_AXES, ("", "UL and DL", n, n, "radio.n_subbands", "radio.blocks_per_subband")


def _check_shape(path: Path, array: np.ndarray, params: ChannelSetting, n_subnets: int, frames: int) -> int:
    """Check one file's shape and dtype; returns the rows to scan."""
    names, what = _axis_names(params)
    want, rows = expected_shape(params, n_subnets, frames)
    tp = tensor_params(params)
    if array.ndim != len(want):
        raise TensorError(f"{path}: {array.ndim} axes, the {tp.layout} layout has {len(want)} ({', '.join(names)})")
    if array.dtype not in (np.float32, np.float64):
        raise TensorError(
            f"{path}: dtype {array.dtype}, gains are floats: float32 or float64 (convert the file with astype)"
        )
    for axis, (n, w) in enumerate(zip(array.shape, want)):
        if w is not None and n != w:
            raise TensorError(f"{path}: axis {axis} ({names[axis]}) has {n}, {what[axis]} = {w}")
    hold = tp.hold_frames
    if array.shape[0] * hold < frames:
        raise TensorError(
            f"{path}: axis 0 ({names[0]}) has {array.shape[0]} rows x channel.tensor.hold_frames {hold} "
            f"= {array.shape[0] * hold} frames, frames = {frames}"
        )
    return rows


@functools.lru_cache(maxsize=256)
def _scan(path: str, size: int, mtime_ns: int, rows: int) -> str | None:
    """The first gain of rows [0, rows) of a file that is negative, not finite or above 1 (0 dB), as a
    message, or None; a message too if every gain of those rows is 0. Cached per file version: a
    scenario is validated again in every batch's process."""
    array = open_gains(path)
    per_row = max(1, math.prod(array.shape[1:]))
    step = max(1, _SCAN_ELEMENTS // per_row)
    nonzero = False
    for start in range(0, rows, step):
        chunk = np.asarray(array[start : min(rows, start + step)])
        low, high = chunk.min(), chunk.max()
        nonzero = nonzero or bool(high > 0)
        if low >= 0 and high <= 1:  # min is NaN if a value is
            continue
        for ok, why in (
            ((chunk >= 0) & (chunk < np.inf), "gains must be finite and >= 0"),  # False for negative, inf and NaN
            (
                chunk <= 1,
                "a power gain is at most 1 (0 dB); the data look like a loss in dB (give 10 ** (-loss_db / 10))",
            ),
        ):
            if not ok.all():
                at = tuple(int(i) for i in np.unravel_index(int(np.argmin(ok)), chunk.shape))
                where = ", ".join(map(str, (at[0] + start, *at[1:])))
                return f"{path}: gain[{where}] = {chunk[at]}: {why}"
    if not nonzero:
        return f"{path}: every gain of rows 0 .. {rows - 1} is 0 (no link carries any power)"
    return None


def check(params: ChannelParams, scenario) -> None:
    """Check the tensor of ``params`` (a ``channel`` section with ``source: tensor``) against the
    scenario: it exists, each episode's file has the layout's shape with the scenario's N, L (and K in
    the netsim layout), enough rows for ``scenario.frames``, dtype float32 or float64, and gains finite,
    in [0, 1] and not all 0 on the rows the run replays. TensorError (one line, naming the file and the
    axis) otherwise."""
    s = ChannelSetting(params, scenario.deployment, scenario.radio)
    n, frames = scenario.deployment.n_subnets, scenario.frames
    sources = _sources(params, range(scenario.episodes))
    tp = tensor_params(params)
    if tp.layout == "netsim":
        read_manifest(Path(str(tp.path)))
    for e, path in enumerate(sources):
        if not path.is_file():
            raise TensorError(
                f"{path}: no such file (episodes = {scenario.episodes} needs one per episode, {e} included)"
            )
    for path in dict.fromkeys(sources):
        rows = _check_shape(path, open_gains(path), s, n, frames)
        st = path.stat()
        bad = _scan(str(path), st.st_size, st.st_mtime_ns, rows)
        if bad is not None:
            raise TensorError(bad)


class TensorParams(Section):
    """Sub-section ``channel.tensor``: the replayed gain tensor (``channel.source: tensor``; before
    this sub-section the keys were ``channel.tensor_path``, ``tensor_layout`` and ``tensor_hold_frames``,
    still read with the same meaning)."""

    path: str | None = Field(None, description="gain tensor to replay: a directory or a .npy/.npz file")
    layout: Literal["netsim", "itu"] = Field(
        "netsim",
        description="netsim: a directory written by `netsim run --export-gains`; itu: (T, K, N, N) snapshots of "
        "the ITU AI/ML challenge",
    )
    hold_frames: int = Field(
        1,
        gt=0,
        description="frames each row (snapshot) of the tensor is used for: frame f replays row f // hold",
        json_schema_extra={"unit": "frames"},
    )


@SOURCES.register("tensor")
class TensorChannel(Channel):
    """The subnetworks' UL and DL gains of R lanes replayed from a gain tensor (module docstring).

    Same interface as :class:`Channel`: ``step(ap, sensor, actuator)`` returns this frame's
    ``(gain_ul, gain_dl)``, each (R, N, N, L, K) linear in ``channel.dtype`` (new arrays each frame);
    the positions are not used. ``episodes`` (R,): the episode of each lane (its file). What is not a
    subnetwork gain still comes from the models: :attr:`shadowing_model` (the episode's field from
    its "shadowing" stream, drawn on first use, e.g. by the parent cell's links) and
    :meth:`pathloss_db`. The per-link diagnostics of Channel (``loss_ul_db``, ``d_ul``, ``los_ul``, ...)
    do not exist here.
    """

    Params = TensorParams

    def __init__(
        self,
        params: ChannelParams | ChannelSetting,
        n_subnets: int,
        rngs: Mapping[str, Sequence[np.random.Generator]],
        episodes: Sequence[int],
    ):
        self.params = params = setting(params)
        self.n_subnets = n = int(n_subnets)
        self.episodes = [int(e) for e in episodes]
        self.n_lanes = n_lanes = len(self.episodes)
        self.dtype = np.dtype(params.dtype)
        self.link_shape = (n_lanes, n, n)
        self.gain_shape = (n_lanes, n, n, *params.subband_shape)
        self._rngs = rngs
        self._pl_floor = float(pathloss_los_db(1.0, params.fc_ghz, 1.0))
        tp = tensor_params(params)
        self.hold, self.itu = tp.hold_frames, tp.layout == "itu"
        try:
            paths = _sources(params.channel, self.episodes)
            opened = {p: open_gains(p) for p in dict.fromkeys(paths)}
        except TensorError as exc:
            raise UserError(f"channel.tensor.path: {exc}") from None
        self.sources = [opened[p] for p in paths]  # (R,) arrays, memory-mapped
        self.frame = -1

    @classmethod
    def build(cls, params, n_subnets, rngs, episodes) -> TensorChannel:
        """The gains of ``episodes`` replayed."""
        return cls(params, n_subnets, rngs, episodes)

    @classmethod
    def check_scenario(cls, channel, scenario, where: str) -> None:
        """The tensor exists and matches the scenario's N, L, K and frames, its gains are finite and
        >= 0 (:func:`check`); the models' checks do not apply."""
        try:
            check(channel, scenario)
        except TensorError as exc:
            raise field_error(f"{where}.tensor.path", str(exc)) from None

    @functools.cached_property
    def shadowing_model(self):
        """The episode's shadowing field (as :class:`Channel`'s), drawn on first use."""
        return SHADOWING.get(self.params.shadowing)(self.params, self.n_lanes, self._rngs["shadowing"])

    def step(self, ap: np.ndarray, sensor: np.ndarray, actuator: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This frame's replayed (gain_ul, gain_dl), each (R, N, N, L, K) linear; positions unused."""
        self.frame += 1
        t = self.frame // self.hold
        gain_ul = np.empty(self.gain_shape, self.dtype)
        gain_dl = np.empty(self.gain_shape, self.dtype)
        for r, src in enumerate(self.sources):
            row = src[t]
            if self.itu:  # (L, N_ap, N_device): UL [i, j] = row[l, i, j], DL [i, j] = row[l, j, i]
                gain_ul[r] = row.transpose(1, 2, 0)[..., None]
                gain_dl[r] = row.transpose(2, 1, 0)[..., None]
            else:  # (2, N, N, L, K)
                gain_ul[r] = row[0]
                gain_dl[r] = row[1]
        return gain_ul, gain_dl
