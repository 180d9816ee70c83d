"""The numpy core of the shared-parameter policy (netsim.rl.shared): the batched env as R N agents,
rollouts, GAE against its closed forms, numpy inference, and the trained policy's plugin under
``netsim run`` equal to the batched env's episodes of the same policy. No learning library needed."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from netsim.cli import main
from netsim.protocols import PROTOCOLS
from netsim.rl import vector_env
from netsim.rl.shared import AgentBatch, NumpyPolicy, failed_plants, gae, greedy_targets, one_band, rollout
from netsim.scenario import config

ROOT = Path(__file__).parents[1]
TINY = {"name": "rl", "episodes": 2, "frames": 30, "batch": 2, "deployment": {"n_subnets": 3}}
R, N, L = 2, 3, 3
FLAT = {"rl.spaces": "flat", "rl.reward": "cost_increment"}


def tiny(**changes) -> config.Scenario:
    return config.build({**TINY, **changes})


# ---- returns and advantages -----------------------------------------------------------------------
def test_gae_with_lambda_one_is_the_discounted_return_and_with_zero_the_td_error():
    rng = np.random.default_rng(0)
    T, B, gamma = 6, 4, 0.9
    rewards, values, boot = rng.normal(size=(T, B)), rng.normal(size=(T, B)), rng.normal(size=B)
    next_values = np.concatenate([values[1:], boot[None]])
    dones = np.zeros((T, B), bool)
    adv, ret = gae(rewards, values, next_values, dones, gamma, 1.0)
    want = np.array([sum(gamma**k * rewards[t + k] for k in range(T - t)) + gamma ** (T - t) * boot for t in range(T)])
    np.testing.assert_allclose(ret, want, rtol=1e-12)
    np.testing.assert_allclose(adv, want - values, rtol=1e-12)
    adv0, _ = gae(rewards, values, next_values, dones, gamma, 0.0)
    np.testing.assert_allclose(adv0, rewards + gamma * next_values - values, rtol=1e-12)


def test_gae_does_not_run_across_a_done():
    rng = np.random.default_rng(1)
    T, gamma, lam = 8, 0.95, 0.9
    rewards, values, next_values = (rng.normal(size=(T, 1)) for _ in range(3))
    dones = np.zeros((T, 1), bool)
    dones[3] = True
    adv, _ = gae(rewards, values, next_values, dones, gamma, lam)
    first, _ = gae(rewards[:4], values[:4], next_values[:4], dones[:4] * False, gamma, lam)
    second, _ = gae(rewards[4:], values[4:], next_values[4:], dones[4:], gamma, lam)
    np.testing.assert_allclose(adv, np.concatenate([first, second]), rtol=1e-12)
    assert not np.allclose(adv[:4], gae(rewards, values, next_values, dones * False, gamma, lam)[0][:4])


# ---- rollouts on the batched env -------------------------------------------------------------------
def _random(rng):
    return lambda obs: np.concatenate([rng.integers(0, 2, (len(obs), L)), rng.integers(0, 4, (len(obs), 1))], 1)


def test_agent_batch_rollout_is_the_batched_env_and_its_return_is_the_cost():
    sc = tiny()
    batch = AgentBatch(vector_env(sc, num_envs=R, **FLAT))
    obs = batch.reset(seed=4)
    assert obs.shape == (R * N, 2 * L + 3) and batch.num_agents == R * N
    ro = rollout(batch, _random(np.random.default_rng(2)), obs, sc.frames - 1)
    assert ro.obs.shape == (sc.frames - 1, R * N, 2 * L + 3) and ro.actions.shape == (sc.frames - 1, R * N, L + 1)
    assert ro.dones[-1].all() and not ro.dones[:-1].any() and len(ro.results) == 1
    returns = ro.rewards.sum(axis=0).reshape(R, N)
    np.testing.assert_allclose(returns, -ro.results[0].cost, rtol=1e-12)  # the lanes' plants' costs
    np.testing.assert_array_equal(ro.next_obs[:-1], ro.obs[1:])
    assert not np.array_equal(ro.next_obs[-1], ro.last_obs)  # the finished episodes' last vs the next batch's first
    # the same actions on the env itself: the same rewards, lane-major agent order
    env = vector_env(sc, num_envs=R, **FLAT)
    env.reset(seed=4)
    for t in range(sc.frames - 1):
        _, rewards, *_ = env.step(ro.actions[t].reshape(R, N, L + 1))
        np.testing.assert_array_equal(rewards.reshape(-1), ro.rewards[t])


def test_team_reward_mixes_the_lanes_mean():
    sc = tiny(frames=8)
    acts = _random(np.random.default_rng(5))
    own = rollout(a := AgentBatch(vector_env(sc, num_envs=R, **FLAT)), acts, a.reset(seed=1), 4)
    acts = _random(np.random.default_rng(5))
    mixed = rollout(b := AgentBatch(vector_env(sc, num_envs=R, **FLAT), team=0.25), acts, b.reset(seed=1), 4)
    r = own.rewards.reshape(4, R, N)
    want = 0.75 * r + 0.25 * r.mean(axis=2, keepdims=True)
    np.testing.assert_allclose(mixed.rewards, want.reshape(4, -1), rtol=1e-12)


def test_agent_batch_refuses_dict_spaces_and_a_bad_team():
    with pytest.raises(ValueError, match="flat"):
        AgentBatch(vector_env(tiny(), num_envs=1))
    with pytest.raises(ValueError, match="team"):
        AgentBatch(vector_env(tiny(), num_envs=1, **FLAT), team=2.0)


def test_failed_plants_are_the_finished_batches_results():
    sc = tiny(frames=12)
    got = failed_plants(AgentBatch(vector_env(sc, num_envs=R, **FLAT)), _random(np.random.default_rng(6)), 5, 2)
    batch = AgentBatch(vector_env(sc, num_envs=R, **FLAT))
    ro = rollout(batch, _random(np.random.default_rng(6)), batch.reset(seed=5), 2 * (sc.frames - 1))
    assert got.shape == (2 * R, N) and got.dtype == bool and len(ro.results) == 2
    np.testing.assert_array_equal(got, np.concatenate([r.failed for r in ro.results]))


# ---- the greedy teacher (behaviour cloning) -----------------------------------------------------------
def test_greedy_targets_move_to_the_least_interfered_sub_band_with_the_switch_probability():
    rows = [
        ([0.5, 0.2, 0.3], [1, 0, 0], [0.5, 0.5, 0.0]),  # a better sub-band: move with probability 0.5
        ([0.2, 0.5, 0.3], [1, 0, 0], [1.0, 0.0, 0.0]),  # already on the least interfered: stay
        ([0.3, 0.3, 0.5], [0, 1, 0], [0.0, 1.0, 0.0]),  # a tie is not better: stay
        ([0.4, 0.1, 0.2], [1, 1, 1], [1 / 6, 2 / 3, 1 / 6]),  # frame 0 (every sub-band): uniform or the best
    ]
    obs = np.array([[*i, 0.3, 1.0, *own, 1.0] for i, own, _ in rows])
    bands, power = greedy_targets(obs, L, 4, switch=0.5)
    np.testing.assert_allclose(bands, [want for *_, want in rows], rtol=1e-12)
    np.testing.assert_array_equal(power, np.tile([0, 0, 0, 1.0], (len(rows), 1)))
    bands, _ = greedy_targets(obs[:1], L, 4, switch=0.2)
    np.testing.assert_allclose(bands, [[0.8, 0.2, 0.0]], rtol=1e-12)


# ---- numpy inference ----------------------------------------------------------------------------
def test_numpy_policy_is_the_mlp_and_takes_each_components_argmax(tmp_path):
    rng = np.random.default_rng(3)
    w = {"w0": rng.normal(size=(5, 4)), "b0": rng.normal(size=4), "w_out": rng.normal(size=(4, 6))}
    w |= {"b_out": rng.normal(size=6), "nvec": np.array([2, 4])}
    np.savez(tmp_path / "w.npz", **w)
    policy = NumpyPolicy.load(tmp_path / "w.npz")
    obs = rng.normal(size=(7, 5))
    z = np.tanh(obs @ w["w0"] + w["b0"]) @ w["w_out"] + w["b_out"]
    np.testing.assert_allclose(policy.logits(obs), z, rtol=1e-12)
    np.testing.assert_array_equal(policy(obs), np.stack([z[:, :2].argmax(1), z[:, 2:].argmax(1)], 1))
    assert policy.obs_size == 5
    with pytest.raises(ValueError, match="nvec"):
        NumpyPolicy({**w, "nvec": np.array([2, 3])})
    with pytest.raises(ValueError, match="w0"):
        NumpyPolicy({k: v for k, v in w.items() if k != "w_out"})


def test_one_band_sets_one_sub_band_and_keeps_the_power_level():
    got = one_band(np.array([[0, 3], [2, 1], [1, 0]]), 3)
    np.testing.assert_array_equal(got, [[1, 0, 0, 3], [0, 0, 1, 1], [0, 1, 0, 0]])
    with pytest.raises(ValueError, match="sub-bands in 0 .. 2"):
        one_band(np.array([[3, 0]]), 3)


def test_numpy_policy_samples_each_component_from_its_softmax():
    rng = np.random.default_rng(4)
    w = {"w_out": rng.normal(size=(3, 5)), "b_out": rng.normal(size=5), "nvec": np.array([2, 3])}
    policy = NumpyPolicy(w)
    obs = np.repeat(rng.normal(size=(1, 3)), 40000, axis=0)
    got = policy.sample(obs, rng.random((len(obs), 2)))
    z = policy.logits(obs[:1])[0]
    for k, part in enumerate((z[:2], z[2:])):
        p = np.exp(part) / np.exp(part).sum()
        freq = np.bincount(got[:, k], minlength=len(p)) / len(got)
        np.testing.assert_allclose(freq, p, atol=0.01)
    np.testing.assert_array_equal(policy.sample(obs[:2], np.zeros((2, 2))), 0)
    np.testing.assert_array_equal(policy.sample(obs[:2], np.full((2, 2), 1 - 1e-12)), [[1, 2], [1, 2]])


# ---- the trained policy under netsim run -------------------------------------------------------------
@pytest.fixture
def ippo():
    spec = importlib.util.spec_from_file_location("ippo_policy_test", ROOT / "examples/rl/ippo_policy.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    try:
        yield module
    finally:
        PROTOCOLS.unregister("ippo")
        sys.modules.pop(spec.name, None)


def test_the_trained_policy_as_protocol_is_the_batched_envs_episode(ippo, monkeypatch):
    """Its most likely action (the observation and inference path) in netsim run's Simulation; the
    sampled one below."""
    from netsim.engine.simulation import Simulation

    monkeypatch.setattr(ippo.IppoPolicy, "sample", False)
    sc = tiny(frames=40, seed=3)
    policy = NumpyPolicy.load(ippo.WEIGHTS)
    batch = AgentBatch(vector_env(sc, num_envs=R, **FLAT))
    ro = rollout(batch, lambda obs: one_band(policy(obs), L), batch.reset(seed=3), sc.frames - 1)
    assert (ro.actions[:, :, :L].sum(axis=2) == 1).all()
    cost = ro.results[0].cost
    np.testing.assert_allclose(ro.rewards.sum(axis=0).reshape(R, N), -cost, rtol=1e-12)
    np.testing.assert_array_equal(Simulation(sc, list(range(R)), ["ippo"]).run()[0].cost, cost)


def test_the_trained_policy_refuses_a_run_of_other_sizes(ippo, tmp_path, capsys):
    path = tmp_path / "rl.yaml"
    path.write_text(tiny(radio={"n_subbands": 4}, protocol={"cadic": {"thresholds": [100, 150, 186]}}).to_yaml())
    argv = ["run", str(path), "--out", str(tmp_path / "run"), "--protocols", "ippo", "--quiet", "--workers", "1"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ippo_weights.npz" in err[0]
    assert not (tmp_path / "run").exists()


def test_the_sampled_policy_is_deterministic_and_batched_over_lanes(ippo):
    from netsim.engine.simulation import Simulation

    sc = tiny(frames=40, episodes=4, batch=4)
    together = Simulation(sc, [0, 1, 2, 3], ["ippo"]).run()[0].cost
    alone = np.concatenate([Simulation(sc, [e], ["ippo"]).run()[0].cost for e in range(4)])
    np.testing.assert_array_equal(together, alone)
    np.testing.assert_array_equal(Simulation(sc, [0, 1, 2, 3], ["ippo"]).run()[0].cost, together)
