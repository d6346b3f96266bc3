#include "mcp_ipopt.hpp"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "mcp_nlp.hpp"

namespace gameplan::detail {

namespace {

SolveStatus ipopt_status(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Maximum_Iterations_Exceeded: return SolveStatus::MaxIterations;
    case Ipopt::Invalid_Number_Detected: return SolveStatus::NonFinite;
    case Ipopt::Maximum_CpuTime_Exceeded: return SolveStatus::TimeLimit;
    default: return SolveStatus::Stalled;
  }
}

}  // namespace

struct IpoptMcp::Impl {
  McpOptions options;
  Ipopt::SmartPtr<McpNlp> nlp;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  Vec seed;
  bool seeded = false, solved_once = false;
};

IpoptMcp::IpoptMcp(const Game& g, const McpOptions& options) : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
  impl_->nlp = new McpNlp(g);
  impl_->app = IpoptApplicationFactory();
  auto& o = *impl_->app->Options();
  o.SetIntegerValue("print_level", 0);
  o.SetStringValue("sb", "yes");
  o.SetStringValue("hessian_approximation", "limited-memory");
  o.SetStringValue("linear_solver", "mumps");
  o.SetStringValue("mu_strategy", "adaptive");
  // IPOPT's own tests are on its scaled NLP error; ours (the MCP's residual) is checked after.
  // (At 1e-2 of it, 1 of 4 crossings ended at an MCP residual of 1.1e-6.)
  o.SetNumericValue("tol", 1e-3 * options.tolerance);
  o.SetNumericValue("constr_viol_tol", 1e-3 * options.tolerance);
  o.SetIntegerValue("max_iter", options.max_iterations);
  if (impl_->app->Initialize() != Ipopt::Solve_Succeeded)
    throw std::runtime_error("mcp (ipopt): could not initialise IPOPT with MUMPS");
}

IpoptMcp::~IpoptMcp() = default;

void IpoptMcp::seed_multipliers(const std::vector<std::vector<Mat>>& per_player) {
  impl_->seed = Vec::Zero(impl_->nlp->rows().count);
  impl_->nlp->rows().gather(per_player, impl_->seed);
  impl_->seeded = impl_->seed.allFinite();
}

McpResult IpoptMcp::solve(Trajectory& joint) {
  const auto t0 = std::chrono::steady_clock::now();
  McpNlp& nlp = *impl_->nlp;
  GameKkt& q = nlp.kkt();
  if (joint.U.rows() != q.nu || joint.U.cols() != q.T)
    throw std::invalid_argument("mcp: initial controls must be " + std::to_string(q.nu) + " x " + std::to_string(q.T));
  McpResult res;
  q.from_controls(joint.U, nlp.start_z);
  nlp.start_lambda.setZero();
  if (impl_->seeded) {
    nlp.start_lambda = impl_->seed;
    for (int i = 0; i < nlp.rows().count; ++i)
      if (!nlp.rows().equality[static_cast<size_t>(i)]) nlp.start_lambda(i) = std::max(0.0, nlp.start_lambda(i));
  }
  impl_->seeded = false;
  if (!nlp.start_z.allFinite()) {
    res.status = SolveStatus::NonFinite;
    res.residual = std::numeric_limits<double>::quiet_NaN();
  } else {
    nlp.finished = false;
    Ipopt::ApplicationReturnStatus st;
    try {
      st = impl_->solved_once ? impl_->app->ReOptimizeTNLP(impl_->nlp) : impl_->app->OptimizeTNLP(impl_->nlp);
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("mcp (ipopt): ") + e.what());
    }
    impl_->solved_once = true;
    const auto stats = impl_->app->Statistics();
    if (IsValid(stats)) res.iterations = stats->IterationCount();
    if (nlp.finished) {
      res.residual = nlp.natural_residual(nlp.result_z, nlp.result_lambda);
      for (int k = 0; k < q.T; ++k) joint.U.col(k) = nlp.result_z.segment(q.u(k), q.nu);
    } else {
      res.residual = std::numeric_limits<double>::infinity();
    }
    res.status = res.residual <= impl_->options.tolerance ? SolveStatus::Converged : ipopt_status(st);
  }
  q.joint.rollout(joint.U, joint.X);
  res.max_violation = q.joint.max_violation(joint, q.scratch);
  if (!joint.X.allFinite() || !joint.U.allFinite()) res.status = SolveStatus::NonFinite;
  res.solve_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace gameplan::detail
