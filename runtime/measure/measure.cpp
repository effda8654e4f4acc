#include "runtime/measure/measure.hpp"

#include <cmath>
#include <limits>

namespace tamp {

ContactCounts count_from_pairs(std::int64_t n, const std::vector<std::int32_t>& fraction,
                               const std::vector<std::pair<std::int32_t, std::int32_t>>& pairs,
                               const std::vector<std::int32_t>& wall_contacts) {
  ContactCounts c;
  c.np = n;
  c.nc = static_cast<std::int64_t>(pairs.size());
  std::vector<std::int32_t> z(static_cast<std::size_t>(n), 0);
  for (auto [i, j] : pairs) {
    ++z[i];
    ++z[j];
    const int f = fraction[i] + fraction[j];
    (f == 0 ? c.coarse_coarse : f == 1 ? c.coarse_fine : c.fine_fine)++;
  }
  for (std::int64_t i = 0; i < n; ++i) {
    if (z[i] == 0) ++c.np0, ++c.np0_by_fraction[fraction[i]];
    if (z[i] == 1) ++c.np1, ++c.np1_by_fraction[fraction[i]];
  }
  const std::int64_t denom = c.np - c.np0 - c.np1;
  c.cn_m = denom > 0 ? static_cast<double>(2 * c.nc - c.np1) / static_cast<double>(denom)
                     : std::numeric_limits<double>::quiet_NaN();
  // Recursive rattler removal: drop particles with < 4 contacts among the remaining ones.
  std::vector<char> active(static_cast<std::size_t>(n), 1);
  for (bool changed = true; changed;) {
    changed = false;
    std::vector<std::int32_t> za(static_cast<std::size_t>(n), 0);
    if (!wall_contacts.empty()) za = wall_contacts;
    for (auto [i, j] : pairs)
      if (active[i] && active[j]) ++za[i], ++za[j];
    for (std::int64_t i = 0; i < n; ++i)
      if (active[i] && za[i] < 4) active[i] = 0, changed = true;
    if (!changed) {
      std::int64_t na = 0, zs = 0;
      for (std::int64_t i = 0; i < n; ++i)
        if (active[i]) ++na, zs += za[i];
      c.n_rattlers = n - na;
      c.cn_rattler_free = na > 0 ? static_cast<double>(zs) / na : 0.0;
    }
  }
  return c;
}

ContactCounts contact_counts(const Scene& s) {
  std::vector<std::pair<std::int32_t, std::int32_t>> pairs;
  for (std::int64_t p = 0; p < s.list.size(); ++p)
    if (s.state.fn[p] > 0.0) pairs.emplace_back(s.list.pair_i[p], s.list.pair_j[p]);
  std::vector<std::int32_t> frac(s.ps.fraction.begin(), s.ps.fraction.begin() + s.ps.n);
  std::vector<std::int32_t> walls(static_cast<std::size_t>(s.ps.n), 0);
  for (std::size_t c = 0; c < s.wall_cand.size(); ++c)
    for (int w = 0; w < 6; ++w) walls[s.wall_cand[c]] += s.wall_fn[6 * c + w] > 0.0;
  return count_from_pairs(s.ps.n, frac, pairs, walls);
}

SampleState sample_state(const Scene& s) {
  SampleState st;
  for (std::int64_t i = 0; i < s.ps.n; ++i) st.solid_volume += sphere_volume(s.ps.radius[i]);
  st.box_volume = s.volume();
  st.void_ratio = st.box_volume / st.solid_volume - 1.0;
  if (s.has_walls) {
    const auto f = wall_forces_total(s);
    for (int a = 0; a < 3; ++a)
      st.wall_stress[a] = 0.5 * (f[2 * a] / s.walls.area(2 * a) + f[2 * a + 1] / s.walls.area(2 * a + 1));
    st.mean_stress = (st.wall_stress[0] + st.wall_stress[1] + st.wall_stress[2]) / 3.0;
  }
  st.contact_stress = love_weber_stress(s, true);
  if (!s.has_walls)
    st.mean_stress = (st.contact_stress[0][0] + st.contact_stress[1][1] + st.contact_stress[2][2]) / 3.0;
  st.unbalanced_ratio = unbalanced_ratio(s);
  st.kinetic_energy = kinetic_energy(s);
  st.elastic_energy = elastic_energy(s);
  return st;
}

}  // namespace tamp
