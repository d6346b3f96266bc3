#include "restart.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "gameplan/game/decompose.hpp"

namespace gameplan::detail {

int reseed_gainers(const Game& game, const Ocp* ocp, const Certificate& c, Trajectory& t) {
  std::vector<const AgentCertificate*> gainers;
  for (const auto& ac : c.agents)
    if (ac.best_response_controls.size()) gainers.push_back(&ac);
  if (gainers.empty()) return 0;
  // Largest gain first; a NaN gain last (it is a start, not a measured gain).
  std::stable_sort(gainers.begin(), gainers.end(), [](const AgentCertificate* a, const AgentCertificate* b) {
    return a->relative_improvement > b->relative_improvement ||
           (!std::isnan(a->relative_improvement) && std::isnan(b->relative_improvement));
  });
  std::vector<int> index;
  for (const AgentCertificate* g : gainers) {
    int found = -1;
    for (int i = 0; i < game.num_agents() && found < 0; ++i)
      if (game.agents[static_cast<size_t>(i)].name == g->agent) found = i;
    if (found < 0) throw std::logic_error("restart: the certificate names an agent the game lacks: " + g->agent);
    index.push_back(found);
  }
  const auto uoff = game.control_offsets();
  auto put = [&](size_t n, Mat& U) {
    U.middleRows(uoff[static_cast<size_t>(index[n])], gainers[n]->best_response_controls.rows()) =
        gainers[n]->best_response_controls;
  };
  if (!ocp || gainers.size() == 1 || t.X.cols() != t.U.cols() + 1) {
    put(0, t.U);
    return 1;
  }
  Trajectory changed = t;
  for (size_t n = 0; n < gainers.size(); ++n)
    if (gainers[n]->relative_improvement > 0) put(n, changed.U);
  ocp->rollout(changed.U, changed.X);
  std::vector<std::vector<int>> singles;
  for (int i = 0; i < game.num_agents(); ++i) singles.push_back({i});
  auto near = cross_group_contacts(game, singles, t);
  const auto after = cross_group_contacts(game, singles, changed);
  near.insert(near.end(), after.begin(), after.end());
  std::vector<int> chosen;
  for (size_t n = 0; n < gainers.size(); ++n) {
    if (n > 0 && !(gainers[n]->relative_improvement > 0)) break;
    const int i = index[n];
    const bool clear = std::none_of(chosen.begin(), chosen.end(), [&](int j) {
      return std::find(near.begin(), near.end(), std::make_pair(std::min(i, j), std::max(i, j))) != near.end();
    });
    if (!clear) continue;
    chosen.push_back(i);
    put(n, t.U);
  }
  return static_cast<int>(chosen.size());
}

}  // namespace gameplan::detail
