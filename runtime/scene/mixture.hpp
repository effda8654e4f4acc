// Gap-graded sand-gravel mixtures: the particle sizes and random initial placement of the paper's
// samples (step 1 of its protocol), and the mass-based particle size distribution with Cu.
//
// Sizes: two fractions, coarse (mean diameter Dc) and fines (mean Df = Dc / PSR), each with
// diameters uniform BY NUMBER in [size_lo, size_hi] x its mean (the paper's [2/3 D, 4/3 D]).
// Fines content FC is the fines' share of the solid MASS (one density for both fractions, so
// mass ~ d^3).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "runtime/io/config.hpp"

namespace tamp {

// All lengths in m. Validation (generate_mixture) throws std::invalid_argument for FC outside
// [0, 1], psr < 1, particles < 2, non-positive or non-finite sizes, size_lo > size_hi, or
// initial_solid_fraction outside (0, 0.74) (0.74: densest sphere packing).
struct MixtureSpec {
  double fines_content = 0.3;                 // FC, fines' share of solid mass, 0..1
  double psr = 7.5;                           // Dc / Df, mean diameters
  double coarse_diameter = 0.015;             // Dc, m
  double size_lo = 0.6667, size_hi = 1.3333;  // diameter range / fraction mean, uniform by number
  long particles = 20000;
  std::uint64_t seed = 1;
  double initial_solid_fraction = 0.35;  // sets the box edge; overlaps are removed by relaxation
};

// Structure of arrays, coarse particles first (indices 0..n_coarse-1), then fines.
struct Mixture {
  std::vector<double> x, y, z, radius;  // m
  std::vector<int32_t> fraction;        // 0 coarse, 1 fines
  double box_edge = 0;                  // cubic box [0, L]^3, m
  double achieved_fc = 0;               // fines' mass share of the sampled diameters
  long n_coarse = 0, n_fines = 0;
};

// Deterministic in spec (incl. seed). The RNG (runtime/scene/rng.hpp) draws, in this order:
//   1. `particles` candidate coarse diameters, 2. `particles` candidate fines diameters,
//   3. x, y, z of every particle in storage order (coarse first, then fines).
// Split: with prefix sums of d^3 over both candidate streams, n_fines in [0, N] is chosen to
// minimise |FC(n_fines) - FC_req| (first minimum), using the first n_fines fines candidates and
// the first N - n_fines coarse ones. FC = 0 gives all coarse, FC = 1 all fines. The achieved FC
// misses the request by at most half the FC change of swapping one coarse for one fine particle.
// Box: L = (solid volume / initial_solid_fraction)^(1/3); centres uniform in [r, L - r]^3 (large
// overlaps allowed). Throws std::invalid_argument if the largest sphere does not fit (L < d_max).
Mixture generate_mixture(const MixtureSpec& spec);

// A representative sample: its box's shortest edge L at least box_dmax x the largest diameter
// (Zhu, Nie, Gong et al. 2020, binary mixtures) and box_d50 x d50 (Gu et al. 2016).
struct RevCriteria {
  double box_dmax = 5.8, box_d50 = 11.5;
};

// The fewest spheres that fill a cube meeting `rev` at solid fraction `solid_fraction`, from
// the spec's size distributions (continuous, by mass; spec.particles is not read): the edge is
// max(box_dmax d_max, box_d50 d50), d_max = size_hi x Dc (Df when FC = 1), d50 where the mass
// passing reaches one half (the coarse end of a gap that sits exactly at one half). Throws
// std::invalid_argument for a solid fraction outside (0, 1), a count above 5e7 (the config's
// limit) and the spec's own rules but the particle count.
long rev_particles(const MixtureSpec& spec, const RevCriteria& rev, double solid_fraction);

// The spec of a config's sample, sample.particles = "rev" resolved by rev_particles.
MixtureSpec mixture_spec(const SampleConfig& sample);

// How a box of edges `box` (m) measures against `rev` for spheres of these diameters (m): L is
// the shortest edge, d_max the largest diameter, d50 interpolated on the mass-passing curve even
// across a gap. One warning per criterion missed, worded
//   "box edge L = ... m is below 5.8 d_max (5.8 x ... m = ... m): G0 may depend on the sample size"
//   "box edge L = ... m is below 11.5 d50 (...): G0 may depend on the sample size".
struct SampleSize {
  double box_over_dmax = 0, box_over_d50 = 0;
  std::vector<std::string> warnings;
};
SampleSize sample_size(const std::vector<double>& diameters, const std::array<double, 3>& box,
                       const RevCriteria& rev);

// Mass-passing curve and characteristic diameters of a set of spheres of one density.
struct PsdStats {
  std::vector<double> diameter, passing;  // sorted diameters (m); cumulative mass fraction 0..1
  double d10, d30, d50, d60;              // m; NaN when undefined
  double cu;                              // d60 / d10; NaN when undefined
  bool cu_defined;
  std::string cu_note;  // why Cu is undefined; empty when defined
};

// passing[i] = mass of spheres 0..i / total mass (the sieve convention: passing at d_i includes
// d_i). d_x interpolates diameter linearly in passing between neighbouring points; x at or below
// passing[0] gives diameter[0].
//
// Gap rule (gap-graded curves, where the curve is flat between the largest fine and the smallest
// coarse): a gap lies between sorted neighbours i, i+1 whenever d[i+1] / d[i] > kGapRatio = 1.2
// (both sides then hold mass by construction). Within one fraction uniform in [2/3, 4/3] x mean,
// neighbour ratios that large need only a handful of particles; between the fractions it happens
// for PSR > 2.4 (the ranges touch at PSR 2). The plateau level is P = passing[i]. A d_x is
// undefined (NaN) when |x - P| <= t, t = max(0.005, m[i+1] / M), the larger of
//   - 0.5 %-points, the reading resolution of a measured grading curve, and
//   - the mass share of the (coarser) particle just above the gap: the interpolation segment
//     across the gap spans [P, P + m[i+1]/M], and the discrete fraction split puts the sampled
//     plateau within about one such share of the requested FC.
// So at PSR 7.5, FC = 10 % leaves d10 and FC = 60 % leaves d60 undefined (as the paper states),
// while at FC = 30 % both are defined. Cu = d60 / d10 is undefined when either is; cu_note says
// which and why. Empty input: all NaN with a note. Throws std::invalid_argument for a
// non-positive or non-finite diameter.
PsdStats psd_stats(const std::vector<double>& diameters);

}  // namespace tamp
