// libFuzzer target: any bytes as a result file for examples/three_unicycles.yaml (the scene of
// `gameplan verify`). Reading must either succeed or throw ScenarioError; a trajectory that
// reads goes through the Nash certificate, which must not crash or certify non-finite input.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "gameplan/io/result.hpp"
#include "gameplan/io/scenario.hpp"
#include "gameplan/verify/certificate.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace gameplan;
  static const Scenario sc = load_scenario(GAMEPLAN_FUZZ_SCENARIO);
  const std::string text(reinterpret_cast<const char*>(data), size);
  Trajectory t;
  try {
    t = read_result_trajectory(text, "fuzz.json", sc.game);
  } catch (const ScenarioError&) {
    return 0;
  }
  CertificateOptions o;
  o.perturbed_starts = 0;
  o.solo_start = false;
  o.solver.max_outer_iterations = 2;
  o.solver.inner.max_iterations = 10;
  const Certificate c = certify(sc.game, t, o);
  if (c.certified && (!t.X.allFinite() || !t.U.allFinite())) std::abort();  // must never happen
  return 0;
}
