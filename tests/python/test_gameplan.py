"""The Python module on the shipped examples (run by ctest: /usr/bin/python3 -m pytest)."""
import os
import threading

import numpy as np
import pytest

import gameplan

EXAMPLES = os.environ.get("GAMEPLAN_EXAMPLES",
                          os.path.join(os.path.dirname(__file__), "..", "..", "examples"))


def example(name):
    return gameplan.load(os.path.join(EXAMPLES, name))


def unicycle(name, start, goal):
    return {"name": name, "dynamics": {"type": "unicycle"}, "initial_state": start,
            "cost": {"goal": goal, "Q": [0.1, 0.1, 0.0, 0.0], "R": [1.0, 1.0],
                     "Q_terminal": [50.0, 50.0, 0.0, 5.0]}}


# examples/four_unicycles.yaml as a dict (numpy arrays where a user would have them).
CROSSING = {
    "name": "four unicycles (collision and input constraints)",
    "horizon": 50,
    "dt": 0.1,
    "agents": [unicycle("agent1", np.array([0.0, 0.0, 0.7854, 0.0]), [3.0, 3.0, 0.7854, 0.0]),
               unicycle("agent2", [3.0, 0.0, 2.3562, 0.0], [0.0, 3.0, 2.3562, 0.0]),
               unicycle("agent3", [3.0, 3.0, -2.3562, 0.0], [0.0, 0.0, -2.3562, 0.0]),
               unicycle("agent4", [0.0, 3.0, -0.7854, 0.0], [3.0, 0.0, -0.7854, 0.0])],
    "constraints": [{"type": "min_distance", "distance": 0.3},
                    {"type": "control_bounds", "lower": [-3.0, -3.0], "upper": [3.0, 3.0]}],
    "solve": {"seed": 1, "perturbation": 0.001},
}


@pytest.fixture(scope="module")
def crossing():
    scene = example("four_unicycles.yaml")
    return scene, gameplan.solve(scene)


def test_a_scenario_reads_as_its_file_says():
    scene = example("four_unicycles.yaml")
    assert scene.agents == ["agent1", "agent2", "agent3", "agent4"]
    assert (scene.horizon, scene.dt) == (50, 0.1)
    assert scene.state_dims == [4] * 4 and scene.control_dims == [2] * 4
    assert scene.dynamics == ["unicycle"] * 4
    np.testing.assert_array_equal(scene.initial_states()[1], [3.0, 0.0, 2.3562, 0.0])
    assert "4 agents" in repr(scene) and "T = 50" in repr(scene)


def test_the_crossing_is_solved_certified_with_arrays_of_the_right_shapes(crossing):
    scene, r = crossing
    assert r.status == "converged" and r.converged and r.certified
    assert r.solver == "altro" and r.iterations > 0 and r.solve_time_ms > 0
    assert r.certificate.max_relative_gain <= 1e-6
    assert len(r.certificate.agents) == 4 and all(a.relative_gain <= 1e-6 for a in r.certificate.agents)
    assert r.states.shape == (51, 16) and r.controls.shape == (50, 8)
    for i, a in enumerate(r.agents):
        assert a.name == scene.agents[i]
        assert a.states.shape == (51, 4) and a.controls.shape == (50, 2)
        assert a.states.dtype == np.float64 and a.states.flags["C_CONTIGUOUS"]
        np.testing.assert_array_equal(a.states, r.states[:, 4 * i:4 * i + 4])
        np.testing.assert_array_equal(a.controls, r.controls[:, 2 * i:2 * i + 2])
        np.testing.assert_array_equal(a.states[0], scene.initial_states()[i])
        assert a.goal_distance < 0.1
    assert r.min_distance >= 0.3 - 1e-6
    assert np.all(np.abs(r.controls) <= 3.0 + 1e-6)
    assert r.potential == pytest.approx(sum(a.cost for a in r.agents), rel=1e-9)  # equal weights
    assert "converged" in repr(r) and "agent1" in repr(r)


def test_the_answer_verifies_in_every_form_it_can_be_given(crossing):
    scene, r = crossing
    assert gameplan.verify(scene, r).certified
    pairs = [(a.states, a.controls) for a in r.agents]
    c = gameplan.verify(scene, pairs)
    assert c.certified and c.dynamics_gap < 1e-9
    assert gameplan.verify(scene, {a.name: (a.states, a.controls) for a in r.agents}).certified


def test_a_trajectory_off_the_answer_is_not_certified(crossing):
    scene, r = crossing
    # Controls 1e-4 off with the states left as they were: the states no longer follow.
    off = [(a.states, a.controls + 1e-4) for a in r.agents]
    c = gameplan.verify(scene, off)
    assert not c.certified and "do not follow" in c.reason and c.dynamics_gap > 1e-7
    bad = [(a.states, a.controls) for a in r.agents]
    bad[2] = (bad[2][0], np.full_like(bad[2][1], np.nan))
    assert not gameplan.verify(scene, bad).certified
    huge = [(a.states, np.full_like(a.controls, 1e308)) for a in r.agents]
    assert not gameplan.verify(scene, huge).certified


def test_a_dict_scenario_is_the_file_scenario(crossing):
    scene, r = crossing
    from_dict = gameplan.Scenario.from_dict(CROSSING)
    assert from_dict.agents == scene.agents
    r2 = gameplan.solve(from_dict, certify=False)
    assert r2.certified is None and r2.certificate is None
    np.testing.assert_array_equal(r2.states, r.states)


def test_a_warm_start_from_the_answer_returns_to_it(crossing):
    scene, r = crossing
    # (the controls alone: the multipliers start from zero again, so it is not fewer iterations)
    again = gameplan.solve(scene, initial_guess=r)
    assert again.certified
    assert "warm start" in again.initial_guess, again.initial_guess
    assert np.max(np.abs(again.states - r.states)) < 1e-3
    per_agent = gameplan.solve(scene, initial_guess=[a.controls for a in r.agents], certify=False)
    assert per_agent.converged


def test_two_threads_solve_in_parallel_and_agree_with_one_after_the_other():
    scenes = [example("four_unicycles.yaml"), example("three_unicycles.yaml")]
    alone = [gameplan.solve(s) for s in scenes]
    together = [None, None]

    def run(i):
        together[i] = gameplan.solve(scenes[i])

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(alone, together):
        assert b.certified == a.certified and b.iterations == a.iterations
        np.testing.assert_array_equal(a.states, b.states)


def test_the_analysis_says_which_games_are_potential_games():
    a = gameplan.analyze(example("four_unicycles.yaml"))
    assert a.is_potential and a.structure
    b = gameplan.analyze(example("crossing_not_potential.yaml"))
    assert not b.is_potential and b.diagnosis


def test_a_game_that_is_not_a_potential_game_is_solved_directly():
    scene = example("crossing_not_potential.yaml")
    r = gameplan.solve(scene, solver="algames")
    assert r.solver == "algames" and r.converged and r.certified
    assert gameplan.verify(scene, r).certified


def test_the_lq_game_and_ipopt_backend():
    scene = example("lq_game.yaml")
    r = gameplan.solve(scene, backend="ipopt")
    assert r.converged and r.certified


def test_bad_input_raises_with_the_message_of_the_command_line(tmp_path):
    with pytest.raises(gameplan.InputError, match="nowhere.yaml"):
        gameplan.load(tmp_path / "nowhere.yaml")
    bad = dict(CROSSING, horizon=-3)
    with pytest.raises(gameplan.InputError, match="horizon"):
        gameplan.Scenario.from_dict(bad)
    bad = dict(CROSSING, agents=[dict(CROSSING["agents"][0], dynamics={"type": "hovercraft"})])
    with pytest.raises(ValueError, match="hovercraft"):
        gameplan.Scenario.from_dict(bad)
    with pytest.raises(ValueError, match="not part of the scenario schema"):
        gameplan.Scenario.from_dict(dict(CROSSING, horizon=object()))
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nhorizon: [1, 2\n")
    with pytest.raises(gameplan.InputError, match="broken.yaml"):
        gameplan.load(path)
    scene = example("four_unicycles.yaml")
    with pytest.raises(ValueError, match="solver must be one of"):
        gameplan.solve(scene, solver="newton")
    with pytest.raises(ValueError, match="max_iterations"):
        gameplan.solve(scene, max_iterations=0)
    with pytest.raises(gameplan.InputError, match=r"max_iterations must be an integer in \[1, 1000\]"):
        gameplan.solve(scene, max_iterations=10**12)
    with pytest.raises(gameplan.InputError, match="seed must be an integer"):
        gameplan.solve(scene, seed=-1)
    with pytest.raises(gameplan.InputError, match=r"^<dict>: dt: expected a number, got 'NaN'"):
        gameplan.Scenario.from_dict(dict(CROSSING, dt=float("nan")))
    with pytest.raises(gameplan.InputError, match="too large to compute with"):
        gameplan.Scenario.from_dict(dict(CROSSING, agents=[dict(CROSSING["agents"][0], initial_state=[1e308, 0, 0, 0])]))
    with pytest.raises(gameplan.InputError, match=r"agent1's controls are \(3, 2\)"):
        gameplan.solve(scene, initial_guess=[np.zeros((3, 2))] * 4)
    with pytest.raises(ValueError, match="not all finite"):
        gameplan.solve(scene, initial_guess=[np.full((50, 2), np.nan)] * 4)
    with pytest.raises(gameplan.InputError, match="3 agents given"):
        gameplan.verify(scene, [(np.zeros((51, 4)), np.zeros((50, 2)))] * 3)
    with pytest.raises(TypeError, match="gameplan.load"):
        gameplan.solve(os.path.join(EXAMPLES, "four_unicycles.yaml"))
    assert issubclass(gameplan.InputError, ValueError)


def test_the_result_file_and_figure_are_written_whole(crossing, tmp_path):
    scene, r = crossing
    out = tmp_path / "crossing.json"
    r.save(out)
    import json
    doc = json.loads(out.read_text())
    assert doc["status"] == "converged" and len(doc["agents"]) == 4
    fig = tmp_path / "crossing.png"
    gameplan.plot(r, fig)
    assert fig.stat().st_size > 1000 and fig.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(gameplan.InputError, match="must end in"):
        gameplan.plot(r, tmp_path / "crossing.txt")
    with pytest.raises(gameplan.InputError, match="does not exist"):
        r.save(tmp_path / "no" / "such" / "folder.json")


def test_the_planner_in_a_python_loop_keeps_the_drones_safe_and_brings_them_home():
    """The quadrotor scene with a Python world: the people walk straight to their goals at
    1 m/s (not the planner's prediction); the drones execute their plans' first controls."""
    scene = example("quadrotors_rod_humans.yaml")
    planner = gameplan.Planner(scene, time_budget_ms=0)  # no budget: the same plans on any machine
    states = scene.initial_states()
    people = {"person1": np.array([0.4, 2.5]), "person2": np.array([-0.4, -2.5])}
    worst, rod, flagged = np.inf, 0.0, 0
    for k in range(120):
        plan = planner.plan(states)
        assert plan.controls[0].shape == (6,) and plan.agents[0].states.shape == (6, 6)
        flagged += plan.flagged
        moved = gameplan.step(scene, states, plan.controls)
        for i, name in enumerate(scene.agents):
            if name in people:  # the world's person: straight at 1 m/s, then stands
                x = states[i].copy()
                gap = people[name] - x[:2]
                x[:2] += gap * min(1.0, 0.1 / max(np.linalg.norm(gap), 1e-12))
                moved[i] = x
        states = moved
        worst = min(worst, gameplan.min_clearance(scene, states))
        rod = max(rod, abs(np.linalg.norm(states[0][:3] - states[1][:3]) - 0.5))
    assert planner.step == 120
    assert worst >= 0.0, f"a drone entered a person's cylinder by {-worst:.3f} m"
    assert rod < 1e-4 and flagged <= 2
    for i, goal in ((0, [2.5, -0.25, 1.0]), (1, [2.5, 0.25, 1.0])):
        assert np.linalg.norm(states[i][:3] - goal) < 0.1


def test_step_returns_the_kind_of_state_it_was_given():
    scene = example("four_unicycles.yaml")
    states = scene.initial_states()
    controls = [np.array([0.1, 0.5])] * len(scene.agents)
    as_list = gameplan.step(scene, states, controls)
    as_dict = gameplan.step(scene, dict(zip(scene.agents, states)), dict(zip(scene.agents, controls)))
    joint = gameplan.step(scene, np.concatenate(states), np.concatenate(controls))
    assert isinstance(as_list, list) and isinstance(as_dict, dict) and isinstance(joint, np.ndarray)
    assert list(as_dict) == list(scene.agents)
    for i, name in enumerate(scene.agents):
        assert np.array_equal(as_dict[name], as_list[i])
        assert not np.array_equal(as_list[i], states[i])  # it moved
    assert np.array_equal(joint, np.concatenate(as_list))
    with pytest.raises(gameplan.InputError, match="controls"):
        gameplan.step(scene, states, {scene.agents[0]: controls[0]})


def test_the_planner_refuses_bad_input():
    scene = example("quadrotors_rod_humans.yaml")
    with pytest.raises(ValueError, match="backend must be one of"):
        gameplan.Planner(scene, backend="acados")
    planner = gameplan.Planner(scene)
    with pytest.raises(gameplan.InputError, match="quad1's state has 3 entries"):
        planner.plan([np.zeros(3)] * 4)
    with pytest.raises(ValueError, match="finite"):
        planner.plan(np.full(20, np.nan))
    with pytest.raises(gameplan.InputError, match="no agent 'quad9'"):
        planner.plan(scene.initial_states(), goals={"quad9": np.zeros(6)})
    with pytest.raises(ValueError, match="needs 6 finite entries"):
        planner.plan(scene.initial_states(), goals={"quad1": np.zeros(2)})


def test_the_search_finds_the_crossings_mirror_equilibria_each_certified():
    scene = example("four_unicycles.yaml")
    found = gameplan.equilibria(scene, starts=16, jobs=2)
    assert len(found) >= 2 and found.starts <= 16
    potentials = [e.result.potential for e in found]
    assert potentials == sorted(potentials)
    assert potentials[1] == pytest.approx(potentials[0], rel=1e-6)  # everyone left / everyone right
    assert found[0].mode != found[1].mode and "on agent1's" in found[0].mode
    for e in found:
        assert e.result.certified and gameplan.verify(scene, e.result).certified
    for a, b in zip(found.equilibria, found.equilibria[1:]):
        assert np.max(np.abs(a.result.states - b.result.states)) > 0.05  # no duplicates


def test_the_benchmark_and_the_lq_check_report_what_the_commands_report():
    scene = example("four_unicycles.yaml")
    b = gameplan.bench(scene, samples=3, solvers=["potential"])
    s = b.summary("potential")
    assert s["samples"] == 3 and s["certified"] == 3 and s["median_ms"] > 0
    assert len(b.samples) == 3 and all(r["certified"] for r in b.samples)
    with pytest.raises(ValueError, match="unknown solver 'newton'"):
        gameplan.bench(scene, samples=1, solvers=["newton"])
    lq = gameplan.lq_check(samples=10)
    assert lq.samples == 10 and lq.max_state_difference < 1e-9 and lq.max_control_difference < 1e-9
    assert lq.potential_mean_states.shape == (31, 4)
    with pytest.raises(ValueError, match="no constraints"):
        gameplan.lq_check(scene)


def test_the_experiment_runs_in_its_own_world_as_gameplan_mpc_runs_it():
    run = gameplan.mpc(example("quadrotors_rod_humans.yaml"), time_budget_ms=0)
    assert run.steps == 120 and run.converged_steps == 120 and run.flagged_steps == 0
    assert run.min_clearance >= 0 and run.min_clearance_between >= 0 and run.max_rod_error < 1e-6
    assert run.reached_goal["quad1"] and run.reached_goal["quad2"]
    assert run.agents[0].states.shape == (121, 6) and run.solve_times_ms.shape == (120,)


def test_generated_scenes_are_the_command_line_generators():
    crowd = gameplan.generate_crowd(8, seed=3)
    assert len(crowd.agents) == 8 and crowd.horizon == 50
    r = gameplan.solve(crowd)
    assert r.converged and r.certified and r.min_distance >= 0.3 - 1e-6
    assert len(gameplan.generate_circle_swap(6).agents) == 6
    assert len(gameplan.generate_crossings(2).agents) == 8
    with pytest.raises(gameplan.InputError, match="agents must be in"):
        gameplan.generate_crowd(1)
    with pytest.raises(gameplan.InputError, match="spacing"):
        gameplan.generate_crossings(2, spacing=1.0)


@pytest.mark.parametrize("script", ["crossing.py", "lq_check.py", "quadrotors_loop.py", "crowd.py"])
def test_the_python_examples_run(script, tmp_path):
    import subprocess
    import sys
    path = os.path.join(EXAMPLES, "python", script)
    args = [sys.executable, path] + ([str(tmp_path / "figure.png")] if script in ("crossing.py", "lq_check.py") else [])
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    if script in ("crossing.py", "lq_check.py"):
        assert (tmp_path / "figure.png").stat().st_size > 1000


def test_a_reference_given_for_one_plan_pulls_the_plan_toward_it():
    scene = example("quadrotors_rod_humans.yaml")
    start = scene.initial_states()
    H = scene.horizon
    plain = gameplan.Planner(scene, time_budget_ms=0).plan(start)
    planner = gameplan.Planner(scene, time_budget_ms=0)
    up = {}
    for name in ("quad1", "quad2"):
        x0 = start[scene.agents.index(name)]
        ref = np.tile(x0, (H + 1, 1))
        ref[:, 2] = 1.6  # 0.6 m above where they fly
        up[name] = ref
    lifted = planner.plan(start, references=up)
    def z(plan):
        return plan.agents[0].states[:, 2]  # quad1's height over the horizon
    assert z(lifted)[-1] > z(plain)[-1] + 0.05
    again = planner.plan(start)  # the reference was for one plan: back to the line
    assert abs(z(again)[-1] - z(plain)[-1]) < abs(z(lifted)[-1] - z(plain)[-1])
    with pytest.raises(ValueError, match=r"needs 6 x 6 finite entries"):
        planner.plan(start, references={"quad1": np.zeros((3, 6))})
    with pytest.raises(gameplan.InputError, match="no agent 'quad7'"):
        planner.plan(start, references={"quad7": np.zeros((6, 6))})


def test_the_search_and_the_benchmark_are_written_and_drawn(tmp_path):
    import json
    import subprocess
    scene = example("three_unicycles.yaml")
    found = gameplan.equilibria(scene, starts=4)
    out = tmp_path / "eq.json"
    found.save(out)
    doc = json.loads(out.read_text())
    assert doc["kind"] == "equilibria" and len(doc["equilibria"]) == len(found) >= 1
    gameplan.plot(found, tmp_path / "eq.png")
    assert (tmp_path / "eq.png").stat().st_size > 1000
    cli = os.environ.get("GAMEPLAN_CLI")
    if cli:  # the command line's verify reads what Python wrote
        done = subprocess.run([cli, "verify", os.path.join(EXAMPLES, "three_unicycles.yaml"), str(out),
                               "--equilibrium", "1"], capture_output=True, text=True)
        assert done.returncode == 0 and "CERTIFIED" in done.stdout, done.stdout + done.stderr
    report = gameplan.bench(scene, samples=2, solvers=["potential"])
    gameplan.plot(report, tmp_path / "bench.png")
    assert (tmp_path / "bench.png").stat().st_size > 1000
    with pytest.raises(TypeError, match="Result, Equilibria or BenchReport"):
        gameplan.plot("crossing.json", tmp_path / "x.png")


def test_a_solve_reports_its_progress_and_a_failing_report_is_raised_after_it():
    scene = gameplan.generate_crowd(16, seed=2)
    seen = []
    r = gameplan.solve(scene, progress=seen.append)
    phases = {p.phase for p in seen}
    assert r.converged and "solve" in phases and "certificate" in phases
    solving = [p for p in seen if p.phase == "solve"]
    assert max(p.outer_iterations for p in solving) >= 1 and r.restarts >= 0
    assert all(p.inner_iterations >= 0 and p.max_violation >= 0 for p in solving)

    def broken(p):
        raise RuntimeError("the display fell over")
    with pytest.raises(RuntimeError, match="the display fell over"):
        gameplan.solve(scene, progress=broken)
    assert gameplan.solve(scene, progress=True).converged  # the line on stderr, cleared
    with pytest.raises(TypeError, match="progress"):
        gameplan.solve(scene, progress="yes")
