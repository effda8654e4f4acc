#include "runtime/run/bench_scene.hpp"

#include <chrono>
#include <omp.h>
#include <string>

#include "kernels/pair_forces_simd.hpp"
#include "runtime/scene/scene_builder.hpp"

namespace tamp {

BenchResult run_bench_scene(const Packing& p, const BenchOptions& o) {
  omp_set_num_threads(o.threads);
  double rmin = 1e300, rsum = 0.0;
  for (double r : p.r) rmin = std::min(rmin, r), rsum += r;
  const double skin = o.skin_factor * 2.0 * rsum / static_cast<double>(p.size());
  const ContactModel model =
      o.mode == "frictionless" ? ContactModel::Frictionless : ContactModel::MindlinNoSlip;
  // The paper's material in the packing's box, as a fixed periodic cell.
  SceneSpec spec;
  spec.box = p.box;
  spec.boundary = Boundary::PeriodicCell;
  spec.cell_shrinks = false;
  spec.skin = skin;
  spec.near_factor = o.near_factor;
  spec.model = model;
  Scene s = build_scene({p.x, p.y, p.z, p.r}, spec);
  s.grid.multilevel = o.multilevel;
  s.simd = o.simd != "off";
  s.simd_isa = o.simd == "auto" || o.simd == "off" ? "" : o.simd;
  s.dt = o.dt > 0 ? o.dt : 0.2 * rayleigh_time(rmin, s.density, s.material.shear_modulus,
                                               s.material.poisson_ratio);
  s.rebuild();
  s.compute_forces();
  BenchResult r;
  r.n = s.ps.n;
  r.dt = s.dt;
  r.contacts = count_contacts(s);
  r.stress = love_weber_stress(s, false);
  // Plain DEM reads nothing on the host between rebuilds: keep the arrays on the device.
  s.device_attach();
  const auto t0 = std::chrono::steady_clock::now();
  for (long k = 0; k < o.steps; ++k) s.step();
  const auto t1 = std::chrono::steady_clock::now();
  s.device_detach();
  r.wall_s = std::chrono::duration<double>(t1 - t0).count();
  r.steps = o.steps;
#if defined(TAMP_OFFLOAD)
  r.kernel = "offload";
#else
  r.kernel = s.simd ? simd_arch_name(s.simd_isa.c_str()) : "scalar";
#endif
  r.rebuilds = s.rebuilds;
  r.near_refreshes = s.near_refreshes;
  r.near_pairs = s.list.size();
  r.part_moves = s.balance.moves();
  r.particle_steps_per_s = r.wall_s > 0 ? static_cast<double>(r.n) * o.steps / r.wall_s : 0.0;
  return r;
}

}  // namespace tamp
