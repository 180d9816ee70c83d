"""The ACK and χ̂ predicted_ack on paper-n15 (not part of the test run; docs/MODEL.md §8.2):
``python benchmarks/ack_estimator.py [--episodes 96] [--open-loop 16]``.

1. Open loop, on ``--open-loop`` episodes: one CADIC network (χ̂ predicted, ACKs on); at every decision
   each AP's χ̂ true, predicted and predicted_ack on the same trajectory: mean and 99th percentile of
   |χ̂ - χ| over the plants that did not fail; and who is behind a missing ACK (the DL lost, or the DL
   delivered and its ACK lost), split by the same slot's UL.
   The open loop again with ``radio.ack_nack`` (the actuator answers every DL on the air).
2. Closed loop, on ``--episodes`` episodes (batches of 16, every estimator on the same worlds): the
   failed fraction with its episode-bootstrap 95% interval, the paired difference to predicted of
   predicted_ack and predicted_ack with NACKs, the 99% cost over the plants that did not fail, the
   ACK and DL loss rates.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from netsim.engine.message import Kind
from netsim.engine.simulation import Simulation
from netsim.protocols.cadic import Cadic
from netsim.scenario import config

SCENARIO = Path(__file__).parents[1] / "scenarios" / "paper-n15.yaml"
ESTIMATES = ("true", "predicted", "predicted_ack")
NACK = "predicted_ack+nack"  # predicted_ack with radio.ack_nack


class _Probe(Cadic):
    """CADIC that logs its AP's three χ̂ at every decision (``log``: per frame, per AP, (3, R))."""

    def __init__(self, scenario):
        super().__init__(scenario)
        self.log: list[list] = []

    def decide(self, ctx):
        if ctx.n == 0:
            self.log.append([])
        self.log[-1].append([ctx.estimated_cost(m).copy() for m in ESTIMATES])
        return super().decide(ctx)


def open_loop(episodes: list[int], nack: bool) -> None:
    sc = config.load(SCENARIO, {"protocols": ["cadic"], "radio.ack": True, "radio.ack_nack": nack})
    probe = _Probe(sc)
    sim = Simulation(sc, episodes, variants=[("cadic", probe, sc)])
    net = sim.networks[0]
    prev: dict = {}
    missing: dict[tuple[str, str], int] = {}

    def observe(s):  # per frame: the missing ACKs of last frame's DLs, by DL outcome and this UL
        t, f = net.trace, s.clock.frame
        count, fail = t.count, t.fail
        ack_ok = count[Kind.ACK] - fail[Kind.ACK]
        ul_n, ul_ok = count[Kind.UL_DATA], count[Kind.UL_DATA] - fail[Kind.UL_DATA]
        dl_n = count[Kind.DL_CONTROL]
        held = np.stack([a.held_seq for a in net.actuators], axis=1)  # (R, N)
        if prev:
            miss = prev["dl_sent"] & (ack_ok == prev["ack_ok"])
            dl_ok = prev["held"] == f - 1
            ul = np.where(ul_n > prev["ul_n"], np.where(ul_ok > prev["ul_ok"], "UL ok", "UL lost"), "no UL")
            for u, d in zip(ul[miss], dl_ok[miss]):
                key = (str(u), "DL delivered" if d else "DL lost")
                missing[key] = missing.get(key, 0) + 1
        prev.update(dl_sent=dl_n > prev.get("dl_n", 0), dl_n=dl_n, ack_ok=ack_ok, ul_n=ul_n, ul_ok=ul_ok, held=held)

    sim.observers.append(observe)
    res = sim.run()[0]
    chi = np.array(probe.log)  # (T, N, 3, R)
    ok = ~res.failed.T[None]  # (1, N, R)
    true = chi[:, :, 0]
    mode = "ACK and NACK" if nack else "ACK"
    print(f"open loop ({mode}), {len(episodes)} episodes: |chi_hat - chi| over the plants that did not fail")
    for i, name in enumerate(ESTIMATES[1:], start=1):
        m = np.isfinite(chi[:, :, i]) & ok
        err = np.abs(chi[:, :, i] - true)[m]
        print(f"  {name:14s} mean {err.mean():.4g}  p99 {np.percentile(err, 99):.4g}")
    total = sum(missing.values())
    if nack:
        return
    print(f"  missing ACKs: {total}")
    for ul in ("UL ok", "UL lost", "no UL"):
        lost, dlv = missing.get((ul, "DL lost"), 0), missing.get((ul, "DL delivered"), 0)
        print(f"    {ul:8s} DL lost {lost:6d}  DL delivered (ACK lost) {dlv:6d}  ({dlv / max(lost + dlv, 1):.0%})")
    dlv_all = sum(v for k, v in missing.items() if k[1] == "DL delivered")
    print(f"    after a delivered DL: {dlv_all / max(total, 1):.0%}")


def closed_loop(n_episodes: int, batch: int = 16) -> None:
    names = (*ESTIMATES, NACK)
    out: dict[str, dict[str, list]] = {chi: {"failed": [], "cost": [], "dl": [], "ack": []} for chi in names}
    for a in range(0, n_episodes, batch):
        episodes = list(range(a, min(a + batch, n_episodes)))
        base = config.load(SCENARIO, {"protocols": ["cadic"]})
        variants = []
        for chi in ESTIMATES:
            sc = config.load(SCENARIO, {"protocols": ["cadic"], "protocol.cadic.chi": chi})
            variants.append((chi, Cadic(sc), sc))
        results = Simulation(base, episodes, variants=variants).run()
        # NACKs are a radio setting: their own simulation, on the same worlds (every stream is per episode)
        sc = config.load(
            SCENARIO, {"protocols": ["cadic"], "protocol.cadic.chi": "predicted_ack", "radio.ack_nack": True}
        )
        results += Simulation(sc, episodes, variants=[(NACK, Cadic(sc), sc)]).run()
        for r in results:
            o = out[r.protocol]
            o["failed"].append(r.failed)
            o["cost"].append(r.cost)
            o["dl"].append((r.count[Kind.DL_CONTROL].sum(), r.fail[Kind.DL_CONTROL].sum()))
            o["ack"].append((r.count[Kind.ACK].sum(), r.fail[Kind.ACK].sum()))
    idx = np.random.default_rng(0).integers(0, n_episodes, size=(4000, n_episodes))
    per_episode = {}
    print(f"closed loop, {n_episodes} episodes (CADIC, paper's parameters): failed fraction [95% episode bootstrap]")
    for chi, o in out.items():
        failed, cost = np.concatenate(o["failed"]), np.concatenate(o["cost"])
        fe = per_episode[chi] = failed.mean(axis=1)
        lo, hi = np.percentile(fe[idx].mean(axis=1), [2.5, 97.5])
        p99 = np.percentile(cost[~failed], 99)
        print(f"  {chi:14s} {fe.mean():.4f} [{lo:.4f}, {hi:.4f}]  p99 of the plants that did not fail {p99:.4g}")
    for name in ("predicted_ack", NACK):
        d = per_episode[name] - per_episode["predicted"]
        lo, hi = np.percentile(d[idx].mean(axis=1), [2.5, 97.5])
        print(f"  paired {name} - predicted: {d.mean():+.4f} [{lo:+.4f}, {hi:+.4f}]")
        n, f = np.sum(out[name]["ack"], axis=0)
        dn, df = np.sum(out[name]["dl"], axis=0)
        print(f"  {name}: ACKs lost {f / n:.2%}, DLs lost {df / dn:.2%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=96, help="closed-loop episodes (0: skip)")
    ap.add_argument("--open-loop", type=int, default=16, help="open-loop episodes (0: skip)")
    args = ap.parse_args()
    if args.open_loop:
        for nack in (False, True):
            open_loop(list(range(args.open_loop)), nack)
    if args.episodes:
        closed_loop(args.episodes)


if __name__ == "__main__":
    main()
