// The scene's time loop: thread-count independence and the stability guard.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstring>

#include "runtime/measure/reductions.hpp"
#include "runtime/scene/inertia.hpp"
#include "test_util.hpp"

using namespace tamp;

TEST(Determinism, OneAndTwoThreadsBitwiseIdentical) {
  auto run = [](int threads) {
    omp_set_num_threads(threads);
    Scene s = test::random_mixture(false, 9, ContactModel::MindlinNoSlip);
    s.reorder_every = 3;
    s.dt = 2e-8;
    s.local_damping = 0.7;
    for (int k = 0; k < 400; ++k) s.step();
    std::vector<double> out;
    for (auto* a : s.ps.double_arrays()) out.insert(out.end(), a->begin(), a->end());
    auto lw = love_weber_stress(s, true);
    for (auto& row : lw) out.insert(out.end(), row.begin(), row.end());
    out.push_back(unbalanced_ratio(s));
    out.push_back(kinetic_energy(s));
    omp_set_num_threads(1);
    return out;
  };
  auto a = run(1), b = run(2);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0);
}

TEST(StabilityGuard, TimeStepAboveCriticalStopsTheRun) {
  Scene s = test::cluster(ContactModel::Frictionless);
  s.dt = 2.5 * critical_time_step(s);  // beyond the central-difference limit
  bool caught = false;
  std::string msg;
  try {
    for (int k = 0; k < 5000; ++k) {
      s.step();
      stability_guard(s);
    }
  } catch (const InstabilityError& e) {
    caught = true;
    msg = e.what();
  }
  ASSERT_TRUE(caught) << "an unstable time step ran without being detected";
  EXPECT_NE(msg.find("time step"), std::string::npos) << msg;
  // The same scene at a safe step runs without tripping the guard.
  Scene t = test::cluster(ContactModel::Frictionless);
  t.dt = 0.3 * critical_time_step(t);
  EXPECT_NO_THROW(for (int k = 0; k < 2000; ++k) { t.step(); stability_guard(t); });
}
