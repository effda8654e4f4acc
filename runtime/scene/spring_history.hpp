// Tangential spring history carried across pair-list rebuilds and near-list refreshes:
// keyed by the pair (the particles' ids), not by list position, so it survives the store's
// reordering and every change of the lists (DESIGN.md, "Contact detection").
#pragma once
#include <cstdint>
#include <vector>

#include "runtime/scene/scene.hpp"

namespace tamp {

// One touching pair's tangential spring, kept across list rebuilds.
struct SpringRecord {
  std::uint64_t key;
  double s[3];  // tangential force on the member of lower id
};

// Tangential history of the touching pairs, keyed by the user's particle ids so it survives
// reordering and list changes, in pair order.
std::vector<SpringRecord> collect_history(const Scene& s);
// Puts collected history back on the pairs of s's (new) list; the others start at zero.
void restore_history(const std::vector<SpringRecord>& hist, Scene& s);

}  // namespace tamp
