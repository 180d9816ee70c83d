"""The plant library (netsim/physics/control_library.py, issue #26 item 3): python-control's LQR and ZOH step,
the normalised cost, the Lyapunov closed form of each linear loop under a perfect channel (in the
simulator), the scenario key ``control.plants`` and every protocol on mixed plants."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sl

from netsim.analysis.verbs import listing
from netsim.cli import main
from netsim.engine.simulation import Simulation
from netsim.physics import control, control_library
from netsim.protocols import PROTOCOLS
from netsim.scenario import config

P = control.ControlParams()
LIBRARY = control_library.library_names()
MIXED = ["cartpole", "dc_motor", "agv", "quadrotor", "cartpole2", "agv"]


def small(plants, **kw) -> config.Scenario:
    data = {"episodes": 2, "frames": 30, "deployment": {"n_subnets": len(plants)}, "control": {"plants": plants}}
    for key, value in kw.items():
        section, _, field = key.partition("__")
        if field:
            data.setdefault(section, {})[field] = value
        else:
            data[key] = value
    return config.build(data)


def test_at_least_three_library_plants_are_listed():
    assert len(LIBRARY) >= 3
    rows = json.loads(listing.render("models", "json"))
    listed = {r["name"] for r in rows if r["registry"] == "plant"}
    assert set(LIBRARY) | {"cartpole", "cartpole1", "cartpole2"} <= listed
    types = [control_library.spec(n).type_id for n in LIBRARY]
    assert len(set(types)) == len(types) and min(types) == 2  # after the cart-poles' 0 and 1


@pytest.mark.parametrize("name", LIBRARY)
def test_gain_and_step_are_python_controls(name):
    ct = pytest.importorskip("control")
    p = control_library.build(name, P)
    s = p.spec
    A, B = np.asarray(s.A), np.asarray(s.B).reshape(-1, 1)
    K, _, _ = ct.lqr(A, B, np.diag(p.q), np.array([[p.r]]))  # the scaled weights: the same gain
    np.testing.assert_allclose(p.K, np.asarray(K).ravel(), rtol=1e-9)
    # ZOH: the exponential of [[A, B], [0, 0]] tau
    n = s.n
    E = sl.expm(np.block([[A, B], [np.zeros((1, n + 1))]]) * P.frame_s)
    np.testing.assert_allclose(p.Ad, E[:n, :n], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(p.Bd, E[:n, n], rtol=1e-10, atol=1e-14)
    # Bryson's weights times one scale
    np.testing.assert_allclose(p.q * np.asarray(s.box) ** 2, p.scale)
    assert p.r * s.u_limit**2 == pytest.approx(p.scale)


@pytest.mark.parametrize("name", LIBRARY)
def test_costs_are_normalised_to_plant1(name):
    """Every plant's expected cost under a perfect channel is the paper's Plant 1's."""
    p = control_library.build(name, P)
    ref = control_library.reference_cost(P)
    own = control_library.expected_cost(p.cost_matrix(0, 1000), p.spec.init_box, 1000)
    assert own == pytest.approx(ref, rel=1e-9)
    # the reference is Plant 1's Lyapunov cost (tests/test_control.py's closed loop, in the engine's convention)
    A, B = control.linearise(P.half_lengths[0], P)
    K = control.lqr_gain(P.half_lengths[0], P)
    Ad = np.eye(4) + P.frame_s * (A - B @ K[None])
    W = P.Q + P.r * np.outer(K, K)
    Pl = sl.solve_discrete_lyapunov(Ad.T, W)
    AT = np.linalg.matrix_power(Ad, 1000)
    # χ after each step: Σ_{t<T} x_{t+1}ᵀ Q x_{t+1} + R u_t² = x0ᵀ (Pl_T - Q + A^Tᵀ Q A^T) x0
    PT = Pl - AT.T @ Pl @ AT - P.Q + AT.T @ P.Q @ AT
    assert ref == pytest.approx(np.trace(PT) * 0.2**2 / 3 / 1000, rel=1e-9)


@pytest.mark.parametrize("name", LIBRARY)
@pytest.mark.parametrize("offset, frames", [(0, 1000), (1, 997), (3, 64)])
def test_closed_form_matches_the_loop_stepped(name, offset, frames):
    """perfect_channel_cost against the loop run frame by frame with the simulator's own pieces."""
    p = control_library.build(name, P)
    n, per = p.n, p.spec.period
    rng = np.random.default_rng(3)
    x0 = rng.uniform(-1, 1, size=(1, 5, n)) * np.asarray(p.spec.init_box)
    x, u, total = x0.copy(), np.zeros((1, 5)), np.zeros((1, 5))
    for t in range(frames):
        if t >= offset and (t - offset) % per == 0:
            u = control.control_force(x, p.K, P, p.spec.u_limit)
        x = p.advance(x, u)
        total += (x * x * p.q).sum(-1) + p.r * u * u
    Pm = p.cost_matrix(offset, frames)
    np.testing.assert_allclose(total[0], np.einsum("mi,ij,mj->m", x0[0], Pm, x0[0]), rtol=1e-9)


def test_the_simulator_under_a_perfect_channel_gives_the_lyapunov_cost():
    """Ideal, no sensor noise: each library plant's χ̃ in the simulator is x0ᵀ P x0 / T of its loop,
    with P from solve_discrete_lyapunov (its offset, its period, the engine's timing)."""
    T = 200
    sc = small(MIXED, frames=T, episodes=3, protocols=["ideal"], control__sensor_noise=0.0)
    sim = Simulation(sc, [0, 1, 2])
    (res,) = sim.run()
    ps = sim.world.plants
    checked = 0
    for n, p in enumerate(ps.mix.models):
        if p is None:
            continue
        for r in range(3):
            x0 = ps.x0[r, n, : p.n]
            assert ps.period[r, n] == p.spec.period and 0 <= ps.offset[r, n] < p.spec.period
            expected = x0 @ p.cost_matrix(int(ps.offset[r, n]), T) @ x0 / T
            assert res.cost[r, n] == pytest.approx(expected, rel=1e-9)
            checked += 1
    assert checked == 3 * 4
    assert res.plant_type[0].tolist() == [res.plant_type[0, 0], 3, 4, 5, 2, 4]
    assert not res.failed.any()


def test_cart_poles_in_a_mixed_run_are_the_cart_poles_of_a_plain_run():
    """Under Ideal the subnetworks do not interact: a cart-pole next to library plants gets the very
    numbers (type, x0, offset, sensor noise, cost) it gets among cart-poles only."""
    mixed = small(MIXED, frames=60, protocols=["ideal"])
    plain = small(["cartpole"] * len(MIXED), frames=60, protocols=["ideal"])
    sm, sp = Simulation(mixed, [0, 1]), Simulation(plain, [0, 1])
    (rm,), (rp,) = sm.run(), sp.run()
    assert sp.world.plants.mix is None
    cols = [0]
    np.testing.assert_array_equal(rm.plant_type[:, cols], rp.plant_type[:, cols])
    assert rm.cost[:, cols].tobytes() == rp.cost[:, cols].tobytes()
    assert (rm.plant_type[:, 4] == 2).all()  # cartpole2: Plant 2 in every lane
    np.testing.assert_array_equal(sm.world.plants.x0[:, 4], sp.world.plants.x0[:, 4])


def test_library_plants_draw_their_noise_and_initial_state_in_their_own_units():
    sc = small(MIXED, protocols=["ideal"])
    sim = Simulation(sc, [0, 1])
    w, ps = sim.world, sim.world.plants
    w.advance()
    for n, p in enumerate(ps.mix.models):
        if p is None:
            assert (ps.noise_scale[:, n] == 1).all()
            continue
        k = p.n
        assert (np.abs(w.noise_u[:, n, :k]) <= np.asarray(p.spec.init_box) / 4).all()
        assert (w.noise_u[:, n, k:] == 0).all() and (ps.x0[:, n, k:] == 0).all()
        assert (np.abs(ps.x0[:, n, :k]) <= np.asarray(p.spec.init_box)).all()
        assert (ps.gain[:, n, k:] == 0).all() and (ps.q[:, n, k:] == 0).all()


def test_failure_box():
    sc = small(["agv", "quadrotor"], protocols=["ideal"])
    ps = Simulation(sc, [0, 1]).world.plants
    x = np.zeros((2, 2, 4))
    assert not ps.failing(x, P).any()
    x[0, 0, 0] = 0.51  # the AGV off its 0.5 m
    x[1, 1, 2] = 0.49  # the quadrotor's torque inside its 0.5 N m
    np.testing.assert_array_equal(ps.failing(x, P), [[True, False], [False, False]])
    x[1, 1, 0] = np.radians(31)
    assert ps.failing(x, P)[1, 1]


def test_open_loop_agv_drifts_out_of_its_box():
    """Zero force from v = 0.2 m/s: the AGV leaves |p| <= 0.5 m within 2.5 s; the controlled one does not."""
    p = control_library.build("agv", P)
    x = np.array([[[0.1, 0.2]]])
    for _ in range(2500):
        x = p.advance(x, np.zeros((1, 1)))
    assert abs(x[0, 0, 0]) > 0.5


@pytest.mark.parametrize("ack", [False, True])
def test_every_protocol_runs_with_mixed_plants(ack):
    sc = small(MIXED, protocols=PROTOCOLS.names(), radio__ack=ack)
    res = Simulation(sc, [0, 1]).run()
    assert {r.protocol for r in res} == set(PROTOCOLS.names())
    for r in res:
        assert np.isfinite(r.cost).all() and (r.cost > 0).all(), r.protocol
        assert (r.plant_type[:, 1:4] == [3, 4, 5]).all()


def test_assignment_list_and_mapping():
    assert control_library.assignment(("agv", "cartpole"), 5) == ["agv", "cartpole", "agv", "cartpole", "agv"]
    sc = small(["cartpole"] * 4, control__plants={2: "dc_motor", "0": "quadrotor"})
    assert sc.control.plants == ((0, "quadrotor"), (2, "dc_motor"))
    assert control_library.assignment(sc.control.plants, 4) == ["quadrotor", "cartpole", "dc_motor", "cartpole"]
    again = config.build(config.yaml.safe_load(sc.to_yaml()))  # the mapping survives the scenario's YAML
    assert again.control == sc.control and hash(again.control) == hash(sc.control)
    assert not control_library.uses_library(("cartpole", "cartpole"))
    assert control.draw_plants(P, 3, [np.random.default_rng(1)]).mix is None


@pytest.mark.parametrize(
    "value, needle",
    [
        ("[cartpole, warp_drive]", "unknown plant 'warp_drive'"),
        ("{7: agv}", "subnetwork 7 is not in the deployment"),
        ("{-1: agv}", "subnetwork indices are >= 0"),
        ("{x: agv}", "keys are subnetwork indices"),
        ("[]", "at least one plant"),
    ],
)
def test_bad_plants_are_one_line_and_exit_2(value, needle, tmp_path, capsys):
    sc = tmp_path / "s.yaml"
    sc.write_text("name: p\ndeployment: {n_subnets: 3}\n")
    code = main(["validate", str(sc), "--set", f"control.plants={value}"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "control.plants" in err and needle in err, err


def test_python_control_is_imported_only_for_library_plants():
    code = (
        "import sys, numpy as np\n"
        "from netsim.scenario import config\n"
        "from netsim.physics.world import World\n"
        "World(config.build({'deployment': {'n_subnets': 3}}), [0])\n"
        "print('control' in sys.modules)\n"
        "World(config.build({'deployment': {'n_subnets': 3}, 'control': {'plants': ['agv']}}), [0])\n"
        "print('control' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True"]


def test_a_tiled_world_of_mixed_plants_repeats_its_numbers():
    """The tuner's tiled world (B copies of the lanes): each copy of a mixed run gives the run's numbers."""
    from netsim.physics.tiled import TiledWorld
    from netsim.physics.world import World

    sc = small(MIXED, protocols=["cadic"])
    ref = Simulation(sc, [0, 1]).run()[0]
    world = TiledWorld(World(sc, [0, 1]), 2)
    got = Simulation(sc, world.episodes, world=world).run()[0]
    for b in range(2):
        assert got.cost[world.copy_lanes(b)].tobytes() == ref.cost.tobytes()
