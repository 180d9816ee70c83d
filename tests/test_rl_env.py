"""The PettingZoo env (netsim.rl): PettingZoo's own API and seed tests, the same episode as
``netsim run`` (same world, same trace, same costs), rewards against their closed forms,
terminations on failure, policies as protocols, and bad input."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test  # the test extra installs pettingzoo

from netsim.cli import main
from netsim.core.errors import UserError
from netsim.engine.message import Kind
from netsim.physics.world import World
from netsim.protocols import PROTOCOLS
from netsim.rl import PolicyProtocol, parallel_env
from netsim.scenario import config

ROOT = Path(__file__).parents[1]
TINY = {"name": "rl", "episodes": 1, "frames": 12, "batch": 1, "deployment": {"n_subnets": 3}}


def tiny(**changes) -> config.Scenario:
    return config.build({**TINY, **changes})


def test_pettingzoo_parallel_api_test():
    parallel_api_test(parallel_env(tiny()), num_cycles=40)


def test_pettingzoo_parallel_seed_test():
    parallel_seed_test(lambda: parallel_env(tiny()), num_cycles=40)


def test_spaces_and_one_episode():
    env = parallel_env(tiny(), **{"rl.power_levels_dbm": [-10, 0]})
    obs, infos = env.reset(seed=3)
    assert env.agents == env.possible_agents == ["ap0", "ap1", "ap2"]
    space = env.observation_space("ap1")
    assert space is env.observation_space("ap1") and space["interference_dbm"].shape == (3,)
    assert env.action_space("ap0")["power"].n == 2 and env.action_space("ap0")["subbands"].n == 3
    assert all(space.contains(o) for o in obs.values())
    steps = 0
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
    assert steps == TINY["frames"] - 1 and all(truncs.values()) and not any(terms.values())
    # the sensing is real: L RSSI operations per AP and frame, counted by the trace
    np.testing.assert_array_equal(env.result.count[Kind.RSSI_SENSE], np.full((1, 3), 3 * TINY["frames"]))


def test_the_ack_observation_follows_the_traced_acks():
    """obs["ack"] at frame k's decision: the ACK of the AP's last DL before frame k-1 arrived in the
    UL slot after it (by frame k-1), from the trace's DL_CONTROL tx and ACK rx rows."""
    env = parallel_env(tiny(frames=40), **{"rl.trace": True})
    obs, _ = env.reset(seed=3)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(i)
    seen = [[int(obs[a]["ack"][0]) for a in env.possible_agents]]
    while env.agents:
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        seen.append([int(obs[a]["ack"][0]) for a in env.possible_agents])
    rows = env.result.rows.to_pylist()
    dl = {(r["frame"], r["subnet"]) for r in rows if r["kind"] == "DL_CONTROL" and r["event"] == "tx"}
    ack = {(r["frame"], r["subnet"]) for r in rows if r["kind"] == "ACK" and r["event"] == "rx" and r["ok"]}
    want = []
    for k in range(1, 41):
        row = []
        for n in range(3):
            sent = [f for f in range(k - 1) if (f, n) in dl]
            row.append(int(bool(sent) and (sent[-1] + 1, n) in ack))
        want.append(row)
    assert seen == want and {0, 1} <= {v for row in seen for v in row}


def test_reset_seeds_pick_netsim_episodes():
    env = parallel_env(tiny())
    env.reset()
    assert (env.seed, env.episode) == (1, 0)  # the scenario's seed, episode 0
    env.reset()
    assert (env.seed, env.episode) == (1, 1)  # then the next episode
    env.reset(seed=7)
    assert (env.seed, env.episode) == (7, 0)
    env.reset(seed=7, options={"episode": 4})
    assert env.sim.world.episodes == [4]
    world = World(tiny(seed=7, episodes=5), [4])
    world.advance()
    world.advance()  # reset ran frame 0 and stopped at frame 1's decision
    np.testing.assert_array_equal(env.sim.world.gain_ul, world.gain_ul)


# ---- the same episode as netsim run --------------------------------------------------------------
def replay_protocol(name: str, space=None):
    """Register a policy protocol ``name`` that replays recorded actions (``Replay.actions[agent]``: one
    per frame), with the env's ``space`` (SpaceParams) if given; yields the class, then unregisters it."""

    class Replay(PolicyProtocol):
        display_name = short_name = "Replay"
        actions: dict = {}

        def __init__(self, scenario, lane_params=None):
            super().__init__(scenario, lane_params)
            self.calls: dict[str, int] = {}

        def act(self, obs, agent):
            i = self.calls[agent] = self.calls.get(agent, -1) + 1
            a = self.actions[agent][i]
            return {"subbands": np.asarray(a["subbands"])[None], "power": np.asarray([a["power"]])}

    Replay.name = name
    if space is not None:
        Replay.space = space
    PROTOCOLS.register(name)(Replay)
    try:
        yield Replay
    finally:
        PROTOCOLS.unregister(name)


@pytest.fixture
def replay():
    yield from replay_protocol("replay_rl")


def _random_episode(env, seed: int):
    """A random-agent episode: (actions per agent, world UL gains per frame (T, N, N, L, K))."""
    env.reset(seed=seed)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(100 + i)
    actions: dict = {a: [] for a in env.possible_agents}
    gains = [env.sim.world.gain_ul[0].copy()]  # frame 1's: the world has advanced to it
    while env.agents:
        step = {a: env.action_space(a).sample() for a in env.agents}
        for a, act in step.items():
            actions[a].append(act)
        env.step(step)
        gains.append(env.sim.world.gain_ul[0].copy())
    return actions, np.stack(gains[:-1])


def test_a_random_agent_sees_the_world_and_the_trace_of_netsim_run(replay, tmp_path):
    sc = tiny(frames=10)
    env = parallel_env(sc, **{"rl.trace": True})
    replay.actions, gains = _random_episode(env, seed=5)
    world = World(tiny(frames=10, seed=5), [0])  # netsim run's world of seed 5, episode 0
    for frame in range(10):
        world.advance()
        if frame >= 1:
            np.testing.assert_array_equal(gains[frame - 1], world.gain_ul[0])
    path = tmp_path / "rl.yaml"
    path.write_text(sc.to_yaml())
    out = tmp_path / "run"
    argv = ["run", str(path), "--out", str(out), "--seed", "5", "--protocols", "replay_rl,fp", "--trace"]
    assert main([*argv, "--workers", "1", "--quiet", "--no-figures"]) == 0
    cols = ["frame", "event", "kind", "src", "subnet", "subbands", "power_dbm", "sinr_db", "ok"]
    trace = pq.read_table(out / "trace.parquet")
    mine = trace.filter(pc.equal(trace["protocol"], "replay_rl"))
    rows = env.result.rows.sort_by([(k, "ascending") for k in ("lane", "tick", "msg_id")])  # as runner sorts
    assert mine.num_rows > 0 and mine.select(cols).to_pylist() == rows.select(cols).to_pylist()
    plants = pq.read_table(out / "plants.parquet").to_pylist()
    cost = [r["cost"] for r in plants if r["protocol"] == "replay_rl"]
    np.testing.assert_array_equal(cost, env.result.cost[0])  # same numbers, not close ones


def _failing_episode(env, seed: int, frames: int):
    """An episode where plants fail: ap0 stays silent (its plant falls), the others act at random.
    Returns (actions per agent, returns per agent, the steps' infos)."""
    env.reset(seed=seed)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(200 + i)
    actions: dict = {a: [] for a in env.possible_agents}
    ret = dict.fromkeys(env.possible_agents, 0.0)
    infos_seen = []
    while env.agents:
        step = {a: env.action_space(a).sample() for a in env.agents}
        step["ap0"] = {"subbands": np.zeros(3, np.int8), "power": 0}
        for a, act in step.items():
            actions[a].append(act)
        _, rewards, terms, _, infos = env.step(step)
        assert set(rewards) == set(env.possible_agents) and not any(terms.values())  # nobody leaves early
        for a, r in rewards.items():
            ret[a] += r
        infos_seen.append(infos)
    assert len(infos_seen) == frames - 1
    return actions, ret, infos_seen


def test_through_failures_the_env_episode_is_netsim_runs_and_the_return_is_the_cost(replay, tmp_path):
    """death="continue" (default): a failed plant's agent stays, acts and is rewarded, as the policy
    protocol goes on deciding under netsim run; so the trace, the per-frame plant states and the
    costs are netsim run's frame by frame after the failures, and the cost_increment return of every
    agent, failed or not, is its plant's cost in plants.parquet."""
    frames = 150
    sc = tiny(frames=frames)
    env = parallel_env(sc, **{"rl.trace": True, "rl.reward": "cost_increment"})
    replay.actions, ret, infos = _failing_episode(env, seed=6, frames=frames)
    failed_at = {
        a: next(i + 1 for i, inf in enumerate(infos) if inf[a]["failed"])
        for a in env.possible_agents
        if infos[-1][a]["failed"]
    }
    assert "ap0" in failed_at and failed_at["ap0"] < frames - 20  # failed, and frames ran after it
    assert all(inf[a]["failed"] for a, f in failed_at.items() for inf in infos[f - 1 :])  # the flag stays
    path = tmp_path / "rl.yaml"
    path.write_text(sc.to_yaml())
    out = tmp_path / "run"
    argv = ["run", str(path), "--out", str(out), "--seed", "6", "--protocols", "replay_rl,fp", "--trace"]
    assert main([*argv, "--workers", "1", "--quiet", "--no-figures"]) == 0
    plants = [r for r in pq.read_table(out / "plants.parquet").to_pylist() if r["protocol"] == "replay_rl"]
    assert [r["failed"] for r in plants] == [a in failed_at for a in env.possible_agents]
    cost = [r["cost"] for r in plants]
    np.testing.assert_array_equal(cost, env.result.cost[0])  # same numbers, not close ones
    np.testing.assert_allclose([ret[a] for a in env.possible_agents], np.negative(cost), rtol=1e-12)
    cols = ["frame", "event", "kind", "src", "subnet", "subbands", "power_dbm", "sinr_db", "ok"]
    trace = pq.read_table(out / "trace.parquet")
    mine = trace.filter(pc.equal(trace["protocol"], "replay_rl"))
    rows = env.result.rows.sort_by([(k, "ascending") for k in ("lane", "tick", "msg_id")])
    late = pc.greater(mine["frame"], failed_at["ap0"] + 5)
    assert mine.filter(late).num_rows > 0 and mine.select(cols).to_pylist() == rows.select(cols).to_pylist()
    states = pq.read_table(out / "plant_trace.parquet")
    states = states.filter(pc.equal(states["protocol"], "replay_rl")).drop_columns(["protocol"])
    assert states.num_rows == 3 * frames
    mine_rows = env.result.plant_rows.drop_columns(["protocol"])
    assert states.column_names == mine_rows.column_names
    for name in states.column_names:  # column by column: an AP holding no sub-band has NaN interference
        np.testing.assert_array_equal(states[name].to_numpy(), mine_rows[name].to_numpy(), err_msg=name)


def test_leaving_agents_return_their_cost_up_to_the_failure():
    """death="leave": the failed agent's cost_increment return is its plant's cost up to its failure frame."""
    env = parallel_env(tiny(frames=120), **{"rl.trace": True, "rl.reward": "cost_increment", "rl.death": "leave"})
    env.reset(seed=1)
    ret, ended = np.zeros(3), {}
    while env.agents:
        _, rewards, terms, _, infos = env.step(_silent(env))
        for a, r in rewards.items():
            ret[int(a[2:])] += r
            if terms[a]:
                ended[int(a[2:])] = infos[a]["frame"]
    assert len(ended) == 3
    states = env.result.plant_rows.to_pylist()
    for n, f in ended.items():
        upto = sum(r["cost"] for r in states if r["subnet"] == n and r["frame"] <= f) / 120
        assert ret[n] == pytest.approx(-upto, rel=1e-9)


def _example():
    """The example plugin examples/rl/scripted_policy.py, loaded as a plugin file would be."""
    spec = importlib.util.spec_from_file_location("scripted_policy", ROOT / "examples/rl/scripted_policy.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def scripted():
    module = _example()
    try:
        yield module
    finally:
        PROTOCOLS.unregister("scripted_rl")


def test_the_scripted_policy_as_protocol_is_the_env_episode(scripted, tmp_path):
    sc = tiny(frames=30, episodes=3, batch=3)
    env = parallel_env(sc, **{"rl.reward": "cost_increment"})
    obs, _ = env.reset(seed=2, options={"episode": 1})
    ret = np.zeros(3)
    while env.agents:
        acts = {}
        for a in env.agents:
            batched = scripted.scripted({k: v[None] for k, v in obs[a].items()}, 4)
            acts[a] = {k: v[0] for k, v in batched.items()}
        obs, rewards, *_ = env.step(acts)
        ret += [rewards[a] for a in env.possible_agents]
    np.testing.assert_allclose(ret, -env.result.cost[0], rtol=1e-12)  # the return is -χ̃
    out = tmp_path / "run"
    path = tmp_path / "rl.yaml"
    path.write_text(sc.to_yaml())
    argv = ["run", str(path), "--out", str(out), "--seed", "2", "--protocols", "scripted_rl,fp,cadic"]
    assert main([*argv, "--workers", "1", "--quiet", "--no-figures"]) == 0
    plants = pq.read_table(out / "plants.parquet").to_pylist()
    cost = [r["cost"] for r in plants if r["protocol"] == "scripted_rl" and r["episode"] == 1]
    np.testing.assert_array_equal(cost, env.result.cost[0])  # lane 1 of a 3-lane batch = the env's episode
    costs = pq.read_table(out / "costs.parquet").to_pylist()
    sensed = [r["count"] for r in costs if r["protocol"] == "scripted_rl" and r["kind"] == "RSSI_SENSE"]
    assert sensed == [3 * 3 * 30] * 3  # L sensing operations per AP and frame: the paper_cost formula
    assert scripted.ScriptedPolicy.paper_cost(3, 3) == (3, 0)


# ---- rewards, terminations ------------------------------------------------------------------------
def _silent(env):
    return {a: {"subbands": np.zeros(3, np.int8), "power": 0} for a in env.agents}


def test_terminations_when_a_plant_fails(tmp_path):
    overrides = {"rl.reward": "mix", "rl.mix_failure": 50.0, "rl.mix_power": 3.0, "rl.trace": True}
    env = parallel_env(tiny(frames=120), **overrides, **{"rl.death": "leave"})
    env.reset(seed=1)
    ended: dict[str, int] = {}
    while env.agents:  # silent APs: no state reaches the controllers, the poles fall
        live = list(env.agents)
        _, rewards, terms, truncs, infos = env.step(_silent(env))
        assert set(rewards) == set(terms) == set(live)
        for a in live:
            chi = infos[a]["chi"]
            assert rewards[a] == pytest.approx(-(chi + 50.0 * terms[a]), rel=1e-12)  # mix: no power, no band
            if terms[a]:
                ended[a] = infos[a]["frame"]
                assert a not in env.agents
    assert sorted(ended) == ["ap0", "ap1", "ap2"] and max(ended.values()) < 119
    # the failure rule of docs/MODEL.md §6.1 on the plants' per-frame states: |θ| > 20° or |x| > 3 m
    rows = np.array([(frame, n, x, theta) for _, _, frame, n, _, _, x, theta, *_ in env.net.plant_rows])
    bad = (np.abs(rows[:, 3]) > np.radians(20)) | (np.abs(rows[:, 2]) > 3)
    first = {f"ap{int(n)}": int(rows[bad & (rows[:, 1] == n), 0].min()) for n in range(3)}
    assert ended == first
    assert env.result.failed.all() and env.sim.env.now == 120 * 1000 + 1  # run to the episode's end
    assert env.net.plant_rows[-1][2] == 119


def test_reward_chi_is_minus_the_plants_cost():
    env = parallel_env(tiny())
    env.reset(seed=4)
    _, rewards, *_ = env.step(_silent(env))
    np.testing.assert_array_equal([rewards[a] for a in env.possible_agents], -env.net.true_cost[0])


def test_the_mix_reward_weighs_power_and_subbands():
    env = parallel_env(tiny(), **{"rl.reward": "mix", "rl.mix_chi": 0.5, "rl.mix_power": 2.0, "rl.mix_subbands": 3.0})
    env.reset(seed=4)
    act = {"subbands": np.array([1, 1, 0], np.int8), "power": 2}  # -5 dBm of P_max = 0 dBm, 2 of L = 3
    _, rewards, _, _, infos = env.step(dict.fromkeys(env.agents, act))
    for a in env.possible_agents:
        want = -(0.5 * infos[a]["chi"] + 2.0 * 10**-0.5 + 3.0 * 2 / 3)
        assert rewards[a] == pytest.approx(want, rel=1e-12)


def test_policy_protocol_is_batched_over_lanes(scripted):
    from netsim.engine.simulation import Simulation

    sc = tiny(frames=15, episodes=4, batch=4)
    together = Simulation(sc, [0, 1, 2, 3], ["scripted_rl"]).run()[0].cost
    alone = np.concatenate([Simulation(sc, [e], ["scripted_rl"]).run()[0].cost for e in range(4)])
    np.testing.assert_array_equal(together, alone)


# ---- bad input ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "overrides, words",
    [
        ({"rl.reward": "speed"}, "rl.reward: "),
        ({"rl.power_levels_dbm": [-10, 5]}, "rl.power_levels_dbm: 5.0 dBm exceeds radio.p_max_dbm"),
        ({"rl.chi": "psychic"}, "rl.chi: unknown estimator"),
        ({"rl.colour": 1}, "rl.colour: unknown key"),
        ({"frames": 1}, "frames: the env needs at least 2 frames"),
        ({"deployment.n_subnets": 0}, "deployment.n_subnets"),
    ],
)
def test_bad_env_input_is_one_line(overrides, words):
    with pytest.raises(UserError) as err:
        parallel_env(tiny(), **overrides)
    assert words in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "action, words",
    [
        ({"subbands": [1, 0, 2], "power": 0}, "subbands must be 0 or 1"),
        ({"subbands": [1, 0, 1], "power": 4}, "power must be an integer level index in 0 .. 3"),
        ({"subbands": [1, 0], "power": 0}, "expected (1, 3), (1,)"),
        ({"power": 0}, "without 'subbands'"),
    ],
)
def test_a_bad_action_is_refused_before_the_frame_runs(action, words):
    env = parallel_env(tiny())
    env.reset(seed=1)
    with pytest.raises(ValueError, match="step: agent ap1: ") as err:
        env.step({"ap0": env.action_space("ap0").sample(), "ap1": action})
    assert words in str(err.value)
    assert env.sim.env.now == 1000 and env.agents == env.possible_agents  # still at frame 1's decision
    env.step({a: env.action_space(a).sample() for a in env.agents})
    assert env.sim.env.now == 2000


def test_unknown_scenario_is_one_line():
    with pytest.raises(UserError, match="scenario no-such: no such file"):
        parallel_env("no-such")


def test_a_policy_protocol_with_levels_above_p_max_exits_2(scripted, tmp_path, capsys, monkeypatch):
    from netsim.rl.spaces import SpaceParams

    monkeypatch.setattr(scripted.ScriptedPolicy, "space", SpaceParams(power_levels_dbm=(3.0,)))
    path = tmp_path / "rl.yaml"
    path.write_text(tiny().to_yaml())
    argv = ["run", str(path), "--out", str(tmp_path / "run"), "--protocols", "scripted_rl", "--workers", "1"]
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "scripted_rl.power_levels_dbm: 3.0 dBm exceeds radio.p_max_dbm" in err and "\n" not in err


@pytest.mark.parametrize("script", ["random_agent.py", "scripted_agent.py"])
def test_the_example_agents_run(script, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "examples/rl"))
    spec = importlib.util.spec_from_file_location(script[:-3], ROOT / "examples/rl" / script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
        module.main("quickstart", 2, frames=6)
    finally:
        if "scripted_rl" in PROTOCOLS:  # scripted_agent imports the plugin, which registers it
            PROTOCOLS.unregister("scripted_rl")
        sys.modules.pop("scripted_policy", None)
    assert ("5 steps" if script == "random_agent.py" else "plants' cost") in capsys.readouterr().out


def test_scenario_by_name():
    env = parallel_env("quickstart", **{"deployment.n_subnets": 2, "frames": 3})
    assert env.possible_agents == ["ap0", "ap1"] and env.scenario.name == "quickstart"
    assert sys.modules["netsim.rl.env"].SCENARIOS == (ROOT / "scenarios").resolve()


def test_a_policy_section_sets_its_levels(tmp_path, capsys):
    from netsim.rl import PolicyParams

    class Quiet(PolicyProtocol):
        name = "quiet_rl"
        display_name = short_name = "Quiet"
        section = "quiet_rl"
        Params = PolicyParams

        def policy(self, obs):
            R, L = obs["interference_dbm"].shape
            return {"subbands": np.eye(L, dtype=np.int8)[np.zeros(R, int)], "power": np.zeros(R, np.int64)}

    PROTOCOLS.register("quiet_rl")(Quiet)
    try:
        sc = config.build({**TINY, "protocol": {"quiet_rl": {"power_levels_dbm": [-30]}}})
        assert Quiet(sc).levels_w.tolist() == [1e-6]  # -30 dBm
        assert Quiet(config.build(TINY)).levels_w.size == 4  # the section's defaults
        path = tmp_path / "rl.yaml"
        path.write_text(config.build(TINY).to_yaml())
        argv = ["run", str(path), "--out", str(tmp_path / "run"), "--protocols", "quiet_rl", "--quiet"]
        assert main([*argv, "--set", "protocol.quiet_rl.power_levels_dbm=[-3, 2]"]) == 2
        err = capsys.readouterr().err.strip()
        assert "protocol.quiet_rl.power_levels_dbm: 2.0 dBm exceeds radio.p_max_dbm" in err and "\n" not in err
    finally:
        PROTOCOLS.unregister("quiet_rl")
