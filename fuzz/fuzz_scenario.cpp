// libFuzzer target: any bytes as a scenario file. Loading must either succeed or throw
// ScenarioError; a loaded game goes through the analysis, the potential construction and a
// short solve, which must not crash whatever the numbers.
#include <cstddef>
#include <cstdint>
#include <string>

#include "gameplan/game/potential.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/solvers/altro.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace gameplan;
  const std::string text(reinterpret_cast<const char*>(data), size);
  Scenario sc;
  try {
    sc = parse_scenario(text, "fuzz.yaml");
  } catch (const ScenarioError&) {
    return 0;  // rejected with a message: fine
  }
  const Game& g = sc.game;
  const PotentialAnalysis pa = analyze_potential(g);
  if (!pa.is_potential) return 0;
  // Keep each input quick: small problems only.
  if (static_cast<long>(g.horizon) * (g.joint_state_dim() + g.joint_control_dim()) > 4000) return 0;
  const Ocp ocp = make_potential_ocp(g, pa);
  AltroOptions o;
  o.max_outer_iterations = 3;
  o.inner.max_iterations = 20;
  AltroSolver solver(ocp, o);
  Trajectory t;
  t.U = Mat::Zero(ocp.control_dim(), ocp.horizon());
  solver.solve(t);
  return 0;
}
