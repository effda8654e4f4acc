#include "runtime/stages/linear_probe/linear_probe.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <numeric>
#include <vector>

namespace tamp {

namespace {
// Periodic cell: per particle, whether its contact cluster (active particles) wraps around the
// cell. A breadth-first walk gives each particle the image it is reached in (a contact (i, j)
// with shift k puts j in image img_i - k); reaching a particle again in another image closes a
// loop around the cell.
std::vector<char> wrapping_clusters(std::int64_t n,
                                    const std::vector<std::pair<std::int32_t, std::int32_t>>& pairs,
                                    const std::vector<std::array<int, 3>>& shift,
                                    const std::vector<char>& active) {
  std::vector<std::int64_t> start(static_cast<std::size_t>(n + 1), 0);
  for (auto [i, j] : pairs)
    if (active[i] && active[j]) ++start[i + 1], ++start[j + 1];
  for (std::int64_t i = 0; i < n; ++i) start[i + 1] += start[i];
  struct Edge {
    std::int32_t to;
    std::array<int, 3> step;  // image of `to` minus the image of the particle it is listed at
  };
  std::vector<Edge> adj(static_cast<std::size_t>(start[n]));
  std::vector<std::int64_t> fill(start.begin(), start.end() - 1);
  for (std::size_t c = 0; c < pairs.size(); ++c) {
    const auto [i, j] = pairs[c];
    if (!active[i] || !active[j]) continue;
    const std::array<int, 3>& k = shift[c];
    adj[fill[i]++] = {j, {-k[0], -k[1], -k[2]}};
    adj[fill[j]++] = {i, k};
  }
  std::vector<std::array<int, 3>> img(static_cast<std::size_t>(n));
  std::vector<std::int32_t> cluster(static_cast<std::size_t>(n), -1), queue;
  std::vector<char> wraps_cluster, out(static_cast<std::size_t>(n), 0);
  for (std::int32_t seed = 0; seed < n; ++seed) {
    if (!active[seed] || cluster[seed] >= 0) continue;
    const auto id = static_cast<std::int32_t>(wraps_cluster.size());
    wraps_cluster.push_back(0);
    cluster[seed] = id;
    img[seed] = {0, 0, 0};
    queue.assign(1, seed);
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const std::int32_t a = queue[q];
      for (std::int64_t e = start[a]; e < start[a + 1]; ++e) {
        const Edge& ed = adj[e];
        const std::array<int, 3> want = {img[a][0] + ed.step[0], img[a][1] + ed.step[1],
                                         img[a][2] + ed.step[2]};
        if (cluster[ed.to] < 0) {
          cluster[ed.to] = id, img[ed.to] = want, queue.push_back(ed.to);
        } else if (img[ed.to] != want) {
          wraps_cluster[id] = 1;
        }
      }
    }
  }
  for (std::int64_t i = 0; i < n; ++i)
    if (active[i]) out[i] = wraps_cluster[cluster[i]];
  return out;
}
}  // namespace

LoadNetwork load_network(std::int64_t n,
                         const std::vector<std::pair<std::int32_t, std::int32_t>>& pairs,
                         const std::vector<std::uint8_t>& wall_touch,
                         const std::vector<char>& excluded,
                         const std::vector<std::array<int, 3>>& image_shift) {
  LoadNetwork net;
  std::vector<char> active(static_cast<std::size_t>(n), 1);
  for (std::size_t i = 0; i < excluded.size(); ++i)
    if (excluded[i]) active[i] = 0, ++net.removed_unstable;
  // A particle with one contact cannot be in equilibrium under a non-zero force: it carries
  // none, and its free rolling about that contact would make K indefinite (geometric term).
  for (bool changed = true; changed;) {
    changed = false;
    std::vector<int> z(static_cast<std::size_t>(n), 0);
    for (std::int64_t i = 0; i < n; ++i) z[i] = std::popcount(static_cast<unsigned>(wall_touch[i]));
    for (auto [i, j] : pairs)
      if (active[i] && active[j]) ++z[i], ++z[j];
    for (std::int64_t i = 0; i < n; ++i)
      if (active[i] && z[i] < 2) active[i] = 0, changed = true, ++net.removed_few_contacts;
  }
  // Clusters (union-find over contacts of active particles). Wall forces push inwards along
  // the axes, so they balance only on a cluster touching both walls of an axis; an isolated
  // cluster of repulsive contacts holds no force at all (virial).
  std::vector<std::int32_t> root(static_cast<std::size_t>(n));
  std::iota(root.begin(), root.end(), 0);
  auto find = [&](std::int32_t a) {
    while (root[a] != a) a = root[a] = root[root[a]];
    return a;
  };
  for (auto [i, j] : pairs)
    if (active[i] && active[j]) root[find(i)] = find(j);
  std::vector<std::uint8_t> touch(static_cast<std::size_t>(n), 0);
  std::vector<std::int64_t> members(static_cast<std::size_t>(n), 0);
  for (std::int32_t i = 0; i < n; ++i)
    if (active[i]) touch[find(i)] |= wall_touch[i], ++members[find(i)];
  auto spans = [](std::uint8_t m) { return (m & 3) == 3 || (m & 12) == 12 || (m & 48) == 48; };
  std::vector<char> carries(static_cast<std::size_t>(n), 0);
  if (image_shift.empty()) {
    for (std::int32_t i = 0; i < n; ++i) carries[i] = active[i] && spans(touch[find(i)]);
  } else {
    carries = wrapping_clusters(n, pairs, image_shift, active);
  }
  for (std::int32_t i = 0; i < n; ++i)
    if (active[i] && find(i) == i && !carries[i])
      ++net.clusters_removed, net.removed_in_clusters += members[i];
  net.index.assign(static_cast<std::size_t>(n), -1);
  for (std::int32_t i = 0; i < n; ++i)
    if (carries[i]) net.index[i] = static_cast<std::int32_t>(net.kept++);
  return net;
}

}  // namespace tamp
