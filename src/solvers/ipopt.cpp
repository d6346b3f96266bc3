#include "gameplan/solvers/ipopt.hpp"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include "ipopt_transcription.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "gameplan/solvers/ilqr.hpp"

namespace gameplan {

void IpoptOptions::validate() const {
  if (!(tolerance > 0)) throw std::invalid_argument("ipopt: tolerance must be > 0");
  if (!(constraint_tolerance > 0)) throw std::invalid_argument("ipopt: constraint tolerance must be > 0");
  if (max_iterations < 1) throw std::invalid_argument("ipopt: max_iterations must be >= 1");
  if (!(time_budget_ms >= 0)) throw std::invalid_argument("ipopt: the time budget must be >= 0 ms");
}

namespace {

using detail::Transcription;

SolveStatus map_status(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded: return SolveStatus::Converged;
    case Ipopt::Maximum_Iterations_Exceeded: return SolveStatus::MaxIterations;
    case Ipopt::Maximum_CpuTime_Exceeded: return SolveStatus::TimeLimit;
    case Ipopt::Infeasible_Problem_Detected:
    case Ipopt::Restoration_Failed: return SolveStatus::ConstraintsNotSatisfied;
    case Ipopt::Invalid_Number_Detected: return SolveStatus::NonFinite;
    default: return SolveStatus::Stalled;  // acceptable level, search failures, errors
  }
}

std::string status_name(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded: return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates: return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop: return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found: return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed: return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option: return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected: return "Invalid_Number_Detected";
    default: return "Internal_Error (" + std::to_string(static_cast<int>(s)) + ")";
  }
}

}  // namespace

struct IpoptSolver::Impl {
  const Ocp& ocp;
  Ipopt::SmartPtr<Transcription> nlp;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  bool solved_once = false;
  Trajectory scratch;
  explicit Impl(const Ocp& o) : ocp(o) {}
};

IpoptSolver::IpoptSolver(const Ocp& ocp, IpoptOptions options)
    : impl_(std::make_unique<Impl>(ocp)), options_(std::move(options)) {
  options_.validate();
  impl_->nlp = new Transcription(ocp);
  impl_->app = IpoptApplicationFactory();
  auto& o = *impl_->app->Options();
  o.SetIntegerValue("print_level", options_.print_level);
  o.SetStringValue("sb", "yes");  // no banner
  o.SetStringValue("hessian_approximation", "exact");
  o.SetStringValue("linear_solver", options_.linear_solver);
  o.SetNumericValue("tol", options_.tolerance);
  o.SetNumericValue("constr_viol_tol", 0.01 * options_.constraint_tolerance);
  o.SetIntegerValue("max_iter", options_.max_iterations);
  o.SetStringValue("mu_strategy", "adaptive");
  if (impl_->app->Initialize() != Ipopt::Solve_Succeeded)
    throw std::runtime_error("ipopt: could not initialise IPOPT (linear solver '" +
                             options_.linear_solver + "' available?)");
}

IpoptSolver::~IpoptSolver() = default;

IpoptResult IpoptSolver::solve(Trajectory& traj) {
  const auto t0 = std::chrono::steady_clock::now();
  const Ocp& ocp = impl_->ocp;
  if (traj.U.rows() != ocp.control_dim() || traj.U.cols() != ocp.horizon())
    throw std::invalid_argument("ipopt: initial controls must be " + std::to_string(ocp.control_dim()) +
                                " x " + std::to_string(ocp.horizon()));
  Transcription& nlp = *impl_->nlp;
  if (!nlp.soft_terms_unchanged())
    throw std::logic_error("ipopt: a constraint term was made soft or hard after the solver was built "
                           "(its slack variables are fixed then); set_soft before building it");
  nlp.start.U = traj.U;
  ocp.rollout(nlp.start.U, nlp.start.X);
  // The cost enters IPOPT divided by its scale, as in the ALTRO-style solver: the same game in
  // other units (x 1e-12) takes the same iterates.
  const double scale = fixed_cost_scale_ > 0 ? fixed_cost_scale_ : cost_scale(ocp, nlp.start, impl_->scratch);
  auto& o = *impl_->app->Options();
  o.SetNumericValue("obj_scaling_factor", 1.0 / scale);
  IpoptResult res;
  res.warm_started = options_.warm_start && nlp.have_multipliers();
  if (res.warm_started) {
    o.SetStringValue("warm_start_init_point", "yes");
    o.SetNumericValue("warm_start_bound_push", 1e-9);
    o.SetNumericValue("warm_start_mult_bound_push", 1e-9);
    o.SetNumericValue("mu_init", 1e-6);
  } else {
    o.SetStringValue("warm_start_init_point", "no");
    o.SetNumericValue("mu_init", 0.1);
  }
  nlp.final_status = Ipopt::UNASSIGNED;
  nlp.has_deadline = options_.time_budget_ms > 0;
  nlp.out_of_time = false;
  nlp.deadline = t0 + std::chrono::microseconds(static_cast<long long>(options_.time_budget_ms * 1e3));
  Ipopt::ApplicationReturnStatus st;
  try {
    st = impl_->solved_once ? impl_->app->ReOptimizeTNLP(impl_->nlp) : impl_->app->OptimizeTNLP(impl_->nlp);
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("ipopt: ") + e.what());
  }
  impl_->solved_once = true;
  res.ipopt_status = status_name(st);
  res.status = nlp.out_of_time ? SolveStatus::TimeLimit : map_status(st);
  const auto stats = impl_->app->Statistics();
  if (IsValid(stats)) res.iterations = stats->IterationCount();
  // IPOPT's states are its variables; the plan a user executes is the rollout of the controls,
  // so the trajectory (and its violation) is that rollout.
  if (nlp.final_status != Ipopt::UNASSIGNED && nlp.result.U.size())
    traj.U = nlp.result.U;
  else if (res.status == SolveStatus::Converged)
    res.status = SolveStatus::Stalled;
  ocp.rollout(traj.U, traj.X);
  res.cost = ocp.total_cost(traj);
  res.max_violation = ocp.max_violation(traj);
  if (!std::isfinite(res.cost) || !traj.U.allFinite()) res.status = SolveStatus::NonFinite;
  if (res.status == SolveStatus::Converged && res.max_violation > options_.constraint_tolerance)
    res.status = SolveStatus::ConstraintsNotSatisfied;
  res.solve_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

void IpoptSolver::shift_multipliers() { impl_->nlp->shift_multipliers(); }
void IpoptSolver::reset_multipliers() { impl_->nlp->reset_multipliers(); }
void IpoptSolver::set_cost_scale(double scale) {
  if (!(scale >= 0) || !std::isfinite(scale)) throw std::invalid_argument("ipopt: the cost scale must be >= 0");
  fixed_cost_scale_ = scale;
}
int IpoptSolver::num_variables() const { return impl_->nlp->num_variables(); }
int IpoptSolver::num_constraints() const { return impl_->nlp->num_constraints(); }
int IpoptSolver::jacobian_nonzeros() const { return impl_->nlp->jacobian_nonzeros(); }
int IpoptSolver::hessian_nonzeros() const { return impl_->nlp->hessian_nonzeros(); }

}  // namespace gameplan
