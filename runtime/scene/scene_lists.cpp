// Scene's contact detection: the Verlet and near lists, the tests that decide when to rebuild
// or refresh them, and the rebuild itself.
#include "runtime/scene/scene.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "kernels/integrate.hpp"
#include "runtime/scene/spring_history.hpp"

namespace tamp {

namespace {
// One step of the adaptive rule shared by the skin and the near skin.
double adapt(double v, std::int64_t lasted, std::int64_t short_steps, std::int64_t long_steps,
             double lo, double hi) {
  if (lasted < short_steps) return std::min(v * Scene::kSkinStep, hi);
  if (lasted > long_steps) return std::max(v / Scene::kSkinStep, lo);
  return v;
}
}  // namespace

void Scene::rebuild() {
  if (built_ && skin_max > skin_min && skin_min > 0.0)
    skin = adapt(skin, step_count - last_rebuild_step_, kSkinShortSteps, kSkinLongSteps, skin_min,
                 skin_max);
  // A periodic cell bounds the skin: the pair list needs edges of 2 (2 r_max + skin), and a
  // stress-controlled cell shrinks (a smaller skin costs rebuilds, never contacts).
  if (domain.periodic[0] || domain.periodic[1] || domain.periodic[2]) {
    const double rmax =
        ps.n > 0 ? *std::max_element(ps.radius.begin(), ps.radius.begin() + ps.n) : 0.0;
    for (int a = 0; a < 3; ++a)
      if (domain.periodic[a]) skin = std::min(skin, 0.5 * domain.length[a] - 2.0 * rmax);
    skin = std::max(skin, 0.0);
  }
  last_rebuild_step_ = step_count;
  // 1. Tangential history.
  std::vector<SpringRecord> hist;
  if (built_ && state_tangential_) hist = collect_history(*this);
  // 2. Wrap periodic coordinates into the primary cell.
  double* pos[3] = {ps.x.data(), ps.y.data(), ps.z.data()};
  for (int a = 0; a < 3; ++a) {
    if (!domain.periodic[a]) continue;
    const double lo = domain.lo[a], L = domain.length[a];
    for (std::int64_t i = 0; i < ps.n; ++i) {
      double t = pos[a][i] - lo;
      t -= L * std::floor(t / L);
      if (t >= L) t -= L;
      pos[a][i] = lo + t;
    }
  }
  // 3. Reorder by cells of one mean diameter so neighbours are near in memory.
  if (reorder_every > 0 && rebuilds % reorder_every == 0) {
    double rmean = 0.0;
    for (std::int64_t i = 0; i < ps.n; ++i) rmean += ps.radius[i];
    rmean = ps.n > 0 ? rmean / ps.n : 1.0;
    Domain d = domain;
    for (int a = 0; a < 3; ++a)
      if (!domain.periodic[a]) d.lo[a] = has_walls ? walls.position[2 * a] : 0.0;
    ps.permute(cell_order(ps.n, ps.x.data(), ps.y.data(), ps.z.data(), d, 2.0 * rmean));
    balance.reset();
  }
  // 4. Pair lists and per-pair state. The old ones go first (the history is saved): a
  // rebuild then needs no more memory than a step.
  list = PairList{};
  outer_ = PairList{};
  state = PairState{};
  near_skin = std::min(near_skin, 0.5 * skin);
  near_on_ = near_skin > 0.0;
  if (near_on_) {
    build_pair_list(ps.n, ps.x.data(), ps.y.data(), ps.z.data(), ps.radius.data(), domain, skin,
                    grid, outer_, /*rows_only=*/true);
    filter_pair_list(outer_, ps.x.data(), ps.y.data(), ps.z.data(), ps.radius.data(), domain,
                     near_skin, list, balance.cost(ps.n));
    set_near_reference();
  } else {
    build_pair_list(ps.n, ps.x.data(), ps.y.data(), ps.z.data(), ps.radius.data(), domain, skin,
                    grid, list, false, balance.cost(ps.n));
  }
  balance.new_list();
  state.resize(list.size(), state_tangential_);
  restore_history(hist, *this);
  // 5. Wall candidates and the reference state for the displacement check.
  if (has_walls) wall_candidates(ps, walls, skin, wall_cand, wall_mask);
  else wall_cand.clear(), wall_mask.clear();
  wall_fn.assign(6 * wall_cand.size(), 0.0);
  wall_gap.assign(6 * wall_cand.size(), 0.0);
  // Gaps of the walls a candidate cannot reach (outside its mask): the kernel never writes
  // them, and their value (> r + skin now, > r until the next rebuild) reads as no contact.
  const double* at[3] = {ps.x.data(), ps.y.data(), ps.z.data()};  // after the reorder
  for (std::size_t c = 0; c < wall_cand.size(); ++c)
    for (int w = 0; w < 6; ++w) {
      const double sign = w % 2 == 0 ? 1.0 : -1.0;
      wall_gap[6 * c + w] = sign * (at[w / 2][wall_cand[c]] - walls.position[w]);
    }
  x0_ = ps.x;
  y0_ = ps.y;
  z0_ = ps.z;
  near_shift_ = near_on_ ? 0.0 : -1.0;  // xn is x0 now
  walls0_ = walls;
  length0_ = domain.length;
  rmax_ = -1.0;  // radii may have changed; recomputed when first needed
  built_ = true;
  ++rebuilds;
}

void Scene::refresh_near() {
  if (near_adaptive())
    near_skin =
        adapt(near_skin, step_count - last_near_step_, kNearShortSteps, kNearLongSteps, near_min,
              near_max);
  near_skin = std::min(near_skin, 0.5 * skin);
  std::vector<SpringRecord> hist;
  if (state_tangential_) hist = collect_history(*this);
  filter_pair_list(outer_, ps.x.data(), ps.y.data(), ps.z.data(), ps.radius.data(), domain,
                   near_skin, list, balance.cost(ps.n));
  balance.new_list();
  state.resize(list.size(), state_tangential_);
  restore_history(hist, *this);
  set_near_reference();
  near_shift_ = x0_.size() == xn_.size()
                    ? std::sqrt(max_squared_displacement(ps, x0_.data(), y0_.data(), z0_.data()))
                    : -1.0;
  ++near_refreshes;
}

void Scene::set_near_reference() {
  forget_motion();
  xn_ = ps.x, yn_ = ps.y, zn_ = ps.z;
  lengthn_ = domain.length;
  last_near_step_ = step_count;
}

const double* Scene::near_reference(int axis) const {
  if (!near_on_ || xn_.size() != ps.x.size()) return nullptr;
  return (axis == 0 ? xn_ : axis == 1 ? yn_ : zn_).data();
}

int Scene::lists_due(double near_d2) const {
  // The common case in one pass over the positions: a near list, walls or a fixed cell.
  if (near_on_ && built_ && x0_.size() == ps.x.size() && xn_.size() == ps.x.size() &&
      domain.length == length0_ && domain.length == lengthn_) {
    const double half = 0.5 * skin;
    double d0 = 0.0, d1 = 0.0;
    // The bound |x - xn| + max |xn - x0| under skin / 2, with a margin far above rounding,
    // decides as the exact test would, reading two reference arrays fewer; when it does not
    // settle it, the exact displacement from x0 does.
    if (near_shift_ >= 0.0 && wall_shift() <= half) {
      d1 = near_d2 >= 0.0 ? near_d2
                          : max_squared_displacement(ps, xn_.data(), yn_.data(), zn_.data());
      if (std::sqrt(d1) + near_shift_ >= half * (1.0 - 1e-9))
        d0 = max_squared_displacement(ps, x0_.data(), y0_.data(), z0_.data());
    } else {
      max_squared_displacements(ps, x0_.data(), y0_.data(), z0_.data(), xn_.data(), yn_.data(),
                                zn_.data(), d0, d1);
    }
    if (std::max(std::sqrt(d0), wall_shift()) > half) return 2;
    return std::sqrt(d1) > 0.5 * near_skin || near_quiet() ? 1 : 0;
  }
  if (rebuild_due()) return 2;
  return near_due() || near_quiet() ? 1 : 0;
}

bool Scene::near_quiet() const {
  // No refresh for twice the adaptive rule's long interval: refresh anyway, so that the near
  // skin shrinks (a quasi-static probe otherwise keeps the compression's wide one, and its
  // skin pairs, to the end). A refresh keeps every pair that can touch: no force changes.
  return near_on_ && near_adaptive() && near_skin > near_min &&
         step_count - last_near_step_ >= 2 * kNearLongSteps;
}

void Scene::update_lists(double near_d2) {
  const int due = lists_due(near_d2);
  if (due == 2) rebuild();
  else if (due == 1) refresh_near();
}

bool Scene::needs_rebuild() const {
  if (!built_ || x0_.size() != ps.x.size()) return true;
  const double d2 = max_squared_displacement(ps, x0_.data(), y0_.data(), z0_.data());
  return std::max(std::sqrt(d2), wall_shift()) > 0.5 * skin;
}

double Scene::wall_shift() const {
  double w = 0.0;
  if (has_walls)
    for (int k = 0; k < 6; ++k) w = std::max(w, std::fabs(walls.position[k] - walls0_.position[k]));
  return w;
}

bool Scene::rebuild_due() const {
  if (!built_ || x0_.size() != ps.x.size() || domain.length == length0_) return needs_rebuild();
  if (has_walls && needs_rebuild()) return true;
  return moved_beyond(x0_, y0_, z0_, length0_, skin);
}

bool Scene::near_due() const {
  if (!near_on_) return false;
  if (xn_.size() != ps.x.size()) return true;
  if (domain.length == lengthn_)
    return std::sqrt(max_squared_displacement(ps, xn_.data(), yn_.data(), zn_.data())) >
           0.5 * near_skin;
  return moved_beyond(xn_, yn_, zn_, lengthn_, near_skin);
}

bool Scene::moved_beyond(const AlignedVector<double>& x0, const AlignedVector<double>& y0,
                         const AlignedVector<double>& z0, const std::array<double, 3>& length0,
                         double margin) const {
  // The cell deformed since the reference: split each displacement into the cell's affine
  // map x -> lo + s (x0 - lo), s = L / L0 per periodic axis, and the rest w. A pair apart by
  // |r0| >= ri + rj + margin in every image is now at s r0 + (w_j - w_i) (the map moves
  // images with the cell), so it cannot touch while 2 max|w| + (1 - s_min) (2 rmax + margin)
  // <= margin.
  double o[3], sc[3], smin = 1.0;
  for (int a = 0; a < 3; ++a) {
    o[a] = domain.periodic[a] ? domain.lo[a] : 0.0;
    sc[a] = domain.periodic[a] ? domain.length[a] / length0[a] : 1.0;
    smin = std::min(smin, sc[a]);
  }
  if (rmax_ < 0.0)
    rmax_ = ps.n > 0 ? *std::max_element(ps.radius.begin(), ps.radius.end()) : 0.0;
  const double w = std::sqrt(
      max_squared_nonaffine_displacement(ps, x0.data(), y0.data(), z0.data(), o, o, sc));
  return 2.0 * w + (1.0 - smin) * (2.0 * rmax_ + margin) > margin;
}

}  // namespace tamp
