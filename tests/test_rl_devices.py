"""The RL env with M = 2 sensor-actuator pairs per subnetwork (docs/RL.md, docs/MODEL.md §2.1), in both
``radio.device_scheduling`` modes: the agents stay the APs; an agent's return is the sum of its
devices' costs in plants.parquet through failures; the env's episode is ``netsim run``'s frame by
frame; death="leave" ends an agent when all its plants have failed; the batched env's lane r is the
single env's episode e + r; PettingZoo's tests, the flat spaces, the global state and the central
view; render refuses M > 1 in one line."""

from __future__ import annotations

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

from netsim.cli import main
from netsim.core.errors import UserError
from netsim.engine.context import Setting
from netsim.engine.message import Kind
from netsim.protocols import PROTOCOLS
from netsim.rl import PolicyProtocol, central_env, parallel_env, vector_env
from netsim.rl.flat import flat_size, log_chi
from netsim.rl.spaces import EnvParams, SpaceParams
from netsim.scenario import config
from test_rl_env import replay_protocol

N, M, L = 3, 2, 3
MODES = ["minislot", "subband"]
WEAK = {"rl.power_levels_dbm": [-60.0, -10.0]}  # level 0 is too weak to get a state through: plants fail


def tiny(mode: str, frames: int = 12, **changes) -> config.Scenario:
    data = {"name": "rl_m2", "episodes": 1, "frames": frames, "batch": 1, **changes}
    data["deployment"] = {"n_subnets": N, "devices_per_subnet": M}
    data["radio"] = {"device_scheduling": mode}
    return config.build(data)


def test_the_agents_protocol_knows_its_pairs_and_asks_for_every_pairs_acks():
    from netsim.rl.lanes import EnvProtocol

    two, one = tiny("minislot"), config.build({"deployment": {"n_subnets": N}})
    assert Setting.of(EnvProtocol, two).M == M and Setting.of(EnvProtocol, one).M == 1
    space = EnvParams().resolved(two, "rl")
    assert EnvProtocol(two, space, None).needs_ack and EnvProtocol(one, space, None).needs_ack
    assert PolicyProtocol.max_devices >= M


@pytest.mark.parametrize("mode", MODES)
def test_pettingzoo_tests_with_two_devices(mode):
    for spaces in ("dict", "flat"):
        over = {**WEAK, "rl.spaces": spaces}
        parallel_api_test(parallel_env(tiny(mode, frames=30), **over), num_cycles=40)
    parallel_seed_test(lambda: parallel_env(tiny(mode, frames=30), **WEAK), num_cycles=40)


@pytest.fixture
def replay():
    yield from replay_protocol("replay_rl_m", SpaceParams(power_levels_dbm=WEAK["rl.power_levels_dbm"]))


@pytest.fixture
def news(monkeypatch) -> dict[tuple[int, int], bool]:
    """(frame, device) -> the pair's ``ack_rx`` in lane 0 after that frame's UL slot, as each controller's
    ``_on_ack`` leaves it (recorded for the runs of the test)."""
    from netsim.engine.nodes import AccessPoint

    seen: dict[tuple[int, int], bool] = {}
    on_ack = AccessPoint._on_ack

    def recording(self):
        on_ack(self)
        seen[self.net.clock.frame, self.d] = bool(self.ack_rx[0])

    monkeypatch.setattr(AccessPoint, "_on_ack", recording)
    return seen


@pytest.mark.parametrize("mode", MODES)
def test_through_failures_the_return_is_the_devices_cost_and_the_episode_is_netsim_runs(mode, replay, tmp_path, news):
    """ap0 silent (both its plants fall), the others at random on weak and strong levels: the
    cost_increment return of every AP is minus the sum of its two devices' costs in plants.parquet
    of netsim run with the same actions, whose trace and per-frame plant states are the env's."""
    frames = 100
    sc = tiny(mode, frames=frames)
    env = parallel_env(sc, **{**WEAK, "rl.trace": True, "rl.reward": "cost_increment"})
    obs, _ = env.reset(seed=6)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(300 + i)
    actions: dict = {a: [] for a in env.possible_agents}
    ret = dict.fromkeys(env.possible_agents, 0.0)
    acks = [int(o["ack"][0]) for o in obs.values()]

    def pairs_acked() -> list[int]:  # each AP: all its pairs' controllers held their last DL's ACK after the slot
        slot = env.lanes.frame - 1  # the frame whose UL slot the observation's news comes from
        return [int(all(news[slot, n * M + m] for m in range(M))) for n in range(N)]

    while env.agents:
        step = {a: env.action_space(a).sample() for a in env.agents}
        step["ap0"] = {"subbands": np.zeros(L, np.int8), "power": 0}
        for a, act in step.items():
            actions[a].append(act)
        obs, rewards, terms, _, infos = env.step(step)
        assert not any(terms.values())
        for a, r in rewards.items():
            ret[a] += r
        seen = [int(o["ack"][0]) for o in obs.values()]
        if env.agents:
            assert seen == pairs_acked()  # read after every pair's ACK news of the slot
        acks += seen
    sent = env.result.count[Kind.ACK].sum()
    assert 0 < sum(acks) < len(acks) and sent > 0  # the actuators of every pair answer their DLs
    failed = env.net.failed[0].reshape(N, M)
    assert failed[0].all() and [infos[a]["failed"] for a in env.possible_agents] == failed.all(axis=1).tolist()
    replay.actions = actions
    path = tmp_path / "rl.yaml"
    path.write_text(sc.to_yaml())
    out = tmp_path / "run"
    argv = ["run", str(path), "--out", str(out), "--seed", "6", "--protocols", "replay_rl_m,fp", "--trace"]
    assert main([*argv, "--workers", "1", "--quiet", "--no-figures"]) == 0
    plants = [r for r in pq.read_table(out / "plants.parquet").to_pylist() if r["protocol"] == "replay_rl_m"]
    by_device = {(r["subnet"], r["device"]): r for r in plants}
    assert sorted(by_device) == [(n, m) for n in range(N) for m in range(M)]
    cost = np.array([[by_device[n, m]["cost"] for m in range(M)] for n in range(N)])
    np.testing.assert_array_equal(cost.reshape(-1), env.result.cost[0])  # same numbers, not close ones
    assert [[by_device[n, m]["failed"] for m in range(M)] for n in range(N)] == failed.tolist()
    np.testing.assert_allclose([ret[a] for a in env.possible_agents], -cost.sum(axis=1), rtol=1e-12)
    # the same rows tick by tick; the msg_ids of one tick's messages may be numbered in another order
    # (the APs resume from the agents' actions after their pairs m >= 1's controllers: docs/RL.md)
    cols = ["tick", "frame", "event", "kind", "src", "dst", "subnet", "subbands", "bits", "power_dbm", "sinr_db", "ok"]
    order = [(k, "ascending") for k in ("lane", "tick", "kind", "event", "src", "dst")]
    trace = pq.read_table(out / "trace.parquet")
    mine = trace.filter(pc.equal(trace["protocol"], "replay_rl_m")).sort_by(order)
    rows = env.result.rows.sort_by(order)
    assert mine.num_rows == rows.num_rows > 0 and mine.select(cols).to_pylist() == rows.select(cols).to_pylist()
    fell = min(r["frame"] for r in env.result.plant_rows.to_pylist() if r["subnet"] == 0 and abs(r["theta"]) > 0.35)
    assert fell < frames - 20 and pc.max(rows["frame"]).as_py() == frames - 1  # frames ran after the failure
    states = pq.read_table(out / "plant_trace.parquet")
    states = states.filter(pc.equal(states["protocol"], "replay_rl_m")).drop_columns(["protocol"])
    mine_rows = env.result.plant_rows.drop_columns(["protocol"])
    assert states.num_rows == N * M * frames and states.column_names == mine_rows.column_names
    for name in states.column_names:
        np.testing.assert_array_equal(states[name].to_numpy(), mine_rows[name].to_numpy(), err_msg=name)


@pytest.mark.parametrize("mode", MODES)
def test_a_leaving_agent_ends_when_all_its_plants_have_failed(mode):
    """death="leave", every AP silent (no state reaches the controllers): an agent terminates at the
    frame its last plant fails, and its cost_increment return is its plants' cost up to that frame."""
    frames = 220  # seed 1: the last plant falls at frame 210 (minislot), 145 (subband)
    env = parallel_env(
        tiny(mode, frames=frames), **{**WEAK, "rl.trace": True, "rl.reward": "cost_increment", "rl.death": "leave"}
    )
    env.reset(seed=1)
    ret, ended = np.zeros(N), {}
    while env.agents:
        _, rewards, terms, _, infos = env.step({a: {"subbands": np.zeros(L, np.int8), "power": 0} for a in env.agents})
        for a, r in rewards.items():
            ret[int(a[2:])] += r
            if terms[a]:
                ended[int(a[2:])] = infos[a]["frame"]
    assert sorted(ended) == list(range(N))
    states = env.result.plant_rows.to_pylist()
    first: dict[tuple[int, int], int] = {}  # the failure rule of docs/MODEL.md §6.1 per plant
    for r in states:
        if abs(r["theta"]) > np.radians(20) or abs(r["x"]) > 3:
            first.setdefault((r["subnet"], r["device"]), r["frame"])
    for n, f in ended.items():
        assert f == max(first[n, m] for m in range(M))  # the last of its plants
        upto = sum(r["cost"] for r in states if r["subnet"] == n and r["frame"] <= f) / frames
        assert ret[n] == pytest.approx(-upto, rel=1e-9)
    assert any(first[n, 0] != first[n, 1] for n in range(N))  # an agent outlived its first failed plant


@pytest.mark.parametrize("mode", MODES)
def test_two_lanes_are_two_single_envs_and_the_state_holds_every_plant(mode):
    """Flat spaces, cost_increment: lane r of the batched env from episode 1 is the single env's episode
    1 + r step by step (observations, state, rewards, infos), and its returns are -(cost summed per AP)."""
    R, frames = 2, 40
    over = {**WEAK, "rl.spaces": "flat", "rl.reward": "cost_increment"}
    sc = tiny(mode, frames=frames)
    vec = vector_env(sc, num_envs=R, **over)
    obs, _ = vec.reset(seed=3, options={"episode": 1})
    singles = [parallel_env(sc, **over) for _ in range(R)]
    s_obs = [env.reset(seed=3, options={"episode": 1 + r})[0] for r, env in enumerate(singles)]
    assert vec.state_space.shape == singles[0].state_space.shape == (N * flat_size(L) + 2 * N * M,)
    rng = np.random.default_rng(5)
    returns = np.zeros((R, N))
    for _ in range(frames - 1):
        state = vec.state()
        for r, env in enumerate(singles):
            np.testing.assert_array_equal(obs[r], np.stack([s_obs[r][a] for a in env.possible_agents]))
            np.testing.assert_array_equal(state[r], env.state())
            assert env.state_space.contains(env.state())
            tail = state[r, N * flat_size(L) :]
            np.testing.assert_array_equal(tail[: N * M], log_chi(env.net.true_cost[0], env.params).astype(np.float32))
            np.testing.assert_array_equal(tail[N * M :], env.net.failed[0])
        acts = np.concatenate([rng.integers(0, 2, (R, N, L)), (rng.random((R, N, 1)) < 0.3).astype(int)], axis=2)
        obs, rewards, _, truncs, infos = vec.step(acts)
        for r, env in enumerate(singles):
            o, rw, _, _, inf = env.step({a: acts[r, n] for n, a in enumerate(env.possible_agents)})
            np.testing.assert_array_equal(rewards[r], [rw[a] for a in env.possible_agents])
            np.testing.assert_array_equal(infos["chi"][r], [inf[a]["chi"] for a in env.possible_agents])
            np.testing.assert_array_equal(infos["failed"][r], [inf[a]["failed"] for a in env.possible_agents])
            np.testing.assert_array_equal(infos["chi"][r], env.net.true_cost[0].reshape(N, M).sum(axis=1))
            s_obs[r] = o
        returns += rewards
    assert truncs.all()
    final = infos["final_result"]
    for r, env in enumerate(singles):
        np.testing.assert_array_equal(final.cost[r], env.result.cost[0])
    np.testing.assert_allclose(returns, -final.cost.reshape(R, N, M).sum(axis=2), rtol=1e-12)


def test_the_central_view_with_two_devices():
    env = central_env(tiny("minislot", frames=30), **WEAK)
    check_env(env, skip_render_check=True)
    par = parallel_env(tiny("minislot", frames=30), **{**WEAK, "rl.spaces": "flat"})
    obs, _ = env.reset(seed=2)
    p_obs, _ = par.reset(seed=2)
    rng = np.random.default_rng(4)
    truncated = False
    while not truncated:
        act = np.concatenate([np.append(rng.integers(0, 2, L), rng.integers(0, 2)) for _ in range(N)])
        obs, reward, _, truncated, info = env.step(act)
        p_obs, rewards, *_ = par.step({a: act[i * 4 : (i + 1) * 4] for i, a in enumerate(par.possible_agents)})
        np.testing.assert_array_equal(obs, np.concatenate([p_obs[a] for a in par.possible_agents]))
        assert reward == pytest.approx(sum(rewards.values()), rel=1e-12)
        np.testing.assert_array_equal(info["chi"], par.net.true_cost[0].reshape(N, M).sum(axis=1))


@pytest.mark.parametrize("mode", MODES)
def test_render_draws_every_pair(mode):
    """The map of an M = 2 env draws each AP's M sensors and actuators at the world's positions."""
    from netsim.analysis.figures import deployment_map

    env = parallel_env(tiny(mode), render_mode="rgb_array")
    env.reset(seed=1)
    drawn = []
    real = deployment_map.draw_map
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(deployment_map, "draw_map", lambda ax, frame, **kw: drawn.append(frame) or real(ax, frame, **kw))
        image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.std() > 0
    sensors, actuators = env.sim.world.devices()
    assert drawn[0].sensor.shape == (N, M, 2) and drawn[0].actuator.shape == (N, M, 2)
    np.testing.assert_array_equal(drawn[0].sensor, sensors[0])
    np.testing.assert_array_equal(drawn[0].actuator, actuators[0])
    np.testing.assert_array_equal(sensors[0, :, 0], env.sim.world.sensor[0])  # pair 0 is the M = 1 arrays'
    assert central_env(tiny(mode), render_mode="rgb_array").render is not None


@pytest.mark.parametrize("mode", MODES)
def test_the_rewards_add_up_the_aps_plants(mode):
    """chi, log_chi and mix against their closed forms summed over each AP's two plants, through failures
    (mix: the power and sub-band terms once per AP, the failure term once per plant failed at that step)."""
    envs = {
        r: parallel_env(tiny(mode, frames=150), **{**WEAK, "rl.reward": r, "rl.mix_failure": 7.0, "rl.mix_power": 2.0})
        for r in ("chi", "log_chi", "mix")
    }
    for env in envs.values():
        env.reset(seed=1)
    before = np.zeros(N * M, bool)
    fell = 0
    act = {"subbands": np.array([1, 0, 1], np.int8), "power": 0}  # the weak level on 2 of L = 3
    while envs["chi"].agents:
        out = {r: env.step(dict.fromkeys(env.agents, act)) for r, env in envs.items()}
        net = envs["chi"].net
        chi, failed = net.true_cost[0].reshape(N, M), net.failed[0]
        new = (failed & ~before).reshape(N, M).sum(axis=1)
        before, fell = failed.copy(), fell + int(new.sum())
        for n, a in enumerate(envs["chi"].possible_agents):
            assert out["chi"][1][a] == -chi[n].sum()
            assert out["log_chi"][1][a] == pytest.approx(-np.log1p(chi[n]).sum(), rel=1e-12)
            want = -(chi[n].sum() + 2.0 * 10**-6 + 2 / 3 + 7.0 * new[n])  # -60 dBm of P_max = 0 dBm
            assert out["mix"][1][a] == pytest.approx(want, rel=1e-12)
            assert out["chi"][4][a]["chi"] == chi[n].sum()
    assert fell >= 2


@pytest.mark.parametrize("mode", MODES)
def test_a_flat_policy_protocol_is_the_flat_env_episode(mode, tmp_path):
    """A deterministic policy on the flat observation, as a FlatPolicyProtocol under netsim run and on
    the flat env: the same decisions, so the same plants' costs to the bit."""
    from netsim.rl import FlatPolicyProtocol

    def policy(obs: np.ndarray) -> np.ndarray:  # (R, 2L + 3) -> (R, L + 1)
        quiet = (obs[:, :L] < 0.3).astype(int)
        return np.concatenate([quiet, (obs[:, L : L + 1] > 0.2).astype(int)], axis=1)

    class Flat(FlatPolicyProtocol):
        name = "flat_rl_m"
        display_name = short_name = "Flat"
        space = EnvParams(power_levels_dbm=WEAK["rl.power_levels_dbm"])

        def flat_policy(self, obs, ctx):
            return policy(obs)

    PROTOCOLS.register("flat_rl_m")(Flat)
    try:
        sc = tiny(mode, frames=60)
        env = parallel_env(sc, **{**WEAK, "rl.spaces": "flat"})
        obs, _ = env.reset(seed=2)
        while env.agents:
            obs, *_ = env.step({a: policy(obs[a][None])[0] for a in env.agents})
        path = tmp_path / "rl.yaml"
        path.write_text(sc.to_yaml())
        out = tmp_path / "run"
        argv = ["run", str(path), "--out", str(out), "--seed", "2", "--protocols", "flat_rl_m", "--workers", "1"]
        assert main([*argv, "--quiet", "--no-figures"]) == 0
    finally:
        PROTOCOLS.unregister("flat_rl_m")
    plants = [r for r in pq.read_table(out / "plants.parquet").to_pylist() if r["protocol"] == "flat_rl_m"]
    np.testing.assert_array_equal([r["cost"] for r in plants], env.result.cost[0])
    assert len({r["cost"] for r in plants}) == N * M


def test_the_agent_batch_and_its_failed_plants_with_two_devices():
    """netsim.rl.shared over the flat batched env: N agents per lane, and failed_plants per plant (R, N M)."""
    from netsim.rl.shared import AgentBatch, failed_plants

    R = 2
    batch = AgentBatch(vector_env(tiny("subband", frames=100), num_envs=R, **{**WEAK, "rl.spaces": "flat"}))
    assert batch.num_agents == R * N
    weak = np.zeros((R * N, L + 1), int)
    weak[:, :L] = 1
    failed = failed_plants(batch, lambda obs: weak, seed=1, batches=1)
    assert failed.shape == (R, N * M) and failed.any() and not failed.all()
    for r in range(R):  # episode r's plants, d = n M + m, as the single env's
        env = parallel_env(tiny("subband", frames=100), **{**WEAK, "rl.spaces": "flat"})
        env.reset(seed=1, options={"episode": r})
        while env.agents:
            env.step({a: weak[0] for a in env.agents})
        np.testing.assert_array_equal(failed[r], env.result.failed[0])


def test_the_ap_decides_on_every_pairs_prediction_of_the_frame(monkeypatch):
    """With M > 1 the AP predicts its pairs m >= 1 before it decides (as its pair 0), so χ̂ at frame t's
    decision is the largest of predictions of frame t under netsim run as in the env (the env's APs
    resume after their pairs' controllers: an order-dependent read would differ between the two)."""
    from netsim.engine import nodes
    from netsim.engine.simulation import Simulation

    predicted_in: dict[int, int] = {}
    seen: list[tuple[int, list[int | None]]] = []
    step = nodes.AccessPoint._predict

    def predict(self):
        predicted_in[self.d] = self.net.clock.frame
        step(self)

    cadic = PROTOCOLS.get("cadic")
    decide = cadic.decide

    def logged(self, ctx):
        seen.append((ctx.frame, [predicted_in.get(ctx.n * M + m) for m in range(M)]))
        return decide(self, ctx)

    monkeypatch.setattr(nodes.AccessPoint, "_predict", predict)
    monkeypatch.setattr(cadic, "decide", logged)
    Simulation(tiny("minislot", frames=6, protocols=["cadic"]), [0]).run()
    assert len(seen) == 6 * N and all(frames == [f] * M for f, frames in seen if f > 0)


@pytest.mark.parametrize("mode", MODES)
def test_under_netsim_run_a_policy_observes_every_pairs_fresh_ack_news(mode, news):
    """With M = 2 a policy protocol's ``ack`` is True where each pair's controller holds its last DL's ACK
    after this slot: pairs m >= 1's news is read before the AP's protocol, whatever order the processes
    resume in (their own processes would read it after the AP's under the plain engine)."""
    from netsim.engine.simulation import Simulation

    seen: list[tuple[int, int, bool]] = []  # (frame decided, AP, observed ack)

    class Watch(PolicyProtocol):
        name = "watch_acks"

        def act(self, obs, agent):
            seen.append((self.frame, int(agent[2:]), bool(obs["ack"][0])))
            return {"subbands": np.ones((1, L), np.int8), "power": np.zeros(1, int)}

        def decide(self, ctx):
            self.frame = ctx.frame
            return super().decide(ctx)

    sc = tiny(mode, frames=40)
    Simulation(sc, [0], protocols=[], variants=[("watch_acks", Watch(sc), sc)]).run()
    decided = [s for s in seen if s[0] > 1]
    assert len(decided) == N * 38 and 0 < sum(a for *_, a in decided) < len(decided)
    for frame, n, ack in decided:
        assert ack == all(news[frame - 1, n * M + m] for m in range(M)), (frame, n)


def test_more_pairs_than_the_ack_part_has_symbols_are_refused_in_one_line(replay):
    """Policies and the env observe every pair's ACK: 15 mini-slots do not fit the ACK part's 14 symbols."""
    over = {"deployment": {"n_subnets": N, "devices_per_subnet": 15}, "radio": {"device_scheduling": "minislot"}}
    with pytest.raises(
        UserError, match=r"^deployment.devices_per_subnet: .*ACK part .*: the env's observation needs ACKs$"
    ):
        parallel_env(config.build(over))
    with pytest.raises(
        UserError, match=r"deployment.devices_per_subnet: .*ACK part .*: protocol 'replay_rl_m' needs ACKs$"
    ):
        config.build({**over, "protocols": ["replay_rl_m"]})
    assert config.build({**over, "protocols": ["cadic"]}).deployment.devices_per_subnet == 15  # no ACKs: runs
