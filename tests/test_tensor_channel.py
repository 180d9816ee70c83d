"""Channels from gain tensors (netsim/physics/tensor.py, netsim/physics/gains_export.py; docs/MODEL.md §4.6):
a run replaying its own exported gains gives exactly its own results; the export is the channel's
gains in the documented axis order; the ITU snapshot layout maps k -> sub-band, every block, UL by
reciprocity and DL transposed, each snapshot held for channel.tensor.hold_frames; bad tensors are refused by
validate exactly as by run, in one line naming the file and the axis, exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from netsim.cli import main
from netsim.physics import tensor
from netsim.physics.channel import ChannelSetting
from netsim.physics.tensor import TensorChannel
from netsim.physics.world import World
from netsim.scenario import config

N, L, K, FRAMES = 3, 2, 2, 12
TINY = f"""\
name: tiny
episodes: 2
frames: {FRAMES}
batch: 1
protocols: [fp, random, sisa, cadic]
deployment: {{n_subnets: {N}}}
radio: {{n_subbands: {L}, blocks_per_subband: {K}}}
protocol: {{cadic: {{thresholds: [100.0]}}}}
"""


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY)
    return p


def _run(scenario: Path, out: Path, *extra: str) -> None:
    assert main(["run", str(scenario), "--out", str(out), "--workers", "1", "--quiet", "--no-figures", *extra]) == 0


def test_replaying_its_own_exported_gains_gives_exactly_its_own_results(scenario, tmp_path, capsys):
    gains = tmp_path / "gains"
    _run(scenario, tmp_path / "model", "--export-gains", str(gains))  # two batches of one episode
    assert sorted(p.name for p in gains.iterdir()) == ["episode-0000000.npy", "episode-0000001.npy", "manifest.json"]
    _run(scenario, tmp_path / "replay", "--set", "channel.source=tensor", "--set", f"channel.tensor.path={gains}")
    capsys.readouterr()
    for name in ("plants.parquet", "costs.parquet", "usage.parquet"):
        assert (tmp_path / "model" / name).read_bytes() == (tmp_path / "replay" / name).read_bytes(), name
    # and a replay of other gains gives other results (the replay is what the run sees)
    for f in gains.glob("episode-*.npy"):
        g = np.load(f, mmap_mode="r+")
        g[:, 0] *= 1e-3  # UL 30 dB weaker
        g.flush()
    _run(scenario, tmp_path / "weaker", "--set", "channel.source=tensor", "--set", f"channel.tensor_path={gains}")
    assert (tmp_path / "model" / "plants.parquet").read_bytes() != (tmp_path / "weaker" / "plants.parquet").read_bytes()


def test_the_export_is_the_channels_gains_rx_major_frame_by_frame(scenario, tmp_path, capsys):
    gains = tmp_path / "gains"
    _run(scenario, tmp_path / "run", "--export-gains", str(gains), "--set", "protocols=[fp]")
    capsys.readouterr()
    manifest = json.loads((gains / "manifest.json").read_text())
    assert manifest["axes"] == ["frame", "direction", "rx", "tx", "subband", "block"]
    assert (manifest["n_subnets"], manifest["n_subbands"], manifest["blocks_per_subband"]) == (N, L, K)
    assert (manifest["frames"], manifest["episodes"], manifest["dtype"]) == (FRAMES, 2, "float32")
    files = [np.load(tensor.episode_file(gains, e), mmap_mode="r") for e in (0, 1)]
    assert all(f.shape == (FRAMES, 2, N, N, L, K) and f.dtype == np.float32 for f in files)
    world = World(config.load(scenario), [0, 1])
    for frame in range(FRAMES):
        world.advance()
        for r in (0, 1):
            np.testing.assert_array_equal(files[r][frame, 0], world.gain_ul[r])
            np.testing.assert_array_equal(files[r][frame, 1], world.gain_dl[r])


def _itu(T: int, n_subbands: int = L, n: int = N) -> np.ndarray:
    """A recognisable (T, K, N, N) tensor: gain[t, k, i, j] = 1000 t + 100 k + 10 i + j + 1."""
    t, k, i, j = np.meshgrid(*(np.arange(s) for s in (T, n_subbands, n, n)), indexing="ij")
    return (1000.0 * t + 100 * k + 10 * i + j + 1).astype(np.float32)


@pytest.mark.parametrize("per_episode", [False, True])
def test_itu_snapshots_map_to_subbands_blocks_directions_and_held_frames(tmp_path, per_episode):
    hold, T = 3, 4  # 4 snapshots held 3 frames cover the 12 frames
    unit = 2.0**-20  # power gains are at most 1: the recognisable integers scaled exactly (a power of 2)
    itu = _itu(T) * np.float32(unit)
    if per_episode:  # a directory of one file per episode (episode 1's gains are 10x episode 0's)
        path = tmp_path / "itu"
        path.mkdir()
        np.save(tensor.episode_file(path, 0), itu)
        np.save(tensor.episode_file(path, 1), 10 * itu)
    else:  # one file, every episode replays it
        path = tmp_path / "itu.npy"
        np.save(path, itu)
    sc = config.build(
        {
            "frames": FRAMES,
            "episodes": 2,
            "deployment": {"n_subnets": N},
            "radio": {"n_subbands": L, "blocks_per_subband": K},
            "protocol": {"cadic": {"thresholds": [100.0]}},
            "channel": {
                "source": "tensor",
                "tensor": {"layout": "itu", "path": str(path), "hold_frames": hold},
            },
        }
    )
    ch = TensorChannel(ChannelSetting(sc.channel, sc.deployment, sc.radio), N, {}, [0, 1])
    scale = np.array([1.0, 10.0 if per_episode else 1.0]) * unit
    for frame in range(FRAMES):
        ul, dl = ch.step(None, None, None)  # type: ignore[arg-type]
        assert ul.shape == dl.shape == (2, N, N, L, K) and ul.dtype == np.float32
        t = frame // hold
        for r, i, j, l, k in np.ndindex(2, N, N, L, K):
            assert ul[r, i, j, l, k] == scale[r] * (1000 * t + 100 * l + 10 * i + j + 1)  # AP i <- device j
            assert dl[r, i, j, l, k] == scale[r] * (1000 * t + 100 * l + 10 * j + i + 1)  # device i <- AP j


def test_a_run_replays_an_itu_tensor_and_exports_it_in_the_netsim_layout(scenario, tmp_path, capsys):
    """(With the flat keys of before ``channel.tensor``, which still mean its keys.)"""
    itu = _itu(FRAMES // 2) * 1e-9
    np.save(tmp_path / "itu.npy", itu)
    flags = ["--set", "channel.source=tensor", "--set", "channel.tensor_layout=itu", "--set", "protocols=[fp]"]
    flags += ["--set", f"channel.tensor_path={tmp_path / 'itu.npy'}", "--set", "channel.tensor_hold_frames=2"]
    _run(scenario, tmp_path / "run", *flags, "--export-gains", str(tmp_path / "gains"))
    capsys.readouterr()
    g = np.load(tensor.episode_file(tmp_path / "gains", 1))
    np.testing.assert_array_equal(g[5, 0], np.repeat(itu[2].transpose(1, 2, 0)[..., None], K, axis=-1))
    np.testing.assert_array_equal(g[5, 1], np.repeat(itu[2].transpose(2, 1, 0)[..., None], K, axis=-1))


def _bad_netsim(
    tmp_path: Path, shape=(FRAMES, 2, N, N, L, K), dtype="float32", value=None, manifest=True, fill=1e-6
) -> str:
    d = tmp_path / "bad"
    d.mkdir()
    if manifest:
        (d / "manifest.json").write_text(json.dumps({"format": tensor.FORMAT}))
    for e in (0, 1):
        a = np.full(shape, fill, dtype)
        if value is not None and e == 1:
            a[3, 1, 0, 2, 1, 0] = value
        np.save(tensor.episode_file(d, e), a)
    return str(d)


def _bad_itu(tmp_path: Path, array: np.ndarray, name: str = "itu.npy") -> str:
    p = tmp_path / name
    if name.endswith(".npz"):
        np.savez(p, a=array, b=array)
    else:
        np.save(p, array)
    return str(p)


BAD = {
    "no path": (lambda t: None, "netsim", "needed with channel.source: tensor"),
    "missing": (lambda t: str(t / "nowhere"), "netsim", "nowhere: no such file or directory"),
    "not a directory": (lambda t: _bad_itu(t, _itu(FRAMES)), "netsim", "a netsim-layout tensor is a directory"),
    "no manifest": (lambda t: _bad_netsim(t, manifest=False), "netsim", "no manifest.json"),
    "N": (lambda t: _bad_netsim(t, shape=(FRAMES, 2, N + 1, N + 1, L, K)), "netsim", "axis 2 (rx) has 4"),
    "L": (lambda t: _bad_netsim(t, shape=(FRAMES, 2, N, N, L + 1, K)), "netsim", "axis 4 (subband) has 3"),
    "blocks": (lambda t: _bad_netsim(t, shape=(FRAMES, 2, N, N, L, 1)), "netsim", "axis 5 (block) has 1"),
    "frames": (lambda t: _bad_netsim(t, shape=(FRAMES - 1, 2, N, N, L, K)), "netsim", "axis 0 (frame) has 11 rows"),
    "axes": (lambda t: _bad_netsim(t, shape=(FRAMES, N, N, L, K)), "netsim", "5 axes, the netsim layout has 6"),
    "dtype": (lambda t: _bad_netsim(t, dtype="int32"), "netsim", "dtype int32, gains are floats"),
    "negative": (lambda t: _bad_netsim(t, value=-1.0), "netsim", "gain[3, 1, 0, 2, 1, 0] = -1.0: gains must be finite"),
    "nan": (lambda t: _bad_netsim(t, value=np.nan), "netsim", "gain[3, 1, 0, 2, 1, 0] = nan"),
    "inf": (lambda t: _bad_netsim(t, value=np.inf), "netsim", "= inf: gains must be finite and >= 0"),
    "itu K != L": (lambda t: _bad_itu(t, _itu(FRAMES, L + 1)), "itu", "axis 1 (subband) has 3, radio.n_subbands = 2"),
    "itu N": (lambda t: _bad_itu(t, _itu(FRAMES, n=N + 1)), "itu", "axis 2 (ap) has 4, deployment.n_subnets = 3"),
    "itu T": (lambda t: _bad_itu(t, _itu(5)), "itu", "5 rows x channel.tensor.hold_frames 1 = 5 frames, frames = 12"),
    "itu npz of two": (lambda t: _bad_itu(t, _itu(FRAMES), "two.npz"), "itu", "holds exactly one array, not 2"),
    "itu negative": (lambda t: _bad_itu(t, -_itu(FRAMES)), "itu", "gain[0, 0, 0, 0] = -1.0"),
    "above 0 dB": (lambda t: _bad_netsim(t, value=1.5), "netsim", "= 1.5: a power gain is at most 1 (0 dB)"),
    "itu a loss in dB": (lambda t: _bad_itu(t, _itu(FRAMES)), "itu", "the data look like a loss in dB"),
    "all zero": (lambda t: _bad_netsim(t, value=None, fill=0.0), "netsim", "every gain of rows 0 .. 11 is 0"),
    "float16": (lambda t: _bad_netsim(t, dtype="float16"), "netsim", "dtype float16, gains are floats: float32 or"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_tensors_are_refused_in_one_line_by_validate_as_by_run(case, scenario, tmp_path, capsys):
    make, layout, expected = BAD[case]
    path = make(tmp_path)
    flags = ["--set", "channel.source=tensor", "--set", f"channel.tensor.layout={layout}"]
    if path is not None:
        flags += ["--set", f"channel.tensor.path={path}"]
    assert main(["validate", str(scenario), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("netsim: error: ") and "channel.tensor.path" in err[0], err
    assert expected in err[0], err
    out = tmp_path / "run"
    assert main(["run", str(scenario), *flags, "--out", str(out), "--workers", "1", "--quiet"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == err
    assert not out.exists()


def test_export_into_another_runs_gains_is_refused(scenario, tmp_path, capsys):
    gains = tmp_path / "gains"
    _run(scenario, tmp_path / "a", "--export-gains", str(gains), "--set", "protocols=[fp]", "--episodes", "1")
    capsys.readouterr()
    out = tmp_path / "b"
    argv = ["run", str(scenario), "--out", str(out), "--quiet", "--export-gains", str(gains), "--seed", "9"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--export-gains" in err[0] and "manifest.json differs" in err[0], err
    assert not out.exists()


def test_a_replay_keeps_the_parent_cells_links_of_the_model_run(scenario, tmp_path, capsys):
    """The air transport's parent links stay on the models (positions, the episode's shadowing field):
    a replay with signalling over the air still gives the model run's results."""
    flags = ["--set", "signalling.transport=air", "--set", "protocols=[sisa, cadic]", "--episodes", "1"]
    gains = tmp_path / "gains"
    _run(scenario, tmp_path / "model", *flags, "--export-gains", str(gains))
    _run(
        scenario, tmp_path / "replay", *flags, "--set", "channel.source=tensor", "--set", f"channel.tensor.path={gains}"
    )
    capsys.readouterr()
    for name in ("plants.parquet", "costs.parquet"):
        assert (tmp_path / "model" / name).read_bytes() == (tmp_path / "replay" / name).read_bytes(), name
