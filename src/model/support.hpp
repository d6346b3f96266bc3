#pragma once
// Internal: the entries of x and u a cost or constraint term reads, for the solvers that work
// on them sparsely (IPOPT's transcription, the augmented-Lagrangian updates, the projection).
#include <numeric>
#include <vector>

namespace gameplan::detail {

struct TermSupport {
  std::vector<int> states, controls;
};

/// The term's declared support, or every state and control index when it declares none.
template <class Term>
TermSupport support_or_all(const Term& term, int nx, int nu) {
  TermSupport s;
  if (!term.support(s.states, s.controls)) {
    s.states.resize(static_cast<size_t>(nx));
    std::iota(s.states.begin(), s.states.end(), 0);
    s.controls.resize(static_cast<size_t>(nu));
    std::iota(s.controls.begin(), s.controls.end(), 0);
  }
  return s;
}

}  // namespace gameplan::detail
