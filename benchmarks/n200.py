"""N = 200 benchmark (not part of the test run): `make bench` or `python benchmarks/n200.py`.

For scenarios/factory-n200.yaml and factory-n200-dense.yaml (N = 200, the 8 protocols), `netsim run`
on one worker, end to end (scenario loading, world, protocols, plants, result writing), each in a
fresh process:

- ``--episodes`` full episodes (``--frames`` frames) in one batch: CPU and wall seconds per episode,
  and the process's peak RSS;
- one batch of the scenario's own size (``batch``, 32 lanes: what each worker of a real run holds)
  of ``--batch-frames`` frames: peak RSS and CPU seconds per episode, scaled to 1000 frames.

Beside each peak, netsim/scenario/memory.py's estimate for one worker (the figure `netsim validate` and
`netsim run` check against the memory available). The load average is printed before and after:
on a shared machine CPU times grow with it (wall times more so).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout

from netsim.scenario import config, memory  # noqa: E402

SCENARIOS = ("factory-n200", "factory-n200-dense")

CHILD = """\
import contextlib, io, json, sys, tempfile, time
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from netsim import cli
argv = json.loads(sys.argv[2])
with tempfile.TemporaryDirectory() as d, contextlib.redirect_stdout(io.StringIO()):
    cpu, wall = time.process_time(), time.perf_counter()
    code = cli.main([*argv, "--out", str(Path(d) / "run")])
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
# VmHWM: this process image's peak RSS (ru_maxrss would carry the forking parent's over the exec)
peak = [int(x.split()[1]) * 1024 for x in open("/proc/self/status") if x.startswith("VmHWM")][0]
print(json.dumps({"code": code, "cpu": cpu, "wall": wall, "peak": peak}))
"""


def measure(name: str, episodes: int, batch: int, frames: int) -> dict:
    """`netsim run scenarios/NAME.yaml` of ``episodes`` episodes in batches of ``batch`` lanes and
    ``frames`` frames on one worker, in a fresh process: its CPU and wall seconds, peak RSS (bytes)
    and netsim/scenario/memory.py's estimate (bytes) of the same run."""
    path = ROOT / "scenarios" / f"{name}.yaml"
    argv = ["run", str(path), "--episodes", str(episodes), "--batch", str(batch), "--workers", "1"]
    argv += ["--set", f"frames={frames}", "--quiet", "--no-figures"]
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(ROOT), json.dumps(argv)], capture_output=True, text=True, check=True
    )
    m = json.loads(out.stdout.strip().splitlines()[-1])
    if m["code"]:
        raise RuntimeError(f"netsim run {name} exited with {m['code']}: {out.stderr.strip()}")
    sc = config.load(str(path), {"episodes": episodes, "batch": batch, "frames": frames})
    return {**m, "estimate": memory.estimate(sc, workers=1).bytes}


def line(what: str, m: dict, episodes: int, frames: int) -> str:
    scale = 1000 / frames / episodes  # seconds per 1000-frame episode
    return (
        f"  {what}: {m['cpu'] * scale:6.1f} s CPU ({m['wall'] * scale:6.1f} s wall) per 1000-frame episode; "
        f"peak RSS {memory.human(m['peak'])}, netsim/scenario/memory.py estimate {memory.human(m['estimate'])} "
        f"({m['estimate'] / m['peak'] - 1:+.0%})"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4, help="full episodes, in one batch")
    ap.add_argument("--frames", type=int, default=1000, help="frames of the full episodes")
    ap.add_argument("--batch-frames", type=int, default=20, help="frames of the scenario-size batch")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = ap.parse_args()
    print(f"N = 200, `netsim run` on one worker, 8 protocols; load average {os.getloadavg()[0]:.2f} (1 min)")
    for name in args.scenarios.split(","):
        print(f"{name}:")
        full = measure(name, args.episodes, args.episodes, args.frames)
        print(line(f"{args.episodes} episodes x {args.frames} frames, one batch", full, args.episodes, args.frames))
        lanes = int(config.load_mapping(str(ROOT / "scenarios" / f"{name}.yaml")).get("batch", 64))
        batch = measure(name, lanes, lanes, args.batch_frames)
        print(line(f"one batch of {lanes} lanes x {args.batch_frames} frames", batch, lanes, args.batch_frames))
    print(f"load average {os.getloadavg()[0]:.2f} (1 min) at the end")


if __name__ == "__main__":
    main()
