// Isotropic compression by FIRE energy minimisation (docs/protocol.md, step 3, method "fire").
#pragma once
#include <array>
#include <cstdint>

#include "runtime/io/config.hpp"
#include "runtime/stages/stage.hpp"

namespace tamp {

// The same end state by FIRE energy minimisation (Bitzek et al. 2006, with the FIRE 2.0
// restart of Guenole et al. 2020) of the enthalpy U + sigma0 V: particles and the six walls are
// the degrees of freedom; a wall's generalised force is its contact force minus sigma0 A.
// For a periodic cell the three edge lengths L_a replace the walls (the particles mapped
// affinely as they change), with generalised force A_a (sigma_aa - sigma0), A_a = V / L_a and
// sigma the Love-Weber stress, and mass M / 12 (M the particles' mass): the dynamics of a pair
// of opposite walls of mass M / 6. Reaches the same two equilibrium criteria.
class FireStage : public Stage {
 public:
  explicit FireStage(const PrepareConfig& p) : Stage(StageKind::Compress, "compress"), p_(p) {}
  void begin(Scene& s) override;
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO& a) override;
 private:
  bool converged(Scene& s, Progress& pr);  // the check every check_interval steps
  PrepareConfig p_;
  double alpha_ = 0.0;       // velocity mixing
  long n_pos_ = 0;           // steps since the power last turned negative
  double dt_max_ = 0.0, dt_ = 0.0;  // s
  std::array<double, 6> wv_{};      // outward wall speeds (cell: the first 3, dL_a/dt), m/s
  double wall_mass_ = 0.0;          // kg, of a wall or a cell edge
  // max |x - xn|^2 (m^2) from the last update's own pass, for the positions of step
  // near_step_ and the near list of generation near_gen_ (Scene::update_lists' near_d2).
  double near_d2_ = -1.0;
  std::int64_t near_step_ = -1, near_gen_ = -1;
};

// FireStage from its start to its end; throws std::runtime_error on time-out.
StageTiming compress_fire(Scene& s, const PrepareConfig& p, History& h, Progress& pr);

}  // namespace tamp
