#include "runtime/scene/scene.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include "kernels/device.hpp"
#include "kernels/integrate.hpp"
#include "kernels/pair_forces_simd.hpp"
#include "kernels/parallel.hpp"
#include "runtime/io/checkpoint.hpp"

namespace tamp {

namespace {
// One touching pair's tangential spring, kept across list rebuilds.
struct SpringRecord {
  std::uint64_t key;
  double s[3];  // tangential force on the member of lower id
};
std::uint64_t pair_key(std::int32_t a, std::int32_t b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b));
  const auto hi = static_cast<std::uint64_t>(std::max(a, b));
  return lo << 32 | hi;
}

// Tangential history of the touching pairs, keyed by the user's particle ids so it survives
// reordering and list changes, in pair order.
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

// A pair list's arrays under "NAME.*" (rows_only: row_start and pair_j, the rest left out).
void io_pair_list(StateIO& a, const std::string& name, PairList& l, bool rows_only) {
  a(name + ".n_particles", l.n_particles);
  a(name + ".row_start", l.row_start);
  if (!rows_only) a(name + ".pair_i", l.pair_i);
  a(name + ".pair_j", l.pair_j);
  if (!rows_only) {
    a(name + ".trow_start", l.trow_start);
    a(name + ".tpair", l.tpair);
  }
  a(name + ".skin", l.skin);
}

// One step of the adaptive rule shared by the skin and the near skin.
double adapt(double v, std::int64_t lasted, std::int64_t short_steps, std::int64_t long_steps,
             double lo, double hi) {
  if (lasted < short_steps) return std::min(v * Scene::kSkinStep, hi);
  if (lasted > long_steps) return std::max(v / Scene::kSkinStep, lo);
  return v;
}
}  // namespace

double Scene::volume() const {
  const auto l = box_lengths();
  return l[0] * l[1] * l[2];
}

std::array<double, 3> Scene::box_lengths() const {
  std::array<double, 3> l{};
  for (int a = 0; a < 3; ++a) l[a] = domain.periodic[a] ? domain.length[a] : walls.length(a);
  return l;
}

void Scene::deform_cell(const std::array<double, 3>& factor) {
  forget_motion();
  double* pos[3] = {ps.x.data(), ps.y.data(), ps.z.data()};
  for (int a = 0; a < 3; ++a) {
    if (!domain.periodic[a] || factor[a] == 1.0) continue;
    affine_map(pos[a], ps.n, domain.lo[a], factor[a]);
    domain.length[a] *= factor[a];
  }
}

void Scene::zero_velocities() {
  for (auto* a : {&ps.vx, &ps.vy, &ps.vz, &ps.wx, &ps.wy, &ps.wz})
    std::fill(a->begin(), a->end(), 0.0);
}

void Scene::set_model(ContactModel m) {
  model = m;
  if (tangential()) rotation = true;
  if (tangential() && !state_tangential_) {
    // Springs start at zero: the probe switches models on a prepared, frictionless sample.
    const std::int64_t np = list.size();
    for (auto* a : {&state.qx, &state.qy, &state.qz, &state.ov, &state.sx, &state.sy, &state.sz})
      a->assign(padded_size(static_cast<std::size_t>(np)), 0.0);
    state_tangential_ = true;
  }
}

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

template <class F>
void Scene::for_each_device_array(F&& f) {
  for (auto* a : ps.double_arrays()) f(*a);
  f(list.row_start), f(list.pair_i), f(list.pair_j), f(list.trow_start), f(list.tpair);
  for (auto* a : {&state.fx, &state.fy, &state.fz, &state.fn, &state.qx, &state.qy,
                  &state.qz, &state.ov, &state.sx, &state.sy, &state.sz})
    f(*a);
  f(wall_cand), f(wall_mask), f(x0_), f(y0_), f(z0_), f(xn_), f(yn_), f(zn_);
}

void Scene::device_attach() {
  if (attached_) return;
  if (!built_) rebuild();
  for_each_device_array([](auto& a) { device_enter(a); });
  attached_ = true;
}

void Scene::device_detach() {
  if (!attached_) return;
  for_each_device_array([](auto& a) { device_exit(a); });
  attached_ = false;
}

void Scene::io(StateIO& a) {
  // The host copies must be current: an attached scene is detached for the io and re-attached.
  const bool reattach = attached_;
  device_detach();
  a("ps.n", ps.n);
  // Names in the order of ParticleStore::double_arrays(); a new array must be named here.
  static const char* const names[] = {"x",  "y",  "z",  "vx", "vy", "vz",     "wx",       "wy",
                                      "wz", "fx", "fy", "fz", "tx", "ty", "tz", "radius",
                                      "inv_mass", "inv_inertia"};
  const auto arrays = ps.double_arrays();
  if (arrays.size() != std::size(names))
    throw std::logic_error("Scene::io: ParticleStore has an array without a checkpoint name");
  for (std::size_t k = 0; k < arrays.size(); ++k) a(std::string("ps.") + names[k], *arrays[k]);
  a("ps.fraction", ps.fraction);
  a("ps.id", ps.id);
  a("domain.periodic", domain.periodic);
  a("domain.lo", domain.lo);
  a("domain.length", domain.length);
  // Checkpoints written before the deforming cell have a fixed one.
  if (a.saving() || a.has("domain.rate")) a("domain.rate", domain.rate);
  if (a.saving() || a.has("length0")) a("length0", length0_);
  else length0_ = domain.length;
  a("has_walls", has_walls);
  a("walls.position", walls.position);
  a("walls.velocity", walls.velocity);
  a("material.shear_modulus", material.shear_modulus);
  a("material.poisson_ratio", material.poisson_ratio);
  a("material.friction", material.friction);
  a("material.normal_damping", material.normal_damping);
  a("material.tangential_damping", material.tangential_damping);
  a("density", density);
  if (a.saving() || a.has("mass_scaling")) a("mass_scaling", mass_scaling);
  if (a.saving() || a.has("stiffness_masses")) {
    int v = stiffness_masses;
    a("stiffness_masses", v);
    stiffness_masses = v != 0;
  }
  int m = static_cast<int>(model);
  a("model", m);
  if (m < 0 || m >= static_cast<int>(kContactModels.size()))
    throw std::runtime_error("checkpoint: unknown contact model " + std::to_string(m));
  model = static_cast<ContactModel>(m);
  a("rotation", rotation);
  a("dt", dt);
  a("local_damping", local_damping);
  a("skin", skin);
  if (a.saving() || a.has("skin_min")) {
    a("skin_min", skin_min);
    a("skin_max", skin_max);
    a("last_rebuild_step", last_rebuild_step_);
  }
  a("grid.multilevel", grid.multilevel);
  a("grid.level_ratio", grid.level_ratio);
  a("grid.max_levels", grid.max_levels);
  a("reorder_every", reorder_every);
  io_pair_list(a, "list", list, false);
  if (!a.saving()) {
    build_gather_parts(list, max_threads());
    balance.reset();
  }
  // Checkpoints written before the near list have none: `list` is their Verlet list.
  if (a.saving() || a.has("near_on")) {
    a("near_on", near_on_);
    a("near_skin", near_skin);
    a("near_min", near_min);
    a("near_max", near_max);
    a("near_refreshes", near_refreshes);
    a("last_near_step", last_near_step_);
    a("lengthn", lengthn_);
    a("xn", xn_);
    a("yn", yn_);
    a("zn", zn_);
    io_pair_list(a, "outer", outer_, true);  // rows only (build_pair_list rows_only)
  } else {
    near_on_ = false;
  }
  // The torque factors (state.qx..ov) are not saved: every step overwrites them before the
  // gather reads them (checkpoints before them hold the six torque arrays, ignored here).
  for (auto [name, arr] : {std::pair{"fx", &state.fx}, {"fy", &state.fy}, {"fz", &state.fz},
                           {"fn", &state.fn}, {"sx", &state.sx}, {"sy", &state.sy},
                           {"sz", &state.sz}})
    a(std::string("state.") + name, *arr);
  if (!a.saving())
    for (auto* q : {&state.qx, &state.qy, &state.qz, &state.ov}) q->assign(state.sx.size(), 0.0);
  a("wall_cand", wall_cand);
  // Checkpoints before the wall masks: every candidate checks all six walls.
  if (a.saving() || a.has("wall_mask")) a("wall_mask", wall_mask);
  else wall_mask.assign(wall_cand.size(), 63);
  a("wall_fn", wall_fn);
  a("wall_gap", wall_gap);
  a("step_count", step_count);
  a("time", time);
  a("rebuilds", rebuilds);
  a("x0", x0_);
  a("y0", y0_);
  a("z0", z0_);
  if (!a.saving()) near_shift_ = -1.0;  // unknown until the next refresh: the exact test
  if (!a.saving()) forget_motion();
  a("walls0.position", walls0_.position);
  a("walls0.velocity", walls0_.velocity);
  a("built", built_);
  a("state_tangential", state_tangential_);
  if (reattach) device_attach();
}

namespace {
// Particles [b0, b1) advanced by one step (Scene::step's integrate, for one thread's share).
void integrate_part(Scene& s, std::int64_t b0, std::int64_t b1) {
  const bool damped = s.local_damping > 0.0;
  if (s.rotation) {
    if (damped) integrate_range<true, true>(s.ps, s.dt, s.local_damping, b0, b1);
    else integrate_range<true, false>(s.ps, s.dt, s.local_damping, b0, b1);
  } else {
    if (damped) integrate_range<false, true>(s.ps, s.dt, s.local_damping, b0, b1);
    else integrate_range<false, false>(s.ps, s.dt, s.local_damping, b0, b1);
  }
}

// integrate_part and the largest squared displacement from (rx, ry, rz) at the new positions.
double integrate_part_measured(Scene& s, const double* rx, const double* ry, const double* rz,
                               std::int64_t b0, std::int64_t b1) {
  const double dt = s.dt, a = s.local_damping;
  ParticleStore& p = s.ps;
  if (s.rotation)
    return a > 0.0 ? integrate_range_measured<true, true>(p, dt, a, rx, ry, rz, b0, b1)
                   : integrate_range_measured<true, false>(p, dt, a, rx, ry, rz, b0, b1);
  return a > 0.0 ? integrate_range_measured<false, true>(p, dt, a, rx, ry, rz, b0, b1)
                 : integrate_range_measured<false, false>(p, dt, a, rx, ry, rz, b0, b1);
}

// Pair forces of model M and their sums into the particles' forces (and torques); returns
// whether the fused region ran, which added the wall forces too (each part for its
// particles) and, with `integrate`, advanced the particles once every force was final (no
// other parallel region a step).
template <class M>
bool pair_forces_for(Scene& s, bool viscous, PairState& st, bool integrate,
                     const double* const* ref, double* d2_slots) {
  if (viscous) {
    pair_forces<M, true>(s.list, s.ps, s.domain, s.material, s.dt, st);
  } else {
#if !defined(TAMP_OFFLOAD)
    if (s.simd) {
      Scene* sp = &s;
      const auto walls = [sp](std::int64_t b0, std::int64_t b1) {  // none: an empty range
        if (sp->has_walls)
          wall_forces_range<false>(sp->wall_cand, sp->wall_mask, sp->walls, sp->material,
                                   sp->ps, sp->wall_fn.data(), sp->wall_gap.data(), b0, b1);
      };
      const double *rx = ref ? ref[0] : nullptr, *ry = ref ? ref[1] : nullptr,
                   *rz = ref ? ref[2] : nullptr;
      const auto advance = [sp, rx, ry, rz, d2_slots](std::int64_t i0, std::int64_t i1) {
        // Measured in the same pass as the translation.
        if (d2_slots)
          d2_slots[kPartSecondsStride * thread_num()] =
              integrate_part_measured(*sp, rx, ry, rz, i0, i1);
        else
          integrate_part(*sp, i0, i1);
      };
      double* const seconds = s.balance.seconds(s.list);
      if (integrate ? pair_forces_gathered<M>(s.list, s.ps, s.domain, s.material, s.dt, st,
                                              s.simd_isa.c_str(), walls, seconds, advance)
                    : pair_forces_gathered<M>(s.list, s.ps, s.domain, s.material, s.dt, st,
                                              s.simd_isa.c_str(), walls, seconds))
        return true;
      pair_forces_fast<M>(s.list, s.ps, s.domain, s.material, s.dt, st, s.simd_isa.c_str());
    } else
#endif
      pair_forces<M, false>(s.list, s.ps, s.domain, s.material, s.dt, st);
  }
  gather_forces<M::tangential>(s.list, st, s.ps);
  return false;
}
}  // namespace

void Scene::compute_forces() { forces(false); }

bool Scene::forces(bool integrate, const double* const* motion_ref) {
  const bool visc = material.normal_damping > 0.0 || material.tangential_damping > 0.0;
  double* const slots = integrate && motion_ref ? step_d2_slots_.data() : nullptr;
  const bool fused = with_model(model, [&](auto tag) {
    return pair_forces_for<decltype(tag)>(*this, visc, state, integrate, motion_ref, slots);
  });
  if (has_walls && !wall_cand.empty() && !fused) {
    if (visc)
      wall_forces<true>(wall_cand, wall_mask, walls, material, ps, wall_fn.data(), wall_gap.data());
    else
      wall_forces<false>(wall_cand, wall_mask, walls, material, ps, wall_fn.data(), wall_gap.data());
  }
  balance.after_step(list);
  return fused && integrate;
}

void Scene::step() {
  const bool known = step_d2_step_ == step_count && step_d2_gen_ == list_generation();
  const double d2 = known ? step_d2_ : -1.0;
  forget_motion();
  if (const int due = lists_due(d2)) {
    const bool was_attached = attached_;
    device_detach();
    if (due == 2) rebuild();
    else refresh_near();
    if (was_attached) device_attach();
  }
  // The integration measures the displacement the next step's list test needs, where that
  // test reads it (a near list, a fixed cell) and nothing moves the particles after it.
  const bool measure = near_on_ && xn_.size() == ps.x.size() &&
                       domain.rate == std::array<double, 3>{};
  const double* const ref[3] = {xn_.data(), yn_.data(), zn_.data()};
  const std::int64_t T = max_threads();
  if (measure) step_d2_slots_.assign(static_cast<std::size_t>(T * kPartSecondsStride), 0.0);
  if (forces(/*integrate=*/true, measure ? ref : nullptr)) {
    if (measure) {
      double m = 0.0;
      for (std::int64_t t = 0; t < T; ++t) m = std::max(m, step_d2_slots_[t * kPartSecondsStride]);
      step_d2_ = m;
      step_d2_step_ = step_count + 1;  // the count this step ends with
      step_d2_gen_ = list_generation();
    }
  } else {
    if (rotation) integrate<true>(ps, dt, local_damping);
    else integrate<false>(ps, dt, local_damping);
  }
  if (has_walls)
    for (int k = 0; k < 6; ++k) walls.position[k] += walls.velocity[k] * dt;
  if (domain.rate != std::array<double, 3>{})
    deform_cell({1.0 + domain.rate[0] * dt, 1.0 + domain.rate[1] * dt, 1.0 + domain.rate[2] * dt});
  ++step_count;
  time += dt;
}

// ---------------------------------------------------------------------------------------
namespace {
struct Sum3 {
  double a = 0, b = 0, c = 0;
  Sum3& operator+=(const Sum3& o) {
    a += o.a;
    b += o.b;
    c += o.c;
    return *this;
  }
};
struct Sum9 {
  double m[9] = {};
  Sum9& operator+=(const Sum9& o) {
    for (int k = 0; k < 9; ++k) m[k] += o.m[k];
    return *this;
  }
};
}  // namespace

std::int64_t count_contacts(const Scene& s) {
  const double* fn = s.state.fn.data();
  return static_cast<std::int64_t>(
      block_sum<double>(s.list.size(), [&](std::int64_t p) { return fn[p] > 0.0 ? 1.0 : 0.0; }));
}

double kinetic_energy(const Scene& s) {
  const ParticleStore& ps = s.ps;
  return block_sum<double>(ps.n, [&](std::int64_t i) {
    double e = 0.5 * (ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i]) /
               ps.inv_mass[i];
    if (s.rotation)
      e += 0.5 * (ps.wx[i] * ps.wx[i] + ps.wy[i] * ps.wy[i] + ps.wz[i] * ps.wz[i]) /
           ps.inv_inertia[i];
    return e;
  });
}

double elastic_energy(const Scene& s) {
  const ParticleStore& ps = s.ps;
  const MinImage box(s.domain);
  const HertzMaterial& m = s.material;
  double e = block_sum<double>(s.list.size(), [&](std::int64_t p) {
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const auto [dx, dy, dz] = pair_branch(s, box, p);
    const double ov = ps.radius[i] + ps.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
    if (ov <= 0.0) return 0.0;
    const double reff = effective_radius(ps.radius[i], ps.radius[j]);
    double u = law::normal_energy(hertz_normal_force(m, reff, ov), ov);
    if (s.tangential() && !s.state.sx.empty())
      u += law::spring_energy(s.state.sx[p], s.state.sy[p], s.state.sz[p],
                              mindlin_tangential_stiffness(m, reff, ov));
    return u;
  });
  if (s.has_walls) {
    const std::int64_t nc = static_cast<std::int64_t>(s.wall_cand.size());
    e += block_sum<double>(nc, [&](std::int64_t k) {
      const std::int32_t i = s.wall_cand[k];
      double u = 0.0;
      for (int w = 0; w < 6; ++w) {
        const int a = w / 2;
        const double pos = a == 0 ? ps.x[i] : (a == 1 ? ps.y[i] : ps.z[i]);
        const double gap = (w % 2 == 0 ? 1.0 : -1.0) * (pos - s.walls.position[w]);
        const double ov = ps.radius[i] - gap;
        if (ov > 0.0) u += law::normal_energy(hertz_normal_force(m, ps.radius[i], ov), ov);
      }
      return u;
    });
  }
  return e;
}

double unbalanced_ratio(const Scene& s) {
  const ParticleStore& ps = s.ps;
  const double net = block_sum<double>(ps.n, [&](std::int64_t i) {
    return std::sqrt(ps.fx[i] * ps.fx[i] + ps.fy[i] * ps.fy[i] + ps.fz[i] * ps.fz[i]);
  });
  const PairState& st = s.state;
  Sum3 c = block_sum<Sum3>(s.list.size(), [&](std::int64_t p) {
    if (st.fn[p] <= 0.0) return Sum3{};
    return Sum3{std::sqrt(st.fx[p] * st.fx[p] + st.fy[p] * st.fy[p] + st.fz[p] * st.fz[p]), 1.0,
                0.0};
  });
  Sum3 w = block_sum<Sum3>(static_cast<std::int64_t>(s.wall_fn.size()), [&](std::int64_t k) {
    return s.wall_fn[k] > 0.0 ? Sum3{s.wall_fn[k], 1.0, 0.0} : Sum3{};
  });
  const double ncontacts = c.b + w.b;
  if (ps.n == 0 || ncontacts == 0.0) return 0.0;
  const double mean_contact = (c.a + w.a) / ncontacts;
  return (net / ps.n) / mean_contact;
}

Mat3 love_weber_stress(const Scene& s, bool include_walls) {
  const PairState& st = s.state;
  const MinImage box(s.domain);
  Sum9 t = block_sum<Sum9>(s.list.size(), [&](std::int64_t p) {
    Sum9 r;
    if (st.fn[p] <= 0.0) return r;
    const std::array<double, 3> l = pair_branch(s, box, p);
    const double f[3] = {-st.fx[p], -st.fy[p], -st.fz[p]};  // force on j
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) r.m[3 * a + b] = f[a] * l[b];
    return r;
  });
  if (include_walls && s.has_walls) {
    Sum9 w = block_sum<Sum9>(static_cast<std::int64_t>(s.wall_fn.size()), [&](std::int64_t k) {
      Sum9 r;
      const int a = static_cast<int>(k % 6) / 2;
      // Branch from the centre to the wall plane (gap) times the wall's normal force.
      if (s.wall_fn[k] > 0.0) r.m[4 * a] = s.wall_fn[k] * s.wall_gap[k];
      return r;
    });
    t += w;
  }
  const double v = s.volume();
  Mat3 out{};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) out[a][b] = t.m[3 * a + b] / v;
  return out;
}

std::array<double, 6> wall_forces_total(const Scene& s) {
  std::array<double, 6> out{};
  if (!s.has_walls) return out;
  // One pass for all six walls (a parallel region costs microseconds at this size); each
  // component is summed in the same blocks and order as a per-wall sum would.
  const std::int64_t nc = static_cast<std::int64_t>(s.wall_cand.size());
  const WallSum6 t = block_sum<WallSum6>(nc, wall_force_terms(s));
  for (int w = 0; w < 6; ++w) out[w] = t.w[w];
  return out;
}

std::vector<std::int32_t> contacts_per_particle(const Scene& s) {
  std::vector<std::int32_t> z(static_cast<std::size_t>(s.ps.n), 0);
  for (std::int64_t p = 0; p < s.list.size(); ++p)
    if (s.state.fn[p] > 0.0) {
      ++z[s.list.pair_i[p]];
      ++z[s.list.pair_j[p]];
    }
  return z;
}

double critical_time_step(const Scene& s) {
  const ParticleStore& ps = s.ps;
  const MinImage box(s.domain);
  const std::int64_t n = ps.n;
  std::vector<double> kn(static_cast<std::size_t>(n), 0.0), kt(static_cast<std::size_t>(n), 0.0),
      kr(static_cast<std::size_t>(n), 0.0);
  for (std::int64_t p = 0; p < s.list.size(); ++p) {
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const auto [dx, dy, dz] = pair_branch(s, box, p);
    const double ov = ps.radius[i] + ps.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
    if (ov <= 0.0) continue;
    const double reff = effective_radius(ps.radius[i], ps.radius[j]);
    const double k = hertz_normal_stiffness(s.material, reff, ov);
    kn[i] += k;
    kn[j] += k;
    if (s.tangential()) {
      const double t = mindlin_tangential_stiffness(s.material, reff, ov);
      kt[i] += t;
      kt[j] += t;
      kr[i] += t * ps.radius[i] * ps.radius[i];
      kr[j] += t * ps.radius[j] * ps.radius[j];
    }
  }
  for (std::size_t k = 0; k < s.wall_cand.size(); ++k)
    for (int w = 0; w < 6; ++w) {
      const std::int32_t i = s.wall_cand[k];
      const double ov = ps.radius[i] - s.wall_gap[6 * k + w];
      if (ov > 0.0) kn[i] += hertz_normal_stiffness(s.material, ps.radius[i], ov);
    }
  double dt = 1e300;
  for (std::int64_t i = 0; i < n; ++i) {
    const double k = kn[i] + kt[i];
    if (k > 0.0) dt = std::min(dt, std::sqrt(1.0 / (ps.inv_mass[i] * k)));
    if (kr[i] > 0.0) dt = std::min(dt, std::sqrt(1.0 / (ps.inv_inertia[i] * kr[i])));
  }
  return dt;
}

void set_inertia(Scene& s, double mass_scaling, bool stiffness) {
  ParticleStore& ps = s.ps;
  double rmin = 1e300, rmax = 0.0;
  for (std::int64_t i = 0; i < ps.n; ++i)
    rmin = std::min(rmin, ps.radius[i]), rmax = std::max(rmax, ps.radius[i]);
  // Density scaling: the lightest sphere at mass_scaling times the density.
  const double floor = sphere_mass(rmin, mass_scaling * s.density);
  const double per_radius = sphere_mass_coefficient(s.density) * rmax * rmax;  // kg/m
  for (std::int64_t i = 0; i < ps.n; ++i) {
    const double r = ps.radius[i];
    ps.set_sphere(i, r, s.density);
    const double m = stiffness ? per_radius * r : floor;
    if ((stiffness || mass_scaling > 1.0) && 1.0 / ps.inv_mass[i] < m) {
      ps.inv_mass[i] = 1.0 / m;
      ps.inv_inertia[i] = 1.0 / sphere_inertia(m, r);
    }
  }
  s.mass_scaling = stiffness ? 1.0 : mass_scaling;
  s.stiffness_masses = stiffness;
}

void stability_guard(const Scene& s, bool speeds) {
  const ParticleStore& ps = s.ps;
  double rmin = 1e300;
  for (std::int64_t i = 0; i < ps.n; ++i) rmin = std::min(rmin, ps.radius[i]);
  const double bad = block_max(ps.n, [&](std::int64_t i) {
    const double v[6] = {ps.x[i], ps.y[i], ps.z[i], ps.vx[i], ps.vy[i], ps.vz[i]};
    for (double q : v)
      if (!std::isfinite(q)) return 1e300;
    return std::sqrt(ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i]);
  });
  std::ostringstream msg;
  if (bad >= 1e300) {
    msg << "non-finite particle state at step " << s.step_count
        << ": the integration diverged (likely cause: time step " << s.dt
        << " s above the critical step; lower prepare.time_step_safety)";
    throw InstabilityError(msg.str());
  }
  if (speeds && bad * s.dt > 0.1 * rmin) {
    const double dtc = critical_time_step(s);
    msg << "velocity blow-up at step " << s.step_count << ": a particle moved "
        << bad * s.dt / rmin << " of the smallest radius in one step (time step " << s.dt
        << " s, critical estimate " << dtc << " s";
    msg << (s.dt > dtc ? "; likely cause: time step above critical: lower "
                         "prepare.time_step_safety)"
                       : ")");
    throw InstabilityError(msg.str());
  }
}

}  // namespace tamp
