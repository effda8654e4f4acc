// Run configuration: TOML (DESIGN.md "Config (contract)") read into plain structs, SI units.
// Each key is range-checked as it is read (the table in config.cpp); the ranges are stated
// beside each member here.
#pragma once
#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tamp {

// Always one line: "FILE: section.key: problem", "FILE:LINE: TOML syntax error: ...",
// "FILE: cannot open config file", or "--set section.key=value: problem".
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct MaterialConfig {
  double density = 2650.0;          // kg/m^3, > 0
  double shear_modulus = 29.0e9;    // Pa, > 0
  double poisson_ratio = 0.15;      // in (-1, 0.5)
  double friction = 0.0;            // Coulomb coefficient during preparation, >= 0
  double normal_damping = 0.0;      // viscous, fraction of critical, [0, 1]; 0 = off
  double tangential_damping = 0.0;  // viscous, fraction of critical, [0, 1]; 0 = off
  bool operator==(const MaterialConfig&) const = default;
};

inline constexpr long kRevParticles = 0;  // sample.particles = "rev"

struct SampleConfig {
  double fines_content = 0.30;                    // mass fraction, [0, 1]
  double psr = 7.5;                               // coarse / fines mean diameter, >= 1
  double coarse_diameter = 0.015;                 // m, > 0
  std::array<double, 2> size_range = {0.6667, 1.3333};  // x mean diameter, 0 < lo <= hi
  // [2, 5e7], or kRevParticles (TOML "rev"): the count rev_particles (runtime/scene/mixture.hpp)
  // gives for a prepared box meeting rev_box_dmax and rev_box_d50 at rev_solid_fraction.
  long particles = 20000;
  long seed = 1;                                  // >= 0
  std::string boundary = "walls";                 // "walls" | "periodic"
  // Optional packing file to start from. A relative path in a config file is resolved against
  // that file's directory; one given with --set is taken as is (relative to the working dir).
  std::string packing = "";
  double initial_solid_fraction = 0.35;  // of the generated cloud, in (0, 0.74)
  // Representative sample: the prepared box's shortest edge over the largest diameter and over
  // d50 (the run warns below them; "rev" sizes the sample to meet them), and the solid fraction
  // assumed for the prepared sample when sizing it, in (0, 1): above the densest sample measured
  // (0.736), so that the shortest edge, up to 1.3 % below the box's mean edge, meets them too.
  double rev_box_dmax = 5.8, rev_box_d50 = 11.5, rev_solid_fraction = 0.82;
  bool operator==(const SampleConfig&) const = default;
};

struct PrepareConfig {
  double confining_stress = 200.0e3;  // Pa, > 0
  double local_damping = 0.7;         // [0, 1)
  double unbalanced_ratio = 1.0e-5;   // equilibrium criterion, > 0
  double stress_tolerance = 1.0e-3;   // relative, > 0
  long relax_steps = 20000;           // >= 0
  long relax_reset_interval = 10;     // >= 1
  double time_step_safety = 0.3;      // fraction of the critical step, (0, 2]
  // Density scaling of relax and compression: every sphere lighter than mass_scaling x the
  // lightest one gets that mass (moment of inertia 0.4 m r^2 with it); >= 1, 1 = off. The
  // probe and every reported quantity use the true masses (material.density).
  double mass_scaling = 1.0;
  // "true" | "stiffness" (method "fire"): once the unbalanced ratio is below
  // stiffness_masses_below, FIRE goes on with masses proportional to the radius, every sphere
  // at the largest one's critical period (set_inertia); the probe and every reported quantity
  // use the true masses. With "stiffness", mass_scaling is not used.
  std::string masses = "true";
  double stiffness_masses_below = 1.0e-2;  // (0, 1)
  long max_steps = 2000000;           // time-out, >= 1
  double servo_gain = 0.5;            // dimensionless (PFC wall servo relaxation), > 0
  double max_wall_speed = 0.0;        // m/s, >= 0; 0 = automatic
  double skin = 0.0;                  // m, Verlet skin, >= 0; 0 = automatic
  std::string method = "fire";        // "fire" | "dynamic"
  long check_interval = 100;          // steps between convergence checks, >= 1
  bool operator==(const PrepareConfig&) const = default;
};

struct ProbeConfig {
  double shear_strain = 1.0e-5;    // (0, 0.01)
  bool sliding = false;
  double strain_rate = 0.0;        // 1/s, >= 0; 0 = automatic
  std::string method = "dynamic";  // "dynamic" | "linear"
  long max_steps = 2000000;        // >= 1
  bool operator==(const ProbeConfig&) const = default;
};

struct OutputConfig {
  long history_interval = 100;  // steps between history rows, >= 1
  bool progress = true;
  double checkpoint_interval = 600.0;  // s of wall time between checkpoints, >= 0; 0 = off
  long checkpoint_steps = 0;           // steps between checkpoints (for tests), >= 0; 0 = off
  bool operator==(const OutputConfig&) const = default;
};

struct Config {
  MaterialConfig material;
  SampleConfig sample;
  PrepareConfig prepare;
  ProbeConfig probe;
  OutputConfig output;
  std::string source;  // file path, or the source name given to parse_config
  std::string text;    // config_to_toml of this config: the TOML as run, overrides applied
  bool operator==(const Config&) const = default;
};

// overrides: "section.key=value", value read as a TOML value (0.3, 20000, true, "walls",
// [0.5, 1.5]); anything that is not valid TOML (a bare word, a path) is taken as a string.
// Overrides apply in order, after the file.
Config load_config(const std::string& path, const std::vector<std::string>& overrides = {});
// source_name names the text in messages; base_dir resolves a relative sample.packing.
Config parse_config(const std::string& text, const std::string& source_name,
                    const std::vector<std::string>& overrides = {},
                    const std::string& base_dir = ".");
// Canonical TOML of every key, in schema order; parse_config of it gives back the same values.
std::string config_to_toml(const Config& config);
// The keys ("section.key", schema order) whose values differ between a and b, each with both
// values: "sample.psr (2.0 vs 3.0)".
std::vector<std::string> differing_keys(const Config& a, const Config& b);
// Whether an entry of differing_keys is a step budget (prepare.max_steps, probe.max_steps): a
// budget only stops a stage that has not converged, so a run that finished within a budget
// gives the same result under any budget at least that large.
bool is_step_budget(const std::string& difference);

// DESIGN.md "Sweep grid (contract)".
struct SweepGrid {
  std::string base_path;           // the base config, resolved against the grid file's dir
  std::vector<std::string> fixed;  // "section.key=value" from [set], in file order
  // From [grid], in file order: key and each value as a canonical TOML literal.
  std::vector<std::pair<std::string, std::vector<std::string>>> axes;
  // [more_seeds] (optional): "sample.seed" values run at a point (one combination of the other
  // axes) only where G0 over the point's [grid] seeds spreads by more than g0_spread
  // ((max - min) / |mean|, dimensionless); canonical literals, in file order.
  std::vector<std::string> more_seeds;
  double g0_spread = 0;
};

// Keys and values of [set], [grid] and [more_seeds] are checked against the config schema (same
// messages); a grid of more than kMaxSweepRuns runs, [more_seeds] included, is refused.
inline constexpr std::size_t kMaxSweepRuns = 10000;
SweepGrid load_sweep_grid(const std::string& path);
// Cartesian product: one list of "key=value" overrides per run, fixed first, then one per axis;
// the last axis varies fastest.
std::vector<std::vector<std::string>> expand_grid(const SweepGrid& grid);

}  // namespace tamp
