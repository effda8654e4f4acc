// The one way to make a Scene from spheres: `tamp run`, `tamp bench-scene`, the benchmarks and
// the tests all call build_scene, so that the tests step the scene a run steps.
#pragma once
#include <array>
#include <cstdint>
#include <span>

#include "kernels/contact_law.hpp"
#include "runtime/io/config.hpp"
#include "runtime/scene/scene.hpp"

namespace tamp {

// Spheres in the user's order (views of equal length: the caller keeps the arrays).
struct SphereArrays {
  std::span<const double> x, y, z, r;           // m
  std::span<const std::int32_t> fraction = {};  // 0 coarse, 1 fines; empty: all coarse
};

enum class Boundary { Walls, PeriodicCell };

struct SceneSpec {
  std::array<double, 3> box{};  // m, from the origin: the walls' gaps or the cell's edges
  Boundary boundary = Boundary::Walls;
  HertzMaterial material;       // the paper's (Table 1) unless set
  double density = 2650.0;      // kg/m^3
  // Verlet skin, m. 0: automatic, as `tamp run` (prepare.skin = 0): 0.2 r_min to start,
  // adapting within [0.2, 1.6] r_min, so that fast rattlers (FIRE) do not force a rebuild every
  // few dozen steps while quasi-static stages keep a thin one. > 0: this skin throughout.
  double skin = 0.0;
  // The near list's skin to start, as a fraction of the skin (0: no near list). With the
  // automatic skin it adapts within [0.02, 0.8] r_min (a quasi-static probe, FIRE's rattlers).
  double near_factor = 0.25;
  ContactModel model = ContactModel::Frictionless;
  // The cell will be compressed (`tamp run`): refuse one whose pair list would not fit even at
  // the densest sphere packing. false: a fixed cell, which the pair list itself checks.
  bool cell_shrinks = true;
};

// The config's material (Hertz constants and density) in spec.
void set_material(SceneSpec& spec, const MaterialConfig& m);

// The scene of these spheres: material, masses from the radii, boundary, skins and model; not
// yet built (the first step or rebuild() builds its lists). Throws std::invalid_argument (one
// line, naming no key) for a shrinking periodic cell too small for the pair list.
Scene build_scene(const SphereArrays& spheres, const SceneSpec& spec);

}  // namespace tamp
