#include "gameplan/solvers/mcp.hpp"

#include <stdexcept>
#include <string>

#include "gameplan/solvers/algames.hpp"
#include "mcp_ipopt.hpp"
#include "mcp_stagewise.hpp"

namespace gameplan {

std::string to_string(McpMethod m) {
  switch (m) {
    case McpMethod::Auto: return "auto";
    case McpMethod::Smoothing: return "smoothing";
    case McpMethod::InteriorPoint: return "interior-point";
    case McpMethod::Semismooth: return "semismooth";
    case McpMethod::Ipopt: return "ipopt";
  }
  return "?";
}

void McpOptions::validate() const {
  auto bad = [](const std::string& w) { throw std::invalid_argument("mcp options: " + w); };
  if (!(tolerance > 0)) bad("tolerance must be > 0");
  if (max_iterations < 1 || max_line_search < 1 || nonmonotone_memory < 1)
    bad("iteration limits and the line-search memory must be >= 1");
  if (!(armijo > 0 && armijo < 0.5)) bad("armijo must be in (0, 0.5)");
  if (!(regularization >= 0)) bad("regularization must be >= 0");
  if (!(local_residual >= 0)) bad("local_residual must be >= 0");
  if (!(local_decrease > 0 && local_decrease < 1)) bad("local_decrease must be in (0, 1)");
  if (!(proximal_initial > 0) || !(proximal_max >= proximal_initial))
    bad("need 0 < proximal_initial <= proximal_max");
  if (!(barrier_initial > 0)) bad("barrier_initial must be > 0");
  if (!(barrier_decrease > 0 && barrier_decrease < 1)) bad("barrier_decrease must be in (0, 1)");
  if (!(fraction_to_boundary > 0 && fraction_to_boundary < 1)) bad("fraction_to_boundary must be in (0, 1)");
  if (!(crash_tolerance > 0)) bad("crash_tolerance must be > 0");
}

struct McpSolver::Impl {
  Impl(const Game& g, const McpOptions& o, McpMethod m) {
    if (m == McpMethod::Ipopt) ipopt = std::make_unique<detail::IpoptMcp>(g, o);
    else stagewise = std::make_unique<detail::StagewiseMcp>(g, o, m);
    if (!o.crash) return;
    // A crash need not converge: where the ALGAMES-style iterations struggle, few of them.
    AlgamesOptions a = AlgamesOptions::at_tolerance(o.crash_tolerance);
    a.max_outer_iterations = 5;
    a.max_inner_iterations = 20;
    crash = std::make_unique<AlgamesSolver>(g, a);
  }
  std::unique_ptr<detail::StagewiseMcp> stagewise;  // one of the two forms
  std::unique_ptr<detail::IpoptMcp> ipopt;
  std::unique_ptr<AlgamesSolver> crash;  // the crash start's solver (null without one)
  Trajectory crashed;
};

McpSolver::McpSolver(const Game& g, McpOptions options) : options_(options) {
  options_.validate();
  method_ = options_.method == McpMethod::Auto ? McpMethod::Semismooth : options_.method;
  impl_ = std::make_unique<Impl>(g, options_, method_);
}

McpSolver::~McpSolver() = default;

McpResult McpSolver::solve(Trajectory& joint) {
  // The crash start (PATH's idea: a cheap phase that brings the start near the answer): the
  // players' conditions solved to crash_tolerance with augmented-Lagrangian terms for the
  // shared constraints, whose multipliers start equal for all players in a row and stay so.
  double crash_ms = 0.0;
  SolveStatus crash_status = SolveStatus::MaxIterations;
  if (impl_->crash) {
    impl_->crashed = joint;
    const AlgamesResult c = impl_->crash->solve(impl_->crashed);
    crash_ms = c.solve_time_ms;
    crash_status = c.status;
    if (impl_->crashed.U.allFinite()) {
      joint.U = impl_->crashed.U;
      const auto& estimates = impl_->crash->multiplier_estimates();
      if (impl_->ipopt) impl_->ipopt->seed_multipliers(estimates);
      else impl_->stagewise->seed_multipliers(estimates);
    }
  }
  McpResult r = impl_->ipopt ? impl_->ipopt->solve(joint) : impl_->stagewise->solve(joint);
  r.method = to_string(method_);
  r.crash = impl_->crash != nullptr;
  r.crash_status = crash_status;
  r.solve_time_ms += crash_ms;
  return r;
}

}  // namespace gameplan
