// Builds a two-robot game in code, finds its equilibrium and checks the certificate.
#include <cstdio>
#include <gameplan/equilibrium.hpp>

int main() {
  using namespace gameplan;
  Game game;
  game.name = "two robots swapping places";
  game.horizon = 40;
  game.dt = 0.1;
  const double start[2][2] = {{0.0, 0.0}, {3.0, 0.05}};
  for (int i = 0; i < 2; ++i) {
    Agent a;
    a.name = i == 0 ? "robot" : "human";
    a.dynamics = std::make_shared<SingleIntegratorDynamics>(2, game.dt, 2);
    a.initial_state = Vec(2);
    a.initial_state << start[i][0], start[i][1];
    a.cost.reference = Vec(2);
    a.cost.reference << start[1 - i][0], start[1 - i][1];
    a.cost.Q = 0.1 * Mat::Identity(2, 2);
    a.cost.Q_terminal = 50.0 * Mat::Identity(2, 2);
    a.cost.R = Mat::Identity(2, 2);
    game.agents.push_back(a);
  }
  Interaction near;  // the robot is ten times more cautious than the human (Lemma 3)
  near.i = 0;
  near.j = 1;
  near.d_m = 1.0;
  near.c_ij.assign(game.horizon + 1, 10.0);
  near.c_ji.assign(game.horizon + 1, 1.0);
  game.interactions.push_back(near);

  const EquilibriumResult r = solve_equilibrium(game);
  std::printf("%s: %s, %s in %.2f ms, certified: %s\n", game.name.c_str(),
              to_string(r.analysis.structure).c_str(), to_string(r.status).c_str(), r.solve_time_ms,
              r.certificate && r.certificate->certified ? "yes" : "no");
  return r.ok() ? 0 : 1;
}
