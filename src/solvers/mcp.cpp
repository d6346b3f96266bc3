#include "gameplan/solvers/mcp.hpp"

#include <stdexcept>
#include <string>

#include "mcp_stagewise.hpp"

namespace gameplan {

std::string to_string(McpMethod m) {
  switch (m) {
    case McpMethod::Auto: return "auto";
    case McpMethod::Smoothing: return "smoothing";
    case McpMethod::InteriorPoint: return "interior-point";
    case McpMethod::Semismooth: return "semismooth";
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
  if (!(proximal_initial > 0) || !(proximal_max >= proximal_initial))
    bad("need 0 < proximal_initial <= proximal_max");
  if (!(barrier_initial > 0)) bad("barrier_initial must be > 0");
  if (!(barrier_decrease > 0 && barrier_decrease < 1)) bad("barrier_decrease must be in (0, 1)");
  if (!(fraction_to_boundary > 0 && fraction_to_boundary < 1)) bad("fraction_to_boundary must be in (0, 1)");
}

struct McpSolver::Impl {
  Impl(const Game& g, const McpOptions& o, McpMethod m) : solver(g, o, m) {}
  detail::StagewiseMcp solver;
};

McpSolver::McpSolver(const Game& g, McpOptions options) : options_(options) {
  options_.validate();
  method_ = options_.method == McpMethod::Auto ? McpMethod::Semismooth : options_.method;
  impl_ = std::make_unique<Impl>(g, options_, method_);
}

McpSolver::~McpSolver() = default;

McpResult McpSolver::solve(Trajectory& joint) {
  McpResult r = impl_->solver.solve(joint);
  r.method = to_string(method_);
  return r;
}

}  // namespace gameplan
