#include "runtime/scene/spring_history.hpp"

#include <algorithm>

namespace tamp {

namespace {
std::uint64_t pair_key(std::int32_t a, std::int32_t b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b));
  const auto hi = static_cast<std::uint64_t>(std::max(a, b));
  return lo << 32 | hi;
}

// Puts collected history back on the pairs of the (new) list; the others start at zero.
void restore_history_by_search(std::vector<SpringRecord> hist, Scene& s) {
  std::sort(hist.begin(), hist.end(),
            [](const SpringRecord& a, const SpringRecord& b) { return a.key < b.key; });
  const ParticleStore& ps = s.ps;
  for (std::int64_t p = 0; p < s.list.size() && !hist.empty(); ++p) {
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const std::uint64_t k = pair_key(ps.id[i], ps.id[j]);
    auto it = std::lower_bound(hist.begin(), hist.end(), k,
                               [](const SpringRecord& h, std::uint64_t v) { return h.key < v; });
    if (it == hist.end() || it->key != k) continue;
    const double sign = ps.id[i] < ps.id[j] ? 1.0 : -1.0;
    s.state.sx[p] = sign * it->s[0];
    s.state.sy[p] = sign * it->s[1];
    s.state.sz[p] = sign * it->s[2];
    s.state.fn[p] = 1.0;  // marks "was touching"; recomputed by the next force pass
  }
}
}  // namespace

std::vector<SpringRecord> collect_history(const Scene& s) {
  std::vector<SpringRecord> hist;
  const ParticleStore& ps = s.ps;
  for (std::int64_t p = 0; p < s.list.size(); ++p) {
    if (s.state.fn[p] <= 0.0) continue;
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const double sign = ps.id[i] < ps.id[j] ? 1.0 : -1.0;
    hist.push_back({pair_key(ps.id[i], ps.id[j]),
                    {sign * s.state.sx[p], sign * s.state.sy[p], sign * s.state.sz[p]}});
  }
  return hist;
}

// The same, faster: few listed pairs touch (rattling fines, skin pairs), so each kept spring
// looks for its pair in the two rows it can be in, instead of every listed pair searching the
// history; the same pairs get the same values.
void restore_history(const std::vector<SpringRecord>& hist, Scene& s) {
  if (hist.empty()) return;
  const ParticleStore& ps = s.ps;
  const std::int64_t n = ps.n;
  std::vector<std::int32_t> index_of(static_cast<std::size_t>(n), -1);  // id -> store index
  for (std::int64_t i = 0; i < n; ++i) {
    const std::int32_t id = ps.id[i];
    if (id < 0 || id >= n || index_of[id] >= 0) {  // ids not 0..n-1 (a hand-made store)
      restore_history_by_search(hist, s);
      return;
    }
    index_of[id] = static_cast<std::int32_t>(i);
  }
  const std::int64_t* rs = s.list.row_start.data();
  const std::int32_t* pj = s.list.pair_j.data();
  for (const SpringRecord& h : hist) {
    const auto lo = static_cast<std::int32_t>(h.key >> 32);
    const auto hi = static_cast<std::int32_t>(h.key & 0xffffffffu);
    if (hi >= n) continue;  // a sphere no longer in the store
    const std::int32_t a = index_of[lo], b = index_of[hi];
    // The pair is in a's row with b as second member, or in b's row with a.
    std::int64_t at = -1;
    for (std::int64_t p = rs[a]; p < rs[a + 1] && at < 0; ++p)
      if (pj[p] == b) at = p;
    for (std::int64_t p = rs[b]; p < rs[b + 1] && at < 0; ++p)
      if (pj[p] == a) at = p;
    if (at < 0) continue;
    // h.s is the force on the member of lower id, lo; the list's first member is the row's.
    const std::int32_t first = s.list.pair_i[at];
    const double sign = ps.id[first] == lo ? 1.0 : -1.0;
    s.state.sx[at] = sign * h.s[0];
    s.state.sy[at] = sign * h.s[1];
    s.state.sz[at] = sign * h.s[2];
    s.state.fn[at] = 1.0;  // marks "was touching"; recomputed by the next force pass
  }
}

}  // namespace tamp
