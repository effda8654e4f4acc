// kernels/pair_forces: the gathers, the fused kernel and gather, and the SIMD kernel against the
// scalar one, to the bit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "kernels/pair_forces_simd.hpp"
#include "runtime/measure/reductions.hpp"
#include "test_util.hpp"

using namespace tamp;

// The host's partitioned gathers (two passes, and one pass on the backward lists the build
// makes) must give the transposed gather's forces and torques to the bit, for any number of
// parts (threads): one part, two, and more parts than a small list has boundaries to spare.
// Pair forces from overlapping spheres of size ratio 9, spinning.
TEST(Gather, PartsMatchTransposedBitwise) {
  {  // a list with a pair in the row of its lower member is not backward
    PairList l;
    l.n_particles = 3;
    l.row_start = {0, 1, 1, 2};
    l.pair_i = {0, 2};
    l.pair_j = {1, 1};
    build_gather_parts(l, 1);
    EXPECT_FALSE(l.backward);
    l.row_start = {0, 0, 1, 2};
    l.pair_i = {1, 2};
    l.pair_j = {0, 1};
    build_gather_parts(l, 2);
    EXPECT_TRUE(l.backward);
  }
  // As built, more pairs touch than there are spheres: the row loop. With the radii shrunk
  // after the list is made, fewer: the parts walk the touching pairs only (detail::sparse_part).
  for (bool sparse : {false, true})
  for (bool periodic : {false, true}) {
    Scene s = test::random_mixture(periodic, 7, ContactModel::MindlinSliding);
    s.material.friction = 0.3;
    s.dt = 2e-8;
    std::mt19937_64 g(11);
    for (std::int64_t i = 0; i < s.ps.n; ++i)
      s.ps.wz[i] = 10.0 * (static_cast<double>(g() >> 11) * 0x1p-53 - 0.5);
    for (int k = 0; k < 20; ++k) s.step();  // springs loaded
    if (sparse)
      for (std::int64_t i = 0; i < s.ps.n; ++i) s.ps.radius[i] *= 0.85;
    pair_forces<MindlinSliding>(s.list, s.ps, s.domain, s.material, s.dt, s.state);
    ASSERT_GT(count_contacts(s), sparse ? 60 : 300);
    EXPECT_EQ(detail::sparse_part(s.state.fn.data(), 0, s.list.size(), s.ps.n), sparse)
        << count_contacts(s) << " contacts, " << s.list.size() << " pairs";
    gather_forces_transposed<true>(s.list, s.state, s.ps);
    std::vector<double> want;
    for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
      want.insert(want.end(), a->begin(), a->begin() + s.ps.n);
    for (int parts : {1, 2, 3, 7, 64})
    for (bool one_pass : {false, true}) {
      build_gather_parts(s.list, parts);
      ASSERT_TRUE(s.list.backward);
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
        std::fill(a->begin(), a->end(), 1.0);  // stale values must all be overwritten
      if (one_pass) gather_forces_parts<true, true>(s.list, s.state, s.ps);
      else gather_forces_parts<true>(s.list, s.state, s.ps);
      std::vector<double> got;
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
        got.insert(got.end(), a->begin(), a->begin() + s.ps.n);
      ASSERT_EQ(got.size(), want.size());
      EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(double)), 0)
          << parts << " parts, periodic " << periodic << ", one pass " << one_pass
          << ", sparse " << sparse;
      // Every pair gathered, none skipped: the same bits.
      detail::gather_parts<true, false, false>(s.list, s.state, s.ps);
      std::vector<double> all;
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
        all.insert(all.end(), a->begin(), a->begin() + s.ps.n);
      EXPECT_EQ(std::memcmp(all.data(), want.data(), all.size() * sizeof(double)), 0);
      EXPECT_EQ(s.list.part_start.size(), static_cast<std::size_t>(parts + 1));
      if (parts > 1) {
        EXPECT_GT(s.list.foreign.size(), 0u) << parts << " parts";
      }
    }
  }
}

// The fused kernel + gather (pair_forces_gathered) against the SIMD kernel followed by the
// transposed gather: the same particle forces and torques and the same pair state to the bit,
// for any number of gather parts (foreign pairs across part boundaries, parts shorter than a
// chunk or than the SIMD width, empty parts), every ISA, dense and sparse contact (parts
// that had fewer touching pairs than particles at the last step sum only the touching ones).
TEST(FusedGather, MatchesKernelThenGatherBitwise) {
  for (const char* isa : {"sse2", "avx2", "avx512f"})
  for (ContactModel model : {ContactModel::Frictionless, ContactModel::MindlinSliding,
                             ContactModel::MindlinNoSlip})
  for (bool sparse : {false, true})
  for (bool periodic : {false, true}) {
    if (!simd_arch_available(isa)) continue;
    Scene s = test::random_mixture(periodic, 7, model);
    s.material.friction = 0.3;
    s.dt = 2e-8;
    s.simd_isa = isa;
    std::mt19937_64 g(11);
    for (std::int64_t i = 0; i < s.ps.n; ++i)
      s.ps.wz[i] = 10.0 * (static_cast<double>(g() >> 11) * 0x1p-53 - 0.5);
    for (int k = 0; k < 20; ++k) s.step();  // springs loaded
    // The walk is picked from every 64th pair's fn (sparse_part): radii grown for the dense
    // case, so that ~16 samples of ~1000 pairs cannot fall under the threshold by chance.
    for (std::int64_t i = 0; i < s.ps.n; ++i) s.ps.radius[i] *= sparse ? 0.85 : 1.1;
    s.step();  // the last step's fn, which picks the walk, with the radii changed
    const PairState before = s.state;
    EXPECT_EQ(detail::sparse_part(before.fn.data(), 0, s.list.size(), s.ps.n), sparse);
    auto outputs = [](const Scene& t) {
      std::vector<double> out;
      for (auto* a : {&t.ps.fx, &t.ps.fy, &t.ps.fz, &t.ps.tx, &t.ps.ty, &t.ps.tz})
        out.insert(out.end(), a->begin(), a->begin() + t.ps.n);
      for (auto* a : {&t.state.fx, &t.state.fy, &t.state.fz, &t.state.fn, &t.state.sx,
                      &t.state.sy, &t.state.sz})
        if (!a->empty()) out.insert(out.end(), a->begin(), a->begin() + t.list.size());
      return out;
    };
    auto run = [&](auto model_tag, bool fused, int parts, const PartCost* cost = nullptr) {
      using M = decltype(model_tag);
      s.state = before;
      build_gather_parts(s.list, parts, cost);
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
        std::fill(a->begin(), a->end(), 1.0);  // stale values must all be overwritten
      if (fused) {
        EXPECT_TRUE(pair_forces_gathered<M>(s.list, s.ps, s.domain, s.material, s.dt, s.state,
                                            isa));
      } else {
        pair_forces_fast<M>(s.list, s.ps, s.domain, s.material, s.dt, s.state, isa);
        gather_forces_transposed<M::tangential>(s.list, s.state, s.ps);
      }
      return outputs(s);
    };
    auto check = [&](auto tag) {
      const auto want = run(tag, false, 1);
      for (int parts : {1, 2, 3, 7, 64, 400}) {
        const auto got = run(tag, true, parts);
        ASSERT_EQ(got.size(), want.size());
        EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(double)), 0)
            << isa << ", model " << static_cast<int>(model) << ", " << parts << " parts, sparse "
            << sparse << ", periodic " << periodic;
        if (parts == 2) {
          EXPECT_GT(s.list.foreign.size(), 0u);
        }
      }
      // Parts of unequal pair counts (PartBalance's): the same bits.
      const std::int64_t n = s.ps.n;
      for (const PartCost& c : {PartCost{{0, n / 3, n}, {1.0, 6.0}},
                                PartCost{{0, n / 2, n}, {7.0, 1.0}},
                                PartCost{{0, n / 5, n / 2, n}, {1.0, 9.0, 2.0}}}) {
        const int parts = static_cast<int>(c.rate.size());
        const auto got = run(tag, true, parts, &c);
        ASSERT_EQ(got.size(), want.size());
        EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(double)), 0)
            << isa << ", model " << static_cast<int>(model) << ", weighted " << parts
            << " parts, sparse " << sparse << ", periodic " << periodic;
      }
    };
    ASSERT_GT(count_contacts(s), sparse ? 40 : 300);
    switch (model) {
      case ContactModel::Frictionless: check(Frictionless{}); break;
      case ContactModel::MindlinSliding: check(MindlinSliding{}); break;
      case ContactModel::MindlinNoSlip: check(MindlinNoSlip{}); break;
    }
  }
}

// Walls added by each part of the fused region, for its own particles (pair_forces_gathered's
// part_done, as Scene::compute_forces does), must give the bits of pair forces, gather and then
// wall_forces over all candidates: particle forces, wall forces and gaps, for any part count.
TEST(FusedGather, WallsPerPartMatchWallForcesBitwise) {
  for (bool frictionless : {true, false}) {
    Scene s = test::random_mixture(false, 9, frictionless ? ContactModel::Frictionless
                                                    : ContactModel::MindlinNoSlip);
    const double L = 0.02, in = 1.1e-3;  // walls pushed into the outer spheres
    s.walls.position = {in, L - in, in, L - in, in, L - in};
    s.dt = 2e-8;
    s.rebuild();
    ASSERT_GT(s.wall_cand.size(), 50u);
    const PairState before = s.state;
    auto run = [&](auto model_tag, int parts) {
      using M = decltype(model_tag);
      s.state = before;
      build_gather_parts(s.list, parts);
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz}) std::fill(a->begin(), a->end(), 1.0);
      std::fill(s.wall_fn.begin(), s.wall_fn.end(), 7.0);
      if (parts == 0) {
        pair_forces_fast<M>(s.list, s.ps, s.domain, s.material, s.dt, s.state);
        gather_forces_transposed<M::tangential>(s.list, s.state, s.ps);
        wall_forces<false>(s.wall_cand, s.wall_mask, s.walls, s.material, s.ps,
                           s.wall_fn.data(), s.wall_gap.data());
      } else {
        EXPECT_TRUE(pair_forces_gathered<M>(
            s.list, s.ps, s.domain, s.material, s.dt, s.state, nullptr,
            [&](std::int64_t b0, std::int64_t b1) {
              wall_forces_range<false>(s.wall_cand, s.wall_mask, s.walls, s.material, s.ps,
                                       s.wall_fn.data(), s.wall_gap.data(), b0, b1);
            }));
      }
      std::vector<double> out;
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz}) out.insert(out.end(), a->begin(), a->end());
      out.insert(out.end(), s.wall_fn.begin(), s.wall_fn.end());
      out.insert(out.end(), s.wall_gap.begin(), s.wall_gap.end());
      return out;
    };
    auto check = [&](auto tag) {
      const auto want = run(tag, 0);
      int touching = 0;
      for (std::size_t k = 0; k < s.wall_fn.size(); ++k) touching += s.wall_fn[k] > 0.0;
      EXPECT_GT(touching, 10);
      for (int parts : {1, 2, 3, 7, 64}) {
        const auto got = run(tag, parts);
        ASSERT_EQ(got.size(), want.size());
        EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(double)), 0)
            << parts << " parts, frictionless " << frictionless;
      }
    };
    if (frictionless) check(Frictionless{});
    else check(MindlinNoSlip{});
  }
}

// The SIMD pair kernel (the widest ISA this CPU has) must reproduce the scalar kernel bit for
// bit: same operations in the same order, no FMA contraction. Random overlapping spheres of size
// ratio 9, spinning, with Coulomb sliding active, periodic and between walls.
class SimdVsScalar
    : public ::testing::TestWithParam<std::tuple<ContactModel, bool, const char*>> {};
TEST_P(SimdVsScalar, BitwiseIdenticalStateAfterSteps) {
  const auto [model, periodic, isa] = GetParam();
  if (!simd_arch_available(isa)) GTEST_SKIP() << isa << " not available on this CPU";
  auto run = [&, model = model, periodic = periodic, isa = isa](bool simd) {
    Scene s = test::random_mixture(periodic, 5, model);
    s.material.friction = 0.3;
    s.simd = simd;
    s.simd_isa = isa;
    s.dt = 2e-8;
    std::mt19937_64 g(3);
    for (std::int64_t i = 0; i < s.ps.n; ++i) {
      s.ps.vx[i] = 1e-3 * (static_cast<double>(g() >> 11) * 0x1p-53 - 0.5);
      s.ps.wz[i] = 10.0 * (static_cast<double>(g() >> 11) * 0x1p-53 - 0.5);
    }
    for (int k = 0; k < 300; ++k) s.step();
    std::vector<double> out;
    for (auto* a : s.ps.double_arrays()) out.insert(out.end(), a->begin(), a->end());
    for (auto* a : {&s.state.fn, &s.state.sx, &s.state.sy, &s.state.sz})
      out.insert(out.end(), a->begin(), a->end());
    return std::make_pair(out, count_contacts(s));
  };
  const auto [a, ca] = run(false);
  const auto [b, cb] = run(true);
  ASSERT_GT(ca, 300);  // overlapping: the contact branch of the kernel is exercised
  EXPECT_EQ(ca, cb);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0)
      << "SIMD path: " << simd_arch_name(isa);
}
INSTANTIATE_TEST_SUITE_P(Models, SimdVsScalar,
                         ::testing::Combine(::testing::ValuesIn(kContactModels),
                                            ::testing::Bool(),
                                            ::testing::Values("sse2", "avx2", "avx512f")));
