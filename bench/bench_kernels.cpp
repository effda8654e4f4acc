// Google Benchmark suite for the kernels: pair-list build (multi-level vs single grid at
// size ratio 9), pair forces per model, force gather, integration. Items are particles or
// pairs per second. Run: build/tamp_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "kernels/integrate.hpp"
#include "runtime/mixture.hpp"
#include "runtime/scene.hpp"

using namespace tamp;

namespace {
// A gap-graded cloud (PSR 9, FC 30 %) at solid fraction 0.6 in a periodic box; overlaps are
// random, which is what contact detection sees during preparation.
Scene mixture_scene(long n, double psr) {
  MixtureSpec spec;
  spec.psr = psr;
  spec.fines_content = 0.3;
  spec.particles = n;
  spec.initial_solid_fraction = 0.6;
  spec.coarse_diameter = 0.015;
  Mixture m = generate_mixture(spec);
  Scene s;
  s.ps.resize(n);
  for (long i = 0; i < n; ++i) {
    s.ps.x[i] = m.x[i], s.ps.y[i] = m.y[i], s.ps.z[i] = m.z[i];
    s.ps.set_sphere(i, m.radius[i], s.density);
  }
  s.domain.periodic = {true, true, true};
  s.domain.length = {m.box_edge, m.box_edge, m.box_edge};
  s.skin = 0.1 * spec.coarse_diameter / psr;
  return s;
}

void BM_PairListBuild(benchmark::State& st) {
  const bool multilevel = st.range(0) != 0;
  const double psr = static_cast<double>(st.range(1));
  Scene s = mixture_scene(20000, psr);
  GridOptions g;
  g.multilevel = multilevel;
  PairList list;
  for (auto _ : st) {
    build_pair_list(s.ps.n, s.ps.x.data(), s.ps.y.data(), s.ps.z.data(), s.ps.radius.data(),
                    s.domain, s.skin, g, list);
    benchmark::DoNotOptimize(list.pair_j.data());
  }
  st.SetItemsProcessed(st.iterations() * s.ps.n);
  st.counters["pairs"] = static_cast<double>(list.size());
}
BENCHMARK(BM_PairListBuild)
    ->ArgNames({"multilevel", "psr"})
    ->Args({1, 9})->Args({0, 9})->Args({1, 2})->Args({0, 2})
    ->Unit(benchmark::kMillisecond);

template <class Model>
void BM_PairForces(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  s.set_model(std::is_same_v<Model, Frictionless> ? ContactModel::Frictionless
                                                  : ContactModel::MindlinNoSlip);
  s.dt = 1e-8;
  s.rebuild();
  for (auto _ : st) {
    pair_forces<Model>(s.list, s.ps, s.domain, s.material, s.dt, s.state);
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations() * s.list.size());
  st.counters["contacts"] = static_cast<double>(count_contacts(s));
}
BENCHMARK(BM_PairForces<Frictionless>)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PairForces<MindlinNoSlip>)->Unit(benchmark::kMillisecond);

void BM_Gather(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  s.set_model(ContactModel::MindlinNoSlip);
  s.rebuild();
  for (auto _ : st) {
    gather_forces<true>(s.list, s.state, s.ps);
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations() * s.ps.n);
}
BENCHMARK(BM_Gather)->Unit(benchmark::kMillisecond);

void BM_Integrate(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  for (auto _ : st) {
    integrate<true>(s.ps, 1e-12, 0.7);
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations() * s.ps.n);
}
BENCHMARK(BM_Integrate)->Unit(benchmark::kMicrosecond);
}  // namespace

BENCHMARK_MAIN();
