// gameplan._core: the C++ library as Python sees it. The Python package (python/gameplan)
// builds its dataclass-like results and keyword-argument API on these few entry points; they
// take and give numpy arrays (Eigen matrices, copied) and release the GIL while they solve.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>

#include "gameplan/bench/bench.hpp"
#include "gameplan/equilibrium.hpp"
#include "gameplan/game/potential.hpp"
#include "gameplan/io/generate.hpp"
#include "gameplan/io/result.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/io/solve_options.hpp"
#include "gameplan/mpc/receding_horizon.hpp"
#include "gameplan/search.hpp"
#include "gameplan/verify/lq_check.hpp"
#include "gameplan/verify/verify.hpp"

namespace py = pybind11;
using namespace gameplan;

namespace {

// A trajectory of the wrong shape is the caller's error: say which and what was expected.
Trajectory joint_trajectory(const Scenario& sc, const Mat& X, const Mat& U) {
  const Game& g = sc.game;
  if (X.rows() != g.joint_state_dim() || X.cols() != g.horizon + 1)
    throw std::invalid_argument("states: expected " + std::to_string(g.joint_state_dim()) + " x " +
                                std::to_string(g.horizon + 1) + " (joint state x steps), got " +
                                std::to_string(X.rows()) + " x " + std::to_string(X.cols()));
  if (U.rows() != g.joint_control_dim() || U.cols() != g.horizon)
    throw std::invalid_argument("controls: expected " + std::to_string(g.joint_control_dim()) + " x " +
                                std::to_string(g.horizon) + " (joint control x steps), got " +
                                std::to_string(U.rows()) + " x " + std::to_string(U.cols()));
  return Trajectory{X, U};
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

OcpBackend backend_named(const std::string& name) {
  if (name != "altro" && name != "ipopt")
    throw std::invalid_argument("backend must be one of altro, ipopt, not '" + name + "'");
  return name == "ipopt" ? OcpBackend::Ipopt : OcpBackend::Altro;
}

using ProgressCallback = std::function<void(const SolveProgress&)>;

// A Python callable as the solve's progress report. The library calls it from its own threads
// and must not see an exception: the callable's first one is kept, the later reports dropped,
// and rethrow() raises it once the solve is over.
struct ProgressRelay {
  ProgressCallback callback;
  std::mutex lock;
  std::exception_ptr failed;

  std::function<void(const SolveProgress&)> reporter() {
    return [this](const SolveProgress& p) {
      std::lock_guard<std::mutex> hold(lock);
      if (failed) return;
      try {
        callback(p);  // pybind11's wrapper takes the GIL for the call
      } catch (...) {
        failed = std::current_exception();
      }
    };
  }
  void rethrow() const {
    if (failed) std::rethrow_exception(failed);
  }
};

// solve()'s keyword arguments over the scenario's solve: section, as the Python package packs
// them (gameplan._override_args): a tuple is cheaper to pass than a bound object set field by
// field, which cost more than the call itself.
SolveOverrides overrides_of(const py::tuple& t) {
  if (t.size() != 12) throw std::logic_error("gameplan._core: the overrides tuple must have 12 entries");
  SolveOverrides o;
  o.solver = t[0].cast<std::string>();
  o.backend = t[1].cast<std::string>();
  o.initial_guess = t[2].cast<std::string>();
  o.linear_solver = t[3].cast<std::string>();
  o.max_iterations = t[4].cast<int>();
  o.seed = t[5].cast<std::optional<unsigned>>();
  o.perturbation = t[6].cast<std::optional<double>>();
  o.decompose = t[7].cast<bool>();
  o.equilibria = t[8].cast<int>();
  if (!t[9].is_none()) o.fallback_starts = t[9].cast<int>();
  o.certificate_tolerance = t[10].cast<double>();
  if (!t[11].is_none()) o.kkt_tolerance = t[11].cast<double>();
  return o;
}

// The result, and the wall time of the library's call alone (what the Python layer adds is
// measured against it: scripts/python_overhead.py).
std::pair<EquilibriumResult, double> solve(const Scenario& sc, const SolveOverrides& overrides, bool certify,
                                           const std::optional<Mat>& initial_controls,
                                           const std::optional<ProgressCallback>& progress) {
  EquilibriumOptions o = equilibrium_options(sc, overrides, certify);
  ProgressRelay relay;
  if (progress) {
    relay.callback = *progress;
    o.progress = relay.reporter();
  }
  if (initial_controls) {
    const Game& g = sc.game;
    if (initial_controls->rows() != g.joint_control_dim() || initial_controls->cols() != g.horizon)
      throw std::invalid_argument("initial_guess: expected controls of " + std::to_string(g.joint_control_dim()) +
                                  " x " + std::to_string(g.horizon) + " (joint control x steps), got " +
                                  std::to_string(initial_controls->rows()) + " x " +
                                  std::to_string(initial_controls->cols()));
    if (!initial_controls->allFinite()) throw std::invalid_argument("initial_guess: the controls are not all finite");
    o.initial_controls = *initial_controls;
  }
  std::pair<EquilibriumResult, double> out;
  {
    py::gil_scoped_release unlocked;  // the scenario is immutable: other threads may solve it too
    const auto t0 = std::chrono::steady_clock::now();
    out.first = solve_equilibrium(sc.game, o);
    out.second = ms_since(t0);
  }
  relay.rethrow();
  return out;
}

Verification verify(const Scenario& sc, const Mat& X, const Mat& U, double tolerance, double kkt_tolerance) {
  const Trajectory t = joint_trajectory(sc, X, U);
  const CertificateOptions co = verification_options(sc, tolerance, kkt_tolerance);
  py::gil_scoped_release unlocked;
  return verify_trajectory(sc.game, t, co);
}

SearchResult equilibria(const Scenario& sc, const SolveOverrides& overrides, int starts, int jobs,
                        double duplicate_tolerance) {
  SearchOptions o;
  o.solve = equilibrium_options(sc, overrides, true);
  o.starts = starts;
  o.jobs = jobs;
  o.seed = o.solve.seed;
  o.duplicate_tolerance = duplicate_tolerance;
  o.validate();
  py::gil_scoped_release unlocked;
  return search_equilibria(sc.game, o);
}

// gameplan bench as the command runs it: the scenario's dynamics model, start and Newton step.
std::string bench(const Scenario& sc, BenchSpec spec, const std::string& initial_guess) {
  for (const auto& s : spec.solvers) {
    if (!is_bench_solver(s)) throw std::invalid_argument("solvers: unknown solver '" + s + "' (known: " + bench_solver_list() + ")");
  }
  spec.second_order_dynamics = sc.solve.second_order_dynamics;
  if (!initial_guess.empty() && initial_guess != "auto" && initial_guess != "zero" && initial_guess != "solo")
    throw std::invalid_argument("initial_guess must be one of auto, zero, solo, not '" + initial_guess + "'");
  spec.initial_guess = initial_guess_named(initial_guess.empty() ? sc.solve.initial_guess : initial_guess);
  spec.linear_solver = linear_solver_named(sc.solve.linear_solver);
  spec.validate();
  py::gil_scoped_release unlocked;
  BenchReport r = run_bench(sc.game, spec);
  r.scenario = sc.source;
  return bench_json(r);
}

// The receding-horizon planner of the scenario's mpc: section (its people the agents it
// predicts), with the backend and budget a caller may change. Its solve releases the GIL; the
// lock keeps two Python threads from planning with one planner at once.
struct Planner {
  std::unique_ptr<RecedingHorizonPlanner> planner;
  std::mutex busy;

  Planner(const Scenario& sc, const std::string& backend, std::optional<double> time_budget_ms) {
    MpcRunOptions ro = mpc_run_options(sc);
    if (!backend.empty()) ro.planner.backend = backend_named(backend);
    if (time_budget_ms) {
      if (!(*time_budget_ms >= 0)) throw std::invalid_argument("time_budget_ms must be >= 0 (0: none)");
      ro.planner.time_budget_ms = ro.planner.ipopt_time_budget_ms = *time_budget_ms;
    }
    planner = std::make_unique<RecedingHorizonPlanner>(sc.game, run_planner_options(sc.game, ro));
  }
  std::pair<PlanStep, double> solve(const Vec& x, int step) {  // with the library call's wall time
    py::gil_scoped_release unlocked;
    std::lock_guard<std::mutex> hold(busy);
    const auto t0 = std::chrono::steady_clock::now();
    PlanStep p = planner->solve(x, step);
    return {p, ms_since(t0)};
  }
  void set_goal(int agent, const Vec& goal, const Vec& x, int step) {
    py::gil_scoped_release unlocked;
    std::lock_guard<std::mutex> hold(busy);
    planner->set_goal(agent, goal, x, step);
  }
  void set_reference(int agent, const Mat& reference) {
    py::gil_scoped_release unlocked;
    std::lock_guard<std::mutex> hold(busy);
    planner->set_reference(agent, reference);
  }
  Trajectory plan() {
    py::gil_scoped_release unlocked;
    std::lock_guard<std::mutex> hold(busy);
    return planner->plan();
  }
};

// One step of the agents' own dynamics from joint state x with joint controls u (a world model
// for the robots: what their plan's first control does).
Vec step_dynamics(const Scenario& sc, const Vec& x, const Vec& u) {
  const Game& g = sc.game;
  if (x.size() != g.joint_state_dim() || u.size() != g.joint_control_dim())
    throw std::invalid_argument("step: expected a state of " + std::to_string(g.joint_state_dim()) +
                                " and controls of " + std::to_string(g.joint_control_dim()) + " entries, got " +
                                std::to_string(x.size()) + " and " + std::to_string(u.size()));
  return g.step_agents(x, u);
}

}  // namespace

void bind_fit(py::module_& m);     // fit.cpp
void bind_replay(py::module_& m);  // replay.cpp

PYBIND11_MODULE(_core, m) {
  m.doc() = "gameplan's C++ core (use the gameplan package, not this module)";
  static py::exception<ScenarioError> input_error(m, "InputError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ScenarioError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    }
  });

  py::class_<Scenario, std::shared_ptr<Scenario>>(m, "Scenario")
      .def_static("load", [](const std::string& path) { return std::make_shared<Scenario>(load_scenario(path)); },
                  py::arg("path"))
      .def_static("parse",
                  [](const std::string& text, const std::string& source) {
                    return std::make_shared<Scenario>(parse_scenario(text, source));
                  },
                  py::arg("text"), py::arg("source"))
      .def_property_readonly("name", [](const Scenario& s) { return s.game.name; })
      .def_property_readonly("source", [](const Scenario& s) { return s.source; })
      .def_property_readonly("description", [](const Scenario& s) { return s.description; })
      .def_property_readonly("warnings", [](const Scenario& s) { return scenario_warnings(s); })
      .def_property_readonly("horizon", [](const Scenario& s) { return s.game.horizon; })
      .def_property_readonly("dt", [](const Scenario& s) { return s.game.dt; })
      .def_property_readonly("agent_names",
                             [](const Scenario& s) {
                               std::vector<std::string> n;
                               for (const auto& a : s.game.agents) n.push_back(a.name);
                               return n;
                             })
      .def_property_readonly("dynamics",
                             [](const Scenario& s) {
                               std::vector<std::string> n;
                               for (const auto& a : s.game.agents) n.push_back(a.dynamics->type_name());
                               return n;
                             })
      .def_property_readonly("state_offsets", [](const Scenario& s) { return s.game.state_offsets(); })
      .def_property_readonly("control_offsets", [](const Scenario& s) { return s.game.control_offsets(); })
      .def_property_readonly("state_dims",
                             [](const Scenario& s) {
                               std::vector<int> n;
                               for (const auto& a : s.game.agents) n.push_back(a.dynamics->state_dim());
                               return n;
                             })
      .def_property_readonly("control_dims",
                             [](const Scenario& s) {
                               std::vector<int> n;
                               for (const auto& a : s.game.agents) n.push_back(a.dynamics->control_dim());
                               return n;
                             })
      .def_property_readonly("initial_state", [](const Scenario& s) { return s.game.joint_initial_state(); });


  py::class_<AgentCertificate>(m, "AgentCertificate")
      .def_readonly("agent", &AgentCertificate::agent)
      .def_readonly("cost", &AgentCertificate::cost)
      .def_readonly("best_response_cost", &AgentCertificate::best_response_cost)
      .def_readonly("relative_gain", &AgentCertificate::relative_improvement)
      .def_readonly("kkt_residual", &AgentCertificate::kkt_residual)
      .def_readonly("stationarity", &AgentCertificate::stationarity)
      .def_readonly("second_order_sufficient", &AgentCertificate::second_order_sufficient)
      .def_readonly("starts", &AgentCertificate::starts)
      .def_readonly("feasible_starts", &AgentCertificate::feasible_starts)
      .def_readonly("best_start", &AgentCertificate::best_start)
      .def_readonly("time_ms", &AgentCertificate::time_ms);
  py::class_<Certificate>(m, "Certificate")
      .def_readonly("certified", &Certificate::certified)
      .def_readonly("reason", &Certificate::reason)
      .def_readonly("max_relative_gain", &Certificate::max_relative_improvement)
      .def_readonly("max_stationarity", &Certificate::max_stationarity)
      .def_readonly("max_violation", &Certificate::max_violation)
      .def_readonly("agents", &Certificate::agents)
      .def_readonly("time_ms", &Certificate::time_ms);
  py::class_<Verification>(m, "Verification")
      .def_readonly("certificate", &Verification::certificate)
      .def_readonly("dynamics_gap", &Verification::dynamics_gap);

  py::class_<EquilibriumResult>(m, "EquilibriumResult")
      .def_property_readonly("status", [](const EquilibriumResult& r) { return to_string(r.status); })
      .def_property_readonly("ok", &EquilibriumResult::ok)
      .def_readonly("solver", &EquilibriumResult::solver)
      .def_readonly("method", &EquilibriumResult::method_reason)
      .def_readonly("iterations", &EquilibriumResult::iterations)
      .def_readonly("inner_iterations", &EquilibriumResult::inner_iterations)
      .def_readonly("start_inner_iterations", &EquilibriumResult::start_inner_iterations)
      .def_readonly("restarts", &EquilibriumResult::restarts)
      .def_readonly("solve_time_ms", &EquilibriumResult::solve_time_ms)
      .def_readonly("potential", &EquilibriumResult::potential_value)
      .def_readonly("max_violation", &EquilibriumResult::max_violation)
      .def_readonly("min_distance", &EquilibriumResult::min_distance)
      .def_readonly("agent_costs", &EquilibriumResult::agent_costs)
      .def_readonly("goal_distances", &EquilibriumResult::goal_distances)
      .def_readonly("initial_guess", &EquilibriumResult::initial_guess)
      .def_readonly("groups", &EquilibriumResult::groups)
      .def_readonly("certificate", &EquilibriumResult::certificate)
      .def_property_readonly("states", [](const EquilibriumResult& r) { return r.trajectory.X; })
      .def_property_readonly("controls", [](const EquilibriumResult& r) { return r.trajectory.U; });

  py::class_<SolveProgress>(m, "SolveProgress")
      .def_property_readonly("phase",
                             [](const SolveProgress& p) {
                               switch (p.phase) {
                                 case SolveProgress::Phase::Start: return "start";
                                 case SolveProgress::Phase::Solve: return "solve";
                                 case SolveProgress::Phase::Certificate: return "certificate";
                                 default: return "search";
                               }
                             })
      .def_readonly("restarts", &SolveProgress::restarts)
      .def_property_readonly("outer_iterations", [](const SolveProgress& p) { return p.solver.outer_iterations; })
      .def_property_readonly("inner_iterations", [](const SolveProgress& p) { return p.solver.inner_iterations; })
      .def_property_readonly("max_violation", [](const SolveProgress& p) { return p.solver.max_violation; })
      .def_property_readonly("stationarity", [](const SolveProgress& p) { return p.solver.stationarity; })
      .def_readonly("judged", &SolveProgress::judged)
      .def_readonly("agents", &SolveProgress::agents)
      .def_readonly("searched", &SolveProgress::searched)
      .def_readonly("search_starts", &SolveProgress::search_starts);
  py::class_<PlanStep>(m, "PlanStep")
      .def_property_readonly("status", [](const PlanStep& p) { return to_string(p.status); })
      .def_readonly("iterations", &PlanStep::iterations)
      .def_readonly("solve_time_ms", &PlanStep::solve_time_ms)
      .def_readonly("cost", &PlanStep::cost)
      .def_readonly("max_violation", &PlanStep::max_violation)
      .def_readonly("warm_started", &PlanStep::warm_started)
      .def_readonly("used_previous_plan", &PlanStep::used_previous_plan)
      .def_readonly("projected", &PlanStep::projected)
      .def_readonly("flagged", &PlanStep::flagged);
  py::class_<Planner>(m, "Planner")
      .def(py::init<const Scenario&, const std::string&, std::optional<double>>(), py::arg("scenario"),
           py::arg("backend"), py::arg("time_budget_ms"))
      .def("solve", &Planner::solve, py::arg("state"), py::arg("step"))
      .def("set_goal", &Planner::set_goal, py::arg("agent"), py::arg("goal"), py::arg("state"), py::arg("step"))
      .def("set_reference", &Planner::set_reference, py::arg("agent"), py::arg("reference"))
      .def("plan", [](Planner& p) {
        const Trajectory t = p.plan();
        return py::make_tuple(t.X, t.U);
      });
  py::class_<MpcStepRecord>(m, "MpcStepRecord")
      .def_readonly("step", &MpcStepRecord::step)
      .def_readonly("plan", &MpcStepRecord::plan)
      .def_readonly("min_clearance", &MpcStepRecord::min_clearance)
      .def_readonly("min_clearance_between", &MpcStepRecord::min_clearance_between)
      .def_readonly("max_violation", &MpcStepRecord::max_violation)
      .def_readonly("max_rod_error", &MpcStepRecord::max_rod_error);
  py::class_<MpcRun>(m, "MpcRun")
      .def_property_readonly("states", [](const MpcRun& r) { return r.executed.X; })
      .def_property_readonly("controls", [](const MpcRun& r) { return r.executed.U; })
      .def_readonly("steps", &MpcRun::steps)
      .def_readonly("reached_goal", &MpcRun::reached_goal)
      .def_readonly("goal_distance", &MpcRun::goal_distance)
      .def_readonly("min_clearance", &MpcRun::min_clearance)
      .def_readonly("min_clearance_between", &MpcRun::min_clearance_between)
      .def_readonly("max_violation", &MpcRun::max_violation)
      .def_readonly("people_min_clearance", &MpcRun::people_min_clearance)
      .def_readonly("max_rod_error", &MpcRun::max_rod_error)
      .def_readonly("converged_steps", &MpcRun::converged_steps)
      .def_readonly("flagged_steps", &MpcRun::flagged_steps)
      .def_readonly("previous_plan_steps", &MpcRun::previous_plan_steps);
  // gameplan mpc: the scenario's experiment with its own world (people by the social-force model).
  m.def("mpc", [](const Scenario& sc, const std::string& backend, std::optional<int> steps,
                  std::optional<double> time_budget_ms) {
    MpcRunOptions o = mpc_run_options(sc);
    if (!backend.empty()) o.planner.backend = backend_named(backend);
    if (steps) o.steps = *steps;
    if (time_budget_ms) o.planner.time_budget_ms = o.planner.ipopt_time_budget_ms = *time_budget_ms;
    o.validate(sc.game);
    py::gil_scoped_release unlocked;
    return run_receding_horizon(sc.game, o);
  }, py::arg("scenario"), py::arg("backend"), py::arg("steps"), py::arg("time_budget_ms"));

  m.def("crowd_scenario", [](int agents, unsigned seed, double density, double separation, double d_m,
                             double min_distance, double control_bound, int horizon, double dt) {
    CrowdSpec c;
    c.agents = agents;
    c.seed = seed;
    c.density = density;
    c.separation = separation;
    c.d_m = d_m;
    c.min_distance = min_distance;
    c.control_bound = control_bound;
    c.horizon = horizon;
    c.dt = dt;
    return crowd_scenario(c);
  });
  m.def("circle_swap_scenario", [](int agents, double radius, int horizon, double dt, double d_m, double min_distance) {
    return circle_swap_scenario({agents, radius, horizon, dt, d_m, min_distance});
  });
  m.def("crossing_grid_scenario", [](int groups, double spacing) { return crossing_grid_scenario({groups, spacing}); });

  m.def("step", &step_dynamics, py::arg("scenario"), py::arg("state"), py::arg("controls"));
  m.def("min_clearance", [](const Scenario& sc, const Vec& x) {
    if (x.size() != sc.game.joint_state_dim())
      throw std::invalid_argument("min_clearance: expected a state of " + std::to_string(sc.game.joint_state_dim()) +
                                  " entries, got " + std::to_string(x.size()));
    return min_clearance(sc.game, x);
  }, py::arg("scenario"), py::arg("state"));

  py::class_<FoundEquilibrium>(m, "FoundEquilibrium")
      .def_readonly("result", &FoundEquilibrium::result)
      .def_readonly("start", &FoundEquilibrium::start)
      .def_readonly("reached_by", &FoundEquilibrium::reached_by);
  py::class_<SearchStart>(m, "SearchStart")
      .def_readonly("kind", &SearchStart::kind)
      .def_readonly("description", &SearchStart::description)
      .def_readonly("pruned", &SearchStart::pruned)
      .def_readonly("certified", &SearchStart::certified)
      .def_readonly("merged", &SearchStart::merged)
      .def_readonly("equilibrium", &SearchStart::equilibrium)
      .def_readonly("solve_time_ms", &SearchStart::solve_time_ms);
  py::class_<SearchResult>(m, "SearchResult")
      .def_readonly("equilibria", &SearchResult::equilibria)
      .def_readonly("starts", &SearchResult::starts)
      .def_readonly("solved", &SearchResult::solved)
      .def_readonly("pruned", &SearchResult::pruned)
      .def_readonly("wall_time_ms", &SearchResult::wall_time_ms);
  m.def("equilibria",
        [](const Scenario& sc, const py::tuple& overrides, int starts, int jobs, double duplicate_tolerance) {
          return equilibria(sc, overrides_of(overrides), starts, jobs, duplicate_tolerance);
        },
        py::arg("scenario"), py::arg("overrides"), py::arg("starts"), py::arg("jobs"), py::arg("duplicate_tolerance"));
  m.def("search_json", &search_json, py::arg("scenario"), py::arg("result"), py::arg("starts_asked"));
  m.def("mode_description", [](const Scenario& sc, const Mat& X, const Mat& U) {
    return interaction_mode(sc.game, joint_trajectory(sc, X, U)).describe(sc.game);
  }, py::arg("scenario"), py::arg("states"), py::arg("controls"));

  py::class_<BenchSpec>(m, "BenchSpec")
      .def(py::init<>())
      .def_readwrite("samples", &BenchSpec::samples)
      .def_readwrite("seed", &BenchSpec::seed)
      .def_readwrite("spread", &BenchSpec::spread)
      .def_readwrite("heading", &BenchSpec::heading)
      .def_readwrite("solvers", &BenchSpec::solvers)
      .def_readwrite("warm", &BenchSpec::warm)
      .def_readwrite("jobs", &BenchSpec::jobs);
  m.def("bench_json", &bench, py::arg("scenario"), py::arg("spec"), py::arg("initial_guess"));

  py::class_<LqCheckResult>(m, "LqCheckResult")
      .def_readonly("samples", &LqCheckResult::samples)
      .def_readonly("potential_not_converged", &LqCheckResult::potential_not_converged)
      .def_readonly("max_state_difference", &LqCheckResult::max_state_difference)
      .def_readonly("max_control_difference", &LqCheckResult::max_control_difference)
      .def_readonly("max_nash_residual", &LqCheckResult::max_nash_residual)
      .def_readonly("mean_potential_solve_ms", &LqCheckResult::mean_potential_solve_ms)
      .def_readonly("mean_nash_solve_ms", &LqCheckResult::mean_nash_solve_ms)
      .def_property_readonly("is_potential", [](const LqCheckResult& r) { return r.analysis.is_potential; })
      .def_readonly("potential_mean_states", &LqCheckResult::potential_mean_X)
      .def_readonly("nash_mean_states", &LqCheckResult::nash_mean_X)
      .def_readonly("potential_std_states", &LqCheckResult::potential_std_X)
      .def_readonly("nash_std_states", &LqCheckResult::nash_std_X);
  m.def("lq_check", [](const Scenario* sc, int horizon, int samples,
                       double spread, unsigned seed) {
    LqCheckOptions o;
    o.samples = samples;
    o.spread = spread;
    o.seed = seed;
    o.validate();
    Game g = sc ? sc->game : paper_lq_game(horizon > 0 ? horizon : 30);
    py::gil_scoped_release unlocked;
    return run_lq_check(g, o);
  }, py::arg("scenario").none(true), py::arg("horizon"), py::arg("samples"), py::arg("spread"), py::arg("seed"));

  m.def("solve",
        [](const Scenario& sc, const py::tuple& overrides, bool certify, const std::optional<Mat>& initial_controls,
           const std::optional<ProgressCallback>& progress) {
          return solve(sc, overrides_of(overrides), certify, initial_controls, progress);
        },
        py::arg("scenario"), py::arg("overrides"), py::arg("certify"), py::arg("initial_controls"),
        py::arg("progress"));
  m.def("verify", &verify, py::arg("scenario"), py::arg("states"), py::arg("controls"), py::arg("tolerance"),
        py::arg("kkt_tolerance"));
  m.def("analysis_json",
        [](const Scenario& sc) { return analysis_json(sc.game, analyze_potential(sc.game)); },
        py::arg("scenario"));
  m.def("result_json", [](const Scenario& sc, const EquilibriumResult& r) { return result_json(sc, r); },
        py::arg("scenario"), py::arg("result"));
  m.def("summary_json",
        [](const Scenario& sc, const EquilibriumResult& r) { return solve_summary_json(sc, r); },
        py::arg("scenario"), py::arg("result"));
  m.def("certificate_json", &certificate_json, py::arg("certificate"));
  bind_fit(m);
  bind_replay(m);
}
