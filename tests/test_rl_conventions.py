"""The env's conventions for RL libraries (netsim.rl, docs/RL.md): PettingZoo's tests for both spaces
variants and both death modes on failing episodes, the flat spaces against the Dict ones, the global
state, the rendered map, unknown agents, SuperSuit's vectorisation through failures and the
Gymnasium single-agent view."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

from netsim.core.errors import UserError
from netsim.rl import central_env, parallel_env
from netsim.rl.flat import flat_size
from netsim.scenario import config

TINY = {"name": "rl", "episodes": 1, "frames": 100, "batch": 1, "deployment": {"n_subnets": 3}}
FAILING = {"rl.power_levels_dbm": [-60.0]}  # too weak to get a state through: every plant fails by frame 90
L = 3


def tiny(**changes) -> config.Scenario:
    return config.build({**TINY, **changes})


@pytest.mark.parametrize("death", ["continue", "leave"])
@pytest.mark.parametrize("spaces", ["dict", "flat"])
def test_pettingzoo_tests_on_failing_episodes(spaces, death):
    over = {**FAILING, "rl.spaces": spaces, "rl.death": death}
    parallel_api_test(parallel_env(tiny(), **over), num_cycles=120)
    parallel_seed_test(lambda: parallel_env(tiny(), **over), num_cycles=120)
    api_test(parallel_to_aec(parallel_env(tiny(), **over)), num_cycles=120)
    env = parallel_env(tiny(), **over)
    env.reset(seed=1)
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
    assert env.result.failed.all()


def _pair(seed: int, frames: int = 60):
    """The Dict env and the flat env stepped with the same random actions: per step
    (dict obs, flat obs, the flat actions taken, infos)."""
    envs = [parallel_env(tiny(frames=frames), **{"rl.spaces": s}) for s in ("dict", "flat")]
    d_obs, _ = envs[0].reset(seed=seed)
    f_obs, _ = envs[1].reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [(d_obs, f_obs, None, None)]
    while envs[0].agents:
        acts = {a: np.append(rng.integers(0, 2, L), rng.integers(0, 4)) for a in envs[0].agents}
        d_obs, _, _, _, infos = envs[0].step({a: {"subbands": x[:L], "power": x[L]} for a, x in acts.items()})
        f_obs, *_ = envs[1].step(acts)
        out.append((d_obs, f_obs, acts, infos))
    return envs, out


def test_the_flat_observation_is_the_dict_one_normalised_and_the_own_allocation():
    envs, steps = _pair(seed=2)
    flat_env = envs[1]
    sc = flat_env.scenario
    noise = sc.radio.noise_per_block_dbm + 10 * np.log10(sc.radio.blocks_per_subband)
    levels_w = 10 ** (np.asarray(flat_env.params.power_levels_dbm) / 10) / 1000
    p_max = 10 ** (sc.radio.p_max_dbm / 10) / 1000
    space = flat_env.observation_space("ap0")
    assert space.shape == (flat_size(L),) and (space.low == 0).all() and (space.high == 1).all()
    seen_clip = False
    for d_obs, f_obs, acts, _ in steps:
        for a, f in f_obs.items():
            d = d_obs[a]
            assert space.contains(f)
            db = (d["interference_dbm"].astype(float) - noise) / 60.0
            np.testing.assert_allclose(f[:L], np.clip(db, 0, 1), rtol=1e-6, atol=1e-6)
            seen_clip |= bool((db > 1).any() or (db < 0).any())
            chi = min(float(d["chi_hat"][0]), 1e6)
            assert f[L] == pytest.approx(np.log1p(chi) / np.log1p(1e6), rel=1e-6)
            assert f[L + 1] == d["ack"][0]
            if acts is None:  # frame 0: the engine's initial allocation, P_max on every sub-band
                np.testing.assert_array_equal(f[L + 2 :], np.ones(L + 1))
            else:
                sub, level = acts[a][:L], acts[a][L]
                np.testing.assert_array_equal(f[L + 2 : 2 * L + 2], sub)
                assert f[2 * L + 2] == pytest.approx(levels_w[level] / p_max * sub.any(), rel=1e-6)
    assert {float(x) for _, f_obs, _, _ in steps for o in f_obs.values() for x in o[L + 2 : 2 * L + 2]} == {0, 1}


def test_the_state_holds_every_flat_observation_and_the_true_costs():
    env = parallel_env(tiny(frames=100), **{**FAILING, "rl.spaces": "flat"})
    obs, _ = env.reset(seed=1)
    assert env.state_space.shape == (3 * flat_size(L) + 6,)
    failed_seen = False
    while env.agents:
        state = env.state()
        assert env.state_space.contains(state)
        np.testing.assert_array_equal(state[: 3 * flat_size(L)], np.concatenate([obs[a] for a in env.possible_agents]))
        chi = env.net.true_cost[0]
        np.testing.assert_allclose(state[-6:-3], np.log1p(np.minimum(chi, 1e6)) / np.log1p(1e6), rtol=1e-6)
        np.testing.assert_array_equal(state[-3:], env.net.failed[0])
        failed_seen |= bool(state[-3:].any())
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
    assert failed_seen


def test_render_draws_the_deployment_map():
    env = parallel_env(tiny(frames=5), render_mode="rgb_array")
    env.reset(seed=1)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3 and first.std() > 0
    env.step({a: {"subbands": np.zeros(L, np.int8), "power": 0} for a in env.agents})  # every AP silent
    assert env.render().shape == first.shape and (env.render() != first).any()  # the sub-band sectors are gone
    quiet = parallel_env(tiny(frames=5))
    quiet.reset(seed=1)
    assert quiet.render() is None
    with pytest.raises(UserError, match="render_mode: 'human' is not one of"):
        parallel_env(tiny(), render_mode="human")


@pytest.mark.parametrize("spaces", ["dict", "flat"])
def test_step_refuses_an_unknown_agent_in_one_line(spaces):
    env = parallel_env(tiny(), **{"rl.spaces": spaces})
    env.reset(seed=1)
    acts = {a: env.action_space(a).sample() for a in env.agents}
    with pytest.raises(ValueError) as err:
        env.step({**acts, "ap_1": acts["ap1"]})
    assert str(err.value) == "step: unknown agent 'ap_1' (agents: ap0 .. ap2)"
    assert env.sim.env.now == 1000  # still at frame 1's decision
    if spaces == "flat":
        with pytest.raises(ValueError, match=r"step: agent ap0: flat action of shape \(3,\); expected \(4,\)"):
            env.step({**acts, "ap0": acts["ap0"][:3]})


def test_rewards_log_chi():
    env = parallel_env(tiny(), **{"rl.reward": "log_chi"})
    env.reset(seed=4)
    _, rewards, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    for a in env.possible_agents:
        assert rewards[a] == pytest.approx(-np.log1p(infos[a]["chi"]), rel=1e-12)


def test_supersuit_vectorises_the_flat_env_through_failures():
    """SuperSuit's pettingzoo_env_to_vec_env_v1 + concat_vec_envs_v1 over two copies of the flat env:
    2 000 env steps (1 000 each, 10 episodes of 100 frames), every plant failing in every episode."""
    ss = pytest.importorskip("supersuit")
    env = parallel_env(tiny(), **{**FAILING, "rl.spaces": "flat"})
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=0, base_class="gymnasium")
    obs, _ = vec.reset(seed=3)
    assert vec.num_envs == 6 and obs.shape == (6, flat_size(L))
    rng = np.random.default_rng(0)
    ends = failed = 0
    for _ in range(1000):
        acts = np.concatenate([rng.integers(0, 2, (6, L)), np.zeros((6, 1), int)], axis=1)
        obs, rewards, terms, truncs, infos = vec.step(acts)
        assert obs.shape == (6, flat_size(L)) and rewards.shape == (6,) and not terms.any()
        assert ((obs >= 0) & (obs <= 1)).all()
        ends += int(truncs.sum())
        failed += sum(bool(i.get("failed")) for i in infos)
    assert ends == 6 * 10 and failed > 0  # every episode ended on time, with failed plants in it


def test_the_single_agent_view_passes_check_env_and_sums_the_rewards():
    env = central_env(tiny(), render_mode="rgb_array", **FAILING)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (3 * flat_size(L),) and env.action_space.shape == (3 * (L + 1),)
    par = parallel_env(tiny(), **{**FAILING, "rl.spaces": "flat"})
    obs, _ = env.reset(seed=5)
    p_obs, _ = par.reset(seed=5)
    rng = np.random.default_rng(1)
    truncated = False
    while not truncated:
        act = np.concatenate([np.append(rng.integers(0, 2, L), 0) for _ in range(3)])
        obs, reward, terminated, truncated, info = env.step(act)
        p_obs, rewards, *_ = par.step({a: act[i * 4 : (i + 1) * 4] for i, a in enumerate(par.possible_agents)})
        np.testing.assert_array_equal(obs, np.concatenate([p_obs[a] for a in par.possible_agents]))
        assert reward == pytest.approx(sum(rewards.values()), rel=1e-12) and not terminated
    assert info["failed"].any() and env.render().ndim == 3
    with pytest.raises(UserError, match="rl.death: "):
        central_env(tiny(), **{"rl.death": "leave"})
