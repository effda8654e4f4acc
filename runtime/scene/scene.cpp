#include "runtime/scene/scene.hpp"

#include <algorithm>

#include "kernels/device.hpp"
#include "kernels/integrate.hpp"
#include "kernels/pair_forces_simd.hpp"
#include "kernels/parallel.hpp"

namespace tamp {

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

}  // namespace tamp
