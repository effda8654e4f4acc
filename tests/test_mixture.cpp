// Tests for runtime/scene/mixture.{hpp,cpp}: the generated mixtures and their PSD.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "runtime/scene/mixture.hpp"

namespace tamp {
namespace {

// ---------------------------------------------------------------------------------------------
// Mixture generation.
// ---------------------------------------------------------------------------------------------

double cube(double v) { return v * v * v; }

struct FractionMass {
  double fines = 0, coarse = 0;  // sums of d^3
};

FractionMass fraction_mass(const Mixture& m) {
  FractionMass fm;
  for (std::size_t i = 0; i < m.radius.size(); ++i)
    (m.fraction[i] == 1 ? fm.fines : fm.coarse) += cube(2.0 * m.radius[i]);
  return fm;
}

// Largest possible |achieved FC - requested FC|. FC(n_f) rises monotonically from 0 to 1, and
// the generator picks the n_f closest to the request, so the miss is at most half the larger of
// the two steps next to the chosen n_f. Swapping one coarse (mass mc) for one fine (mf) from
// fines mass F and coarse mass C (total T) changes FC by (mf C + F mc) / (T T'), T' the new
// total: mostly mf / T at low FC and mc / T at high FC, one particle of the relevant fraction
// relative to the total. Here mf, mc and T' take their worst cases from the size range.
double fc_miss_bound(const Mixture& m, const MixtureSpec& s) {
  const FractionMass fm = fraction_mass(m);
  const double f = fm.fines, c = fm.coarse, t = f + c;
  const double df = s.coarse_diameter / s.psr, dc = s.coarse_diameter;
  const double mf_max = cube(s.size_hi * df), mf_min = cube(s.size_lo * df);
  const double mc_max = cube(s.size_hi * dc), mc_min = cube(s.size_lo * dc);
  double step = 0;
  if (m.n_coarse > 0)  // to n_f + 1: add a fine candidate, drop the last coarse particle
    step = std::max(step, (mf_max * c + f * mc_max) / (t * std::max(t - mc_max, f + mf_min)));
  if (m.n_fines > 0)  // to n_f - 1: drop the last fine particle, add a coarse candidate
    step = std::max(step,
                    (mf_max * (c + mc_max) + f * mc_max) / (t * std::max(t - mf_max, c + mc_min)));
  return 0.5 * step + 1e-12;
}

TEST(Mixture, AchievedFinesContentWithinOneParticleOfRequest) {
  const double psrs[] = {2.0, 3.0, 4.45, 6.0, 7.5, 9.0};
  for (double psr : psrs) {
    double worst = 0, worst_ratio = 0;
    for (int k = 0; k <= 20; ++k) {
      MixtureSpec s;
      s.fines_content = 0.05 * k;
      s.psr = psr;
      s.particles = 4000;
      const Mixture m = generate_mixture(s);
      ASSERT_EQ(m.n_coarse + m.n_fines, s.particles);
      ASSERT_EQ(m.radius.size(), static_cast<std::size_t>(s.particles));
      ASSERT_EQ(std::count(m.fraction.begin(), m.fraction.end(), 1), m.n_fines);
      const FractionMass fm = fraction_mass(m);
      EXPECT_NEAR(m.achieved_fc, fm.fines / (fm.fines + fm.coarse), 1e-12);
      const double miss = std::abs(m.achieved_fc - s.fines_content);
      const double bound = fc_miss_bound(m, s);
      EXPECT_LE(miss, bound) << "psr " << psr << " fc " << s.fines_content;
      worst = std::max(worst, miss);
      worst_ratio = std::max(worst_ratio, miss / bound);
      if (k == 0) {
        EXPECT_EQ(m.n_fines, 0);
      }
      if (k == 20) {
        EXPECT_EQ(m.n_coarse, 0);
      }
    }
    std::printf("  psr %-4g N 4000: worst |FC - FC_req| = %.2e (%.0f %% of its bound)\n", psr,
                worst, 100.0 * worst_ratio);
  }
}

TEST(Mixture, SameSpecSameMixtureOtherSeedDiffers) {
  MixtureSpec s;
  s.particles = 3000;
  const Mixture a = generate_mixture(s), b = generate_mixture(s);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.z, b.z);
  EXPECT_EQ(a.radius, b.radius);
  EXPECT_EQ(a.fraction, b.fraction);
  EXPECT_EQ(a.box_edge, b.box_edge);
  EXPECT_EQ(a.achieved_fc, b.achieved_fc);
  s.seed = 2;
  const Mixture c = generate_mixture(s);
  EXPECT_NE(a.x, c.x);
  EXPECT_NE(a.radius, c.radius);
}

// Golden values for the default spec (FC 0.3, PSR 7.5, 20000 particles, seed 1), identical with
// g++ -O0 and clang++ -O3 -march=native -ffp-contract=fast. Radii and the split use only the RNG,
// exact operations and explicit fma, so they are bitwise portable; positions also pass through
// std::cbrt (the box edge), which libms need not round alike, so they are not pinned here.
TEST(Mixture, GoldenRadiiForDefaultSpec) {
  const Mixture m = generate_mixture(MixtureSpec{});
  std::uint64_t hash = 1469598103934665603ULL;  // FNV-1a over the radii's bit patterns
  for (double r : m.radius) {
    std::uint64_t bits;
    std::memcpy(&bits, &r, sizeof bits);
    hash = (hash ^ bits) * 1099511628211ULL;
  }
  EXPECT_EQ(m.n_fines, 19897);
  EXPECT_EQ(m.radius[0], 0x1.1700de1126927p-7);
  EXPECT_EQ(hash, 0xd8e35f674320bbd5ULL);
}

TEST(Mixture, CentresInsideBoxAndFractionMeansMatch) {
  MixtureSpec s;  // FC 0.3, PSR 7.5, 20000 particles
  const Mixture m = generate_mixture(s);
  const double l = m.box_edge;
  for (std::size_t i = 0; i < m.radius.size(); ++i) {
    const double r = m.radius[i];
    ASSERT_GE(m.x[i], r);
    ASSERT_LE(m.x[i], l - r);
    ASSERT_GE(m.y[i], r);
    ASSERT_LE(m.y[i], l - r);
    ASSERT_GE(m.z[i], r);
    ASSERT_LE(m.z[i], l - r);
  }
  // Coarse first, then fines.
  for (std::size_t i = 0; i < m.fraction.size(); ++i)
    ASSERT_EQ(m.fraction[i], i < static_cast<std::size_t>(m.n_coarse) ? 0 : 1);

  // Box edge from the solid volume and the initial solid fraction.
  double solid = 0;
  for (double r : m.radius) solid += 4.0 / 3.0 * std::numbers::pi * cube(r);
  EXPECT_NEAR(solid / cube(l), s.initial_solid_fraction, 1e-12);

  // Mean diameter of each fraction: uniform by number in [lo, hi] x D has mean (lo + hi) / 2 x D
  // and standard deviation (hi - lo) / sqrt(12) x D; allow 5 standard errors.
  const double centre = 0.5 * (s.size_lo + s.size_hi),
               spread = (s.size_hi - s.size_lo) / std::sqrt(12.0);
  const double mean_d[2] = {s.coarse_diameter, s.coarse_diameter / s.psr};
  for (int f = 0; f < 2; ++f) {
    double sum = 0;
    long count = 0;
    for (std::size_t i = 0; i < m.radius.size(); ++i)
      if (m.fraction[i] == f) sum += 2.0 * m.radius[i], ++count;
    ASSERT_GT(count, 30);
    const double tol = 5.0 * spread * mean_d[f] / std::sqrt(static_cast<double>(count));
    EXPECT_NEAR(sum / count, centre * mean_d[f], tol) << "fraction " << f;
  }
}

TEST(Mixture, SampleSizeWarnings) {
  // Monodisperse 10 mm spheres: d_max = d50 = 0.01 m.
  const std::vector<double> d(50, 0.01);
  const RevCriteria rev;
  const SampleSize small = sample_size(d, {0.057, 0.2, 0.2}, rev);  // shortest edge 5.7 d_max
  EXPECT_NEAR(small.box_over_dmax, 5.7, 1e-12);
  EXPECT_NEAR(small.box_over_d50, 5.7, 1e-12);
  ASSERT_EQ(small.warnings.size(), 2u);
  EXPECT_NE(small.warnings[0].find("box edge L = 0.057 m is below 5.8 d_max (5.8 x 0.01 m = 0.058 m)"),
            std::string::npos) << small.warnings[0];
  EXPECT_NE(small.warnings[0].find("G0 may depend on the sample size"), std::string::npos);
  EXPECT_NE(small.warnings[1].find("is below 11.5 d50"), std::string::npos) << small.warnings[1];
  EXPECT_TRUE(sample_size(d, {0.116, 0.116, 0.116}, rev).warnings.empty());
  // Criteria from the config: a stricter d_max ratio alone.
  const SampleSize strict = sample_size(d, {0.116, 0.116, 0.116}, {12.0, 11.5});
  ASSERT_EQ(strict.warnings.size(), 1u);
  EXPECT_NE(strict.warnings[0].find("below 12 d_max"), std::string::npos) << strict.warnings[0];

  // The paper's FC 0.3, PSR 7.5: d50 is a coarse size, so the d50 criterion binds.
  MixtureSpec paper;
  const Mixture m = generate_mixture(paper);
  std::vector<double> dm;
  for (double r : m.radius) dm.push_back(2.0 * r);
  const double dmax = *std::max_element(dm.begin(), dm.end());
  const SampleSize c = sample_size(dm, {7.0 * dmax, 7.0 * dmax, 7.0 * dmax}, rev);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("below 11.5 d50"), std::string::npos) << c.warnings[0];
}

TEST(Mixture, RevParticlesClosedForm) {
  // One size (lo = hi = 1), no fines: d_max = d50 = Dc, the edge is 11.5 Dc, and
  // N = 0.75 x 11.5^3 / (pi / 6) = 2178.5...
  MixtureSpec mono;
  mono.fines_content = 0.0;
  mono.size_lo = mono.size_hi = 1.0;
  EXPECT_EQ(rev_particles(mono, {}, 0.75), 2179);
  // d_max binding: 20 d_max with d50 kept at 11.5: 0.5 x 20^3 / (pi / 6) = 7639.4...
  EXPECT_EQ(rev_particles(mono, {20.0, 11.5}, 0.5), 7640);
  EXPECT_THROW(rev_particles(mono, {}, 1.0), std::invalid_argument);
  EXPECT_THROW(rev_particles(mono, {1e6, 11.5}, 0.75), std::invalid_argument);  // > 5e7
}

// The count rev_particles gives, drawn by generate_mixture and packed at the assumed solid
// fraction, fills a box that meets the binding criterion (measured on the drawn spheres, d50
// from their mass-passing curve) to within the sampling noise, and 10 % fewer spheres miss it.
TEST(Mixture, RevParticlesMeetTheCriteriaOnTheDrawnSample) {
  const RevCriteria rev;
  const double phi = 0.75;
  for (const auto& [fc, psr] : std::vector<std::pair<double, double>>{
           {0.0, 2.0}, {0.3, 3.0}, {0.5, 2.0}, {0.7, 4.45}, {1.0, 6.0}}) {
    MixtureSpec spec;
    spec.fines_content = fc;
    spec.psr = psr;
    const long n = rev_particles(spec, rev, phi);
    const auto margin = [&](long count) {
      spec.particles = count;
      const Mixture m = generate_mixture(spec);
      std::vector<double> d;
      double solid = 0.0;
      for (double r : m.radius) d.push_back(2.0 * r), solid += 4.0 / 3.0 * M_PI * r * r * r;
      const double l = std::cbrt(solid / phi);
      const SampleSize s = sample_size(d, {l, l, l}, rev);
      return std::min(s.box_over_dmax / rev.box_dmax, s.box_over_d50 / rev.box_d50);
    };
    const double at_n = margin(n);
    EXPECT_GT(at_n, 0.985) << "FC " << fc << " PSR " << psr << " N " << n;
    EXPECT_LT(at_n, 1.03) << "FC " << fc << " PSR " << psr << " N " << n;
    EXPECT_LT(margin(static_cast<long>(0.9 * n)), 1.0) << "FC " << fc << " PSR " << psr;
  }
}

TEST(Mixture, InvalidSpecsThrow) {
  auto with = [](auto change) {
    MixtureSpec s;
    s.particles = 100;
    change(s);
    return s;
  };
  const MixtureSpec bad[] = {
      with([](MixtureSpec& s) { s.fines_content = -0.01; }),
      with([](MixtureSpec& s) { s.fines_content = 1.01; }),
      with([](MixtureSpec& s) { s.fines_content = std::nan(""); }),
      with([](MixtureSpec& s) { s.psr = 0.9; }),
      with([](MixtureSpec& s) { s.particles = 1; }),
      with([](MixtureSpec& s) { s.coarse_diameter = 0.0; }),
      with([](MixtureSpec& s) { s.coarse_diameter = -0.015; }),
      with([](MixtureSpec& s) { s.size_lo = 0.0; }),
      with([](MixtureSpec& s) { s.size_hi = -1.0; }),
      with([](MixtureSpec& s) { s.size_lo = 1.5, s.size_hi = 1.2; }),
      with([](MixtureSpec& s) { s.initial_solid_fraction = 0.0; }),
      with([](MixtureSpec& s) { s.initial_solid_fraction = 0.74; }),
  };
  for (const MixtureSpec& s : bad) EXPECT_THROW(generate_mixture(s), std::invalid_argument);
  // Valid edge cases.
  EXPECT_NO_THROW(generate_mixture(with([](MixtureSpec& s) { s.psr = 1.0; })));
  EXPECT_NO_THROW(generate_mixture(with([](MixtureSpec& s) { s.size_lo = s.size_hi = 1.0; })));
}

// ---------------------------------------------------------------------------------------------
// PSD and Cu.
// ---------------------------------------------------------------------------------------------

std::vector<double> diameters_of(const Mixture& m) {
  std::vector<double> d(m.radius.size());
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = 2.0 * m.radius[i];
  return d;
}

// Diameters uniform by number in [a, b] (as multiples of the mean): the mass CDF is
// (d^4 - a^4) / (b^4 - a^4), so d_x = (a^4 + x (b^4 - a^4))^(1/4).
double analytic_cu(double a, double b) {
  const double a4 = std::pow(a, 4), span = std::pow(b, 4) - a4;
  return std::pow((a4 + 0.6 * span) / (a4 + 0.1 * span), 0.25);
}

TEST(Psd, SingleFractionCuMatchesAnalytic) {
  EXPECT_NEAR(analytic_cu(2.0 / 3.0, 4.0 / 3.0), std::sqrt(2.0), 1e-12);  // the paper's 1.414
  for (double fc : {0.0, 1.0}) {
    MixtureSpec s;
    s.fines_content = fc;  // a single fraction
    const PsdStats p = psd_stats(diameters_of(generate_mixture(s)));
    ASSERT_TRUE(p.cu_defined) << p.cu_note;
    EXPECT_TRUE(p.cu_note.empty());
    EXPECT_NEAR(p.cu, analytic_cu(s.size_lo, s.size_hi), 0.01) << "fc " << fc;
    EXPECT_LT(p.d10, p.d30);
    EXPECT_LT(p.d30, p.d50);
    EXPECT_LT(p.d50, p.d60);
  }
}

TEST(Psd, PassingCurveIsSortedAndCumulative) {
  const PsdStats p = psd_stats({2.0, 1.0, 1.0});  // masses 1, 1, 8 (x 1/10)
  EXPECT_EQ(p.diameter, (std::vector<double>{1.0, 1.0, 2.0}));
  ASSERT_EQ(p.passing.size(), 3u);
  EXPECT_NEAR(p.passing[0], 0.1, 1e-15);
  EXPECT_NEAR(p.passing[1], 0.2, 1e-15);
  EXPECT_EQ(p.passing[2], 1.0);
  // The 1 -> 2 step is a gap (ratio 2 > 1.2) with its plateau at 20 % and a coarse share of 80 %,
  // so every d_x from 10 % to 60 % lies within it.
  EXPECT_FALSE(p.cu_defined);
  EXPECT_TRUE(std::isnan(p.d10) && std::isnan(p.d60) && std::isnan(p.cu));

  const PsdStats empty = psd_stats({});
  EXPECT_FALSE(empty.cu_defined);
  EXPECT_FALSE(empty.cu_note.empty());
  EXPECT_THROW(psd_stats({1.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(psd_stats({1.0, std::nan("")}), std::invalid_argument);
}

TEST(Psd, GapGradedCuUndefinedWhereThePaperSays) {
  for (long n : {20000L, 4000L}) {
    for (std::uint64_t seed = 1; seed <= 5; ++seed) {
      MixtureSpec s;  // PSR 7.5
      s.particles = n;
      s.seed = seed;

      s.fines_content = 0.1;
      const PsdStats p10 = psd_stats(diameters_of(generate_mixture(s)));
      EXPECT_FALSE(p10.cu_defined) << "n " << n << " seed " << seed;
      EXPECT_TRUE(std::isnan(p10.d10));
      EXPECT_TRUE(std::isnan(p10.cu));
      EXPECT_NE(p10.cu_note.find("d10"), std::string::npos) << p10.cu_note;

      s.fines_content = 0.6;
      const PsdStats p60 = psd_stats(diameters_of(generate_mixture(s)));
      EXPECT_FALSE(p60.cu_defined) << "n " << n << " seed " << seed;
      EXPECT_TRUE(std::isnan(p60.d60));
      EXPECT_NE(p60.cu_note.find("d60"), std::string::npos) << p60.cu_note;

      s.fines_content = 0.3;
      const PsdStats p30 = psd_stats(diameters_of(generate_mixture(s)));
      ASSERT_TRUE(p30.cu_defined) << p30.cu_note;
      const double df = s.coarse_diameter / s.psr;
      EXPECT_LE(p30.d10, s.size_hi * df);                 // d10 is a fines size
      EXPECT_GE(p30.d60, s.size_lo * s.coarse_diameter);  // d60 is a coarse size
      EXPECT_TRUE(std::isnan(p30.d30));                   // the plateau itself
      EXPECT_GT(p30.cu, s.psr * s.size_lo / s.size_hi);
      if (n == 20000 && seed == 1) {
        std::printf("  PSR 7.5, FC 0.1: %s\n", p10.cu_note.c_str());
        std::printf("  PSR 7.5, FC 0.6: %s\n", p60.cu_note.c_str());
        std::printf("  PSR 7.5, FC 0.3: Cu = %.3f\n", p30.cu);
      }
    }
  }
}

TEST(Psd, TouchingFractionsHaveNoGap) {
  // At PSR 2 the fines' range [1/3, 2/3] Dc meets the coarse range [2/3, 4/3] Dc: no gap.
  for (double fc : {0.1, 0.6}) {
    MixtureSpec s;
    s.psr = 2.0;
    s.fines_content = fc;
    const PsdStats p = psd_stats(diameters_of(generate_mixture(s)));
    EXPECT_TRUE(p.cu_defined) << p.cu_note;
  }
}

}  // namespace
}  // namespace tamp
