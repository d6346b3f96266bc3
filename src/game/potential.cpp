#include "gameplan/game/potential.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "game_terms.hpp"

namespace gameplan {

std::string to_string(PotentialStructure s) {
  switch (s) {
    case PotentialStructure::Decoupled:
      return "no coupling costs: exact potential with unit weights (coupled only through shared "
             "constraints)";
    case PotentialStructure::Dyadic: return "Lemma 3 (dyadic interaction)";
    case PotentialStructure::TreatsOthersAlike: return "Lemma 4 (each agent treats all others alike)";
    case PotentialStructure::TreatedAlikeByOthers:
      return "Lemma 5 (each agent is treated alike by all others)";
    case PotentialStructure::AllCoefficientsEqual:
      return "Lemmas 4 and 5 (all coefficients equal: exact potential up to scale)";
    case PotentialStructure::GeneralWeighted:
      return "general weighted potential (coefficients consistent on every cycle)";
    case PotentialStructure::LinearQuadratic: return "LQ potential (Lemma 1 on the cost matrices)";
    case PotentialStructure::NotPotential: return "not a WCPDG";
  }
  return "unknown";
}

namespace {

std::string num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

// Sum of all joint-state cost matrices of one agent (stage or terminal).
Mat joint_matrix(const Game& g, int agent, bool terminal) {
  const int nx = g.joint_state_dim();
  Mat Q = Mat::Zero(nx, nx);
  for (const auto& jc : g.joint_costs)
    if (jc.agent == agent) Q += terminal ? jc.Q_terminal : jc.Q;
  return Q;
}

struct BlockRatio {
  enum { None, Ratio, Inconsistent } kind = None;
  double ratio = 1.0;
  std::string reason;
};

// Lemma 1 for LQ costs: agent i's block Q^i[i,j] must equal (w^i / w^j) Q^j[i,j]. A block
// counts as zero relative to the size of the agent's whole cost matrix (`scale_a`, `scale_b`),
// never to an absolute floor: the same game with its costs times 1e-12 is the same game.
BlockRatio block_ratio(const Mat& a, const Mat& b, double scale_a, double scale_b) {
  const double na = a.norm(), nb = b.norm();
  const double tiny_a = 1e-12 * scale_a, tiny_b = 1e-12 * scale_b;
  BlockRatio r;
  if (na <= tiny_a && nb <= tiny_b) return r;
  if (na <= tiny_a || nb <= tiny_b) {
    r.kind = BlockRatio::Inconsistent;
    r.reason = na <= tiny_a ? "is zero in the first agent's cost but not in the second's"
                            : "is zero in the second agent's cost but not in the first's";
    return r;
  }
  const double rho = (a.array() * b.array()).sum() / (nb * nb);
  if (!(rho > 0) || (a - rho * b).norm() > 1e-9 * na) {
    r.kind = BlockRatio::Inconsistent;
    r.reason = "is not a positive multiple of the other agent's block";
    return r;
  }
  r.kind = BlockRatio::Ratio;
  r.ratio = rho;
  return r;
}

bool all_equal(const std::vector<double>& v, double tol) {
  for (double x : v)
    if (std::abs(x - v.front()) > tol * std::abs(v.front())) return false;
  return true;
}

}  // namespace

namespace {

// One ratio requirement w^i / w^j over a run of consecutive steps [first, last] where it is the
// same number: a horizon of T steps with one schedule change gives two edges, not T + 1.
struct StepEdges {
  std::vector<RatioEdge> edges;
  void add(int i, int j, double num, double den, const std::string& source, int k, double tol) {
    for (auto it = edges.rbegin(); it != edges.rend(); ++it) {
      if (it->i != i || it->j != j || it->source != source) continue;
      if (it->last_step == k - 1 &&
          std::abs(std::log(num / den) - std::log(it->ratio())) <= tol) {
        it->last_step = k;
        return;
      }
      break;
    }
    edges.push_back(RatioEdge{i, j, num, den, source, k, k});
  }
};

std::string steps_text(const RatioEdge& e, int T) {
  if (e.first_step < 0) return "";
  if (e.first_step == 0 && e.last_step == T) return " (all steps)";
  if (e.first_step == e.last_step) return " (step " + std::to_string(e.first_step) + ")";
  return " (steps " + std::to_string(e.first_step) + "-" + std::to_string(e.last_step) + ")";
}

// The product of a cycle's ratios, as a number a reader can tell from 1.
std::string product_text(double p) {
  std::ostringstream os;
  if (std::abs(p - 1.0) < 1e-3) {
    os.precision(3);
    os << "1 " << (p >= 1 ? "+ " : "- ") << std::scientific << std::abs(p - 1.0);
  } else {
    os.precision(6);
    os << p;
  }
  return os.str();
}

}  // namespace

PotentialAnalysis analyze_potential(const Game& g, double tol) {
  g.validate();
  const int N = g.num_agents(), T = g.horizon;
  const auto off = g.state_offsets();
  PotentialAnalysis out;
  out.weights = Vec::Ones(N);
  const bool has_joint = !g.joint_costs.empty();
  std::vector<Mat> Qs, Qf;
  for (int i = 0; i < N && has_joint; ++i) {
    Qs.push_back(joint_matrix(g, i, false));
    Qf.push_back(joint_matrix(g, i, true));
  }
  auto dim = [&](int i) { return g.agents[static_cast<size_t>(i)].dynamics->state_dim(); };
  auto name = [&](int i) { return g.agents[static_cast<size_t>(i)].name; };
  auto not_potential = [&](std::string diagnosis, int step) {
    out.diagnosis = std::move(diagnosis);
    out.conflict_step = step;
    out.structure = PotentialStructure::NotPotential;
    return out;
  };

  // Every ratio requirement of every step goes into one graph: Theorem 1 needs one weight per
  // agent for the whole horizon (DESIGN.md sec. 2), so a ratio that differs between steps is a
  // conflict like an inconsistent cycle.
  StepEdges all;
  bool coupled = false;
  for (const auto& in : g.interactions)
    for (int k = 0; k <= T; ++k) {
      const double cij = in.c_ij[static_cast<size_t>(k)], cji = in.c_ji[static_cast<size_t>(k)];
      if (cij == 0.0 && cji == 0.0) continue;
      if (cij == 0.0 || cji == 0.0) {
        const int carer = cij == 0.0 ? in.j : in.i, other = cij == 0.0 ? in.i : in.j;
        return not_potential(
            "not a WCPDG (time step " + std::to_string(k) + "): c[" + name(carer) + "][" +
                name(other) + "] = " + num(std::max(cij, cji)) + " but c[" + name(other) + "][" +
                name(carer) + "] = 0: " + name(other) +
                "'s cost lacks the pair term that " + name(carer) +
                "'s contains, so no positive weight ratio w^" + name(carer) + "/w^" +
                name(other) + " = c[" + name(carer) + "][" + name(other) + "] / c[" + name(other) +
                "][" + name(carer) + "] exists (Lemma 1).\nGive both coefficients of the pair "
                "positive values, or solve the game with a direct game solver.",
            k);
      }
      coupled = true;
      all.add(in.i, in.j, cij, cji, "proximity", k, tol);
    }
  if (has_joint) {
    for (int phase = 0; phase < 2; ++phase) {  // stages 0..T-1, then the terminal step T
      const bool terminal = phase == 1;
      const std::vector<Mat>& Q = terminal ? Qf : Qs;
      for (int i = 0; i < N; ++i)
        for (int j = i + 1; j < N; ++j) {
          const Mat a = Q[static_cast<size_t>(i)].block(off[static_cast<size_t>(i)], off[static_cast<size_t>(j)], dim(i), dim(j));
          const Mat b = Q[static_cast<size_t>(j)].block(off[static_cast<size_t>(i)], off[static_cast<size_t>(j)], dim(i), dim(j));
          const BlockRatio br = block_ratio(a, b, Q[static_cast<size_t>(i)].norm(), Q[static_cast<size_t>(j)].norm());
          const std::string which = std::string(terminal ? "terminal " : "") + "cross block (" +
                                    name(i) + " rows, " + name(j) + " columns)";
          if (br.kind == BlockRatio::Inconsistent) {
            std::ostringstream os;
            const Eigen::IOFormat f(10, 0, ", ", "; ", "", "", "[", "]");
            os << "not a WCPDG: the " << which << " of the state cost " << br.reason
               << ", so no positive weights make the block-rows Q^i[i,:]/w^i one symmetric "
                  "matrix (Lemma 1).\n  in " << name(i) << "'s cost: " << a.format(f) << "\n  in "
               << name(j) << "'s cost: " << b.format(f)
               << "\nThe two blocks must be positive multiples of each other (w^" << name(i)
               << "/w^" << name(j) << ").";
            return not_potential(os.str(), terminal ? T : 0);
          }
          if (br.kind == BlockRatio::Ratio) {
            coupled = true;
            const std::string src = terminal ? "terminal state cost" : "state cost";
            if (terminal) {
              all.add(i, j, br.ratio, 1.0, src, T, tol);
            } else {
              all.edges.push_back(RatioEdge{i, j, br.ratio, 1.0, src, 0, T - 1});
            }
          }
        }
    }
  }

  const WeightSolution ws = solve_weight_ratios(N, all.edges, tol);
  if (!ws.consistent) {
    RatioConflict c = *ws.conflict;
    if (c.product < 1.0) {  // walk the cycle the other way so the product reads >= 1
      std::reverse(c.cycle.begin(), c.cycle.end());
      std::reverse(c.edges.begin(), c.edges.end());
      for (auto& e : c.edges) {
        std::swap(e.i, e.j);
        std::swap(e.numerator, e.denominator);
      }
      c.product = 1.0 / c.product;
    }
    // Edges of different steps on one cycle: each step may be consistent on its own, but the
    // weights would have to change over time.
    bool across_steps = false;
    for (const auto& e : c.edges)
      across_steps = across_steps || e.first_step != c.edges.front().first_step ||
                     e.last_step != c.edges.front().last_step;
    std::ostringstream os;
    os << "not a WCPDG: around the cycle ";
    for (size_t s = 0; s < c.cycle.size(); ++s) os << (s ? " -> " : "") << name(c.cycle[s]);
    os << " the ratios w^i/w^j required by Lemma 1 multiply to " << product_text(c.product)
       << " instead of 1:";
    for (const auto& e : c.edges) {
      os << "\n  " << name(e.i) << " -> " << name(e.j) << ": ";
      if (e.source == "proximity")
        os << "c[" << name(e.i) << "][" << name(e.j) << "] / c[" << name(e.j) << "][" << name(e.i)
           << "] = " << num(e.numerator) << " / " << num(e.denominator);
      else
        os << e.source << " block ratio Q^" << name(e.i) << " / Q^" << name(e.j) << " = "
           << num(e.ratio());
      os << steps_text(e, T);
    }
    if (across_steps)
      os << "\nThe ratios differ between time steps: the weights would have to change over time, "
            "and a potential with time-varying weights does not give an equilibrium (the proof of "
            "Theorem 1 needs one weight per agent for the whole horizon). Keep every ratio "
            "c^ij/c^ji the same at all steps (scaling a pair's two coefficients together is "
            "fine), or solve the game with a direct game solver.";
    else
      os << "\nChange one of these coefficients so that the product is 1, or make every agent "
            "treat all others alike (Lemma 4) or be treated alike by all others (Lemma 5).";
    out.conflict = c;
    return not_potential(os.str(), c.edges.front().first_step);
  }
  out.weights = ws.weights;
  out.is_potential = true;

  // Name the structure after the paper's lemmas.
  if (!coupled) {
    out.structure = PotentialStructure::Decoupled;
  } else if (has_joint) {
    out.structure = PotentialStructure::LinearQuadratic;
  } else if (N == 2) {
    out.structure = PotentialStructure::Dyadic;
  } else {
    bool lemma4 = true, lemma5 = true;
    for (int k = 0; k <= T; ++k) {
      std::map<int, std::vector<double>> by_row, by_col;  // c^ij grouped by i and by j
      for (const auto& in : g.interactions) {
        if (in.c_ij[static_cast<size_t>(k)] == 0.0) continue;  // the pair does not interact at k
        by_row[in.i].push_back(in.c_ij[static_cast<size_t>(k)]);
        by_row[in.j].push_back(in.c_ji[static_cast<size_t>(k)]);
        by_col[in.j].push_back(in.c_ij[static_cast<size_t>(k)]);
        by_col[in.i].push_back(in.c_ji[static_cast<size_t>(k)]);
      }
      for (auto& [a, v] : by_row) lemma4 = lemma4 && all_equal(v, tol);
      for (auto& [a, v] : by_col) lemma5 = lemma5 && all_equal(v, tol);
    }
    out.structure = lemma4 && lemma5 ? PotentialStructure::AllCoefficientsEqual
                    : lemma4         ? PotentialStructure::TreatsOthersAlike
                    : lemma5         ? PotentialStructure::TreatedAlikeByOthers
                                     : PotentialStructure::GeneralWeighted;
  }
  return out;
}

Ocp make_potential_ocp(const Game& g, const PotentialAnalysis& pa) {
  if (!pa.is_potential)
    throw std::logic_error("make_potential_ocp: the game is not a WCPDG: " + pa.diagnosis);
  const int N = g.num_agents(), T = g.horizon;
  Ocp ocp(T, g.dt);
  for (const auto& a : g.agents) ocp.add_free_block(a.dynamics);
  ocp.set_initial_state(g.joint_initial_state());
  const AgentLayout layout = detail::all_free_layout(g);
  auto inverse_weight = [&](int i) {
    return TimeScale(static_cast<size_t>(T + 1), 1.0 / pa.weights(i));
  };
  for (int i = 0; i < N; ++i) detail::add_own_cost(g, layout, i, inverse_weight(i), ocp);
  for (const auto& in : g.interactions) {
    TimeScale s(static_cast<size_t>(T + 1));
    for (int k = 0; k <= T; ++k)
      s[static_cast<size_t>(k)] = in.c_ij[static_cast<size_t>(k)] / pa.weights(in.i);
    detail::add_proximity(g, layout, in, std::move(s), ocp);
  }
  if (!g.joint_costs.empty()) {
    // The potential's Q has agent i's block-rows of Q^i divided by w^i; it is symmetric by the
    // analysis, so the diagonal blocks and the (i < j) cross blocks with their mirror suffice.
    const auto off = g.state_offsets();
    for (int i = 0; i < N; ++i) {
      const Mat Qi = joint_matrix(g, i, false), Qfi = joint_matrix(g, i, true);
      const auto si = detail::state_indices(g, layout, i);
      const int ni = static_cast<int>(si.size()), oi = off[static_cast<size_t>(i)];
      QuadraticCostSpec diag;
      diag.state_indices = si;
      diag.Q = Qi.block(oi, oi, ni, ni);
      diag.Q_terminal = Qfi.block(oi, oi, ni, ni);
      diag.scale = inverse_weight(i);
      diag.label = "potential state block " + g.agents[static_cast<size_t>(i)].name;
      if (diag.Q.norm() + diag.Q_terminal.norm() > 0)
        ocp.add_cost(std::make_shared<QuadraticCost>(std::move(diag)));
      for (int j = i + 1; j < N; ++j) {
        const auto sj = detail::state_indices(g, layout, j);
        const int nj = static_cast<int>(sj.size()), oj = off[static_cast<size_t>(j)];
        auto mirror = [&](const Mat& M) {
          Mat S = Mat::Zero(ni + nj, ni + nj);
          S.topRightCorner(ni, nj) = M;
          S.bottomLeftCorner(nj, ni) = M.transpose();
          return S;
        };
        const Mat M = Qi.block(oi, oj, ni, nj), Mf = Qfi.block(oi, oj, ni, nj);
        if (M.norm() + Mf.norm() == 0) continue;
        QuadraticCostSpec cross;
        cross.state_indices = si;
        cross.state_indices.insert(cross.state_indices.end(), sj.begin(), sj.end());
        cross.Q = mirror(M);
        cross.Q_terminal = mirror(Mf);
        cross.scale = inverse_weight(i);
        cross.label = "potential cross block " + g.agents[static_cast<size_t>(i)].name + "-" +
                      g.agents[static_cast<size_t>(j)].name;
        ocp.add_cost(std::make_shared<QuadraticCost>(std::move(cross)));
      }
    }
  }
  add_shared_constraints(g, layout, -1, ocp);
  return ocp;
}

}  // namespace gameplan
