// Google Benchmark suite for the kernels: pair-list build (multi-level vs single grid at
// size ratio 9), the near-list refresh, pair forces per model and per instruction set, force gather, integration,
// wall forces, measurement reductions, cell-order reorder, a STREAM triad for the machine's
// bandwidth, its scaling to two threads by working set (BM_StreamScaling) and a register-only
// test of what a second hardware thread adds (BM_CoreThroughput).
// Items are particles, pairs or wall candidates per second.
// Run: OMP_NUM_THREADS=1 build/tamp_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "kernels/integrate.hpp"
#include "kernels/pair_forces_simd.hpp"
#include "kernels/parallel.hpp"
#include "kernels/walls.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/scene/mixture.hpp"
#include "runtime/scene/scene.hpp"
#include "runtime/scene/scene_builder.hpp"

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
  const Mixture m = generate_mixture(spec);
  // A fixed skin and no near list: the kernels run over the Verlet list.
  SceneSpec sc;
  sc.box = {m.box_edge, m.box_edge, m.box_edge};
  sc.boundary = Boundary::PeriodicCell;
  sc.cell_shrinks = false;
  sc.skin = 0.1 * spec.coarse_diameter / psr;
  sc.near_factor = 0.0;
  return build_scene({m.x, m.y, m.z, m.radius, m.fraction}, sc);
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

// The near-list refresh (two-level Verlet list): one distance test per Verlet pair, no grid.
void BM_NearListFilter(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  s.rebuild();
  PairList near;
  for (auto _ : st) {
    filter_pair_list(s.list, s.ps.x.data(), s.ps.y.data(), s.ps.z.data(), s.ps.radius.data(),
                     s.domain, 0.25 * s.skin, near);
    benchmark::DoNotOptimize(near.pair_j.data());
  }
  st.SetItemsProcessed(st.iterations() * s.list.size());
  st.counters["pairs"] = static_cast<double>(s.list.size());
  st.counters["near_pairs"] = static_cast<double>(near.size());
}
BENCHMARK(BM_NearListFilter)->Unit(benchmark::kMillisecond);

template <class Model>
void BM_PairForces(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  s.set_model(Model::model);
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

// Force gather after a real force pass; arg 0: the host's partitioned gather (rows, then a
// pass over the pairs in pair order), 1: the transposed gather of the offload build (same
// result, to the bit), at size ratio 2 (dense) and 7.5 (the default scene's, mostly skin pairs).
void BM_Gather(benchmark::State& st) {
  Scene s = mixture_scene(st.range(2), st.range(1) == 0 ? 2.0 : 7.5);
  const bool torques = st.range(3) != 0;
  if (torques) s.set_model(ContactModel::MindlinNoSlip);
  s.dt = 1e-8;
  s.rebuild();
  if (torques) pair_forces<MindlinNoSlip>(s.list, s.ps, s.domain, s.material, s.dt, s.state);
  else pair_forces<Frictionless>(s.list, s.ps, s.domain, s.material, s.dt, s.state);
  for (auto _ : st) {
    if (st.range(0) == 0) {
      if (torques) gather_forces_parts<true>(s.list, s.state, s.ps);
      else gather_forces_parts<false>(s.list, s.state, s.ps);
    } else if (st.range(0) == 2) {
      if (torques) gather_forces_parts<true, true>(s.list, s.state, s.ps);
      else gather_forces_parts<false, true>(s.list, s.state, s.ps);
    } else if (st.range(0) == 3) {
      if (torques) detail::gather_parts<true, false, false>(s.list, s.state, s.ps);
      else detail::gather_parts<false, false, false>(s.list, s.state, s.ps);
    } else {
      if (torques) gather_forces_transposed<true>(s.list, s.state, s.ps);
      else gather_forces_transposed<false>(s.list, s.state, s.ps);
    }
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations() * s.ps.n);
  st.counters["pairs"] = static_cast<double>(s.list.size());
  st.counters["contacts"] = static_cast<double>(count_contacts(s));
}
// Args: gather (0 partitioned, 1 transposed, 2 partitioned in one pass, 3 partitioned rows
// without skipping the pairs apart), PSR (0: 2, 1: 7.5), spheres, torques.
BENCHMARK(BM_Gather)
    ->ArgsProduct({{0, 1, 2, 3}, {0, 1}, {20000, 100000}, {0, 1}})
    ->Unit(benchmark::kMillisecond);

void BM_Integrate(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  for (auto _ : st) {
    integrate<true>(s.ps, 1e-12, 0.7);
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations() * s.ps.n);
}
BENCHMARK(BM_Integrate)->Unit(benchmark::kMicrosecond);
// Scene::step's integration with the next list test's displacement, on the calling thread:
// kind 0 the whole 17-array update and then a 6-array measurement pass, kind 1
// integrate_range_measured (translation and measurement in one pass, then the rotation), what
// Scene::step runs.
void BM_IntegrateMeasured(benchmark::State& st) {
  Scene s = mixture_scene(st.range(1), 2.0);
  const std::vector<double> x0(s.ps.x.begin(), s.ps.x.end()), y0(s.ps.y.begin(), s.ps.y.end()),
      z0(s.ps.z.begin(), s.ps.z.end());
  double m = 0.0;
  for (auto _ : st) {
    if (st.range(0) == 0) {
      integrate_range<true, false>(s.ps, 1e-12, 0.0, 0, s.ps.n);
      m = max_squared_displacement_range(s.ps, x0.data(), y0.data(), z0.data(), 0, s.ps.n);
    } else {
      m = integrate_range_measured<true, false>(s.ps, 1e-12, 0.0, x0.data(), y0.data(),
                                                z0.data(), 0, s.ps.n);
    }
    benchmark::DoNotOptimize(m);
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations() * s.ps.n);
}
BENCHMARK(BM_IntegrateMeasured)
    ->ArgNames({"kind", "n"})
    ->ArgsProduct({{0, 1}, {20000, 100000}})
    ->Unit(benchmark::kMicrosecond);
// SIMD pair kernels per instruction set (range 0: scalar, 1: SSE2, 2: AVX2, 3: AVX-512F); a
// set this CPU lacks is skipped. Items are pairs in the list (contacts and skin pairs).
template <class Model>
void BM_PairForcesIsa(benchmark::State& st) {
  static const char* names[] = {"scalar", "sse2", "avx2", "avx512f"};
  const char* isa = names[st.range(0)];
  if (st.range(0) > 0 && !simd_arch_available(isa)) {
    st.SkipWithError("instruction set not available on this CPU");
    return;
  }
  Scene s = mixture_scene(20000, 2.0);
  s.set_model(Model::model);
  s.dt = 1e-8;
  s.rebuild();
  for (auto _ : st) {
    if (st.range(0) == 0) pair_forces<Model>(s.list, s.ps, s.domain, s.material, s.dt, s.state);
    else pair_forces_fast<Model>(s.list, s.ps, s.domain, s.material, s.dt, s.state, isa);
    benchmark::ClobberMemory();
  }
  st.SetLabel(st.range(0) == 0 ? "scalar" : simd_arch_name(isa));
  st.SetItemsProcessed(st.iterations() * s.list.size());
  st.counters["pairs"] = static_cast<double>(s.list.size());
}
BENCHMARK(BM_PairForcesIsa<Frictionless>)->ArgName("isa")->DenseRange(0, 3)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PairForcesIsa<MindlinNoSlip>)->ArgName("isa")->DenseRange(0, 3)
    ->Unit(benchmark::kMillisecond);

// The cloud between six walls just inside its box: every particle within a skin of a wall is
// a candidate, the outermost layer overlaps.
void BM_WallForces(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  const double L = s.domain.length[0], inset = 0.25 * s.skin;
  s.domain.periodic = {false, false, false};
  s.has_walls = true;
  s.walls.position = {inset, L - inset, inset, L - inset, inset, L - inset};
  s.rebuild();
  for (auto _ : st) {
    wall_forces<false>(s.wall_cand, s.wall_mask, s.walls, s.material, s.ps, s.wall_fn.data(),
                       s.wall_gap.data());
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations() * static_cast<std::int64_t>(s.wall_cand.size()));
  st.counters["candidates"] = static_cast<double>(s.wall_cand.size());
}
BENCHMARK(BM_WallForces)->Unit(benchmark::kMicrosecond);

// Measurement reductions the protocol evaluates every check interval (deterministic block
// sums); items are pairs for the pair reductions, particles for the others.
void BM_Reductions(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  s.set_model(ContactModel::MindlinNoSlip);
  s.dt = 1e-8;
  s.rebuild();
  s.compute_forces();
  double sink = 0.0;
  const int which = static_cast<int>(st.range(0));
  for (auto _ : st) {
    switch (which) {
      case 0: sink += unbalanced_ratio(s); break;
      case 1: sink += love_weber_stress(s, false)[2][2]; break;
      case 2: sink += static_cast<double>(count_contacts(s)); break;
      case 3: sink += kinetic_energy(s); break;
      default: sink += love_weber_normal_stresses(s)[2]; break;
    }
    benchmark::DoNotOptimize(sink);
  }
  static const char* names[] = {"unbalanced_ratio", "love_weber_stress", "count_contacts",
                                "kinetic_energy", "love_weber_normal_stresses"};
  st.SetLabel(names[which]);
  st.SetItemsProcessed(st.iterations() * (which == 3 ? s.ps.n : s.list.size()));
}
BENCHMARK(BM_Reductions)->ArgName("kind")->DenseRange(0, 4)->Unit(benchmark::kMicrosecond);

// A deterministic sum of three dot products per particle over n particles (FIRE's power
// F . v, |v|^2 and |F / m|^2 of a step): the blocked sum's cost, apart from the rest of the step.
void BM_BlockSumPower(benchmark::State& st) {
  const std::int64_t n = st.range(0);
  std::mt19937_64 g(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> a[7];
  for (auto& v : a) {
    v.resize(static_cast<std::size_t>(n));
    for (auto& x : v) x = u(g);
  }
  struct P3 {
    double p = 0, v2 = 0, a2 = 0;
    P3& operator+=(const P3& o) { p += o.p, v2 += o.v2, a2 += o.a2; return *this; }
  };
  const double *fx = a[0].data(), *fy = a[1].data(), *fz = a[2].data(), *vx = a[3].data(),
               *vy = a[4].data(), *vz = a[5].data(), *im = a[6].data();
  double sink = 0.0;
  for (auto _ : st) {
    const P3 t = block_sum<P3>(n, [=](std::int64_t i) {
      return P3{fx[i] * vx[i] + fy[i] * vy[i] + fz[i] * vz[i],
                vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i],
                im[i] * im[i] * (fx[i] * fx[i] + fy[i] * fy[i] + fz[i] * fz[i])};
    });
    sink += t.p + t.v2 + t.a2;
    benchmark::DoNotOptimize(sink);
  }
  st.SetItemsProcessed(st.iterations() * n);
}
BENCHMARK(BM_BlockSumPower)->Arg(28000)->Arg(60000)->Arg(250000)->Unit(benchmark::kMicrosecond);

// Cell-order reorder of the particle store (every 10th rebuild): order, then permute every array.
void BM_Reorder(benchmark::State& st) {
  Scene s = mixture_scene(20000, 2.0);
  Domain d = s.domain;
  for (auto _ : st) {
    auto perm = cell_order(s.ps.n, s.ps.x.data(), s.ps.y.data(), s.ps.z.data(), d,
                           2.0 * s.ps.radius[0]);
    s.ps.permute(perm);
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations() * s.ps.n);
}
BENCHMARK(BM_Reorder)->Unit(benchmark::kMillisecond);

// STREAM-style triad a = b + s c over arrays far larger than the caches: the memory bandwidth
// a kernel's bytes per second are compared with (24 bytes moved per element).
void BM_StreamTriad(benchmark::State& st) {
  const std::int64_t n = st.range(0);
  AlignedVector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  const double k = 3.0;
  for (auto _ : st) {
    double* pa = a.data();
    const double *pb = b.data(), *pc = c.data();
    TAMP_HOST_PARALLEL_FOR
    for (std::int64_t i = 0; i < n; ++i) pa[i] = pb[i] + k * pc[i];
    benchmark::ClobberMemory();
  }
  st.SetBytesProcessed(st.iterations() * n * 24);
}
BENCHMARK(BM_StreamTriad)->Arg(1 << 24)->Unit(benchmark::kMillisecond);

// What a second thread can add when the work is moving data: the triad over a working set
// of range(0) KiB on range(1) threads, repeated inside one parallel region with the same static
// slices every pass (no region, no barrier between passes), so each thread's slice stays in
// its own caches when it fits. Bytes per second summed over the threads; the 2-thread rate over
// the 1-thread one is the most a memory-bound kernel of that working set can scale here.
void BM_StreamScaling(benchmark::State& st) {
  const std::int64_t n = st.range(0) * 1024 / 24;
  [[maybe_unused]] const int threads = static_cast<int>(st.range(1));
  AlignedVector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  const std::int64_t passes = std::max<std::int64_t>(1, (std::int64_t{1} << 24) / n);
  for (auto _ : st) {
    double* pa = a.data();
    const double *pb = b.data(), *pc = c.data();
#if defined(_OPENMP)
#pragma omp parallel num_threads(threads)
#endif
    for (std::int64_t r = 0; r < passes; ++r) {
#if defined(_OPENMP)
#pragma omp for schedule(static) nowait
#endif
      for (std::int64_t i = 0; i < n; ++i) pa[i] = pb[i] + 1.0000001 * pc[i];
    }
    benchmark::ClobberMemory();
  }
  st.SetBytesProcessed(st.iterations() * passes * n * 24);
}
BENCHMARK(BM_StreamScaling)
    ->ArgNames({"KiB", "threads"})
    ->ArgsProduct({{256, 768, 4096, 16384, 131072}, {1, 2}})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// What a second thread can add on this core, without memory. Kind 0 saturates the
// floating-point units from one thread (16 independent chains of 4-wide AVX2 multiply-adds),
// kind 1 is eight dependent chains of square roots (latency-bound: one thread leaves the units
// idle). Each iteration runs the same work on each of `threads` OpenMP threads at once. On two
// separate cores both rates double at 2 threads; on two hyperthreads of one core (SMT
// siblings) kind 0 stays flat and only kind 1 gains. Items are operations, summed over the
// threads, per wall-clock second.
typedef double v4d __attribute__((vector_size(32)));
__attribute__((target("avx2"))) double fp_throughput_work(std::int64_t iters, double seed) {
  v4d a[16];
  for (int k = 0; k < 16; ++k) a[k] = v4d{seed + k, 1.0, 2.0, 3.0};
  const v4d m = {0.9999999, 0.9999999, 0.9999999, 0.9999999}, c = {1e-7, 1e-7, 1e-7, 1e-7};
  for (std::int64_t i = 0; i < iters; ++i)
    for (int k = 0; k < 16; ++k) a[k] = a[k] * m + c;
  double s = 0.0;
  for (const v4d& v : a) s += v[0] + v[1] + v[2] + v[3];
  return s;
}
double sqrt_latency_work(std::int64_t iters, double seed) {
  double b[8];
  for (int k = 0; k < 8; ++k) b[k] = seed + k;
  for (std::int64_t i = 0; i < iters; ++i)
    for (int k = 0; k < 8; ++k) b[k] = std::sqrt(b[k] + 0.5);
  return b[0] + b[7];
}
void BM_CoreThroughput(benchmark::State& st) {
  const int kind = static_cast<int>(st.range(0)), threads = static_cast<int>(st.range(1));
  if (kind == 0 && !__builtin_cpu_supports("avx2")) {
    st.SkipWithError("AVX2 not available on this CPU");
    return;
  }
  const std::int64_t iters = 1 << 17;
  double sink = 0.0;
  for (auto _ : st) {
#if defined(_OPENMP)
#pragma omp parallel num_threads(threads) reduction(+ : sink)
    {
      const double seed = 1.0 + omp_get_thread_num();
      sink += kind == 0 ? fp_throughput_work(iters, seed) : sqrt_latency_work(iters, seed);
    }
#else
    sink += kind == 0 ? fp_throughput_work(iters, 1.0) : sqrt_latency_work(iters, 1.0);
#endif
  }
  benchmark::DoNotOptimize(sink);
  st.SetLabel(kind == 0 ? "fp-throughput" : "sqrt-latency");
  st.SetItemsProcessed(st.iterations() * iters * threads * (kind == 0 ? 128 : 8));
}
BENCHMARK(BM_CoreThroughput)->ArgNames({"kind", "threads"})
    ->ArgsProduct({{0, 1}, {1, 2}})->UseRealTime()->Unit(benchmark::kMillisecond);
}  // namespace

BENCHMARK_MAIN();
