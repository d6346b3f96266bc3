// The sensitivities' JSON (gameplan solve --sensitivity).
#include <nlohmann/json.hpp>

#include "gameplan/fit/sensitivity.hpp"
#include "gameplan/io/result.hpp"

namespace gameplan {

namespace {

nlohmann::json rows_of(const Mat& M) {  // dims x steps -> one row per step
  nlohmann::json rows = nlohmann::json::array();
  for (int k = 0; k < M.cols(); ++k) {
    nlohmann::json row = nlohmann::json::array();
    for (int r = 0; r < M.rows(); ++r) row.push_back(M(r, k));
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace

std::string sensitivity_json(const Game& game, const EquilibriumSensitivity& s) {
  nlohmann::json per_path = nlohmann::json::object();
  for (int p = 0; p < s.num_parameters(); ++p) {
    const TrajectoryDerivative d = s.derivative(p);
    const Trajectory joint{d.dX, d.dU};
    nlohmann::json agents = nlohmann::json::object();
    for (int i = 0; i < game.num_agents(); ++i) {
      const Trajectory t = agent_trajectory(game, joint, i);
      agents[game.agents[static_cast<size_t>(i)].name] = {{"states", rows_of(t.X)}, {"controls", rows_of(t.U)}};
    }
    per_path[s.names()[static_cast<size_t>(p)]] = std::move(agents);
  }
  nlohmann::json weak = nlohmann::json::array();
  for (const WeakRow& w : s.weakly_active())
    weak.push_back({{"constraint", w.constraint}, {"term", w.term}, {"step", w.step}, {"row", w.row},
                    {"slack", w.slack}, {"multiplier", w.multiplier}});
  const SensitivityStats& st = s.stats();
  nlohmann::json out = {{"sensitivities", per_path},
                        {"weakly_active", weak},
                        {"sensitivity_stats",
                         {{"unknowns", st.unknowns}, {"active_rows", st.active_rows},
                          {"kkt_residual", st.kkt_residual}, {"feasibility", st.feasibility},
                          {"build_ms", st.build_ms}, {"factor_ms", st.factor_ms},
                          {"linear_solve", st.linear_solve}}}};
  return out.dump();
}

}  // namespace gameplan
