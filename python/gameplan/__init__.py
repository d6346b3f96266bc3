"""gameplan: equilibria of multi-agent trajectory games, from Python.

    import gameplan
    scene = gameplan.load("examples/four_unicycles.yaml")
    result = gameplan.solve(scene)
    result.agents[0].states          # (T+1) x n numpy array
    gameplan.verify(scene, result).certified

Every function takes the scenario made by `load` or `Scenario.from_dict`; arrays are numpy
float64, one row per time step. Bad input raises `gameplan.InputError` (a `ValueError`) with the
same message the command-line tool prints. Solves release the GIL: threads solve in parallel.
"""
from __future__ import annotations

import functools
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from . import _core
from ._core import InputError

__all__ = [
    "InputError", "Scenario", "Analysis", "AgentTrajectory", "AgentVerdict", "Certificate",
    "Result", "Plan", "Planner", "Equilibrium", "Equilibria", "BenchReport", "LqCheck", "load",
    "analyze", "solve", "verify", "equilibria", "bench", "lq_check", "plot", "step", "min_clearance",
    "MpcRun", "mpc", "generate_crowd", "generate_circle_swap", "generate_crossings", "Fit", "fit",
    "PedestrianFit", "fit_pedestrians", "predict_pedestrians", "ReplayWorld",
]


def _rows(a: np.ndarray) -> np.ndarray:
    """A (dims x steps) Eigen matrix as numpy's habit has it: one row per step, C order."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).T)


class Scenario:
    """A game and its settings, as read from a scenario file (YAML) or a dict of the same schema."""

    def __init__(self, core: "_core.Scenario", text: Optional[str] = None):
        self._core = core
        self._text = text  # the file's text: what parameter paths name
        # Immutable once read: kept on the Python side (a call into the core costs microseconds).
        self._names = list(core.agent_names)
        self._xdims, self._udims = list(core.state_dims), list(core.control_dims)
        self._xslices = [slice(o, o + n) for o, n in zip(core.state_offsets, self._xdims)]
        self._uslices = [slice(o, o + m) for o, m in zip(core.control_offsets, self._udims)]
        self._horizon, self._dt = core.horizon, core.dt

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Scenario":
        core = _core.Scenario.load(os.fspath(path))
        with open(os.fspath(path), encoding="utf-8") as f:
            return cls(core, f.read())

    @classmethod
    def from_yaml(cls, text: str, source: str = "<string>") -> "Scenario":
        return cls(_core.Scenario.parse(text, source), text)

    @classmethod
    def from_dict(cls, spec: dict, source: str = "<dict>") -> "Scenario":
        """The YAML schema as a dict (numbers, strings, lists and dicts; numpy arrays allowed)."""
        def plain(x):
            if isinstance(x, np.ndarray):
                return x.tolist()
            if isinstance(x, np.generic):
                return x.item()
            raise TypeError(f"{type(x).__name__} is not part of the scenario schema")
        try:
            text = json.dumps(spec, default=plain, allow_nan=True)
        except (TypeError, ValueError) as e:
            raise InputError(f"{source}: {e}") from None
        try:
            return cls(_core.Scenario.parse(text, source), text)  # JSON is YAML: one schema, one parser
        except InputError as e:  # the key path says where; a line of the JSON text would not
            raise InputError(re.sub(r"^(" + re.escape(source) + r"):\d+: ", r"\1: ", str(e))) from None

    name = property(lambda self: self._core.name)
    source = property(lambda self: self._core.source)
    description = property(lambda self: self._core.description)
    warnings = property(lambda self: list(self._core.warnings),
                        doc="What in the file will likely not mean what was meant, one sentence each naming the "
                            "entries (weights spanning more than 1e12, a lane turning back on itself, a goal "
                            "outside its state bounds); the commands print them before any solve")
    horizon = property(lambda self: self._horizon, doc="T: the number of steps")
    dt = property(lambda self: self._dt)
    agents = property(lambda self: list(self._names), doc="the agents' names")
    dynamics = property(lambda self: list(self._core.dynamics), doc="each agent's dynamics model")
    state_dims = property(lambda self: list(self._xdims))
    control_dims = property(lambda self: list(self._udims))

    def _document(self) -> str:
        if self._text is None:
            raise InputError(f"{self.source}: this scenario has no file text, so its numbers have no paths")
        return self._text

    def parameter(self, path: str) -> float:
        """The number at a parameter path (agents.agent1.cost.goal.0, interactions.0.d_m, ...)."""
        return _core.parameter_values(self._document(), self.source, [path])[0]

    def with_parameters(self, values: dict) -> "Scenario":
        """A copy with the numbers at the given paths changed ({path: value}); the file's text,
        comments included, is kept, and the parser checks the new values."""
        paths = list(values)
        text = _core.with_parameters(self._document(), self.source, paths, [float(values[p]) for p in paths])
        return Scenario.from_yaml(text, self.source)

    def initial_states(self) -> list[np.ndarray]:
        x0 = np.asarray(self._core.initial_state)
        return [x0[s].copy() for s in self._xslices]

    def _split(self, XT: np.ndarray, UT: np.ndarray):
        """Joint (steps x dims) arrays -> per agent (states, controls), each C-contiguous."""
        return [(np.ascontiguousarray(XT[:, xs]), np.ascontiguousarray(UT[:, us]))
                for xs, us in zip(self._xslices, self._uslices)]

    def _joint(self, per_agent: Sequence, what: str):
        """Per-agent ((T+1) x n states, T x m controls) pairs -> the joint (dims x steps) arrays."""
        if len(per_agent) != len(self._names):
            raise InputError(f"{what}: {len(per_agent)} agents given, the scenario has {len(self._names)}")
        xs, us = [], []
        for name, n, m, pair in zip(self._names, self._xdims, self._udims, per_agent):
            try:
                x, u = pair
            except (TypeError, ValueError):
                raise InputError(f"{what}: {name}: expected (states, controls)") from None
            x = None if x is None else np.asarray(x, dtype=np.float64)
            u = np.asarray(u, dtype=np.float64)
            if u.shape != (self.horizon, m):
                raise InputError(f"{what}: {name}'s controls are {u.shape}, expected ({self.horizon}, {m})")
            if x is not None and x.shape != (self.horizon + 1, n):
                raise InputError(f"{what}: {name}'s states are {x.shape}, expected ({self.horizon + 1}, {n})")
            xs.append(x)
            us.append(u)
        U = np.concatenate([u.T for u in us], axis=0) if us else np.zeros((0, self.horizon))
        X = None if any(x is None for x in xs) else np.concatenate([x.T for x in xs], axis=0)
        return X, U

    def __repr__(self):
        return (f"Scenario({self.name!r}: {len(self.agents)} agents ({', '.join(self.agents[:6])}"
                f"{', ...' if len(self.agents) > 6 else ''}), T = {self.horizon}, dt = {self.dt})")


def load(path: str | os.PathLike) -> Scenario:
    """Reads a scenario file (YAML); `InputError` names the file, line and key when it is wrong."""
    return Scenario.load(path)


@dataclass(frozen=True)
class Analysis:
    """Is the game a weighted constrained potential dynamic game, with which weights, and if not why."""
    structure: str
    is_potential: bool
    weights: dict
    diagnosis: str
    raw: dict = field(repr=False)


def analyze(scene: Scenario) -> Analysis:
    """Whether the game is a WCPDG, as `gameplan analyze` decides: the structure (which lemma),
    each agent's weight in the potential, or the diagnosis that names what prevents it."""
    j = json.loads(_core.analysis_json(_scene(scene)))
    return Analysis(structure=j.get("structure", ""), is_potential=bool(j.get("is_potential")),
                    weights=j.get("weights", {}), diagnosis=j.get("diagnosis", ""), raw=j)


@dataclass(frozen=True)
class AgentTrajectory:
    name: str
    states: np.ndarray = field(repr=False)    # (T+1) x n
    controls: np.ndarray = field(repr=False)  # T x m
    cost: float
    goal_distance: float                      # m from the goal at the end (nan: no goal)


@dataclass(frozen=True)
class AgentVerdict:
    agent: str
    cost: float
    best_response_cost: float
    relative_gain: float
    stationarity: float
    second_order_sufficient: bool
    feasible_starts: int
    starts: int


@dataclass(frozen=True)
class Certificate:
    """The Nash certificate: no agent gains alone (see gameplan verify)."""
    certified: bool
    reason: str
    max_relative_gain: float
    max_stationarity: float
    agents: list = field(repr=False)
    time_ms: float = 0.0
    dynamics_gap: float = 0.0

    def __bool__(self):
        return self.certified


def _certificate(c, dynamics_gap: float = 0.0) -> Optional[Certificate]:
    if c is None:
        return None
    agents = [AgentVerdict(a.agent, a.cost, a.best_response_cost, a.relative_gain, a.stationarity,
                           a.second_order_sufficient, a.feasible_starts, a.starts) for a in c.agents]
    return Certificate(c.certified, c.reason, c.max_relative_gain, c.max_stationarity, agents,
                       c.time_ms, dynamics_gap)


def _core_value(name: str, doc: str = ""):
    return property(lambda self: getattr(self._core, name), doc=doc)


class Result:
    """An equilibrium solve: the trajectories, what the solver did, and the certificate.

    status: converged, max_iterations, ... (a solver that did not converge says so); certified:
    None when certify=False; states / controls: joint (T+1) x sum n and T x sum m arrays; agents:
    one AgentTrajectory each; library_ms: the C++ call's wall time (solve and certificate). The
    arrays and per-agent views are made when first asked for.
    """

    def __init__(self, scene: Scenario, core, library_ms: float = float("nan")):
        self._scene, self._core, self.library_ms = scene, core, library_ms

    status = _core_value("status")
    solver = _core_value("solver", "altro, ipopt, ilqr, algames or mcp")
    method = _core_value("method", "which method ran and why")
    iterations = _core_value("iterations", "outer iterations")
    inner_iterations = _core_value("inner_iterations")
    start_inner_iterations = _core_value("start_inner_iterations", "of inner_iterations, the solo-optimum start's")
    restarts = _core_value("restarts", "best-response restarts after a certificate found a gain")
    solve_time_ms = _core_value("solve_time_ms", "the equilibrium solves alone (no certificate)")
    potential = _core_value("potential", "nan for the direct solvers")
    max_violation = _core_value("max_violation")
    min_distance = _core_value("min_distance")
    initial_guess = _core_value("initial_guess", "how the solve was started")
    converged = property(lambda self: self._core.status == "converged")

    @property
    def certified(self) -> Optional[bool]:
        c = self.certificate
        return None if c is None else c.certified

    @functools.cached_property
    def certificate(self) -> Optional[Certificate]:
        return _certificate(self._core.certificate)

    @functools.cached_property
    def states(self) -> np.ndarray:
        return np.asarray(self._core.states).T  # Eigen's column-major: the transpose is C order

    @functools.cached_property
    def controls(self) -> np.ndarray:
        return np.asarray(self._core.controls).T

    @functools.cached_property
    def agents(self) -> list:
        costs, goals = self._core.agent_costs, self._core.goal_distances
        nan = float("nan")
        return [AgentTrajectory(name, x, u, costs[i] if i < len(costs) else nan, goals[i] if i < len(goals) else nan)
                for i, (name, (x, u)) in enumerate(zip(self._scene._names,
                                                       self._scene._split(self.states, self.controls)))]

    @functools.cached_property
    def groups(self) -> list:
        names = self._scene._names
        return [[names[i] for i in g] for g in self._core.groups]

    def __repr__(self):
        certified = self.certified
        verdict = ("not certified (certify=False)" if certified is None else "certified" if certified
                   else "not certified")
        costs = ", ".join(f"{a.name} {a.cost:.6g}" for a in self.agents[:6])
        more = f", ... ({len(self.agents)} agents)" if len(self.agents) > 6 else ""
        return (f"Result({self.status}, {verdict}; {self.solver}: {self.iterations} iterations "
                f"({self.inner_iterations} inner), {self.solve_time_ms:.1f} ms; potential "
                f"{self.potential:.6g}; costs {costs}{more})")

    def _sensitivity(self):
        s = getattr(self, "_sens", None)
        if s is None:
            raise InputError("no sensitivities: solve(scene, sensitivities=[PATH, ...]) computes them")
        return s

    @property
    def weakly_active(self) -> list:
        """Constraint rows with slack and multiplier both ~0: the derivative is one-sided there."""
        return self._sensitivity().weakly_active

    def jacobian(self, path: str) -> dict:
        """d(equilibrium)/d(parameter): {agent: (d states (T+1) x n, d controls T x m)}."""
        s = self._sensitivity()
        names = list(s.names)
        if path not in names:
            raise KeyError(f"no sensitivity for {path!r} (computed: {', '.join(names)})")
        dX, dU = s.derivative(names.index(path))
        return {name: pair for name, pair in zip(self._scene._names, self._scene._split(_rows(dX), _rows(dU)))}

    def vjp(self, cotangents: dict) -> dict:
        """The gradient of a loss l with {agent: (dl/d states, dl/d controls)} at the equilibrium
        (either may be None) for every parameter at once: {path: dl/dtheta}, one adjoint solve."""
        s = self._sensitivity()
        sc = self._scene
        X = np.zeros((sum(sc._xdims), sc.horizon + 1))
        U = np.zeros((sum(sc._udims), sc.horizon))
        for name, pair in cotangents.items():
            if name not in sc._names:
                raise KeyError(f"no agent {name!r} (agents: {', '.join(sc._names)})")
            i = sc._names.index(name)
            dx, du = pair
            if dx is not None:
                X[sc._xslices[i], :] = np.asarray(dx, dtype=np.float64).reshape(sc.horizon + 1, sc._xdims[i]).T
            if du is not None:
                U[sc._uslices[i], :] = np.asarray(du, dtype=np.float64).reshape(sc.horizon, sc._udims[i]).T
        g = s.vjp(X, U)
        return dict(zip(s.names, (float(v) for v in g)))

    def agent(self, name: str) -> AgentTrajectory:
        for a in self.agents:
            if a.name == name:
                return a
        raise KeyError(f"no agent {name!r} (agents: {', '.join(a.name for a in self.agents)})")

    def to_json(self) -> str:
        """The result file of `gameplan solve --out` (gameplan verify and plot read it)."""
        return _core.result_json(self._scene._core, self._core)

    def save(self, path: str | os.PathLike) -> None:
        """Writes the result file whole or not at all."""
        _write_atomically(os.fspath(path), self.to_json())


def _scene(scene) -> "_core.Scenario":
    if isinstance(scene, Scenario):
        return scene._core
    if isinstance(scene, (str, os.PathLike)):
        raise TypeError("pass a Scenario: gameplan.load(path) reads the file")
    raise TypeError(f"expected a gameplan.Scenario, got {type(scene).__name__}")


def _override_args(*, solver=None, backend=None, linear_solver=None, initial_guess=None, max_iterations=None,
                   seed=None, perturbation=None, decompose=True, equilibria=0, fallback_starts=None,
                   certificate_tolerance=1e-6, kkt_tolerance=None) -> tuple:
    """Keyword arguments over the scenario's solve: section (None keeps the scenario's), packed
    as the core's overrides_of() reads them."""
    _check_solve_ints(seed, max_iterations, equilibria, fallback_starts)
    return (solver or "", backend or "", initial_guess or "", linear_solver or "",
            -1 if max_iterations is None else int(max_iterations), seed,
            None if perturbation is None else float(perturbation), bool(decompose), int(equilibria),
            fallback_starts, float(certificate_tolerance), None if kkt_tolerance is None else float(kkt_tolerance))


class _ProgressLine:
    """progress=True: one line on stderr, rewritten at most five times a second (as the CLI's)."""

    def __init__(self, agents: int):
        self.agents, self.last, self.shown = agents, 0.0, False

    def __call__(self, p) -> None:
        now = time.monotonic()
        if now - self.last < 0.2:
            return
        self.last = now
        restart = f", restart {p.restarts}" if p.restarts else ""
        if p.phase == "start":
            text = f"starting ({self.agents} agents)"
        elif p.phase == "solve":
            text = (f"solving: outer iteration {p.outer_iterations} ({p.inner_iterations} inner so far), "
                    f"violation {p.max_violation:.1e}, stationarity {p.stationarity:.1e}{restart}")
        elif p.phase == "certificate":
            text = f"certificate: {p.judged} of {p.agents} agents judged{restart}"
        else:
            text = f"searching further starts: {p.searched} of at most {p.search_starts} solved"
        sys.stderr.write("\r\x1b[K  " + text)
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\r\x1b[K")
            sys.stderr.flush()


def _check_int(name, value, low, high):
    """None passes (the scenario's choice); anything else must be an integer in [low, high]."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise InputError(f"{name} must be an integer in [{low}, {high}], not {value!r}")


def _check_solve_ints(seed, max_iterations, equilibria, fallback_starts):
    _check_int("seed", seed, 0, 2**32 - 1)
    _check_int("max_iterations", max_iterations, 1, 1000)
    _check_int("equilibria", equilibria, 0, 100000)
    _check_int("fallback_starts", fallback_starts, 0, 100000)


def solve(scene: Scenario, *, solver: Optional[str] = None, backend: Optional[str] = None,
          initial_guess=None, linear_solver: Optional[str] = None, certify: bool = True,
          max_iterations: Optional[int] = None, seed: Optional[int] = None,
          perturbation: Optional[float] = None, decompose: bool = True, equilibria: int = 0,
          fallback_starts: Optional[int] = None, certificate_tolerance: float = 1e-6,
          kkt_tolerance: Optional[float] = None, progress=None, sensitivities=None) -> Result:
    """The equilibrium of the scenario, as `gameplan solve` finds it.

    sensitivities: parameter paths (agents.agent1.cost.goal.0, interactions.0.d_m, ...) whose
    derivatives the result gives (result.jacobian(path), result.vjp(...)), by the implicit
    function theorem on the potential's KKT conditions at the answer.

    solver: auto | potential | algames | mcp; backend: altro | ipopt; linear_solver: auto |
    riccati | sparse; initial_guess: auto | zero | solo, or a warm start: a Result, or one
    T x m controls array per agent. None keeps the scenario's solve: section. progress: True
    shows a line on stderr as the command does (a many-agent solve takes minutes), or a callable
    gets a SolveProgress (phase, outer and inner iterations, violation, ...) from the solver's
    threads; an exception it raises ends the reports and is raised when the solve is over.
    """
    core = _scene(scene)
    warm, start = None, None
    if isinstance(initial_guess, Result):
        warm = initial_guess._core.controls
    elif isinstance(initial_guess, str) or initial_guess is None:
        start = initial_guess
    else:
        _, warm = scene._joint([(None, u) for u in initial_guess], "initial_guess")
    overrides = _override_args(solver=solver, backend=backend, linear_solver=linear_solver, initial_guess=start,
                               max_iterations=max_iterations, seed=seed, perturbation=perturbation,
                               decompose=decompose, equilibria=equilibria, fallback_starts=fallback_starts,
                               certificate_tolerance=certificate_tolerance, kkt_tolerance=kkt_tolerance)
    line = _ProgressLine(len(scene._names)) if progress is True else None
    report = line or (progress if callable(progress) else None)
    if progress not in (None, False, True) and report is None:
        raise TypeError(f"progress: expected True, False, None or a callable, got {type(progress).__name__}")
    paths = list(sensitivities or [])
    if paths:
        _core.parameter_values(scene._document(), scene.source, paths)  # bad paths fail before the solve
    try:
        r, library_ms = _core.solve(core, overrides, bool(certify), warm, report)
    finally:
        if line:
            line.close()
    result = Result(scene, r, library_ms)
    if paths:
        if r.status != "converged":
            raise RuntimeError(f"no sensitivities: the solve did not converge ({r.status})")
        result._sens = _core.Sensitivity(scene._document(), scene.source, paths, r.states, r.controls)
    return result


def verify(scene: Scenario, trajectories, *, tolerance: float = 1e-6,
           kkt_tolerance: float = 1e-5) -> Certificate:
    """The Nash certificate of a trajectory, as `gameplan verify` gives it.

    trajectories: a Result; a list of (states, controls) per agent ((T+1) x n, T x m); or a dict
    of them by agent name.
    """
    core = _scene(scene)
    if isinstance(trajectories, Result):
        X, U = np.asarray(trajectories.states).T, np.asarray(trajectories.controls).T
    else:
        if isinstance(trajectories, dict):
            missing = [n for n in scene._names if n not in trajectories]
            if missing:
                raise InputError(f"trajectories: no entry for {', '.join(missing)}")
            trajectories = [trajectories[n] for n in scene._names]
        X, U = scene._joint(list(trajectories), "trajectories")
        if X is None:
            raise InputError("trajectories: every agent needs its states as well as its controls")
    v = _core.verify(core, np.asarray(X, dtype=np.float64), np.asarray(U, dtype=np.float64),
                     float(tolerance), float(kkt_tolerance))
    return _certificate(v.certificate, v.dynamics_gap)


class Plan:
    """One receding-horizon solve: the controls to apply now, and the plan they begin.

    controls: per agent, its first control (m,); flagged: not a converged, feasible solve (the
    best plan the planner had); agents: per agent, the plan over the horizon (AgentTrajectory,
    its cost and goal distance nan); library_ms: the C++ planner's wall time.
    """

    def __init__(self, scene: Scenario, step, library_ms: float, X: np.ndarray, U: np.ndarray):
        self._scene, self._step, self.library_ms = scene, step, library_ms
        self._XT, self._UT = X.T, U.T
        first = self._UT[0]
        self.controls = [first[s].copy() for s in scene._uslices]

    status = property(lambda self: self._step.status)
    flagged = property(lambda self: self._step.flagged)
    solve_time_ms = property(lambda self: self._step.solve_time_ms)
    iterations = property(lambda self: self._step.iterations)
    cost = property(lambda self: self._step.cost)
    max_violation = property(lambda self: self._step.max_violation)
    warm_started = property(lambda self: self._step.warm_started)
    used_previous_plan = property(lambda self: self._step.used_previous_plan)

    @functools.cached_property
    def agents(self) -> list:
        nan = float("nan")
        return [AgentTrajectory(n, x, u, nan, nan)
                for n, (x, u) in zip(self._scene._names, self._scene._split(self._XT, self._UT))]

    def control(self, name: str) -> np.ndarray:
        try:
            return self.controls[self._scene._names.index(name)]
        except ValueError:
            raise KeyError(f"no agent {name!r}") from None

    def __repr__(self):
        return (f"Plan({self.status}{', FLAGGED' if self.flagged else ''}: {self.iterations} iterations, "
                f"{self.solve_time_ms:.2f} ms, cost {self.cost:.6g}, violation {self.max_violation:.1e})")


def _joint_state(scene: Scenario, state) -> np.ndarray:
    """One state per agent (a list, or a dict by name) or the joint state -> the joint vector."""
    names = scene._names
    if isinstance(state, dict):
        missing = [n for n in names if n not in state]
        if missing:
            raise InputError(f"state: no entry for {', '.join(missing)}")
        state = [state[n] for n in names]
    if not isinstance(state, (list, tuple)):
        return np.asarray(state, dtype=np.float64).reshape(-1)
    if len(state) != len(names):
        raise InputError(f"state: {len(state)} agents given, the scenario has {len(names)}")
    parts = [np.asarray(x, dtype=np.float64).reshape(-1) for x in state]
    for name, n, x in zip(names, scene._xdims, parts):
        if x.size != n:
            raise InputError(f"state: {name}'s state has {x.size} entries, expected {n}")
    return np.concatenate(parts)


class Planner:
    """The receding-horizon planner of a scenario (its mpc: section) for the caller's own loop.

        planner = gameplan.Planner(scene)
        while running:
            plan = planner.plan(observed_states)      # one state per agent, or the joint state
            apply(plan.control("quad1"))

    The world is the caller's: the planner only plans. Each call solves over the scenario's
    horizon from the given state, warm-started from the previous plan shifted by one step; the
    scenario's mpc.people are the agents it predicts (their constraints among themselves soft).
    goals: {agent: goal state} moves goals from this step on; references: {agent: (H+1) x n
    states} replaces an agent's line for one plan. One thread at a time plans with one planner
    (calls from several threads wait for each other).
    """

    def __init__(self, scene: Scenario, *, backend: Optional[str] = None,
                 time_budget_ms: Optional[float] = None):
        self._scene = scene
        self._core = _core.Planner(_scene(scene), backend or "",
                                   None if time_budget_ms is None else float(time_budget_ms))
        self.step = 0  # the loop's step (for the references' motion along each agent's line)

    def plan(self, state, goals: Optional[dict] = None, references: Optional[dict] = None,
             step: Optional[int] = None) -> Plan:
        """Plans from `state`. goals: {agent: goal state}, from this step on; references: {agent:
        (H+1) x n states}, for this plan only, instead of the point moving along its line."""
        x = _joint_state(self._scene, state)
        k = self.step if step is None else int(step)
        names = self._scene._names
        for name, goal in (goals or {}).items():
            if name not in names:
                raise InputError(f"goals: no agent {name!r} (agents: {', '.join(names)})")
            self._core.set_goal(names.index(name), np.asarray(goal, dtype=np.float64), x, k)
        for name, ref in (references or {}).items():
            if name not in names:
                raise InputError(f"references: no agent {name!r} (agents: {', '.join(names)})")
            self._core.set_reference(names.index(name), np.asarray(ref, dtype=np.float64).T)
        s, library_ms = self._core.solve(x, k)
        self.step = k + 1
        X, U = self._core.plan()
        return Plan(self._scene, s, library_ms, X, U)


class ReplayWorld:
    """Recorded people walking as they walked (an ETH / UCY file), for a user's own loop:
    `at(t)` gives {pedestrian id: (position, velocity)} at t seconds from the start frame,
    linear between the recording's annotations; people enter and leave as recorded."""

    def __init__(self, path: str | os.PathLike, start_frame: Optional[int] = None):
        self._core = _core.ReplayWorld(os.fspath(path), start_frame)

    def at(self, t: float) -> dict:
        """{pedestrian id: (position (2,), velocity (2,))} of the people present at time t (s)."""
        return self._core.at(float(t))

    duration = property(lambda self: self._core.duration)
    walkable_box = property(lambda self: self._core.walkable_box)


def step(scene: Scenario, state, controls):
    """The agents' own dynamics one step on: states and controls per agent (a list, or a dict
    by agent name) -> the states one step on, of the kind the state was given in (a dict by
    name, a list per agent, or one joint vector)."""
    core = _scene(scene)
    x = _joint_state(scene, state)
    if isinstance(controls, dict):
        missing = [n for n in scene._names if n not in controls]
        if missing:
            raise InputError(f"controls: no entry for {', '.join(missing)}")
        controls = [controls[name] for name in scene._names]
    if isinstance(controls, (list, tuple)):
        controls = np.concatenate([np.asarray(u, dtype=np.float64).reshape(-1) for u in controls])
    nxt = np.asarray(_core.step(core, x, np.asarray(controls, dtype=np.float64).reshape(-1)))
    per_agent = [nxt[o:o + n].copy() for o, n in zip(core.state_offsets, scene.state_dims)]
    if isinstance(state, dict):
        return dict(zip(scene._names, per_agent))
    if isinstance(state, np.ndarray) and state.ndim == 1:
        return nxt.copy()
    return per_agent


def min_clearance(scene: Scenario, state) -> float:
    """The least margin of the shared collision constraints at a state (m; inf when none)."""
    return float(_core.min_clearance(_scene(scene), _joint_state(scene, state)))


@dataclass(frozen=True)
class Equilibrium:
    result: Result
    mode: str        # for every pair that came close: who passed on which side, who went first
    reached_by: int  # how many starts reached it


@dataclass(frozen=True)
class Equilibria:
    """Every distinct certified equilibrium the search found, lowest potential first."""
    equilibria: list
    starts: int       # starts solved
    pruned: int       # starts skipped: their rollout was in a mode already found
    wall_time_ms: float
    _scene: Any = field(repr=False, compare=False)
    _core: Any = field(repr=False, compare=False)
    _asked: int = field(repr=False, compare=False)

    def to_json(self) -> str:
        """The file of `gameplan equilibria --out` (gameplan verify --equilibrium K reads it)."""
        return _core.search_json(self._scene._core, self._core, self._asked)

    def save(self, path: str | os.PathLike) -> None:
        _write_atomically(os.fspath(path), self.to_json())

    def __len__(self):
        return len(self.equilibria)

    def __getitem__(self, i):
        return self.equilibria[i]


def equilibria(scene: Scenario, *, starts: int = 16, jobs: int = 0, duplicate_tolerance: float = 0.05,
               **solve_options) -> Equilibria:
    """Several equilibria (gameplan equilibria): up to `starts` starts, `jobs` at a time (0: one
    per core), each kept when converged and certified, duplicates merged, ranked by potential.
    solve_options: solve()'s keyword arguments (solver, backend, seed, ...)."""
    core = _scene(scene)
    r = _core.equilibria(core, _override_args(**solve_options), int(starts), int(jobs), float(duplicate_tolerance))
    found = []
    for e in r.equilibria:
        res = Result(scene, e.result)
        mode = _core.mode_description(core, np.asarray(e.result.states), np.asarray(e.result.controls))
        found.append(Equilibrium(res, mode, e.reached_by))
    return Equilibria(found, r.solved, r.pruned, r.wall_time_ms, scene, r, int(starts))


@dataclass(frozen=True)
class BenchReport:
    """gameplan bench: per solver, converged and certified counts and the solve times (ms)."""
    summaries: list   # dicts: solver, warm, samples, converged, certified, mean_ms, median_ms, p99_ms, ...
    samples: list = field(repr=False)  # dicts: one per solve
    raw: dict = field(repr=False)

    def summary(self, solver: str, warm: bool = False) -> dict:
        for s in self.summaries:
            if s["solver"] == solver and bool(s.get("warm")) == warm:
                return s
        raise KeyError(f"no summary for {solver!r}")


def bench(scene: Scenario, *, samples: int = 200, seed: int = 1, spread: float = 0.5, heading: float = 0.3,
          solvers: Sequence[str] = ("potential", "algames", "algames-tight", "mcp"), warm: bool = False,
          jobs: int = 1, initial_guess: Optional[str] = None) -> BenchReport:
    """The random-start benchmark (gameplan bench): the same perturbed starts for every solver."""
    spec = _core.BenchSpec()
    spec.samples, spec.seed, spec.spread, spec.heading = int(samples), int(seed), float(spread), float(heading)
    spec.solvers, spec.warm, spec.jobs = list(solvers), bool(warm), int(jobs)
    j = json.loads(_core.bench_json(_scene(scene), spec, initial_guess or ""))
    return BenchReport(j["solvers"], j["runs"], j)


@dataclass(frozen=True)
class LqCheck:
    """Potential minimisation against the exact open-loop Nash equilibrium of an LQ game."""
    samples: int
    max_state_difference: float
    max_control_difference: float
    max_nash_residual: float
    potential_not_converged: int
    mean_potential_solve_ms: float
    mean_nash_solve_ms: float
    potential_mean_states: np.ndarray = field(repr=False)  # (T+1) x n, over the samples
    nash_mean_states: np.ndarray = field(repr=False)


def lq_check(scene: Optional[Scenario] = None, *, horizon: int = 30, samples: int = 200, spread: float = 0.5,
             seed: int = 1) -> LqCheck:
    """gameplan lq-check: the paper's two-player LQ game (or an LQ scenario) from random starts."""
    r = _core.lq_check(None if scene is None else _scene(scene), int(horizon), int(samples), float(spread), int(seed))
    if not r.is_potential:
        raise InputError("lq_check: the game is not a potential game (gameplan.analyze says why)")
    return LqCheck(r.samples, r.max_state_difference, r.max_control_difference, r.max_nash_residual,
                   r.potential_not_converged, r.mean_potential_solve_ms, r.mean_nash_solve_ms,
                   _rows(r.potential_mean_states), _rows(r.nash_mean_states))


@dataclass(frozen=True)
class MpcRun:
    """gameplan mpc: the scenario's receding-horizon experiment in its own world (the people
    moved by the social-force model of its mpc: section, which the planner does not know)."""
    steps: int
    converged_steps: int
    flagged_steps: int
    min_clearance: float           # over the run, pairs with a robot in them (m; < 0: a collision)
    min_clearance_between: float   # the same with the motion between steps interpolated
    max_violation: float
    max_rod_error: float
    reached_goal: dict             # per agent
    goal_distance: dict            # per agent, at the end (m)
    solve_times_ms: np.ndarray = field(repr=False)  # per step
    agents: list = field(repr=False)                # per agent, the executed AgentTrajectory


def mpc(scene: Scenario, *, backend: Optional[str] = None, steps: Optional[int] = None,
        time_budget_ms: Optional[float] = None, episodes: Optional[int] = None, seed: int = 1):
    """The scenario's receding-horizon run, as `gameplan mpc` runs it (its mpc: section; the
    world's people by their social-force model): the executed trajectories, the least clearance
    at the steps and between them, the violations, who reached the goal and each step's time.

    With `episodes` (a scenario whose mpc.people is a replay of recorded people), as `gameplan
    mpc --episodes K --seed S`: a list of episodes, each a dict with success, collisions,
    min_distance, time_to_goal, path_length, path_irregularity, jerk, flagged_steps,
    flagged_causes, step_time_ms and robot_positions (one row per step). A plan's time budget
    (`time_budget_ms`, 0: none) makes the outcome depend on the machine's speed; the episodes
    drawn depend on the seed alone."""
    if episodes is not None:
        _check_int("episodes", episodes, 1, 100000)
        if backend is not None:
            raise InputError("episodes: the backend comes from the scenario's mpc: section")
        return _core.replay_episodes(_scene(scene), int(episodes), int(seed), steps,
                                     None if time_budget_ms is None else float(time_budget_ms))
    core = _scene(scene)
    r = _core.mpc(core, backend or "", steps, time_budget_ms)
    XT, UT = np.asarray(r.states).T, np.asarray(r.controls).T
    names, nan = scene._names, float("nan")
    agents = [AgentTrajectory(n, x, u, nan, d) for n, (x, u), d in zip(names, scene._split(XT, UT), r.goal_distance)]
    return MpcRun(len(r.steps), r.converged_steps, r.flagged_steps, r.min_clearance, r.min_clearance_between,
                  r.max_violation, r.max_rod_error, dict(zip(names, r.reached_goal)), dict(zip(names, r.goal_distance)),
                  np.array([st.plan.solve_time_ms for st in r.steps]), agents)


def _check_range(name, value, low, high=float("inf")):
    if not (low <= value <= high):
        raise InputError(f"{name} must be in [{low}, {high}], not {value}")
    return value


def generate_crowd(agents: int = 16, *, seed: int = 1, density: float = 1 / 9, separation: float = 0.5,
                   d_m: float = 1.0, min_distance: float = 0.3, control_bound: float = 3.0, horizon: int = 50,
                   dt: float = 0.1) -> Scenario:
    """A random crowd at constant density (gameplan generate crowd)."""
    _check_range("agents", agents, 2, 4096)
    _check_range("horizon", horizon, 1, 20000)
    for name, v in (("density", density), ("d_m", d_m), ("min_distance", min_distance),
                    ("control_bound", control_bound), ("dt", dt)):
        _check_range(name, v, 1e-300)
    _check_range("separation", separation, 0.0)
    text = _core.crowd_scenario(int(agents), int(seed), float(density), float(separation), float(d_m),
                                float(min_distance), float(control_bound), int(horizon), float(dt))
    return Scenario.from_yaml(text, f"<crowd of {agents}, seed {seed}>")


def generate_circle_swap(agents: int = 8, *, radius: Optional[float] = None, horizon: int = 50, dt: float = 0.1,
                         d_m: float = 1.0, min_distance: float = 0.5) -> Scenario:
    """N unicycles evenly on a circle, each driving to the antipode (gameplan generate circle)."""
    _check_range("agents", agents, 2, 1024)
    _check_range("horizon", horizon, 1, 20000)
    for name, v in (("dt", dt), ("d_m", d_m), ("min_distance", min_distance)) + ((("radius", radius),) if radius else ()):
        _check_range(name, v, 1e-300)
    text = _core.circle_swap_scenario(int(agents), -1.0 if radius is None else float(radius), int(horizon), float(dt),
                                      float(d_m), float(min_distance))
    return Scenario.from_yaml(text, f"<circle swap of {agents}>")


def generate_crossings(groups: int = 4, *, spacing: float = 10.0) -> Scenario:
    """Copies of the four-unicycle crossing on a grid, never meeting (gameplan generate crossings)."""
    _check_range("groups", groups, 1, 256)
    _check_range("spacing", spacing, 3.3, 1e6)
    return Scenario.from_yaml(_core.crossing_grid_scenario(int(groups), float(spacing)), f"<{groups} crossings>")


_PLOT_SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "gameplan_plot.py")


def plot(what, path: str | os.PathLike, *, gif: Optional[str] = None) -> None:
    """Draws a Result (its trajectories; gif: also an animation), an Equilibria (one panel per
    equilibrium, lowest potential first) or a BenchReport (the solve times), with matplotlib:
    the figures of `gameplan solve --plot`, `gameplan equilibria --plot`, `gameplan bench --plot`."""
    if isinstance(what, Result):
        kind, text = "trajectories", what.to_json()
    elif isinstance(what, Equilibria):
        kind, text = "equilibria", what.to_json()
    elif isinstance(what, BenchReport):
        kind, text = "bench", json.dumps(what.raw)
    else:
        raise TypeError(f"expected a gameplan.Result, Equilibria or BenchReport, got {type(what).__name__}")
    if gif and kind != "trajectories":
        raise InputError("gif: only a Result's trajectories are animated")
    path = os.fspath(path)
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        f.write(text)
        data = f.name
    try:
        cmd = ["/usr/bin/python3", _PLOT_SCRIPT, kind, data, "-o", path]
        if gif:
            cmd += ["--gif", os.fspath(gif)]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise (InputError if done.returncode == 2 else RuntimeError)(done.stderr.strip().removeprefix("error: "))
    finally:
        os.unlink(data)


def _write_atomically(path: str, text: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise InputError(f"cannot write {path}: it is a folder")
    if not os.path.isdir(folder):
        raise InputError(f"cannot write {path}: the folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".gameplan-")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class Fit:
    """A fit of a scenario's parameters to observed trajectories (gameplan fit).

    scenario: the fitted Scenario (the input's text with the fitted values); parameters, stderr:
    {path: value} and {path: standard error, None where not identifiable}; identifiable:
    {path: bool}; status: converged, stalled or max_iterations; residual: the root-mean-square
    residual (observation units) at the answer, initial_residual at the start.
    """

    def __init__(self, scene: Scenario, core: dict):
        self._core = core
        self.scenario = Scenario.from_yaml(core["fitted_text"], scene.source)
        ps = core["parameters"]
        self.parameters = {p["name"]: p["value"] for p in ps}
        self.stderr = {p["name"]: (p["stderr"] if p["identifiable"] else None) for p in ps}
        self.identifiable = {p["name"]: p["identifiable"] for p in ps}
        self.at_bound = {p["name"]: p["at_bound"] for p in ps}
        self.shared_by = {p["name"]: list(p["shared_by"]) for p in ps}
        for key in ("status", "message", "warning", "residual", "initial_residual", "kkt_residual",
                    "started_from_residual", "iterations", "solves", "time_ms", "observations"):
            setattr(self, key, core[key])

    converged = property(lambda self: self.status == "converged")

    def __repr__(self):
        ps = ", ".join(f"{k} = {v:.6g}" + (f" +- {self.stderr[k]:.2g}" if self.stderr[k] is not None else " (not identifiable)")
                       for k, v in self.parameters.items())
        return f"Fit({self.status}; residual {self.initial_residual:.4g} -> {self.residual:.4g}; {ps})"


def _observations_csv(scene: Scenario, observations) -> tuple[str, str]:
    """CSV text of gameplan's observation form from a path or {agent: (steps x 2) positions}."""
    if isinstance(observations, (str, os.PathLike)):
        path = os.fspath(observations)
        with open(path, encoding="utf-8") as f:
            return f.read(), path
    if isinstance(observations, dict):
        lines = ["agent,step,x,y"]
        for name, xy in observations.items():
            a = np.asarray(xy, dtype=np.float64)
            if a.ndim != 2 or a.shape[1] != 2:
                raise InputError(f"observations: {name}: expected a (steps x 2) array of positions, got {a.shape}")
            for k, (x, y) in enumerate(a):
                if np.isfinite(x) and np.isfinite(y):
                    lines.append(f"{name},{k},{x!r},{y!r}")
                elif not (np.isnan(x) and np.isnan(y)):
                    raise InputError(f"observations: {name}, step {k}: not finite (NaN marks a step not observed)")
        return "\n".join(lines) + "\n", "<observations>"
    raise TypeError("observations: a CSV path, or {agent: (steps x 2) positions with NaN rows for missing steps}")


def fit(scene: Scenario, observations, *, parameters=None, method: str = "likelihood",
        noise: Optional[float] = None, max_iterations: int = 50) -> Fit:
    """The scenario's parameters (paths; default the scenario's fit: section) that make its
    equilibrium pass through the observations, as `gameplan fit` does.

    observations: a CSV file (agent,step,x,y[,x<r>]) or {agent: (steps x 2) positions}, NaN rows
    for steps not observed. noise: the observations' standard deviation (m) for the standard
    errors (default: the scenario's fit.noise, else estimated from the residual). method:
    "likelihood" (the equilibrium's positions against the observations, a solve per step) or
    "residual" (the potential's KKT conditions at the smoothed observations: no solve per step,
    biased under noise; kkt_residual is its stationarity at the answer).
    """
    if method not in ("likelihood", "residual"):
        raise InputError(f"method {method!r}: the methods are 'likelihood' and 'residual'")
    _check_int("max_iterations", max_iterations, 1, 10000)
    csv, source = _observations_csv(scene, observations)
    core = _core.fit(scene._document(), scene.source, csv, source, list(parameters or []),
                     0.0 if noise is None else float(noise), int(max_iterations), method)
    return Fit(scene, core)


def _model_text(model) -> tuple[str, str]:
    """A pedestrian model: None (the default), a PedestrianFit, or a model file's path."""
    if model is None:
        return "", "the default pedestrian model"
    if isinstance(model, PedestrianFit):
        return model.model_text, "<fitted pedestrian model>"
    path = os.fspath(model)
    with open(path, encoding="utf-8") as f:
        return f.read(), path


class PedestrianFit:
    """A pedestrian model fitted to recorded tracks (gameplan fit --tracks): model_text (the model
    file), parameters, stderr, identifiable, status, residual (m, rms), dropped_cases (windows
    whose first equilibrium failed), solves, time_ms."""

    def __init__(self, core: dict):
        self.model_text = core["fitted_text"]
        ps = core["parameters"]
        self.parameters = {p["name"]: p["value"] for p in ps}
        self.stderr = {p["name"]: (p["stderr"] if p["identifiable"] else None) for p in ps}
        self.identifiable = {p["name"]: p["identifiable"] for p in ps}
        for key in ("status", "message", "warning", "residual", "initial_residual", "kkt_residual", "iterations",
                    "solves", "dropped_cases", "time_ms"):
            setattr(self, key, core[key])

    def save(self, path: str | os.PathLike) -> None:
        _write_atomically(os.fspath(path), self.model_text)

    def __repr__(self):
        ps = ", ".join(f"{k.rsplit('.', 1)[1]} = {v:.4g}" for k, v in self.parameters.items())
        return f"PedestrianFit({self.status}; residual {self.initial_residual:.3f} -> {self.residual:.3f} m; {ps})"


def fit_pedestrians(tracks, *, model=None, parameters=None, max_windows: int = 200,
                    max_iterations: int = 50, method: str = "likelihood") -> PedestrianFit:
    """The pedestrian model's population parameters fitted to recorded tracks (ETH / UCY files),
    as `gameplan fit --tracks` does (method as fit's)."""
    if method not in ("likelihood", "residual"):
        raise InputError(f"method {method!r}: the methods are 'likelihood' and 'residual'")
    _check_int("max_windows", max_windows, 1, 1000000)
    _check_int("max_iterations", max_iterations, 1, 10000)
    text, source = _model_text(model)
    files = [os.fspath(t) for t in ([tracks] if isinstance(tracks, (str, os.PathLike)) else tracks)]
    return PedestrianFit(_core.fit_tracks(files, text, source, list(parameters or []), int(max_windows),
                                          int(max_iterations), method))


def predict_pedestrians(tracks, *, model=None, observe: int = 8, predict: int = 12, stride: int = 1) -> dict:
    """Every window of the tracks predicted by the model's equilibria and scored (ADE, FDE) beside
    constant velocity and social force, as `gameplan predict` does; "example" holds the most
    interacting window's paths (2 x steps arrays per pedestrian) for a figure."""
    _check_int("observe", observe, 2, 1000)
    _check_int("predict", predict, 1, 1000)
    _check_int("stride", stride, 1, 100000)
    text, source = _model_text(model)
    files = [os.fspath(t) for t in ([tracks] if isinstance(tracks, (str, os.PathLike)) else tracks)]
    return _core.predict_tracks(files, text, source, int(observe), int(predict), int(stride))
