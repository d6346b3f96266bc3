#include "gameplan/io/result.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <numeric>

#include "gameplan/search.hpp"

namespace gameplan {

namespace {

using nlohmann::json;

// Rows are time steps: states as (T+1) x n, controls as T x m.
json rows_of(const Mat& M) {
  json out = json::array();
  for (int c = 0; c < M.cols(); ++c) {
    json row = json::array();
    for (int r = 0; r < M.rows(); ++r) row.push_back(M(r, c));
    out.push_back(row);
  }
  return out;
}

// JSON has no NaN or infinity (nlohmann writes them as null, which reads as "no value"): a
// non-finite number is written as the string "NaN", "Infinity" or "-Infinity" so that it is
// never lost from a summary.
json number(double v) {
  if (std::isfinite(v)) return v;
  if (std::isnan(v)) return "NaN";
  return v > 0 ? "Infinity" : "-Infinity";
}

json vec_json(const Vec& v) {
  json out = json::array();
  for (int r = 0; r < v.size(); ++r) out.push_back(v(r));
  return out;
}

json certificate_object(const Certificate& c) {
  json agents = json::array();
  for (const auto& a : c.agents)
    agents.push_back({{"agent", a.agent},
                      {"cost", number(a.cost)},
                      {"best_response_cost", number(a.best_response_cost)},
                      {"improvement", number(a.improvement)},
                      {"relative_improvement", number(a.relative_improvement)},
                      {"kkt_residual", number(a.kkt_residual)},
                      {"stationarity", number(a.stationarity)},
                      {"second_order_sufficient", a.second_order_sufficient},
                      {"starts", a.starts},
                      {"feasible_starts", a.feasible_starts},
                      {"inner_iterations", a.inner_iterations},
                      {"best_start", a.best_start},
                      {"time_ms", a.time_ms}});
  json j = {{"certified", c.certified},
            {"max_relative_improvement", number(c.max_relative_improvement)},
            {"max_stationarity", number(c.max_stationarity)},
            {"max_kkt_residual", number(c.max_kkt_residual)},
            {"max_violation", number(c.max_violation)},
            {"time_ms", c.time_ms},
            {"agents", agents}};
  if (!c.certified) j["reason"] = c.reason;
  return j;
}

// Structure, weights (one number per agent for the whole horizon) and diagnosis.
json analysis_object(const Game& g, const PotentialAnalysis& a) {
  json weights = json::object();
  for (int i = 0; i < g.num_agents() && a.is_potential; ++i)
    weights[g.agents[static_cast<size_t>(i)].name] = a.weights(i);
  json j = {{"structure", to_string(a.structure)},
            {"is_potential", a.is_potential},
            {"weights", weights}};
  if (!a.is_potential) j["diagnosis"] = a.diagnosis;
  return j;
}

json summary_object(const Scenario& sc, const EquilibriumResult& r) {
  const Game& g = sc.game;
  json costs = json::object(), goals = json::object();
  for (int i = 0; i < g.num_agents(); ++i) {
    const std::string& name = g.agents[static_cast<size_t>(i)].name;
    if (i < static_cast<int>(r.agent_costs.size())) costs[name] = number(r.agent_costs[static_cast<size_t>(i)]);
    if (i < static_cast<int>(r.goal_distances.size())) {
      const double d = r.goal_distances[static_cast<size_t>(i)];
      goals[name] = std::isfinite(d) ? json(d) : json(nullptr);
    }
  }
  // The interaction groups solved apart, by agent name (one group: solved whole).
  json group_names = json::array();
  for (const auto& grp : r.groups) {
    json names = json::array();
    for (int i : grp) names.push_back(g.agents[static_cast<size_t>(i)].name);
    group_names.push_back(names);
  }
  json j = analysis_object(g, r.analysis);
  j.update({{"scenario", sc.source},
            {"name", g.name},
            {"solver", r.solver},
            {"method", r.method_reason},
            {"status", r.solver.empty() ? "not_potential" : to_string(r.status)},
            {"iterations", r.iterations},
            {"inner_iterations", r.inner_iterations},
            {"start_inner_iterations", r.start_inner_iterations},
            {"restarts", r.restarts},
            {"search_starts", r.search_starts},
            {"search_found", r.search_found},
            {"solve_time_ms", r.solve_time_ms},
            {"potential_value", number(r.potential_value)},
            {"agent_costs", costs},
            {"max_violation", number(r.max_violation)},
            {"min_distance", std::isfinite(r.min_distance) ? json(r.min_distance) : json(nullptr)},
            {"goal_distances", goals},
            {"initial_guess", r.initial_guess},
            {"groups", group_names},
            {"group_merges", r.group_merges}});
  if (r.solver == "altro" || r.solver == "ilqr") {
    const LinearSolveStats& ls = r.linear_solve;
    j["linear_solver"] = {{"used", to_string(ls.used)},
                          {"riccati_flops", ls.riccati_flops},
                          {"kkt_nonzeros", ls.matrix_nonzeros},
                          {"factor_nonzeros", ls.factor_nonzeros},
                          {"factor_flops", ls.factor_flops},
                          {"analyses", ls.analyses},
                          {"factorizations", ls.factorizations},
                          {"refused_factorizations", ls.refused},
                          {"ordering", ls.ordering},
                          {"factorization", ls.factorization}};
    j["stationarity"] = number(r.stationarity);
    j["roundoff_limited"] = r.roundoff_limited;
    const StepStats& st = r.steps;
    j["newton_steps"] = {{"accepted", st.accepted}, {"full", st.full}, {"short", st.short_steps},
                         {"regularized", st.regularized}, {"refused", st.refused}, {"not_factored", st.not_factored},
                         {"mean_step_length", st.mean_alpha()}, {"mean_decrease_ratio", st.mean_ratio()}};
  }
  j["certificate"] = r.certificate ? certificate_object(*r.certificate) : json(nullptr);
  return j;
}

}  // namespace

std::string certificate_json(const Certificate& c) { return certificate_object(c).dump(); }

std::string analysis_json(const Game& game, const PotentialAnalysis& analysis) {
  return analysis_object(game, analysis).dump();
}

std::string solve_summary_json(const Scenario& sc, const EquilibriumResult& r) {
  return summary_object(sc, r).dump();
}

std::string result_json(const Scenario& sc, const EquilibriumResult& r) {
  const Game& g = sc.game;
  json agents = json::array();
  for (int i = 0; i < g.num_agents(); ++i) {
    const Agent& a = g.agents[static_cast<size_t>(i)];
    json ag = {{"name", a.name},
               {"dynamics", a.dynamics->type_name()},
               {"initial_state", vec_json(a.initial_state)},
               {"position_indices", a.dynamics->position_indices()}};
    // A goal only where the cost pulls the position to it (see goal_distances).
    if (a.cost.reference.size() && i < static_cast<int>(r.goal_distances.size()) &&
        std::isfinite(r.goal_distances[static_cast<size_t>(i)]))
      ag["goal"] = vec_json(a.cost.reference.col(a.cost.reference.cols() - 1));
    json lanes = json::array();
    for (const auto& lane : a.cost.lanes) lanes.push_back(rows_of(lane.points));
    if (!lanes.empty()) ag["lanes"] = lanes;
    if (r.trajectory.X.size()) {
      const Trajectory t = agent_trajectory(g, r.trajectory, i);
      ag["states"] = rows_of(t.X);
      ag["controls"] = rows_of(t.U);
    }
    if (i < static_cast<int>(r.agent_costs.size())) ag["cost"] = r.agent_costs[static_cast<size_t>(i)];
    agents.push_back(ag);
  }
  double safety = 0.0, proximity = 0.0;
  for (const auto& c : g.constraints)
    if (c.kind == SharedConstraint::Kind::MinDistance) safety = std::max(safety, c.distance);
  for (const auto& in : g.interactions) proximity = std::max(proximity, in.d_m);
  json rods = json::array();
  for (const auto& c : g.constraints)
    if (c.kind == SharedConstraint::Kind::DistanceEquality) rods.push_back(c.agents);
  json j = summary_object(sc, r);
  j["rods"] = rods;
  j["dt"] = g.dt;
  j["horizon"] = g.horizon;
  j["collision_distance"] = safety;
  j["proximity_distance"] = proximity;
  j["agents"] = agents;
  return j.dump(2) + "\n";
}

std::string trajectories_csv(const Game& g, const Trajectory& joint) {
  // Shortest round-trip formatting: the CSV holds the same numbers as the JSON.
  std::string out;
  int max_n = 0, max_m = 0;
  for (const auto& a : g.agents) {
    max_n = std::max(max_n, a.dynamics->state_dim());
    max_m = std::max(max_m, a.dynamics->control_dim());
  }
  out += "agent,k,t";
  for (int r = 0; r < max_n; ++r) out += fmt::format(",x{}", r);
  for (int r = 0; r < max_m; ++r) out += fmt::format(",u{}", r);
  out += "\n";
  for (int i = 0; i < g.num_agents(); ++i) {
    const Trajectory t = agent_trajectory(g, joint, i);
    for (int k = 0; k < t.X.cols(); ++k) {
      out += fmt::format("{},{},{:.6g}", g.agents[static_cast<size_t>(i)].name, k, k * g.dt);
      for (int r = 0; r < max_n; ++r) out += r < t.X.rows() ? fmt::format(",{}", t.X(r, k)) : ",";
      for (int r = 0; r < max_m; ++r)
        out += r < t.U.rows() && k < t.U.cols() ? fmt::format(",{}", t.U(r, k)) : ",";
      out += "\n";
    }
  }
  return out;
}

Trajectory read_result_trajectory(const std::string& text, const std::string& source, const Game& g) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {  // syntax errors, and numbers like 1e999 out of range
    throw ScenarioError(source + ": not valid JSON: " + e.what());
  }
  if (!j.is_object() || !j.contains("agents") || !j["agents"].is_array())
    throw ScenarioError(source + ": agents: expected a list of agents");
  if (static_cast<int>(j["agents"].size()) != g.num_agents())
    throw ScenarioError(source + ": agents: the result has " + std::to_string(j["agents"].size()) +
                        " agents, the scenario " + std::to_string(g.num_agents()));
  Trajectory t;
  t.X = Mat::Zero(g.joint_state_dim(), g.horizon + 1);
  t.U = Mat::Zero(g.joint_control_dim(), g.horizon);
  const auto xo = g.state_offsets(), uo = g.control_offsets();
  for (int i = 0; i < g.num_agents(); ++i) {
    const json& a = j["agents"][static_cast<size_t>(i)];
    const auto& d = *g.agents[static_cast<size_t>(i)].dynamics;
    const std::string key = source + ": agents[" + std::to_string(i) + "]";
    if (!a.contains("name") || a["name"] != g.agents[static_cast<size_t>(i)].name)
      throw ScenarioError(key + ".name: expected '" + g.agents[static_cast<size_t>(i)].name + "'");
    auto read = [&](const char* field, int rows, int cols, Mat& out, int offset) {
      if (!a.contains(field) || !a[field].is_array() || static_cast<int>(a[field].size()) != cols)
        throw ScenarioError(key + "." + field + ": expected " + std::to_string(cols) + " rows");
      for (int k = 0; k < cols; ++k) {
        const json& row = a[field][static_cast<size_t>(k)];
        if (!row.is_array() || static_cast<int>(row.size()) != rows)
          throw ScenarioError(key + "." + field + "[" + std::to_string(k) + "]: expected " +
                              std::to_string(rows) + " numbers");
        for (int r = 0; r < rows; ++r) {
          const std::string where = key + "." + field + "[" + std::to_string(k) + "][" + std::to_string(r) + "]";
          if (!row[static_cast<size_t>(r)].is_number()) throw ScenarioError(where + ": not a number");
          const double v = row[static_cast<size_t>(r)].get<double>();
          if (!std::isfinite(v)) throw ScenarioError(where + ": not a finite number");
          out(offset + r, k) = v;
        }
      }
    };
    read("states", d.state_dim(), g.horizon + 1, t.X, xo[static_cast<size_t>(i)]);
    read("controls", d.control_dim(), g.horizon, t.U, uo[static_cast<size_t>(i)]);
  }
  return t;
}

namespace {

nlohmann::json mode_json(const Game& g, const InteractionMode& m) {
  nlohmann::json pairs = nlohmann::json::array();
  for (const auto& p : m.pairs) {
    const auto name = [&](int i) { return g.agents[static_cast<size_t>(i)].name; };
    pairs.push_back({{"agents", {name(p.i), name(p.j)}},
                     {"side", p.side > 0 ? "left" : p.side < 0 ? "right" : "unresolved"},
                     {"first", p.first < 0 ? nlohmann::json(nullptr) : nlohmann::json(name(p.first))},
                     {"closest_step", p.closest_step},
                     {"closest_distance", p.closest_distance}});
  }
  return pairs;
}

}  // namespace

std::string search_json(const Scenario& sc, const SearchResult& r, int starts_asked) {
  const Game& g = sc.game;
  nlohmann::json eqs = nlohmann::json::array();
  for (size_t e = 0; e < r.equilibria.size(); ++e) {
    const FoundEquilibrium& f = r.equilibria[e];
    nlohmann::json costs = nlohmann::json::object();
    for (int i = 0; i < g.num_agents(); ++i)
      costs[g.agents[static_cast<size_t>(i)].name] = f.result.agent_costs[static_cast<size_t>(i)];
    nlohmann::json j = {{"rank", e + 1},
                        {"potential", std::isfinite(f.result.potential_value) ? nlohmann::json(f.result.potential_value)
                                                                             : nlohmann::json(nullptr)},
                        {"agent_costs", costs},
                        {"mode", f.mode.describe(g)},
                        {"mode_against_first", e == 0 ? nlohmann::json(nullptr) : nlohmann::json(f.mode.difference(g, r.equilibria[0].mode))},
                        {"pairs", mode_json(g, f.mode)},
                        {"start", r.starts[static_cast<size_t>(f.start)].description},
                        {"reached_by", f.reached_by},
                        {"total_cost", std::accumulate(f.result.agent_costs.begin(), f.result.agent_costs.end(), 0.0)},
                        {"min_distance", std::isfinite(f.result.min_distance) ? nlohmann::json(f.result.min_distance)
                                                                             : nlohmann::json(nullptr)},
                        {"certificate", nlohmann::json::parse(certificate_json(*f.result.certificate))}};
    j["result"] = nlohmann::json::parse(result_json(sc, f.result));
    eqs.push_back(j);
  }
  nlohmann::json starts = nlohmann::json::array();
  for (const SearchStart& s : r.starts)
    starts.push_back({{"kind", s.kind},
                      {"description", s.description},
                      {"pruned", s.pruned},
                      {"status", s.solved ? nlohmann::json(to_string(s.status)) : nlohmann::json(nullptr)},
                      {"certified", s.certified},
                      {"merged", s.merged},
                      {"equilibrium", s.equilibrium >= 0 ? nlohmann::json(s.equilibrium + 1) : nlohmann::json(nullptr)},
                      {"inner_iterations", s.inner_iterations},
                      {"solve_time_ms", s.solve_time_ms},
                      {"time_ms", s.time_ms}});
  const nlohmann::json doc = {{"command", "equilibria"},    {"kind", "equilibria"},
                              {"scenario", sc.source},      {"name", g.name},
                              {"starts_asked", starts_asked}, {"solved", r.solved},
                              {"pruned", r.pruned},         {"wall_time_ms", r.wall_time_ms},
                              {"equilibria", eqs},          {"starts", starts}};
  return doc.dump(1);
}

}  // namespace gameplan
