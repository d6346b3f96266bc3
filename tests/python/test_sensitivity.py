"""Sensitivities from Python: Result.jacobian / vjp against re-solved equilibria, parameter paths,
and gameplan.torch under torch.autograd.gradcheck."""
import os

import numpy as np
import pytest

import gameplan
from gameplan import _core

EXAMPLES = os.environ.get("GAMEPLAN_EXAMPLES", os.path.join(os.path.dirname(__file__), "..", "..", "examples"))
PATHS = ["agents.agent1.cost.goal.0", "interactions.0.d_m", "agents.agent2.cost.R.1"]


def scene():
    return gameplan.load(os.path.join(EXAMPLES, "three_unicycles.yaml"))


def refined_states(sc, warm):
    r = gameplan.solve(sc, certify=False, initial_guess=warm)
    X, _ = _core.refine(sc._document(), sc.source, r._core.states, r._core.controls, 3)
    return np.asarray(X).T


def test_jacobian_matches_central_differences_of_resolved_equilibria():
    sc = scene()
    r = gameplan.solve(sc, certify=False, sensitivities=PATHS)
    for path in PATHS:
        v, h = sc.parameter(path), 1e-4
        up = refined_states(sc.with_parameters({path: v + h}), r)
        down = refined_states(sc.with_parameters({path: v - h}), r)
        fd = (up - down) / (2 * h)
        J = r.jacobian(path)
        ift = np.concatenate([J[name][0] for name in sc.agents], axis=1)
        assert np.max(np.abs(ift - fd)) <= 1e-5 * max(np.max(np.abs(fd)), 1e-6), path


def test_vjp_is_the_jacobian_transposed():
    sc = scene()
    r = gameplan.solve(sc, certify=False, sensitivities=PATHS)
    rng = np.random.default_rng(1)
    w = {name: (rng.standard_normal((sc.horizon + 1, 4)), rng.standard_normal((sc.horizon, 2))) for name in sc.agents}
    g = r.vjp(w)
    for path in PATHS:
        J = r.jacobian(path)
        direct = sum(np.sum(J[n][0] * w[n][0]) + np.sum(J[n][1] * w[n][1]) for n in sc.agents)
        assert g[path] == pytest.approx(direct, rel=1e-9, abs=1e-12)


def test_parameter_paths_and_their_errors():
    sc = scene()
    assert sc.parameter("interactions.0.coefficients.agent1") == 20.0
    moved = sc.with_parameters({"interactions.0.d_m": 1.5})
    assert moved.parameter("interactions.0.d_m") == 1.5
    with pytest.raises(gameplan.InputError, match="agent9"):
        sc.parameter("agents.agent9.cost.goal.0")
    with pytest.raises(gameplan.InputError, match="must be > 0"):
        sc.with_parameters({"interactions.0.d_m": -1.0})
    with pytest.raises(gameplan.InputError, match="past the end"):
        gameplan.solve(sc, sensitivities=["agents.agent1.cost.goal.7"])
    r = gameplan.solve(sc, certify=False)
    with pytest.raises(gameplan.InputError, match="sensitivities="):
        r.jacobian("interactions.0.d_m")


def test_torch_layer_passes_gradcheck():
    torch = pytest.importorskip("torch")
    import gameplan.torch as gt
    sc = scene()
    paths = PATHS[:2]
    theta = torch.tensor([sc.parameter(p) for p in paths], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda th: gt.equilibrium(th, sc, paths)[::5, :2], (theta,),
                                    eps=1e-5, atol=1e-6, rtol=1e-4)
    # A loss through the equilibrium: its gradient is the VJP.
    loss = gt.equilibrium(theta, sc, paths)[-1, 0]
    loss.backward()
    r = gameplan.solve(sc, certify=False, sensitivities=paths)
    assert theta.grad[1].item() == pytest.approx(r.jacobian(paths[1])["agent1"][0][-1, 0], rel=1e-4)


def test_fit_recovers_the_example_and_writes_the_fitted_scenario():
    sc = gameplan.load(os.path.join(EXAMPLES, "fit", "three_unicycles.yaml"))
    f = gameplan.fit(sc, os.path.join(EXAMPLES, "fit", "three_unicycles_observed.csv"))
    assert f.converged, f
    truth = {"agents.agent1.cost.goal.0": 0.0, "agents.agent2.cost.R.1": 1.0, "interactions.0.d_m": 2.0}
    for path, value in truth.items():
        assert abs(f.parameters[path] - value) <= 3 * f.stderr[path], (path, f)
        assert f.scenario.parameter(path) == f.parameters[path]
    # From arrays: exact positions of the true game, every step, one step missing.
    true_scene = gameplan.load(os.path.join(EXAMPLES, "three_unicycles.yaml"))
    r = gameplan.solve(true_scene, certify=False)
    obs = {a.name: a.states[:, :2].copy() for a in r.agents}
    obs["agent2"][7] = np.nan
    f2 = gameplan.fit(sc, obs)
    assert f2.residual < 1e-5 and abs(f2.parameters["interactions.0.d_m"] - 2.0) < 1e-3, f2
    # The KKT-residual fit from every exact position (said so: the file's noise is 5 cm, which
    # would smooth them): near the truth without a solve per step (the unicycles' unobserved
    # terminal headings and speeds bias it a little).
    every = {a.name: a.states[:, :2].copy() for a in r.agents}
    f3 = gameplan.fit(sc, every, method="residual", noise=1e-6)
    assert f3.converged and f3.solves == 1 and f3.kkt_residual >= 0, f3
    assert abs(f3.parameters["interactions.0.d_m"] - 2.0) < 0.01, f3
    assert abs(f3.parameters["agents.agent2.cost.R.1"] - 1.0) < 0.02, f3
    assert abs(f3.parameters["agents.agent1.cost.goal.0"]) < 0.02, f3
    with pytest.raises(gameplan.InputError, match="the methods are"):
        gameplan.fit(sc, obs, method="bogus")
    with pytest.raises(gameplan.InputError, match="not in the scenario"):
        gameplan.fit(sc, {"nobody": np.zeros((3, 2))})


def test_pedestrian_example_runs_on_the_recorded_scenes(tmp_path):
    import subprocess
    import sys
    example = os.path.join(EXAMPLES, "python", "fit_pedestrians.py")
    figure = tmp_path / "fp.png"
    out = subprocess.run([sys.executable, example, "--test", "biwi_hotel", "--max-windows", "6",
                          "--max-iterations", "2", "--stride", "60", "--figure", str(figure)],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert out.returncode == 0, out.stderr
    assert "constant velocity" in out.stdout and figure.stat().st_size > 1000


def test_predict_scores_the_model_and_the_baselines(tmp_path):
    eth = os.path.join(EXAMPLES, "..", "data", "eth_ucy")
    hotel = os.path.join(eth, "biwi_hotel.txt")
    r = gameplan.predict_pedestrians(hotel, stride=40)
    assert r["failed"] == 0
    assert r["equilibrium"]["pedestrians"] == r["constant_velocity"]["all"]["pedestrians"] > 0
    assert 0.2 < r["constant_velocity"]["all"]["ade"] < 0.6
    # Without interaction the pedestrian game's equilibrium is constant velocity itself.
    alone = tmp_path / "alone.yaml"
    alone.write_text("pedestrian_model: {interaction: {coefficient: 0.0}}\n")
    a = gameplan.predict_pedestrians(hotel, model=alone, stride=40)
    assert a["failed"] == 0
    assert abs(a["equilibrium"]["ade"] - a["constant_velocity"]["all"]["ade"]) < 1e-6
    assert abs(a["equilibrium"]["fde"] - a["constant_velocity"]["all"]["fde"]) < 1e-6
