// Scene's checkpoint state: every member saved and loaded through a StateIO.
#include "runtime/scene/scene.hpp"

#include <iterator>
#include <stdexcept>
#include <string>

#include "kernels/parallel.hpp"
#include "runtime/io/checkpoint.hpp"

namespace tamp {

namespace {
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
}  // namespace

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

}  // namespace tamp
