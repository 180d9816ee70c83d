"""The batched env (netsim.rl.vector_env): R = 4 lanes equal four single-episode envs step by step,
across failures and the automatic reset, for both spaces variants; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from netsim.core.errors import UserError
from netsim.rl import parallel_env, vector_env
from netsim.scenario import config

TINY = {"name": "rl", "episodes": 1, "frames": 90, "batch": 1, "deployment": {"n_subnets": 3}}
L, N, R = 3, 3, 4
WEAK = {"rl.power_levels_dbm": [-60.0, -10.0]}  # level 0 is too weak to get a state through: plants fail


def tiny(**changes) -> config.Scenario:
    return config.build({**TINY, **changes})


@pytest.mark.parametrize("spaces, reward", [("flat", "cost_increment"), ("dict", "mix")])
def test_four_lanes_are_four_single_envs_step_by_step(spaces, reward):
    over = {**WEAK, "rl.spaces": spaces, "rl.reward": reward}
    sc = tiny(frames=90 if spaces == "flat" else 12)
    vec = vector_env(sc, num_envs=R, **over)
    obs, infos = vec.reset(seed=7)
    np.testing.assert_array_equal(infos["episode"], np.arange(R))
    singles = [parallel_env(sc, **over) for _ in range(R)]
    rng = np.random.default_rng(3)
    returns, failed_seen = np.zeros((R, N)), False
    for batch in range(2):  # the second batch comes from the automatic reset: episodes 4 .. 7
        s_obs = [env.reset(seed=7, options={"episode": batch * R + r})[0] for r, env in enumerate(singles)]
        for step in range(sc.frames - 1):
            for r in range(R):
                for n, a in enumerate(singles[r].possible_agents):
                    got = obs[r, n] if spaces == "flat" else {k: v[r, n] for k, v in obs.items()}
                    want = s_obs[r][a]
                    if spaces == "flat":
                        np.testing.assert_array_equal(got, want)
                    else:
                        for k in want:
                            np.testing.assert_array_equal(got[k], want[k])
            np.testing.assert_array_equal(vec.state(), np.stack([env.state() for env in singles]))
            sub = rng.integers(0, 2, (R, N, L))
            power = (rng.random((R, N)) < 0.3).astype(int)  # mostly the weak level
            acts = (
                np.concatenate([sub, power[..., None]], axis=2)
                if spaces == "flat"
                else {"subbands": sub, "power": power}
            )
            obs, rewards, terms, truncs, infos = vec.step(acts)
            assert not terms.any() and truncs.all() == (step == sc.frames - 2) and infos["frame"] == step + 1
            for r, env in enumerate(singles):
                per = {
                    a: (acts[r, n] if spaces == "flat" else {"subbands": sub[r, n], "power": power[r, n]})
                    for n, a in enumerate(env.possible_agents)
                }
                o, rw, _, tr, inf = env.step(per)
                np.testing.assert_array_equal(rewards[r], [rw[a] for a in env.possible_agents])
                np.testing.assert_array_equal(infos["failed"][r], [inf[a]["failed"] for a in env.possible_agents])
                s_obs[r] = o
            returns += rewards
            failed_seen |= bool(infos["failed"].any())
        final = infos["final_result"]
        for r, env in enumerate(singles):
            np.testing.assert_array_equal(final.cost[r], env.result.cost[0])
        if reward == "cost_increment":
            np.testing.assert_allclose(returns, -final.cost, rtol=1e-12)
        returns[:] = 0
        np.testing.assert_array_equal(infos["episode"], np.arange(R) + batch * R)
        if spaces == "flat":
            final_obs = np.stack([[s_obs[r][a] for a in singles[r].possible_agents] for r in range(R)])
            np.testing.assert_array_equal(infos["final_observation"], final_obs)
    assert vec.episodes.tolist() == [8, 9, 10, 11]
    assert failed_seen or spaces == "dict"


def test_bad_batched_input():
    with pytest.raises(UserError, match="rl.death: the batched env keeps failed plants"):
        vector_env(tiny(), num_envs=2, **{"rl.death": "leave"})
    with pytest.raises(UserError, match="num_envs: must be at least 1"):
        vector_env(tiny(), num_envs=0)
    vec = vector_env(tiny(frames=5), num_envs=2, **{"rl.spaces": "flat"})
    vec.reset(seed=1)
    with pytest.raises(ValueError, match=r"step: actions of shape \(2, 3, 3\); expected \(2, 3, 4\)"):
        vec.step(np.zeros((2, 3, 3), int))
    with pytest.raises(ValueError, match="step: power must be an integer level index in 0 .. 3"):
        vec.step(np.concatenate([np.ones((2, 3, 3), int), np.full((2, 3, 1), 4)], axis=2))
    assert vec.lanes is not None and vec.lanes.frame == 1  # refused before the frame ran


@pytest.fixture
def scripted():
    """examples/rl/scripted_policy.py, loaded as a plugin file would be (registers scripted_rl)."""
    import importlib.util
    from pathlib import Path

    from netsim.protocols import PROTOCOLS

    path = Path(__file__).parents[1] / "examples/rl/scripted_policy.py"
    spec = importlib.util.spec_from_file_location("scripted_policy", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        yield module
    finally:
        PROTOCOLS.unregister("scripted_rl")


def test_lane_r_is_episode_e_plus_r_of_netsim_run(scripted, tmp_path):
    """The scripted policy on the batched env's Dict arrays (R = 3 lanes from episode 2, seed 4) gives
    the plants' costs of netsim run --seed 4 --protocols scripted_rl in episodes 2, 3, 4, to the bit."""
    import pyarrow.parquet as pq

    from netsim.cli import main

    sc = tiny(frames=40, episodes=5, batch=2)
    vec = vector_env(sc, num_envs=3, **{"rl.reward": "cost_increment"})
    obs, _ = vec.reset(seed=4, options={"episode": 2})
    levels = len(vec.params.power_levels_dbm)
    returns = np.zeros((3, N))
    for _ in range(sc.frames - 1):
        per_ap = [scripted.scripted({k: v[:, n] for k, v in obs.items()}, levels) for n in range(N)]
        acts = {k: np.stack([a[k] for a in per_ap], axis=1) for k in ("subbands", "power")}
        obs, rewards, _, truncs, infos = vec.step(acts)
        returns += rewards
    assert truncs.all() and vec.episodes.tolist() == [5, 6, 7]  # reset to the next batch
    path = tmp_path / "rl.yaml"
    path.write_text(sc.to_yaml())
    out = tmp_path / "run"
    argv = ["run", str(path), "--out", str(out), "--seed", "4", "--protocols", "scripted_rl", "--workers", "1"]
    assert main([*argv, "--quiet", "--no-figures"]) == 0
    rows = [r for r in pq.read_table(out / "plants.parquet").to_pylist() if r["protocol"] == "scripted_rl"]
    cost = np.array(
        [[next(r["cost"] for r in rows if (r["episode"], r["subnet"]) == (e, n)) for n in range(N)] for e in (2, 3, 4)]
    )
    np.testing.assert_array_equal(cost, infos["final_result"].cost)
    np.testing.assert_allclose(returns, -cost, rtol=1e-12)
