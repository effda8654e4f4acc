#include "pair_list.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "parallel.hpp"

namespace tamp {
namespace {

struct Level {
  double rmax = 0.0;
  std::array<int, 3> nc{1, 1, 1};
  std::array<double, 3> origin{0, 0, 0}, inv_cell{0, 0, 0};
  std::vector<std::int64_t> cell_start;  // ncells+1
  std::vector<std::int32_t> members;     // particle indices sorted by cell
  std::vector<double> mx, my, mz, mr;    // their coordinates and radii, in the same order:
                                         // the search streams through them cell by cell
};

struct Grids {
  std::vector<Level> levels;
  std::vector<std::int32_t> level_of;  // per particle
};

int cell_coord(double v, const Level& L, int d, const Domain& dom) {
  double t = (v - L.origin[d]) * L.inv_cell[d];
  int c = static_cast<int>(std::floor(t));
  if (dom.periodic[d]) {
    c %= L.nc[d];
    if (c < 0) c += L.nc[d];
  } else {
    c = std::clamp(c, 0, L.nc[d] - 1);
  }
  return c;
}

Grids make_grids(std::int64_t n, const double* x, const double* y, const double* z,
                 const double* r, const Domain& dom, double skin, const GridOptions& opt) {
  const double* pos[3] = {x, y, z};
  double rmax = 0.0, rmin = 1e300;
  for (std::int64_t i = 0; i < n; ++i) {
    rmax = std::max(rmax, r[i]);
    rmin = std::min(rmin, r[i]);
  }
  // Levels (top_m / ratio, top_m], top_0 = rmax and top_m+1 the largest radius under level m:
  // each level starts at a sphere, so a size gap (a gap-graded mixture's fines) puts no
  // boundary inside one population; the last level takes the rest. The list does not depend
  // on the levels (rows are sorted), only the search's cost.
  std::vector<double> bottom;  // lower bound of each level but the last
  if (opt.multilevel) {
    double top = rmax;
    while (static_cast<int>(bottom.size()) + 1 < opt.max_levels && top / opt.level_ratio >= rmin) {
      const double b = top / opt.level_ratio;
      bottom.push_back(b);
      double next = 0.0;
      for (std::int64_t i = 0; i < n; ++i)
        if (r[i] <= b) next = std::max(next, r[i]);
      top = next;
    }
  }
  const int nlev = static_cast<int>(bottom.size()) + 1;
  Grids g;
  g.level_of.assign(static_cast<std::size_t>(n), 0);
  std::vector<double> lev_rmax(nlev, 0.0);
  for (std::int64_t i = 0; i < n; ++i) {
    int m = 0;
    while (m < nlev - 1 && r[i] <= bottom[m]) ++m;
    g.level_of[i] = m;
    lev_rmax[m] = std::max(lev_rmax[m], r[i]);
  }
  // Extent: periodic dims use the box, others the particles' bounding box.
  std::array<double, 3> lo, hi;
  for (int d = 0; d < 3; ++d) {
    if (dom.periodic[d]) {
      lo[d] = dom.lo[d];
      hi[d] = dom.lo[d] + dom.length[d];
    } else {
      lo[d] = 1e300;
      hi[d] = -1e300;
      for (std::int64_t i = 0; i < n; ++i) {
        lo[d] = std::min(lo[d], pos[d][i]);
        hi[d] = std::max(hi[d], pos[d][i]);
      }
      if (n == 0) lo[d] = hi[d] = 0.0;
    }
  }
  g.levels.resize(nlev);
  for (int m = 0; m < nlev; ++m) {
    Level& L = g.levels[m];
    L.rmax = lev_rmax[m];
    double cell = 2.0 * L.rmax + skin;
    std::int64_t count = 0;
    for (std::int64_t i = 0; i < n; ++i) count += g.level_of[i] == m;
    // Never more cells than ~2 per particle of this level: empty cells cost a scan too.
    // Counted in double: an empty level's cell is just the skin, and a tiny cell in a large box
    // (extreme size ratios) gives more cells than any integer holds.
    for (bool empty = count == 0;;) {
      double total = 1.0;
      std::array<double, 3> c{1.0, 1.0, 1.0};
      for (int d = 0; d < 3; ++d) {
        double ext = hi[d] - lo[d];
        if (!empty) c[d] = std::max(1.0, std::floor(ext / cell));  // NaN extent: 1
        if (dom.periodic[d] && ext < 2.0 * (2.0 * rmax + skin))
          throw std::runtime_error("periodic box edge " + std::to_string(ext) +
                                   " m is smaller than twice the cut-off 2 r_max + skin = " +
                                   std::to_string(2.0 * rmax + skin) + " m");
        total *= c[d];
      }
      if (total <= std::max(2.0 * static_cast<double>(count), 27.0)) {
        for (int d = 0; d < 3; ++d) L.nc[d] = static_cast<int>(c[d]);
        break;
      }
      cell *= 1.25;
    }
    for (int d = 0; d < 3; ++d) {
      L.origin[d] = lo[d];
      double ext = hi[d] - lo[d];
      L.inv_cell[d] = ext > 0 ? L.nc[d] / ext : 0.0;
      if (!dom.periodic[d]) L.inv_cell[d] = ext > 0 ? 1.0 / std::max(cell, ext / L.nc[d]) : 0.0;
    }
    const std::int64_t ncells = static_cast<std::int64_t>(L.nc[0]) * L.nc[1] * L.nc[2];
    L.cell_start.assign(ncells + 1, 0);
    std::vector<std::int64_t> cell_of;
    cell_of.reserve(count);
    std::vector<std::int32_t> who;
    who.reserve(count);
    for (std::int64_t i = 0; i < n; ++i) {
      if (g.level_of[i] != m) continue;
      int cx = cell_coord(x[i], L, 0, dom), cy = cell_coord(y[i], L, 1, dom),
          cz = cell_coord(z[i], L, 2, dom);
      std::int64_t c = (static_cast<std::int64_t>(cz) * L.nc[1] + cy) * L.nc[0] + cx;
      cell_of.push_back(c);
      who.push_back(static_cast<std::int32_t>(i));
      ++L.cell_start[c + 1];
    }
    // Counting sort by cell; stable, so members of a cell stay in index order.
    for (std::int64_t c = 0; c < ncells; ++c) L.cell_start[c + 1] += L.cell_start[c];
    L.members.resize(who.size());
    std::vector<std::int64_t> fill(L.cell_start.begin(), L.cell_start.end() - 1);
    for (std::size_t k = 0; k < who.size(); ++k) L.members[fill[cell_of[k]]++] = who[k];
    L.mx.resize(who.size()), L.my.resize(who.size()), L.mz.resize(who.size());
    L.mr.resize(who.size());
    for (std::size_t k = 0; k < who.size(); ++k) {
      const std::int32_t i = L.members[k];
      L.mx[k] = x[i], L.my[k] = y[i], L.mz[k] = z[i], L.mr[k] = r[i];
    }
  }
  return g;
}

// The cells along one axis that a sphere at cell coordinate u (in cells from the grid's origin)
// can have a partner in, for a reach of `reach` cells (the largest centre distance of a pair,
// plus a margin far above rounding): up to two runs [first, last] of consecutive cells, split
// where a periodic grid wraps; the whole axis once when the reach covers it. Returns the runs.
int cell_runs(double u, double reach, int nc, bool periodic, int first[2], int last[2]) {
  const double lo_d = std::floor(u - reach), hi_d = std::floor(u + reach);
  // A non-finite position (a run blowing up, which the stability guard then reports) reaches
  // no cell rather than an undefined one.
  if (!(hi_d >= lo_d) || !std::isfinite(hi_d - lo_d)) return 0;
  if (hi_d - lo_d + 1.0 >= nc) {  // in double: a huge sphere's reach overflows an int
    first[0] = 0, last[0] = nc - 1;
    return 1;
  }
  if (!periodic) {
    // Clamped in double; a sphere outside the grid's extent still reaches the edge cell.
    const double top = nc - 1;
    const int lo = static_cast<int>(std::clamp(lo_d, 0.0, top));
    const int hi = static_cast<int>(std::clamp(hi_d, 0.0, top));
    first[0] = lo, last[0] = hi;
    return 1;
  }
  int lo = static_cast<int>(lo_d), hi = static_cast<int>(hi_d);
  lo = ((lo % nc) + nc) % nc, hi = ((hi % nc) + nc) % nc;
  if (lo <= hi) {
    first[0] = lo, last[0] = hi;
    return 1;
  }
  first[0] = lo, last[0] = nc - 1;  // wraps: the cells at the top, then those from 0
  first[1] = 0, last[1] = hi;
  return 2;
}

// The partners of p: on its own level those of higher index, on every finer level all (each
// pair is found once, by its coarser member, or by its lower index within a level). A coarse
// sphere reaches over several cells of a fine grid; a fine sphere never scans a coarse grid,
// whose cells hold few spheres that each fine one would test. The order the pairs are found in
// does not matter: build_pair_list sorts each row.
template <class Emit>
void search_particle(std::int32_t p, const Grids& g, const double* x, const double* y,
                     const double* z, const double* r, const Domain& dom, double skin,
                     Emit&& emit) {
  const int lp = g.level_of[p];
  const double xp = x[p], yp = y[p], zp = z[p], rp = r[p];
  const int nlev = static_cast<int>(g.levels.size());
  for (int m = lp; m < nlev; ++m) {
    const Level& L = g.levels[m];
    if (L.members.empty()) continue;
    // A grid of 8 or more cells along an axis keeps the candidates of the cells next to p
    // within a quarter of the box unless they are across its boundary: min_image's shortcut
    // is then mostly taken; on coarser grids (the coarse level at size ratio 9) it is not, and
    // selects replace its division.
    bool quick[3], per[3];
    double len[3];
    for (int a = 0; a < 3; ++a)
      quick[a] = L.nc[a] >= 8, per[a] = dom.periodic[a], len[a] = dom.length[a];
    auto image = [quick, per, len](double d, int a) {
      return quick[a] ? min_image(d, len[a], per[a]) : min_image_for_test(d, len[a], per[a]);
    };
    // A partner is closer than rp + rmax + skin along each axis: the cells within that reach
    // of p (margin 1e-6 cell) are scanned, the others cannot hold one.
    const double h = rp + L.rmax + skin;
    int first[3][2], last[3][2], runs[3];
    const double at[3] = {xp, yp, zp};
    for (int a = 0; a < 3; ++a) {
      double u = (at[a] - L.origin[a]) * L.inv_cell[a];
      // Periodic: the image p is in (cell_coord's wrap); the reach is in cells of this axis.
      if (dom.periodic[a]) u -= L.nc[a] * std::floor(u / L.nc[a]);
      runs[a] = cell_runs(u, h * L.inv_cell[a] + 1e-6, L.nc[a], dom.periodic[a], first[a],
                          last[a]);
    }
    // In locals: emit writes memory, which could otherwise alias what the loop reads.
    const std::int32_t* mem = L.members.data();
    const double *mx = L.mx.data(), *my = L.my.data(), *mz = L.mz.data(), *mr = L.mr.data();
    const std::int32_t skip_upto = m == lp ? p : -1;  // same level: partners of higher index
    const auto scan = [&, image](std::int64_t k0, std::int64_t k1) {
      for (std::int64_t k = k0; k < k1; ++k) {
        const std::int32_t q = mem[k];
        const double dx = image(mx[k] - xp, 0);
        const double dy = image(my[k] - yp, 1);
        const double dz = image(mz[k] - zp, 2);
        const double cut = rp + mr[k] + skin;
        // One branch, rarely taken: the index test alone would be mispredicted half the time.
        if ((q > skip_upto) & (dx * dx + dy * dy + dz * dz < cut * cut)) emit(q);
      }
    };
    // Cells in a row along x are adjacent in `members`: a run of them is one scan.
    const std::int64_t* cs = L.cell_start.data();
    for (int rz = 0; rz < runs[2]; ++rz)
      for (int cz = first[2][rz]; cz <= last[2][rz]; ++cz)
        for (int ry = 0; ry < runs[1]; ++ry)
          for (int cy = first[1][ry]; cy <= last[1][ry]; ++cy) {
            const std::int64_t row = (static_cast<std::int64_t>(cz) * L.nc[1] + cy) * L.nc[0];
            for (int rx = 0; rx < runs[0]; ++rx)
              scan(cs[row + first[0][rx]], cs[row + last[0][rx] + 1]);
          }
  }
}

}  // namespace

void build_pair_list(std::int64_t n, const double* x, const double* y, const double* z,
                     const double* r, const Domain& dom, double skin, const GridOptions& opt,
                     PairList& out, bool rows_only, const PartCost* parts_cost) {
  Grids g = make_grids(n, x, y, z, r, dom, skin, opt);
  out.n_particles = n;
  out.skin = skin;
  out.row_start.assign(static_cast<std::size_t>(n + 1), 0);
  // One search per particle: block b of rows fills its own buffer, and the buffers are
  // concatenated in block order, so the list is the same for any thread count.
  const std::int64_t nb = std::max<std::int64_t>(1, std::min<std::int64_t>(n, max_threads()));
  std::vector<std::vector<std::int32_t>> part(static_cast<std::size_t>(nb));
  TAMP_HOST_PARALLEL_FOR
  for (std::int64_t b = 0; b < nb; ++b) {
    auto& buf = part[static_cast<std::size_t>(b)];
    buf.reserve(static_cast<std::size_t>(8 * (n / nb + 1)));
    for (std::int64_t p = n * b / nb; p < n * (b + 1) / nb; ++p) {
      search_particle(static_cast<std::int32_t>(p), g, x, y, z, r, dom, skin,
                      [&](std::int32_t q) { buf.push_back(q); });
      out.row_start[p + 1] = static_cast<std::int64_t>(buf.size());  // block-local for now
    }
  }
  std::vector<std::int64_t> offset(static_cast<std::size_t>(nb + 1), 0);
  for (std::int64_t b = 0; b < nb; ++b)
    offset[b + 1] = offset[b] + static_cast<std::int64_t>(part[b].size());
  const std::int64_t npairs = offset[nb];
  // Found pairs (searcher, partner) in search order, then each moved to the row of its member
  // of higher index, stably (a counting sort): the same list for any thread count.
  std::vector<std::int32_t> fi(static_cast<std::size_t>(npairs)), fj(fi.size());
  TAMP_HOST_PARALLEL_FOR
  for (std::int64_t b = 0; b < nb; ++b) {
    const auto& buf = part[static_cast<std::size_t>(b)];
    const std::int64_t p0 = n * b / nb, p1 = n * (b + 1) / nb, o = offset[b];
    std::int64_t k = o;
    for (std::int64_t p = p0; p < p1; ++p)
      for (const std::int64_t end = o + out.row_start[p + 1]; k < end; ++k) {
        const std::int32_t q = buf[static_cast<std::size_t>(k - o)];
        fi[k] = std::max(static_cast<std::int32_t>(p), q);
        fj[k] = std::min(static_cast<std::int32_t>(p), q);
      }
  }
  part.clear();
  part.shrink_to_fit();
  std::fill(out.row_start.begin(), out.row_start.end(), 0);
  for (std::int64_t k = 0; k < npairs; ++k) ++out.row_start[fi[k] + 1];
  for (std::int64_t p = 0; p < n; ++p) out.row_start[p + 1] += out.row_start[p];
  out.pair_i.resize(rows_only ? 0 : static_cast<std::size_t>(npairs));
  out.pair_j.resize(static_cast<std::size_t>(npairs));
  {
    std::vector<std::int64_t> fill(out.row_start.begin(), out.row_start.end() - 1);
    for (std::int64_t k = 0; k < npairs; ++k) {
      const std::int64_t o = fill[fi[k]]++;
      out.pair_j[o] = fj[k];
      if (!rows_only) out.pair_i[o] = fi[k];
    }
  }
  // Each row in ascending second member: an order that depends only on the pairs, not on how
  // the grids found them, so the force sums (and every result) do not change with the levels,
  // cell sizes or search direction. Rows are short (insertion sort inside std::sort).
  {
    std::int32_t* pj = out.pair_j.data();
    const std::int64_t* rs = out.row_start.data();
    TAMP_HOST_PARALLEL_FOR
    for (std::int64_t a = 0; a < n; ++a) std::sort(pj + rs[a], pj + rs[a + 1]);
  }
  if (rows_only) {
    out.trow_start.clear(), out.tpair.clear();
    out.trow_start.shrink_to_fit(), out.tpair.shrink_to_fit();
    out.pair_i.shrink_to_fit();
  } else {
    build_transpose(out, parts_cost);
  }
}

void build_transpose(PairList& out, const PartCost* parts_cost) {
  // Pairs grouped by their second member, in pair order.
  const std::int64_t n = out.n_particles, npairs = out.size();
  out.trow_start.assign(static_cast<std::size_t>(n + 1), 0);
  for (std::int64_t k = 0; k < npairs; ++k) ++out.trow_start[out.pair_j[k] + 1];
  for (std::int64_t p = 0; p < n; ++p) out.trow_start[p + 1] += out.trow_start[p];
  out.tpair.resize(static_cast<std::size_t>(npairs));
  std::vector<std::int64_t> fill(out.trow_start.begin(), out.trow_start.end() - 1);
  for (std::int64_t k = 0; k < npairs; ++k)
    out.tpair[fill[out.pair_j[k]]++] = static_cast<std::int32_t>(k);
  build_gather_parts(out, max_threads(), parts_cost);
}

namespace {
void split_foreign(PairList& out, std::int64_t T);
}  // namespace

void build_gather_parts(PairList& out, int parts, const PartCost* cost) {
  const std::int64_t n = out.n_particles, npairs = out.size();
  const std::int64_t T =
      std::max<std::int64_t>(1, std::min<std::int64_t>(parts, std::max<std::int64_t>(n, 1)));
  out.backward = true;
  for (std::int64_t a = 0; a < n && out.backward; ++a)
    for (std::int64_t p = out.row_start[a]; p < out.row_start[a + 1]; ++p)
      if (out.pair_j[p] >= a) {
        out.backward = false;
        break;
      }
  out.part_start.assign(static_cast<std::size_t>(T + 1), n);
  out.part_start[0] = 0;
  const bool weighted = cost && cost->start.size() == cost->rate.size() + 1 &&
                        cost->start.size() >= 2 && cost->start.front() == 0 &&
                        cost->start.back() == n;
  if (weighted) {
    // Boundaries where the cost of the rows before passes t / T of the total.
    const std::int64_t S = static_cast<std::int64_t>(cost->rate.size());
    auto row_cost = [&](std::int64_t a, std::int64_t& s) {
      while (s + 1 < S && a >= cost->start[s + 1]) ++s;
      return static_cast<double>(out.row_start[a + 1] - out.row_start[a]) * cost->rate[s];
    };
    double total = 0.0;
    for (std::int64_t a = 0, s = 0; a < n; ++a) total += row_cost(a, s);
    double c = 0.0;
    std::int64_t t = 1, s = 0;
    for (std::int64_t a = 0; a < n && t < T; ++a) {
      while (t < T && c >= total * static_cast<double>(t) / static_cast<double>(T))
        out.part_start[t++] = a;
      c += row_cost(a, s);
    }
  } else {  // boundaries at rows where the pair count passes t npairs / T
    std::int64_t a = 0;
    for (std::int64_t t = 1; t < T; ++t) {
      while (a < n && out.row_start[a] < t * npairs / T) ++a;
      out.part_start[t] = std::max(a, out.part_start[t - 1]);
    }
  }
  std::vector<std::int64_t> part_of(static_cast<std::size_t>(n));
  for (std::int64_t t = 0; t < T; ++t)
    for (std::int64_t b = out.part_start[t]; b < out.part_start[t + 1]; ++b) part_of[b] = t;
  // Counting sort of the foreign pairs by (part of j, before or after its rows), stable.
  out.foreign_start.assign(static_cast<std::size_t>(2 * T + 1), 0);
  auto first_pair = [&](std::int64_t t) { return out.row_start[out.part_start[t]]; };
  auto slot = [&](std::int64_t p, std::int64_t t) { return 2 * t + (p >= first_pair(t + 1)); };
  for (std::int64_t t = 0; t < T && T > 1; ++t)
    for (std::int64_t p = first_pair(t); p < first_pair(t + 1); ++p) {
      const std::int64_t u = part_of[out.pair_j[p]];
      if (u != t) ++out.foreign_start[slot(p, u) + 1];
    }
  for (std::int64_t k = 0; k < 2 * T; ++k) out.foreign_start[k + 1] += out.foreign_start[k];
  out.foreign.resize(static_cast<std::size_t>(out.foreign_start[2 * T]));
  std::vector<std::int64_t> fill(out.foreign_start.begin(), out.foreign_start.end() - 1);
  for (std::int64_t t = 0; t < T && T > 1; ++t)
    for (std::int64_t p = first_pair(t); p < first_pair(t + 1); ++p) {
      const std::int64_t u = part_of[out.pair_j[p]];
      if (u != t) out.foreign[fill[slot(p, u)]++] = static_cast<std::int32_t>(p);
    }
  split_foreign(out, T);
}

namespace {
// The slices of each part's later foreign pairs (PairList::foreign_cut, foreign_split).
void split_foreign(PairList& out, std::int64_t T) {
  const std::int64_t W = T + 1;
  out.foreign_cut.assign(static_cast<std::size_t>(T * W), 0);
  out.foreign_split.assign(static_cast<std::size_t>(T * W), 0);
  std::vector<std::int64_t> count, chunk;
  std::vector<std::int32_t> sorted;
  for (std::int64_t t = 0; t < T; ++t) {
    const std::int64_t b0 = out.part_start[t], b1 = out.part_start[t + 1];
    const std::int64_t k0 = out.foreign_start[2 * t + 1], k1 = out.foreign_start[2 * t + 2];
    std::int64_t* cut = out.foreign_cut.data() + t * W;
    std::int64_t* split = out.foreign_split.data() + t * W;
    // Slice boundaries where the count of foreign pairs of the particles before passes u / T.
    count.assign(static_cast<std::size_t>(b1 - b0), 0);
    for (std::int64_t k = k0; k < k1; ++k) ++count[out.pair_j[out.foreign[k]] - b0];
    split[0] = b0;
    std::int64_t c = 0, u = 1;
    for (std::int64_t a = b0; a < b1 && u < T; ++a) {
      while (u < T && c * T >= u * (k1 - k0)) split[u++] = a;
      c += count[a - b0];
    }
    while (u <= T) split[u++] = b1;
    // Stable counting sort of the part's foreign pairs by slice.
    chunk.assign(static_cast<std::size_t>(T + 1), 0);
    auto slice_of = [&](std::int32_t j) {
      return static_cast<std::int64_t>(std::upper_bound(split + 1, split + T, j) - (split + 1));
    };
    for (std::int64_t k = k0; k < k1; ++k) ++chunk[slice_of(out.pair_j[out.foreign[k]]) + 1];
    for (std::int64_t v = 0; v < T; ++v) chunk[v + 1] += chunk[v];
    for (std::int64_t v = 0; v <= T; ++v) cut[v] = k0 + chunk[v];
    sorted.resize(static_cast<std::size_t>(k1 - k0));
    for (std::int64_t k = k0; k < k1; ++k) {
      const std::int32_t p = out.foreign[k];
      sorted[chunk[slice_of(out.pair_j[p])]++] = p;
    }
    std::copy(sorted.begin(), sorted.end(), out.foreign.begin() + k0);
  }
}
}  // namespace

void filter_pair_list(const PairList& in, const double* x, const double* y, const double* z,
                      const double* r, const Domain& dom, double skin, PairList& out,
                      const PartCost* parts_cost) {
  const std::int64_t n = in.n_particles, np = in.size();
  out.n_particles = n;
  out.skin = skin;
  out.row_start.assign(static_cast<std::size_t>(n + 1), 0);
  std::vector<unsigned char> keep(static_cast<std::size_t>(np));
  const double Lx = dom.length[0], Ly = dom.length[1], Lz = dom.length[2];
  const bool px = dom.periodic[0], py = dom.periodic[1], pz = dom.periodic[2];
  // Pass 1: which pairs stay, counted per row; pass 2 copies them. Same list for any thread
  // count: rows keep their order and each row its pairs' order.
  TAMP_HOST_PARALLEL_FOR
  for (std::int64_t a = 0; a < n; ++a) {
    std::int64_t c = 0;
    for (std::int64_t p = in.row_start[a]; p < in.row_start[a + 1]; ++p) {
      const std::int32_t j = in.pair_j[p];
      const double dx = min_image(x[j] - x[a], Lx, px), dy = min_image(y[j] - y[a], Ly, py),
                   dz = min_image(z[j] - z[a], Lz, pz);
      const double cut = r[a] + r[j] + skin;
      const bool k = dx * dx + dy * dy + dz * dz < cut * cut;
      keep[static_cast<std::size_t>(p)] = k;
      c += k;
    }
    out.row_start[a + 1] = c;
  }
  for (std::int64_t a = 0; a < n; ++a) out.row_start[a + 1] += out.row_start[a];
  out.pair_i.resize(static_cast<std::size_t>(out.row_start[n]));
  out.pair_j.resize(static_cast<std::size_t>(out.row_start[n]));
  TAMP_HOST_PARALLEL_FOR
  for (std::int64_t a = 0; a < n; ++a) {
    std::int64_t o = out.row_start[a];
    for (std::int64_t p = in.row_start[a]; p < in.row_start[a + 1]; ++p)
      if (keep[static_cast<std::size_t>(p)]) {
        out.pair_i[o] = static_cast<std::int32_t>(a);
        out.pair_j[o++] = in.pair_j[p];
      }
  }
  build_transpose(out, parts_cost);
}

std::vector<std::pair<std::int32_t, std::int32_t>> brute_force_pairs(
    std::int64_t n, const double* x, const double* y, const double* z, const double* r,
    const Domain& dom, double skin) {
  std::vector<std::pair<std::int32_t, std::int32_t>> pairs;
  for (std::int64_t i = 0; i < n; ++i)
    for (std::int64_t j = i + 1; j < n; ++j) {
      double dx = min_image(x[j] - x[i], dom.length[0], dom.periodic[0]);
      double dy = min_image(y[j] - y[i], dom.length[1], dom.periodic[1]);
      double dz = min_image(z[j] - z[i], dom.length[2], dom.periodic[2]);
      double cut = r[i] + r[j] + skin;
      if (dx * dx + dy * dy + dz * dz < cut * cut)
        pairs.emplace_back(static_cast<std::int32_t>(i), static_cast<std::int32_t>(j));
    }
  return pairs;
}

// Row-major cells (x fastest, then y, then z): the neighbours of a particle lie within two
// slabs of cells of it, a window of a few thousand particles at N = 100 000 (a few hundred KB
// of the kernels' arrays, inside L2), where a Morton curve jumps far at its block boundaries
// (docs/performance.md, "Tuned constants").
std::vector<std::int32_t> cell_order(std::int64_t n, const double* x, const double* y,
                                     const double* z, const Domain& dom, double h) {
  const double* pos[3] = {x, y, z};
  std::array<double, 3> lo{};
  std::array<std::uint64_t, 3> nc{};
  for (int d = 0; d < 3; ++d) {
    lo[d] = dom.lo[d];
    double hi = dom.lo[d] + dom.length[d];
    for (std::int64_t i = 0; i < n; ++i) {
      if (!dom.periodic[d]) lo[d] = std::min(lo[d], pos[d][i]);
      hi = std::max(hi, pos[d][i]);
    }
    nc[d] = static_cast<std::uint64_t>(std::max(0.0, (hi - lo[d]) / h)) + 1;
  }
  std::vector<std::uint64_t> key(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    std::uint64_t c[3];
    for (int d = 0; d < 3; ++d)
      c[d] = std::min(nc[d] - 1, static_cast<std::uint64_t>(std::max(0.0, (pos[d][i] - lo[d]) / h)));
    key[i] = (c[2] * nc[1] + c[1]) * nc[0] + c[0];
  }
  std::vector<std::int32_t> perm(static_cast<std::size_t>(n));
  std::iota(perm.begin(), perm.end(), 0);
  std::sort(perm.begin(), perm.end(), [&](std::int32_t a, std::int32_t b) {
    return key[a] != key[b] ? key[a] < key[b] : a < b;
  });
  return perm;
}

}  // namespace tamp
