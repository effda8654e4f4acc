// The scene: particles, boundary (six walls and/or periodic axes), material, contact state and
// the shared time loop. Protocols (relax, compress, probe) drive it by setting wall velocities,
// the contact model and damping, and calling step().
// Its members are defined by concern: scene.cpp (forces, the step, device residency),
// scene_lists.cpp (the pair lists and when to rebuild them), scene_io.cpp (the checkpoint
// state). Beside it: spring_history.hpp (tangential springs across list changes), inertia.hpp
// (masses, critical step, stability guard), runtime/measure/reductions.hpp (sums over a scene).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "kernels/pair_forces.hpp"
#include "kernels/pair_list.hpp"
#include "kernels/particles.hpp"
#include "kernels/walls.hpp"
#include "runtime/scene/part_balance.hpp"

namespace tamp {

class StateIO;  // runtime/io/checkpoint.hpp

struct Scene {
  ParticleStore ps;
  Domain domain;          // periodic axes and their lengths
  bool has_walls = false; // six planar walls on the non-periodic axes
  WallSet walls;
  HertzMaterial material;
  double density = 2650.0;  // kg/m^3
  double mass_scaling = 1.0;  // inertia floor of the preparation (set_inertia); 1: true masses
  // Masses of the preparation proportional to the radius (set_inertia): every sphere has the
  // period of the largest one at the reference stress; false: mass_scaling's floor, if any.
  bool stiffness_masses = false;
  ContactModel model = ContactModel::Frictionless;
  bool rotation = false;    // integrate angular velocity (automatic for Mindlin models)
  double dt = 0.0;          // s
  double local_damping = 0.0;
  double skin = 0.0;        // m, pair-list skin
  // Adaptive skin (skin_max > skin_min > 0): each rebuild widens the skin by kSkinStep when
  // the list lasted fewer than kSkinShortSteps steps and narrows it when it lasted over
  // kSkinLongSteps, within [skin_min, skin_max]. Depends on step counts only, so runs stay
  // deterministic.
  double skin_min = 0.0, skin_max = 0.0;  // m
  // A quarter per rebuild: the skin follows a stage's speed within a few rebuilds.
  static constexpr double kSkinStep = 1.25;
  // The list lasts 100 to 1000 steps; 300 / 3000 rebuild less but move the store's reorders,
  // and so the sample (docs/performance.md, "Tuned constants").
  static constexpr std::int64_t kSkinShortSteps = 100, kSkinLongSteps = 1000;
  GridOptions grid;
  bool simd = true;        // SIMD pair kernel where built (bit-identical to the scalar one)
  std::string simd_isa;    // "sse2" | "avx2" | "avx512f"; empty: the best this CPU has
  int reorder_every = 10;   // reorder the store by cells every this many rebuilds (0: never)

  // Two-level Verlet list (near_skin > 0): the kernels run over `list`, the pairs of the
  // Verlet list (skin) within r_i + r_j + near_skin, refreshed from it without a grid search
  // when a particle has moved near_skin / 2. A packing holds few contacts per listed pair
  // (rattling fines, skin pairs), so the kernels skip most of the list. The near skin adapts
  // like the skin (x kSkinStep when a near list lasted under kNearShortSteps, / kSkinStep over
  // kNearLongSteps) within [near_min, near_max] and at most skin / 2; a near list that lasts
  // 2 x kNearLongSteps is refreshed
  // anyway, so that the near skin shrinks in a quasi-static stage. 0: `list` is the Verlet
  // list itself. Forces are bitwise the same either way: a dropped pair is one that exerts none.
  double near_skin = 0.0;                 // m
  double near_min = 0.0, near_max = 0.0;  // m
  // 10 / 100 gained nothing on default.toml (docs/performance.md, "Tuned constants").
  static constexpr std::int64_t kNearShortSteps = 25;
  static constexpr std::int64_t kNearLongSteps = 250;  // a near list this old shrinks the skin
  std::int64_t near_refreshes = 0;

  PairList list;
  PairState state;
  AlignedVector<std::int32_t> wall_cand;  // particles in reach of a wall, in index order
  AlignedVector<std::int32_t> wall_mask;  // per candidate: bit k set when wall k is in reach
  std::vector<double> wall_fn, wall_gap;  // per candidate x 6 walls

  std::int64_t step_count = 0;
  double time = 0.0;
  std::int64_t rebuilds = 0;
  // The gather parts of the fused pair region, balanced by measured time (no effect on
  // results; not saved in checkpoints).
  PartBalance balance;

  // Builds contact detection from scratch (keeps tangential history keyed by particle ids).
  void rebuild();
  // Switches the contact model; tangential springs start at zero when they are first needed.
  void set_model(ContactModel m);
  // Contact forces and torques at the current positions (pairs, then walls).
  void compute_forces();
  // One time step: rebuild if needed, forces, integration, wall and cell motion.
  void step();
  // Rebuilds the Verlet list when due, else refreshes the near list when due: what a time
  // loop calls before computing forces. near_d2: the largest squared displacement since the
  // near list's reference positions (near_reference), if the caller's position update measured
  // it in the same pass for these very positions (< 0: unknown, measured here).
  void update_lists(double near_d2 = -1.0);
  // The near list's reference positions (x, y, z), nullptr where there is no near list; they
  // change at every rebuild and refresh (list_generation).
  const double* near_reference(int axis) const;
  std::int64_t list_generation() const { return rebuilds + near_refreshes; }
  bool needs_rebuild() const;
  // needs_rebuild(), and for a periodic cell that changed since the last rebuild a test that
  // separates its affine map from the particles' own motion. Callers use this one.
  bool rebuild_due() const;
  // Maps the periodic axes affinely about domain.lo: length_a *= factor_a and every particle's
  // x_a -> lo_a + factor_a (x_a - lo_a), so a cell deformation is homogeneous (velocities, the
  // fluctuations about the mean flow, are kept). Non-periodic axes are left alone.
  void deform_cell(const std::array<double, 3>& factor);
  // OpenMP offload: keep particle, pair and wall arrays resident on the device from attach to
  // detach (rebuilds in between detach and re-attach around the host-side list build). Host
  // code must not read or write the arrays while attached. No-ops on the host build.
  void device_attach();
  void device_detach();
  bool device_attached() const { return attached_; }

  // Saves or loads every member, private ones included (the pair list and the reference
  // positions of the rebuild check): a loaded scene steps bitwise as the saved one would.
  void io(StateIO& a);

  bool tangential() const { return model != ContactModel::Frictionless; }
  double volume() const;  // box volume from the walls and periodic lengths, m^3
  std::array<double, 3> box_lengths() const;  // m, per axis: the cell's edge or the walls' gap
  bool periodic_cell() const {  // a periodic cell on every axis, no walls
    return !has_walls && domain.periodic[0] && domain.periodic[1] && domain.periodic[2];
  }
  void zero_velocities();
  // The particles were moved by hand: the next step() measures their displacement itself.
  void forget_motion() { step_d2_ = -1.0, step_d2_step_ = -1; }

 private:
  AlignedVector<double> x0_, y0_, z0_;
  PairList outer_;                    // the Verlet list when the near list is on
  AlignedVector<double> xn_, yn_, zn_;  // positions at the last near refresh
  std::array<double, 3> lengthn_{};
  // max |xn - x0|, m (-1: unknown): |x - x0| <= |x - xn| + this, so while that bound stays
  // under skin / 2 the rebuild test need not read x0 (lists_due).
  double near_shift_ = -1.0;
  // max |x - xn|^2 at the end of the last step(), measured by its integration as it moved the
  // particles (-1: unknown); the next step()'s list test reads it instead of a pass of its
  // own, if no other time loop stepped in between (step_count and list_generation() as they
  // were; FireStage keys its own measurement the same way). Whatever else moves the particles
  // through Scene forgets it (set_near_reference, deform_cell, io); code that writes ps.x, y, z
  // between steps must call forget_motion().
  double step_d2_ = -1.0;
  std::int64_t step_d2_step_ = -1, step_d2_gen_ = -1;
  AlignedVector<double> step_d2_slots_;  // kPartSecondsStride per thread
  std::int64_t last_near_step_ = 0;
  bool near_on_ = false;              // list is a near list of outer_
  void refresh_near();
  bool near_due() const;
  bool near_adaptive() const { return near_max > near_min && near_min > 0.0; }
  bool near_quiet() const;  // adaptive, above near_min and unrefreshed for 2 x kNearLongSteps
  int lists_due(double near_d2 = -1.0) const;  // 2: rebuild, 1: refresh the near list, 0: neither
  double wall_shift() const;  // largest wall move since the last rebuild, m
  void set_near_reference();  // positions, cell and step of the near list just made
  // Whether a pair apart by more than r_i + r_j + margin at the reference state (positions,
  // cell lengths) may touch now.
  bool moved_beyond(const AlignedVector<double>& x0, const AlignedVector<double>& y0,
                    const AlignedVector<double>& z0, const std::array<double, 3>& length0,
                    double margin) const;
  WallSet walls0_;
  std::array<double, 3> length0_{};  // domain.length at the last rebuild
  std::int64_t last_rebuild_step_ = 0;
  mutable double rmax_ = -1.0;  // largest radius, cached for the rebuild test (< 0: unknown)
  bool built_ = false;
  bool state_tangential_ = false;
  bool attached_ = false;
  // compute_forces(); with `integrate`, also the step's integration where the fused pair
  // region could do it (returns whether it did), each thread then writing the largest
  // squared displacement of its particles from `motion_ref` (if not null: x, y, z) to its
  // slot of step_d2_slots_.
  bool forces(bool integrate, const double* const* motion_ref = nullptr);
  template <class F>
  void for_each_device_array(F&& f);
};

// Branch vector from sphere i to sphere j (minimum image in a periodic cell), m; on raw
// arrays, for loops that would otherwise reload each vector's data every pair.
inline std::array<double, 3> pair_branch(const double* x, const double* y, const double* z,
                                         std::int32_t i, std::int32_t j, const MinImage& box) {
  return {min_image(x[j] - x[i], box.lx, box.px), min_image(y[j] - y[i], box.ly, box.py),
          min_image(z[j] - z[i], box.lz, box.pz)};
}

// The branch vector of list pair p, from its first member to its second.
inline std::array<double, 3> pair_branch(const Scene& s, const MinImage& box, std::int64_t p) {
  return pair_branch(s.ps.x.data(), s.ps.y.data(), s.ps.z.data(), s.list.pair_i[p],
                     s.list.pair_j[p], box);
}

}  // namespace tamp
