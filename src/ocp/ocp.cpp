#include "gameplan/ocp/ocp.hpp"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <stdexcept>

#include "pair_culling.hpp"
#include "stage_blocks.hpp"

namespace gameplan {

namespace {
// Stamps tell a derivative buffer which problem's terms wrote it last; never 0 (unknown).
std::uint64_t new_stamp() {
  static std::atomic<std::uint64_t> next{1};
  return next.fetch_add(1, std::memory_order_relaxed);
}

void merge_sorted(std::vector<int>& into, const std::vector<int>& more) {
  into.insert(into.end(), more.begin(), more.end());
  std::sort(into.begin(), into.end());
  into.erase(std::unique(into.begin(), into.end()), into.end());
}
}  // namespace

struct Ocp::CullingCache {
  std::once_flag once;
  std::unique_ptr<detail::PairCulling> culling;
};

Ocp::Ocp(int horizon, double dt)
    : horizon_(horizon), dt_(dt), stamp_(new_stamp()), culling_(std::make_shared<CullingCache>()) {
  if (horizon < 1) throw std::invalid_argument("ocp: horizon must be >= 1");
}

void Ocp::terms_changed() { culling_ = std::make_shared<CullingCache>(); }

void Ocp::set_pair_culling(bool on) { culling_on_ = on; }

const detail::PairCulling* Ocp::pair_culling() const {
  if (!culling_on_) return nullptr;
  // Built once for the terms as they are now, also when several threads solve this problem.
  CullingCache& c = *culling_;
  std::call_once(c.once, [&] { c.culling = std::make_unique<detail::PairCulling>(*this); });
  return c.culling->enabled() ? c.culling.get() : nullptr;
}

namespace {
// The list of terms a culled evaluation visits, per thread (sized by the first evaluations).
std::vector<int>& culled_terms() {
  static thread_local std::vector<int> terms;
  return terms;
}
}  // namespace

void Ocp::add_written(const std::vector<int>& states, const std::vector<int>& controls, bool known) {
  stamp_ = new_stamp();
  if (!known) written_all_ = true;
  if (written_all_) return;
  merge_sorted(written_x_, states);
  merge_sorted(written_u_, controls);
}

void Ocp::add_cost(CostPtr cost) {
  std::vector<int> xs, us;
  const bool known = cost->support(xs, us);
  add_written(xs, us, known);
  costs_.push_back(std::move(cost));
  terms_changed();
}

void Ocp::add_constraint(ConstraintPtr c) {
  std::vector<int> xs, us;
  const bool known = c->support(xs, us);
  // A Newton method adds the constraint's curvature on these entries (AugmentedObjective).
  merge_sorted(xs, c->curvature_indices());
  merge_sorted(us, c->control_curvature_indices());
  add_written(xs, us, known);
  constraints_.push_back(std::move(c));
  terms_changed();
}

void Ocp::set_soft(size_t term, double price) {
  if (term >= constraints_.size())
    throw std::invalid_argument("ocp: no constraint term " + std::to_string(term));
  if (!(price >= 0) || !std::isfinite(price)) throw std::invalid_argument("ocp: a soft constraint's price must be >= 0");
  soft_price_.resize(constraints_.size(), 0.0);
  soft_price_[term] = price;
}

bool Ocp::has_soft_constraints() const {
  return std::any_of(soft_price_.begin(), soft_price_.end(), [](double p) { return p > 0; });
}

int Ocp::add_free_block(DynamicsPtr dynamics) {
  DynamicsBlock b;
  b.state_offset = nx_;
  b.control_offset = nu_;
  nx_ += dynamics->state_dim();
  nu_ += dynamics->control_dim();
  b.dynamics = std::move(dynamics);
  blocks_.push_back(std::move(b));
  x0_ = Vec::Zero(nx_);
  zero_u_ = Vec::Zero(nu_);
  terms_changed();
  return static_cast<int>(blocks_.size()) - 1;
}

int Ocp::add_fixed_block(DynamicsPtr dynamics, Mat controls) {
  if (controls.rows() != dynamics->control_dim() || controls.cols() != horizon_)
    throw std::invalid_argument("ocp: fixed controls must be m x T");
  DynamicsBlock b;
  b.state_offset = nx_;
  b.control_offset = -1;
  b.fixed_controls = std::move(controls);
  nx_ += dynamics->state_dim();
  b.dynamics = std::move(dynamics);
  blocks_.push_back(std::move(b));
  x0_ = Vec::Zero(nx_);
  zero_u_ = Vec::Zero(nu_);
  terms_changed();
  return static_cast<int>(blocks_.size()) - 1;
}

void Ocp::set_fixed_controls(int block, const Mat& controls) {
  if (block < 0 || block >= static_cast<int>(blocks_.size()) || blocks_[static_cast<size_t>(block)].control_offset >= 0)
    throw std::invalid_argument("ocp: set_fixed_controls needs a fixed block");
  DynamicsBlock& b = blocks_[static_cast<size_t>(block)];
  if (controls.rows() != b.dynamics->control_dim() || controls.cols() != horizon_)
    throw std::invalid_argument("ocp: fixed controls must be m x T");
  b.fixed_controls = controls;
}

std::vector<FreeBlock> Ocp::free_blocks() const {
  std::vector<FreeBlock> out;
  int xc = 0;
  for (size_t bi = 0; bi < blocks_.size(); ++bi) {
    const auto& b = blocks_[bi];
    if (b.control_offset < 0) continue;
    const int n = b.dynamics->state_dim();
    out.push_back({b.state_offset, xc, n, b.control_offset, b.dynamics->control_dim(), static_cast<int>(bi)});
    xc += n;
  }
  return out;
}

void Ocp::set_tracking_cost(int block, std::shared_ptr<QuadraticCost> cost) {
  if (block < 0 || block >= static_cast<int>(blocks_.size()))
    throw std::invalid_argument("set_tracking_cost: no block " + std::to_string(block));
  tracking_.resize(blocks_.size());
  tracking_[static_cast<size_t>(block)] = std::move(cost);
}

QuadraticCost* Ocp::tracking_cost(int block) const {
  return block >= 0 && block < static_cast<int>(tracking_.size())
             ? tracking_[static_cast<size_t>(block)].get()
             : nullptr;
}

void Ocp::set_initial_state(Vec x0) {
  if (x0.size() != nx_) throw std::invalid_argument("ocp: initial state has the wrong size");
  x0_ = std::move(x0);
  for (auto& b : blocks_) {
    if (b.control_offset >= 0) continue;
    const int n = b.dynamics->state_dim();
    b.fixed_states.resize(n, horizon_ + 1);
    b.fixed_states.col(0) = x0_.segment(b.state_offset, n);
    for (int k = 0; k < horizon_; ++k)
      b.dynamics->step(b.fixed_states.col(k), b.fixed_controls.col(k), b.fixed_states.col(k + 1));
  }
}

void Ocp::step(int k, const CVecRef& x, const CVecRef& u, VecRef x_next) const {
  step_free(k, x, u, x_next);
  for (const auto& b : blocks_) {
    if (b.control_offset >= 0) continue;
    const int n = b.dynamics->state_dim();
    if (b.fixed_states.cols() == horizon_ + 1 && x.segment(b.state_offset, n) == b.fixed_states.col(k))
      x_next.segment(b.state_offset, n) = b.fixed_states.col(k + 1);
    else
      b.dynamics->step(x.segment(b.state_offset, n), b.fixed_controls.col(k),
                       x_next.segment(b.state_offset, n));
  }
}

void Ocp::step_free(int, const CVecRef& x, const CVecRef& u, VecRef x_next) const {
  for (const auto& b : blocks_) {
    if (b.control_offset < 0) continue;
    const int n = b.dynamics->state_dim(), m = b.dynamics->control_dim();
    b.dynamics->step(x.segment(b.state_offset, n), u.segment(b.control_offset, m),
                     x_next.segment(b.state_offset, n));
  }
}

void Ocp::linearize(int k, const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const {
  A.setZero();
  B.setZero();
  linearize_blocks(k, x, u, A, B);
}

void Ocp::linearize_blocks(int k, const CVecRef& x, const CVecRef& u, MatRef A, MatRef B) const {
  for (const auto& b : blocks_) {
    const int n = b.dynamics->state_dim(), m = b.dynamics->control_dim();
    const int so = b.state_offset;
    if (b.control_offset >= 0) {
      b.dynamics->linearize(x.segment(so, n), u.segment(b.control_offset, m), A.block(so, so, n, n),
                            B.block(so, b.control_offset, n, m));
    } else {
      // The fixed block's B is not a column of this problem: it is computed into scratch on
      // the stack (no allocation inside solver iterations) and dropped.
      constexpr int kScratch = 1024;
      double scratch[kScratch];
      if (n * m <= kScratch) {
        Eigen::Map<Mat> B_unused(scratch, n, m);
        b.dynamics->linearize(x.segment(so, n), b.fixed_controls.col(k), A.block(so, so, n, n),
                              B_unused);
      } else {
        Mat B_unused(n, m);
        b.dynamics->linearize(x.segment(so, n), b.fixed_controls.col(k), A.block(so, so, n, n),
                              B_unused);
      }
    }
  }
}

void Ocp::rollout(const Mat& U, Mat& X) const {
  X.resize(nx_, horizon_ + 1);
  X.col(0) = x0_;
  for (int k = 0; k < horizon_; ++k) step(k, X.col(k), U.col(k), X.col(k + 1));
}

namespace {
// The sum of the problem's cost terms at one stage, in their order: the culled list's, or all.
double sum_of_costs(const Ocp& ocp, int k, bool terminal, const CVecRef& x, const CVecRef& u) {
  double v = 0.0;
  std::vector<int>& terms = culled_terms();
  const detail::PairCulling* pc = ocp.pair_culling();
  if (pc && pc->costs_at(x, terms)) {
    for (int t : terms) v += ocp.costs()[static_cast<size_t>(t)]->value(k, terminal, x, u);
    return v;
  }
  for (const auto& c : ocp.costs()) v += c->value(k, terminal, x, u);
  return v;
}
}  // namespace

double Ocp::stage_cost(int k, const CVecRef& x, const CVecRef& u) const { return sum_of_costs(*this, k, false, x, u); }

double Ocp::terminal_cost(const CVecRef& x) const { return sum_of_costs(*this, horizon_, true, x, zero_u_); }

void Ocp::cost_derivatives(int k, const CVecRef& x, const CVecRef& u, HessianMode mode,
                           StageDerivatives& d) const {
  // Zeroing the written entries one by one pays when they are under a third of lxx's (memset
  // clears a buffer ~8 entries per cycle): a best response's terms touch one agent and its
  // partners' positions (circle swap N = 32: 66 of 128 states, 26 % of lxx); a potential's
  // touch every agent's.
  const size_t nw = written_x_.size(), nx = static_cast<size_t>(nx_);
  const bool sparse = !written_all_ && 3 * nw * nw <= nx * nx;
  const detail::PairCulling* pc = pair_culling();
  const bool same_problem = d.zero_outside_stamp == stamp_ && d.lx.size() == nx_ && d.lu.size() == nu_;
  if (pc && same_problem && d.pairs_known) {
    // This problem wrote last and said which pairs it coupled: only those and the agents' own
    // blocks can be non-zero.
    d.value = 0.0;
    d.lx.setZero();
    d.lu.setZero();
    detail::for_each_stage_block(*this, d, [](auto&& block) { block.setZero(); });
  } else if (sparse && same_problem) {
    d.value = 0.0;
    for (int j : written_x_) {
      d.lx(j) = 0.0;
      for (int i : written_x_) d.lxx(i, j) = 0.0;
      for (int c : written_u_) d.lux(c, j) = 0.0;
    }
    for (int j : written_u_) {
      d.lu(j) = 0.0;
      for (int i : written_u_) d.luu(i, j) = 0.0;
    }
  } else {
    d.set_zero();
    if (sparse || pc) d.zero_outside_stamp = stamp_;
  }
  const bool terminal = k == horizon_;
  const CVecRef& uk = terminal ? CVecRef(zero_u_) : u;
  std::vector<int>& terms = culled_terms();
  d.pairs.clear();
  d.pairs_known = pc && pc->static_pairs_known() && pc->costs_at(x, terms);
  if (d.pairs_known) {
    // Which pairs of blocks the terms coupled (once each: a caller scales their blocks), for
    // the next zeroing and a sparse factorisation's pattern.
    d.pairs = pc->static_cost_pairs();
    for (int t : terms) {
      costs_[static_cast<size_t>(t)]->accumulate(k, terminal, x, uk, mode, d);
      const detail::BlockPair p = pc->cost_pair(t);
      if (p.first >= 0) d.pairs.push_back(p);
    }
    std::sort(d.pairs.begin(), d.pairs.end());
    d.pairs.erase(std::unique(d.pairs.begin(), d.pairs.end()), d.pairs.end());
    return;
  }
  for (const auto& c : costs_) c->accumulate(k, terminal, x, uk, mode, d);
}

double Ocp::total_cost(const Trajectory& t) const {
  double v = 0.0;
  for (int k = 0; k < horizon_; ++k) v += stage_cost(k, t.X.col(k), t.U.col(k));
  return v + terminal_cost(t.X.col(horizon_));
}

double Ocp::max_violation(const Trajectory& t) const {
  int dim = 1;
  for (const auto& con : constraints_) dim = std::max(dim, con->dim());
  Vec scratch(dim);
  return max_violation(t, scratch);
}

namespace {
// max_violation stage by stage with the pair terms out of range skipped (their rows are <= 0);
// false when a stage's positions cannot be placed by the broad phase (then every term counts).
bool culled_max_violation(const Ocp& ocp, const detail::PairCulling& pc, const Trajectory& t, Vec& scratch,
                          double& worst) {
  std::vector<int>& terms = culled_terms();
  const int T = ocp.horizon();
  worst = 0.0;
  for (int k = 0; k <= T; ++k) {
    if (!pc.constraints_at(t.X.col(k), nullptr, terms)) return false;
    const CVecRef& uk = k < T ? CVecRef(t.U.col(k)) : CVecRef(ocp.no_control());
    for (int term : terms) {
      const ConstraintPtr& con = ocp.constraints()[static_cast<size_t>(term)];
      if (ocp.soft_price(static_cast<size_t>(term)) > 0 || !con->active_at(k, T)) continue;
      auto c = scratch.head(con->dim());
      con->evaluate(t.X.col(k), uk, c);
      for (int r = 0; r < c.size(); ++r) worst = std::max(worst, violation(con->kind(), c(r)));
    }
  }
  return true;
}
}  // namespace

double Ocp::max_violation(const Trajectory& t, Vec& scratch) const {
  double worst = 0.0;
  const detail::PairCulling* pc = pair_culling();
  if (pc && culled_max_violation(*this, *pc, t, scratch, worst)) return worst;
  worst = 0.0;
  for (size_t term = 0; term < constraints_.size(); ++term) {
    if (soft_price(term) > 0) continue;
    const ConstraintPtr& con = constraints_[term];
    auto c = scratch.head(con->dim());
    for (int k = 0; k <= horizon_; ++k) {
      if (!con->active_at(k, horizon_)) continue;
      if (k < horizon_) con->evaluate(t.X.col(k), t.U.col(k), c);
      else con->evaluate(t.X.col(k), zero_u_, c);
      for (int r = 0; r < c.size(); ++r) worst = std::max(worst, violation(con->kind(), c(r)));
    }
  }
  return worst;
}

void rollout_sensitivities(const Ocp& ocp, const Trajectory& t, Mat& S, Mat& A, Mat& B) {
  const int nx = ocp.state_dim(), nu = ocp.control_dim(), T = ocp.horizon();
  S.resize(nx * (T + 1), nu * T);
  A.resize(nx, nx);
  B.resize(nx, nu);
  S.topRows(nx).setZero();
  for (int k = 0; k < T; ++k) {
    ocp.linearize(k, t.X.col(k), t.U.col(k), A, B);
    auto Sk = S.middleRows(nx * k, nx);
    auto Sn = S.middleRows(nx * (k + 1), nx);
    Sn.leftCols(nu * k).noalias() = A * Sk.leftCols(nu * k);
    Sn.middleCols(nu * k, nu) = B;
    Sn.rightCols(nu * (T - k - 1)).setZero();
  }
}

}  // namespace gameplan
