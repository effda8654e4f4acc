// The drained triaxial probe along z and its G0 (docs/protocol.md, step 4).
#pragma once
#include <array>
#include <limits>
#include <nlohmann/json.hpp>

#include "runtime/stages/servo.hpp"
#include "runtime/io/config.hpp"
#include "runtime/stages/stage.hpp"

namespace tamp {

// The probe's duration at the automatic strain rate, in elastic-wave transits of the sample:
// the quasi-static flag asks for 20 (ProbeStage::finish), and the wave speed is an estimate.
inline constexpr double kProbeTransitTimes = 50.0;

struct ProbeResult {
  double G0 = 0.0;          // Pa, d_sigma1 / (2 gamma), wall stresses (periodic cell: contact)
  double G0_contact = 0.0;  // Pa, same from the Love-Weber contact stress
  double gamma = 0.0, d_eps1 = 0.0, d_eps2 = 0.0, d_eps3 = 0.0, d_sigma1 = 0.0;
  double strain_rate = 0.0;          // 1/s, axial
  double max_kinetic_ratio = 0.0;    // max kinetic / elastic energy during the probe
  double max_unbalanced_ratio = 0.0;
  // Probe duration in elastic-wave transits of the sample (automatic rate: kProbeTransitTimes);
  // NaN for the static linear probe.
  double transit_times = std::numeric_limits<double>::quiet_NaN();
  bool quasi_static = true;
  StageTiming timing;
};
// Drained triaxial probe along z: axial walls strain at a constant rate, lateral walls hold
// the confining stress by servo, contacts switch to Hertz-Mindlin (springs start at zero;
// frictionless when sliding is allowed at zero friction: no springs, torques or rotations).
// A negative shear_strain probes in axial extension (the amplitude study of docs/methods.md).
// In a periodic cell the edge Lz strains at the rate and the cell servo holds sigma_xx and
// sigma_yy; sigma1 is the cell's Love-Weber stress, so G0 = G0_contact, and with no second
// stress measure the quasi-static flag rests on the kinetic energy alone.
class ProbeStage : public Stage {
 public:
  // Reads the probe, the confining stress, servo gain and local damping of the preparation,
  // and the material's friction.
  explicit ProbeStage(const Config& c);
  void begin(Scene& s) override;
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO& a) override;
  const ProbeResult& result() const { return res_; }  // complete once step() returned true
  void report(nlohmann::json& summary) const override;
 private:
  void finish(Scene& s);
  ProbeConfig p_;
  PrepareConfig prepare_;
  double friction_;
  ProbeResult res_;
  Servo servo_;
  CellServo cell_servo_;  // instead of servo_ for a periodic cell
  std::array<double, 3> L0_{};  // m, box lengths at the start
  double s1_0_ = 0.0;           // Pa, axial wall stress at the start
  double lw0_zz_ = 0.0;         // Pa, axial Love-Weber stress at the start
  double v_axial_ = 0.0;        // m/s
  double e_el0_ = 0.0;          // J, elastic energy at the start
};
// ProbeStage from its start to its end; throws std::runtime_error on time-out.
ProbeResult triaxial_probe(Scene& s, const Config& c, History& h, Progress& pr);

// The probe's summary fields (G0, gamma, d_sigma1, ..., docs/manual.md "Summary fields").
void report_probe(const ProbeResult& r, nlohmann::json& summary);

}  // namespace tamp
