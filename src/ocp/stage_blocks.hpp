#pragma once
// Internal: the blocks of a stage model that can be non-zero when its pairs are known
// (StageDerivatives::pairs_known): every agent's own blocks and the listed pairs' blocks.
// Zeroing and scaling them instead of the whole nx x nx model is what keeps a crowd's
// linearisation linear in its interactions (N = 64: the model is 256 x 256 per stage, the
// blocks a few percent of it).
#include "gameplan/ocp/ocp.hpp"

namespace gameplan::detail {

/// f(block) for each of lxx's, luu's and lux's blocks of the agents and of the pairs in d.pairs
/// (both orders); a pair listed twice is visited twice.
template <class F>
void for_each_stage_block(const Ocp& ocp, StageDerivatives& d, F&& f) {
  const auto& blocks = ocp.blocks();
  for (const DynamicsBlock& b : blocks) {
    const int so = b.state_offset, n = b.dynamics->state_dim();
    f(d.lxx.block(so, so, n, n));
    if (b.control_offset < 0) continue;
    const int m = b.dynamics->control_dim();
    f(d.luu.block(b.control_offset, b.control_offset, m, m));
    f(d.lux.block(b.control_offset, so, m, n));
  }
  for (const auto& [i, j] : d.pairs) {
    const DynamicsBlock& a = blocks[static_cast<size_t>(i)];
    const DynamicsBlock& b = blocks[static_cast<size_t>(j)];
    const int na = a.dynamics->state_dim(), nb = b.dynamics->state_dim();
    f(d.lxx.block(a.state_offset, b.state_offset, na, nb));
    f(d.lxx.block(b.state_offset, a.state_offset, nb, na));
    const int ma = a.control_offset < 0 ? 0 : a.dynamics->control_dim();
    const int mb = b.control_offset < 0 ? 0 : b.dynamics->control_dim();
    if (ma > 0) f(d.lux.block(a.control_offset, b.state_offset, ma, nb));
    if (mb > 0) f(d.lux.block(b.control_offset, a.state_offset, mb, na));
    if (ma > 0 && mb > 0) {
      f(d.luu.block(a.control_offset, b.control_offset, ma, mb));
      f(d.luu.block(b.control_offset, a.control_offset, mb, ma));
    }
  }
}

}  // namespace gameplan::detail
