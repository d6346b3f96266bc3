#include "gameplan/game/lemma1.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <sstream>

namespace gameplan {

namespace {

// Gradient of f(k, x, u) with respect to agent block b (its state then its control entries).
Vec own_gradient(const StageFunction& f, const Lemma1Sample& s, const AgentBlock& b, double h) {
  Vec g(b.state_dim + b.control_dim);
  Vec x = s.x, u = s.u;
  // Central difference in entry i of v (x or u), restoring it afterwards.
  auto partial = [&](Vec& v, int i) {
    const double v0 = v(i), step = h * (1.0 + std::abs(v0));
    v(i) = v0 + step;
    const double fp = f(s.k, x, u);
    v(i) = v0 - step;
    const double fm = f(s.k, x, u);
    v(i) = v0;
    return (fp - fm) / (2 * step);
  };
  for (int r = 0; r < b.state_dim; ++r) g(r) = partial(x, b.state_offset + r);
  for (int r = 0; r < b.control_dim; ++r) g(b.state_dim + r) = partial(u, b.control_offset + r);
  return g;
}

}  // namespace

Lemma1Check check_lemma1(const std::vector<StageFunction>& agent_costs,
                         const StageFunction& potential, const std::vector<AgentBlock>& blocks,
                         const std::vector<Lemma1Sample>& samples, double tol, double h) {
  Lemma1Check out;
  const int N = static_cast<int>(agent_costs.size());
  out.multipliers = Mat::Constant(N, static_cast<int>(samples.size()),
                                  std::numeric_limits<double>::quiet_NaN());
  auto fail = [&](const std::string& m) {
    if (out.holds) out.message = m;
    out.holds = false;
  };
  for (int i = 0; i < N; ++i) {
    for (size_t s = 0; s < samples.size(); ++s) {
      const Vec gi = own_gradient(agent_costs[static_cast<size_t>(i)], samples[s], blocks[static_cast<size_t>(i)], h);
      const Vec gp = own_gradient(potential, samples[s], blocks[static_cast<size_t>(i)], h);
      const double scale = std::max(gi.norm(), gp.norm());
      if (scale < 1e-8) continue;  // no information at this sample
      const double w = gp.squaredNorm() > 0 ? gi.dot(gp) / gp.squaredNorm() : 0.0;
      const double residual = (gi - w * gp).norm() / scale;
      out.max_residual = std::max(out.max_residual, residual);
      out.multipliers(i, static_cast<int>(s)) = w;
      std::ostringstream where;
      where << "agent " << i << ", sample " << s << " (k = " << samples[s].k << ")";
      if (!(w > 0)) fail(where.str() + ": the best multiplier " + std::to_string(w) + " is not positive");
      else if (residual > tol)
        fail(where.str() + ": the agent's gradient is not parallel to the potential's (residual " +
             std::to_string(residual) + ")");
    }
    // One multiplier per agent for every step: Theorem 1 needs constant weights.
    for (size_t s = 0; s < samples.size(); ++s)
      for (size_t t = s + 1; t < samples.size(); ++t) {
        const double a = out.multipliers(i, static_cast<int>(s)), b = out.multipliers(i, static_cast<int>(t));
        if (std::isnan(a) || std::isnan(b)) continue;
        if (std::abs(a - b) > tol * std::max(std::abs(a), std::abs(b)))
          fail("agent " + std::to_string(i) + ": multipliers differ between samples " +
               std::to_string(s) + " and " + std::to_string(t) + " (steps " + std::to_string(samples[s].k) + " and " +
               std::to_string(samples[t].k) + ": " +
               std::to_string(a) + " vs " + std::to_string(b) + ")");
      }
  }
  return out;
}

Lemma1Check check_lemma1(const Game& game, const PotentialAnalysis& analysis, int count,
                         unsigned seed, double tol) {
  const Ocp potential = make_potential_ocp(game, analysis);
  std::vector<Ocp> agent_ocps;
  for (int i = 0; i < game.num_agents(); ++i) agent_ocps.push_back(make_agent_cost_ocp(game, i));
  const int T = game.horizon;
  auto as_function = [T](const Ocp& ocp) -> StageFunction {
    return [&ocp, T](int k, const Vec& x, const Vec& u) {
      return k == T ? ocp.terminal_cost(x) : ocp.stage_cost(k, x, u);
    };
  };
  std::vector<StageFunction> fs;
  for (const auto& o : agent_ocps) fs.push_back(as_function(o));
  std::vector<AgentBlock> blocks;
  const auto xo = game.state_offsets(), uo = game.control_offsets();
  for (int i = 0; i < game.num_agents(); ++i) {
    const auto& d = *game.agents[static_cast<size_t>(i)].dynamics;
    blocks.push_back({xo[static_cast<size_t>(i)], d.state_dim(), uo[static_cast<size_t>(i)], d.control_dim()});
  }
  // Samples spread so that proximity terms are active at some of them.
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_int_distribution<int> pick_k(0, T);
  std::vector<Lemma1Sample> samples;
  const Vec x0 = game.joint_initial_state();
  double spread = 1.0;
  for (const auto& in : game.interactions) spread = std::max(spread, in.d_m);
  for (int s = 0; s < count; ++s) {
    Lemma1Sample smp;
    smp.k = pick_k(rng);
    smp.x = x0;
    for (int r = 0; r < x0.size(); ++r) smp.x(r) = 0.5 * spread * n01(rng);
    smp.u = Vec(game.joint_control_dim());
    for (int r = 0; r < smp.u.size(); ++r) smp.u(r) = n01(rng);
    samples.push_back(std::move(smp));
  }
  Lemma1Check out = check_lemma1(fs, as_function(potential), blocks, samples, tol);
  // The fitted multipliers must be the analysis' weights.
  for (int i = 0; i < game.num_agents() && out.holds; ++i)
    for (size_t s = 0; s < samples.size(); ++s) {
      const double w = out.multipliers(i, static_cast<int>(s));
      const double expected = analysis.weights(i);
      if (!std::isnan(w) && std::abs(w - expected) > tol * expected) {
        out.holds = false;
        out.message = "agent " + std::to_string(i) + ": fitted multiplier " + std::to_string(w) +
                      " differs from the weight " + std::to_string(expected);
        break;
      }
    }
  return out;
}

}  // namespace gameplan
