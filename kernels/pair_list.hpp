// Verlet pair list in CSR form, built from a multi-level cell grid.
//
// Each unordered pair within (r_i + r_j + skin) appears once, in the row of its member of
// higher index (the second member has the lower index: its data were just read as a row of its
// own, and the gather can finish a particle's row before any later row subtracts from it),
// and each row in ascending second member: the list, and so every force sum, depends only on
// the pairs, not on how the grid search found them. Rows are contiguous so a pair kernel
// streams through them;
// the transposed index lists, per particle, the pairs it takes part in as the second member,
// so forces can be gathered per particle without atomics (deterministic for any thread count).
//
// Multi-level grid (Ogarko & Luding 2012): particles are put in size levels (radius ranges of
// a factor 2, each starting at the largest radius below the level above, so a size gap splits
// no population); level m has cells of edge >= 2 rmax_m + skin. A particle of level l searches
// the neighbouring cells of its own level (keeping partners of higher index) and, over as
// many cells as its reach spans, those of every finer level (keeping all): each cross-level
// pair is found from its coarse member. A fine particle never scans a cell sized for the
// coarsest sphere, and the few coarse spheres test only the fines around them, so the cost
// stays O(N) at size ratio 9 instead of O(N * fines per coarse cell) or O(N * coarse per fine).
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "aligned.hpp"

namespace tamp {

struct Domain {
  std::array<bool, 3> periodic{false, false, false};
  std::array<double, 3> lo{0, 0, 0};  // periodic: the cell [lo, lo + length)
  std::array<double, 3> length{0, 0, 0};
  // Edge strain rates of a deforming periodic cell, 1/s: the mean flow is v_a = rate_a (x_a -
  // lo_a), which Scene::step applies to positions affinely; particle velocities are the
  // fluctuations about it, and a contact's relative velocity gains rate_a l_a (l the branch).
  std::array<double, 3> rate{0, 0, 0};
};

struct PairList {
  std::int64_t n_particles = 0;
  std::vector<std::int64_t> row_start;       // n+1
  AlignedVector<std::int32_t> pair_i, pair_j;
  std::vector<std::int64_t> trow_start;      // n+1
  std::vector<std::int32_t> tpair;           // pair indices, grouped by second member
  // Host gather partition (gather_forces_parts): part t owns particles [part_start[t],
  // part_start[t + 1]); `foreign` holds, per part, the pairs whose second member it owns but
  // whose row it does not, in pair order: those before its rows at [foreign_start[2t],
  // foreign_start[2t + 1]), those after at [foreign_start[2t + 1], foreign_start[2t + 2]).
  std::vector<std::int64_t> part_start;      // parts + 1
  std::vector<std::int64_t> foreign_start;   // 2 parts + 1
  std::vector<std::int32_t> foreign;
  // Each part's later foreign pairs are in T = parts slices by second member (stably, so each
  // particle's are still in pair order): slice u of part t holds the pairs whose second
  // member is in [foreign_split[t (T + 1) + u], foreign_split[t (T + 1) + u + 1]), at
  // [foreign_cut[t (T + 1) + u], foreign_cut[t (T + 1) + u + 1]) of `foreign`, the slices of
  // a part of about equal counts. After the fused region's barrier thread u adds slice u of
  // every part: the foreign sums are shared, where left to the lower parts the other threads
  // would wait.
  std::vector<std::int64_t> foreign_cut;     // parts (parts + 1)
  std::vector<std::int64_t> foreign_split;   // parts (parts + 1)
  // Every pair's second member has a lower index than its row (set by build_gather_parts):
  // the host gather then needs one pass, and no part has foreign pairs before its rows.
  bool backward = false;
  double skin = 0.0;
  std::int64_t size() const { return static_cast<std::int64_t>(pair_j.size()); }
};

struct GridOptions {
  bool multilevel = true;  // false: one grid sized by the largest sphere (for benchmarks)
  double level_ratio = 2.0;
  int max_levels = 6;
};

// Measured cost per pair over ranges of particle indices (the parts of an earlier partition
// of the same particles): a row in [start[t], start[t + 1]) costs rate[t] per pair, s.
struct PartCost {
  std::vector<std::int64_t> start;  // parts + 1, start.back() = particles
  std::vector<double> rate;         // parts
};

// Builds the pair list for positions x,y,z and radii r (rows_only: row_start and pair_j only,
// all that filter_pair_list reads; no pair_i or transposed index, to save memory), with the
// gather partition for max_threads() parts (weighted by parts_cost, see build_gather_parts).
// Throws std::runtime_error when a periodic box is too small for the cut-off
// (L < 2 (2 rmax + skin)).
void build_pair_list(std::int64_t n, const double* x, const double* y, const double* z,
                     const double* r, const Domain& domain, double skin,
                     const GridOptions& options, PairList& out, bool rows_only = false,
                     const PartCost* parts_cost = nullptr);

// The pairs of `in` (a list for the same particles) within r_i + r_j + skin at the given
// positions, in the same row and pair order: the near list of a two-level Verlet scheme, made
// without a grid search.
void filter_pair_list(const PairList& in, const double* x, const double* y, const double* z,
                      const double* r, const Domain& domain, double skin, PairList& out,
                      const PartCost* parts_cost = nullptr);

// Fills out.trow_start and out.tpair from its rows, and the gather partition for
// max_threads() parts (weighted by parts_cost).
void build_transpose(PairList& out, const PartCost* parts_cost = nullptr);

// The gather partition for `parts` parts of about equal cost: pair counts, or pairs weighted
// by `cost` where it covers these particles. Any partition gives the same forces to the bit:
// only which thread sums which particle changes.
void build_gather_parts(PairList& out, int parts, const PartCost* cost = nullptr);

// Reference O(N^2) search with the same criterion, for tests.
std::vector<std::pair<std::int32_t, std::int32_t>> brute_force_pairs(
    std::int64_t n, const double* x, const double* y, const double* z, const double* r,
    const Domain& domain, double skin);

// Permutation that sorts particles by row-major cells of edge h (x fastest), ties by index.
std::vector<std::int32_t> cell_order(std::int64_t n, const double* x, const double* y,
                                     const double* z, const Domain& domain, double h);

// For |d| <= length / 4 the rounded d / length + 0.5 lies in [0.25, 0.75], so the floor is 0
// and the result is d itself: the test returns it without the division, to the same bit.
inline double min_image(double d, double length, bool periodic) {
  if (!periodic || std::fabs(d) <= 0.25 * length) return d;
  return d - length * std::floor(d / length + 0.5);
}

// For a distance test against a cut-off c <= length / 2 (the pair-list search, where
// L >= 2 (2 r_max + skin)): min_image with selects instead of a division for |d| < length.
// The result differs from min_image's only where d is within rounding of +-length / 2, where
// both images are length / 2 away and no test against c can tell them apart.
inline double min_image_for_test(double d, double length, bool periodic) {
  if (!periodic) return d;
  if (std::fabs(d) >= length) return d - length * std::floor(d / length + 0.5);
  const double h = 0.5 * length;
  return d > h ? d - length : (d < -h ? d + length : d);
}

}  // namespace tamp
