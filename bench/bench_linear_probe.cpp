// Linear-response probe (runtime/stages/linear_probe/linear_probe.hpp): which Eigen solver is faster at the default
// scene size, and the amplitude study of docs/methods.md (the dynamic probe at +-1e-7..1e-4
// against the linear G0 of the same prepared mixture). Samples are prepared once per process
// (FIRE, as `tamp run`; the 8000-sphere ones take minutes). Run:
//   OMP_NUM_THREADS=1 build/tamp_bench --benchmark_filter=LinearSolve --benchmark_counters_tabular=true
//   OMP_NUM_THREADS=1 build/tamp_bench --benchmark_filter=ProbeAmplitude --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <cmath>

#include "runtime/stages/fire.hpp"
#include "runtime/stages/linear_probe/linear_probe.hpp"
#include "runtime/stages/probe.hpp"
#include "runtime/stages/relax.hpp"
#include "tests/test_util.hpp"

using namespace tamp;

namespace {

Scene prepared(long n, double psr, double fc, std::uint64_t seed, long relax_steps,
               double unbalanced_ratio, double stress_tolerance) {
  MixtureSpec spec;
  spec.particles = n;
  spec.psr = psr;
  spec.fines_content = fc;
  spec.seed = seed;
  Scene s = test::walled_mixture(spec);
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.relax_steps = relax_steps;
  p.unbalanced_ratio = unbalanced_ratio;
  p.stress_tolerance = stress_tolerance;
  relax_overlaps(s, p, h, pr);
  compress_fire(s, p, h, pr);
  return s;
}

// 0: configs/default.toml's sample (8000 spheres, PSR 7.5, FC 30 %: 44 coarse spheres carry
// the load, most fines are rattlers); 1: 8000 spheres at PSR 2, FC 30 %, where most carry load.
const Scene& solver_scene(int which) {  // each prepared on first use only
  if (which == 0) {
    static const Scene s = prepared(8000, 7.5, 0.3, 1, 20000, 1e-5, 1e-3);
    return s;
  }
  static const Scene s = prepared(8000, 2.0, 0.3, 1, 20000, 1e-5, 1e-3);
  return s;
}

// configs/ci/tiny.toml's sample (400 spheres, PSR 2, FC 30 %, seed 3) prepared with the default
// criteria (0: unbalanced ratio 1e-5, wall stress within 1e-3) or tight ones (1: 1e-7, 1e-6).
const Scene& study_scene(int tight) {
  if (tight == 0) {
    static const Scene s = prepared(400, 2.0, 0.3, 3, 1000, 1e-5, 1e-3);
    return s;
  }
  static const Scene s = prepared(400, 2.0, 0.3, 3, 1000, 1e-7, 1e-6);
  return s;
}

Config probe(double strain) {
  Config q;
  q.probe.shear_strain = strain;
  return q;
}

void BM_LinearSolve(benchmark::State& st) {
  const auto solver = static_cast<LinearSolver>(st.range(0));
  const Scene& base = solver_scene(static_cast<int>(st.range(1)));
  LinearProbeOptions o;
  o.solver = solver;
  LinearProbeResult r;
  for (auto _ : st) {
    st.PauseTiming();
    Scene s = base;
    st.ResumeTiming();
    r = linear_probe(s, probe(1e-5), o);
  }
  st.SetLabel(solver_name(solver));
  st.counters["G0_MPa"] = r.probe.G0 / 1e6;
  st.counters["dofs"] = static_cast<double>(r.dofs);
  st.counters["iterations"] = static_cast<double>(r.iterations);
  st.counters["residual"] = r.residual;
}
BENCHMARK(BM_LinearSolve)
    ->ArgsProduct({{0, 1, 2}, {0, 1}})
    ->ArgNames({"solver", "scene"})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

// Dynamic probe at strain sign x 10^-k against the linear G0 (deviation = dynamic / linear - 1).
void BM_ProbeAmplitude(benchmark::State& st) {
  const double strain = (st.range(1) > 0 ? 1.0 : -1.0) * std::pow(10.0, -static_cast<double>(st.range(0)));
  const Scene& base = study_scene(static_cast<int>(st.range(2)));
  Scene lin = base;
  const double G0_linear = linear_probe(lin, probe(strain)).probe.G0;
  ProbeResult r;
  for (auto _ : st) {
    Scene s = base;
    History h;
    Progress pr(false);
    r = triaxial_probe(s, probe(strain), h, pr);
  }
  if (!(std::fabs(r.gamma) >= 0.999 * std::fabs(strain))) {
    st.SkipWithError("the dynamic probe did not reach the strain (it only compresses)");
    return;
  }
  st.counters["G0_dynamic_MPa"] = r.G0 / 1e6;
  st.counters["G0_linear_MPa"] = G0_linear / 1e6;
  st.counters["deviation"] = r.G0 / G0_linear - 1.0;
  st.counters["G0_contact_dev"] = r.G0_contact / G0_linear - 1.0;
  st.counters["quasi_static"] = r.quasi_static ? 1.0 : 0.0;
  st.counters["steps"] = static_cast<double>(r.timing.steps);
}
BENCHMARK(BM_ProbeAmplitude)
    ->ArgsProduct({{7, 6, 5, 4}, {1, -1}, {0, 1}})
    ->ArgNames({"minus_log10_strain", "sign", "tight"})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

}  // namespace
