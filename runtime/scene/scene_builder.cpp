#include "runtime/scene/scene_builder.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tamp {

namespace {
// The automatic skins, in smallest radii (SceneSpec::skin, near_factor): a thin skin to start
// and in quasi-static stages, up to 8 x as wide so that FIRE's fast rattlers do not force a
// rebuild every few dozen steps; the near skin down to a tenth of the thinnest skin.
constexpr double kAutoSkinMin = 0.2, kAutoSkinMax = 1.6;
constexpr double kAutoNearMin = 0.02, kAutoNearMax = 0.8;
}  // namespace

void set_material(SceneSpec& spec, const MaterialConfig& m) {
  spec.density = m.density;
  spec.material.shear_modulus = m.shear_modulus;
  spec.material.poisson_ratio = m.poisson_ratio;
  spec.material.friction = m.friction;
  spec.material.normal_damping = m.normal_damping;
  spec.material.tangential_damping = m.tangential_damping;
}

Scene build_scene(const SphereArrays& sp, const SceneSpec& spec) {
  const std::span<const double> r = sp.r;
  Scene s;
  s.material = spec.material;
  s.density = spec.density;
  s.ps.resize(static_cast<std::int64_t>(r.size()));
  for (std::size_t i = 0; i < r.size(); ++i) {
    s.ps.x[i] = sp.x[i], s.ps.y[i] = sp.y[i], s.ps.z[i] = sp.z[i];
    s.ps.set_sphere(static_cast<std::int64_t>(i), r[i], s.density);
    s.ps.fraction[i] = sp.fraction.empty() ? 0 : sp.fraction[i];
  }
  const bool automatic = spec.skin <= 0.0;
  const double rmin = r.empty() ? 0.0 : *std::min_element(r.begin(), r.end());
  s.skin = automatic ? kAutoSkinMin * rmin : spec.skin;
  if (automatic) s.skin_min = kAutoSkinMin * rmin, s.skin_max = kAutoSkinMax * rmin;
  s.near_skin = spec.near_factor * s.skin;
  if (automatic && spec.near_factor > 0.0)
    s.near_min = kAutoNearMin * rmin, s.near_max = kAutoNearMax * rmin;
  const std::array<double, 3>& box = spec.box;
  if (spec.boundary == Boundary::PeriodicCell) {
    // The cell [0, box) replaces the walls. Compression shrinks it, at most to the densest
    // sphere packing (0.74), where the pair list still needs an edge of twice the cut-off.
    s.domain.periodic = {true, true, true};
    s.domain.lo = {0.0, 0.0, 0.0};
    s.domain.length = box;
    if (spec.cell_shrinks && !r.empty()) {
      const double rmax = *std::max_element(r.begin(), r.end());
      double solid = 0.0;
      for (double ri : r) solid += sphere_volume(ri);
      const double densest = std::min({box[0], box[1], box[2]}) *
                             std::cbrt(solid / (box[0] * box[1] * box[2]) / 0.74);
      const double need = 2.0 * (2.0 * rmax + s.skin);
      if (densest < need)
        throw std::invalid_argument("a periodic cell of " + std::to_string(r.size()) +
                                    " spheres would shrink to an edge of " +
                                    std::to_string(densest) +
                                    " m, below twice the contact cut-off 2 (2 r_max + skin) = " +
                                    std::to_string(need) + " m");
    }
  } else {
    s.has_walls = true;
    s.walls.position = {0.0, box[0], 0.0, box[1], 0.0, box[2]};
  }
  s.set_model(spec.model);
  return s;
}

}  // namespace tamp
