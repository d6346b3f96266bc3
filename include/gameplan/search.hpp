#pragma once
// Several equilibria of one game. A potential game has as many local equilibria as its
// potential has local minima — in a crossing one per way the agents pass each other — and a
// local solver finds the one its start leads to. The search solves the game from many starts
// (structured ones: zero controls, the solo optima, one per way the close pairs can pass or, in
// a crowd, one pair of the best equilibrium flipped; one per crossing pair with its first agent
// delayed; and samples around the equilibria found, drawn toward low potential as a particle
// filter would), keeps every answer that converged and is certified, merges duplicates and
// ranks them by potential. Each
// answer is labelled by its mode: for every pair that came close, on which side each passed the
// other and who went first.
#include <functional>
#include <string>
#include <vector>

#include "gameplan/equilibrium.hpp"

namespace gameplan {

/// How one pair passed: at its closest approach, on which side of agent i agent j was (the sign
/// of the cross product of i's velocity with j's relative position: +1 j on i's left, -1 on its
/// right, 0 not resolved), and which agent reached the point where their paths cross first
/// (i, j, or -1 when the paths do not cross, e.g. head-on).
struct PairPassing {
  int i = 0, j = 1;
  int side = 0;
  int first = -1;
  int closest_step = 0;
  double closest_distance = 0.0;
  /// When the paths cross: the (fractional) steps at which i and j reach the crossing point.
  double crossing_i = -1.0, crossing_j = -1.0;
  bool operator==(const PairPassing& o) const { return i == o.i && j == o.j && side == o.side && first == o.first; }
};

/// The passings of every pair that came within its pair term's range plus the margin.
struct InteractionMode {
  std::vector<PairPassing> pairs;
  bool operator==(const InteractionMode& o) const { return pairs == o.pairs; }
  /// One readable line, e.g. "agent1-agent2: agent2 on agent1's left, agent1 first; ...".
  std::string describe(const Game& game) const;
  /// The pairs that passed otherwise than in `from` (or came close in one mode only), in the
  /// same words; "the same passings" when none did.
  std::string difference(const Game& game, const InteractionMode& from) const;
};

/// The mode of a joint trajectory. A pair counts when a pair term joins it (a proximity cost, a
/// minimum distance) and it comes within that term's range plus `margin` (m). Agents need planar
/// positions (the first two position indices).
InteractionMode interaction_mode(const Game& game, const Trajectory& joint, double margin = 0.5);

/// How far the search has come (SearchOptions::progress).
struct SearchProgress {
  int solved = 0, starts = 0;  // starts solved so far, of at most
  int pruned = 0;              // starts skipped: their rollout was in a mode already found
  int found = 0;               // distinct certified equilibria so far
};

struct SearchOptions {
  /// Each start's solve (its certificate always runs; initial_controls is set per start).
  EquilibriumOptions solve;
  /// Starts solved at most (pruned ones do not count).
  int starts = 16;
  /// Solves run side by side (0: one per core), each worker taking the next start as soon as it
  /// is free; each solve's own threads share the cores. With one job the search is reproducible
  /// bit for bit; with more, which starts are pruned or merged can depend on which solve ended
  /// first (every equilibrium found keeps the answer of the first start that reached it).
  int jobs = 0;
  /// Stop at the first certified equilibrium (what `gameplan solve` does when its first solve
  /// fails) instead of trying every start.
  bool stop_at_first = false;
  /// Leave out the zero start (its caller solved it already: solve_equilibrium's fallback).
  bool skip_zero = false;
  /// Two answers are one equilibrium when no agent's position differs by more than this (m)
  /// at any step.
  double duplicate_tolerance = 0.05;
  /// A pair counts in a mode when it comes within its range plus this (m).
  double mode_margin = 0.5;
  /// Order starts (who passes first), once an equilibrium is found: at most this share of the
  /// starts, one per pair whose paths cross on the best equilibrium, its first agent delayed.
  double order_share = 0.25;
  /// Sampled starts, once the structured ones are solved: perturbations of the equilibria found
  /// (of the structured starts while none is), each of one random agent and its neighbours
  /// there, with this standard deviation relative to the largest of the bases' root-mean-square
  /// controls (absolute when all zero), drawn `particles` per start wanted, weighted by
  /// exp(-(P - P_min) / (temperature |P_min|)) on their potential P and resampled.
  double sample_spread = 0.5;
  int particles = 8;
  double temperature = 0.1;
  /// A sampled start's potential solve (the ALTRO-style backend) gets at most this many times the
  /// slowest structured start's solve time so far; one that runs out ends as time_limit (not
  /// kept). A sample far from every equilibrium can otherwise run to the iteration cap: on the
  /// intersection 21 of 21 samples did, for minutes. 0: no budget.
  double sample_time_factor = 5.0;
  unsigned seed = 1;
  /// Called after every start solved or pruned, one call at a time, from the worker that took it
  /// (the calling thread is one of them).
  std::function<void(const SearchProgress&)> progress;
  void validate() const;
};

/// One start of the search and what became of it.
struct SearchStart {
  std::string kind;          // "zero", "solo", "mode" (sides), "order" (who first), "sample"
  std::string description;   // e.g. "agent1-agent2 pass with agent2 on agent1's left"
  bool pruned = false;       // skipped before solving (its rollout's mode was found already)
  bool solved = false;
  SolveStatus status = SolveStatus::MaxIterations;
  /// Its answer is a certified equilibrium: by its own certificate, or (merged) by the one of the
  /// equilibrium it converged onto.
  bool certified = false;
  /// Converged within the duplicate tolerance of an equilibrium certified already: merged with
  /// it before a certificate of its own (which would judge the same point again) ran.
  bool merged = false;
  int equilibrium = -1;      // the index of the equilibrium it reached (ranked), -1: none
  int inner_iterations = 0;
  double solve_time_ms = 0.0;  // its equilibrium solve alone (restarts included)
  double time_ms = 0.0;        // its solve and certificate, wall
};

struct FoundEquilibrium {
  EquilibriumResult result;  // converged and certified
  InteractionMode mode;
  int start = 0;             // the first start that reached it (index into SearchResult::starts)
  int reached_by = 1;        // how many starts reached it
};

struct SearchResult {
  /// Distinct certified equilibria, lowest potential first (for the direct solvers, which have
  /// no potential, the lowest sum of the agents' costs).
  std::vector<FoundEquilibrium> equilibria;
  std::vector<SearchStart> starts;
  int solved = 0, pruned = 0;
  double wall_time_ms = 0.0;
  bool empty() const { return equilibria.empty(); }
};

/// The ranking key: the potential, or the agents' total cost when a direct solver ran (it has no
/// potential).
double ranking_value(const EquilibriumResult& r);

/// Throws std::invalid_argument on bad options or an infeasible start (as solve_equilibrium).
SearchResult search_equilibria(const Game& game, const SearchOptions& options = {});

}  // namespace gameplan
