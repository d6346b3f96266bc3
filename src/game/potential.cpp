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
  os.precision(6);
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

// Lemma 1 for LQ costs: agent i's block Q^i[i,j] must equal (w^i / w^j) Q^j[i,j].
BlockRatio block_ratio(const Mat& a, const Mat& b) {
  const double na = a.norm(), nb = b.norm();
  const double tiny = 1e-12 * (1.0 + std::max(na, nb));
  BlockRatio r;
  if (na <= tiny && nb <= tiny) return r;
  if (na <= tiny || nb <= tiny) {
    r.kind = BlockRatio::Inconsistent;
    r.reason = na <= tiny ? "is zero in the first agent's cost but not in the second's"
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

PotentialAnalysis analyze_potential(const Game& g, double tol) {
  g.validate();
  const int N = g.num_agents(), T = g.horizon;
  const auto off = g.state_offsets();
  PotentialAnalysis out;
  out.weights = Mat::Ones(N, T + 1);
  const bool has_joint = !g.joint_costs.empty();
  std::vector<Mat> Qs, Qf;
  for (int i = 0; i < N && has_joint; ++i) {
    Qs.push_back(joint_matrix(g, i, false));
    Qf.push_back(joint_matrix(g, i, true));
  }
  auto dim = [&](int i) { return g.agents[static_cast<size_t>(i)].dynamics->state_dim(); };
  auto name = [&](int i) { return g.agents[static_cast<size_t>(i)].name; };
  bool coupled = !g.interactions.empty();

  for (int k = 0; k <= T; ++k) {
    std::vector<RatioEdge> edges;
    for (const auto& in : g.interactions) {
      RatioEdge e{in.i, in.j, in.c_ij[static_cast<size_t>(k)], in.c_ji[static_cast<size_t>(k)],
                  "proximity"};
      edges.push_back(e);
    }
    if (has_joint) {
      const std::vector<Mat>& Q = k == T ? Qf : Qs;
      for (int i = 0; i < N; ++i)
        for (int j = i + 1; j < N; ++j) {
          const Mat a = Q[static_cast<size_t>(i)].block(off[static_cast<size_t>(i)], off[static_cast<size_t>(j)], dim(i), dim(j));
          const Mat b = Q[static_cast<size_t>(j)].block(off[static_cast<size_t>(i)], off[static_cast<size_t>(j)], dim(i), dim(j));
          const BlockRatio br = block_ratio(a, b);
          const std::string which = std::string(k == T ? "terminal " : "") + "cross block (" +
                                    name(i) + " rows, " + name(j) + " columns)";
          if (br.kind == BlockRatio::Inconsistent) {
            std::ostringstream os;
            const Eigen::IOFormat f(6, 0, ", ", "; ", "", "", "[", "]");
            os << "not a WCPDG: the " << which << " of the state cost " << br.reason
               << ", so no positive weights make the block-rows Q^i[i,:]/w^i one symmetric "
                  "matrix (Lemma 1).\n  in " << name(i) << "'s cost: " << a.format(f) << "\n  in "
               << name(j) << "'s cost: " << b.format(f)
               << "\nThe two blocks must be positive multiples of each other (w^" << name(i)
               << "/w^" << name(j) << ").";
            out.diagnosis = os.str();
            out.conflict_step = k;
            out.structure = PotentialStructure::NotPotential;
            return out;
          }
          if (br.kind == BlockRatio::Ratio) {
            coupled = true;
            edges.push_back(RatioEdge{i, j, br.ratio, 1.0, std::string(k == T ? "terminal " : "") + "state cost"});
          }
        }
    }
    const WeightSolution ws = solve_weight_ratios(N, edges, tol);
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
      std::ostringstream os;
      os << "not a WCPDG";
      if (T > 0) os << " (time step " << k << ")";
      os << ": around the cycle ";
      for (size_t s = 0; s < c.cycle.size(); ++s) os << (s ? " -> " : "") << name(c.cycle[s]);
      os << " the ratios w^i/w^j required by Lemma 1 multiply to " << num(c.product)
         << " instead of 1:";
      for (const auto& e : c.edges) {
        os << "\n  " << name(e.i) << " -> " << name(e.j) << ": ";
        if (e.source == "proximity")
          os << "c[" << name(e.i) << "][" << name(e.j) << "] / c[" << name(e.j) << "][" << name(e.i)
             << "] = " << num(e.numerator) << " / " << num(e.denominator);
        else
          os << e.source << " block ratio Q^" << name(e.i) << " / Q^" << name(e.j) << " = "
             << num(e.ratio());
      }
      os << "\nChange one of these coefficients so that the product is 1, or make every agent "
            "treat all others alike (Lemma 4) or be treated alike by all others (Lemma 5).";
      out.diagnosis = os.str();
      out.conflict_step = k;
      out.conflict = c;
      out.structure = PotentialStructure::NotPotential;
      return out;
    }
    out.weights.col(k) = ws.weights;
  }
  out.is_potential = true;
  for (int k = 1; k <= T; ++k)
    if ((out.weights.col(k) - out.weights.col(0)).cwiseAbs().maxCoeff() > 1e-12 * out.weights.col(0).cwiseAbs().maxCoeff())
      out.weights_time_invariant = false;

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
    TimeScale s(static_cast<size_t>(T + 1));
    for (int k = 0; k <= T; ++k) s[static_cast<size_t>(k)] = 1.0 / pa.weights(i, k);
    return s;
  };
  for (int i = 0; i < N; ++i) detail::add_own_cost(g, layout, i, inverse_weight(i), ocp);
  for (const auto& in : g.interactions) {
    TimeScale s(static_cast<size_t>(T + 1));
    for (int k = 0; k <= T; ++k)
      s[static_cast<size_t>(k)] = in.c_ij[static_cast<size_t>(k)] / pa.weights(in.i, k);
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
