#include "runtime/stages/linear_probe/linear_probe.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "runtime/run/resources.hpp"
#include "runtime/stages/linear_probe/system.hpp"

namespace tamp {

const char* solver_name(LinearSolver s) {
  switch (s) {
    case LinearSolver::LDLT: return "ldlt";
    case LinearSolver::CG: return "cg";
    case LinearSolver::CGIncompleteCholesky: return "cg_ichol";
  }
  return "?";
}

namespace linear {
namespace {

// Assembles K u = f on the kept particles and the lateral walls (periodic cell: its strains
// e_x, e_y), solves it and measures the probe's strains and stresses with triaxial_probe()'s
// definitions.
Solution solve(const ProbeInput& in, const std::vector<std::int32_t>& idx, std::int64_t kept) {
  Solution sol;
  Assembly a = assemble(in, idx, kept);
  const ScaledSystem sys = scale_system(a, in.s.periodic_cell(), in.o);
  sol.dofs = sys.m;
  sol.dofs_pinned = sys.dofs_pinned;
  const ScaledSolver solver(sys, a.nfull, in.o);
  sol.inertia = solver.inertia(idx, kept, a.np);
  const auto [y, r] = solver.solve(a.f, sol.iterations, sol.residual);
  require_converged(in, sys, idx, a.np, r, sol.residual, sol.iterations);
  const ResponseMeasure measure(in, a, sys, idx);
  const Response ax = measure(y, a.dw, a.ez);
  sol.probe = probe_result(ax, in.c.probe.shear_strain);
  sol.stiffness = drained_stiffness(ax, a, solver, measure, in.o.tolerance);
  return sol;
}

// The contact graph of the gathered contacts, and the network that carries load on it: the
// graph's rules, then recursively without the particles unstable on their own (and those
// excluded at negative pivots).
struct Graph {
  explicit Graph(const ProbeInput& in) : in(in) {
    const std::int64_t n = in.s.ps.n;
    for (const auto& c : in.pairs) {
      ij.emplace_back(c.i, c.j);
      if (in.s.periodic_cell()) shifts.push_back(c.shift);
    }
    touch.assign(static_cast<std::size_t>(n), 0);
    for (const auto& c : in.walls) touch[c.i] |= static_cast<std::uint8_t>(1u << c.wall);
    excluded.assign(static_cast<std::size_t>(n), 0);
  }
  LoadNetwork network() {
    for (;;) {
      LoadNetwork net = load_network(in.s.ps.n, ij, touch, excluded, shifts);
      const auto bad =
          unstable_particles(in.pairs, in.walls, net.index, net.kept, in.o.regularisation);
      if (bad.empty()) return net;
      for (std::int32_t i : bad) excluded[i] = 1;
    }
  }
  const ProbeInput& in;
  std::vector<std::pair<std::int32_t, std::int32_t>> ij;
  std::vector<std::array<int, 3>> shifts;  // periodic cell only: the images in contact
  std::vector<std::uint8_t> touch;
  std::vector<char> excluded;
};

// Refuses a network that gives the probe no load path, or a system above the memory limit.
void check_network(const ProbeInput& in, const LoadNetwork& net) {
  const bool cell = in.s.periodic_cell();
  if (cell) {
    double kz = 0.0;  // affine stiffness of the network along z
    for (const auto& c : in.pairs)
      if (net.index[c.i] >= 0 && net.index[c.j] >= 0)
        kz += c.kn * c.n.z() * c.n.z() * c.l.z() * c.l.z();
    if (!(kz > 0.0))
      throw std::runtime_error("linear probe: no load-bearing network wraps around the periodic "
                               "cell along z: the probe has no load path");
  }
  for (int w = 4; w < 6 && !cell; ++w) {
    bool loaded = false;
    for (const auto& c : in.walls) loaded |= c.wall == w && net.index[c.i] >= 0;
    if (!loaded)
      throw std::runtime_error(std::string("linear probe: axial wall ") + wall_name(w) +
                               " touches no load-bearing particle: the probe has no load path");
  }
  std::int64_t contacts = 0;
  for (const auto& c : in.pairs) contacts += net.index[c.i] >= 0 && net.index[c.j] >= 0;
  const LinearProbeOptions& o = in.o;
  const MemoryLimit limit =
      o.memory_limit > 0 ? MemoryLimit{o.memory_limit, "LinearProbeOptions::memory_limit"}
                         : machine_memory_limit();
  check_memory("linear probe: the stiffness matrix of " + std::to_string(net.kept) +
                   " load-bearing particles and " + std::to_string(contacts) + " contacts",
               linear_probe_memory(net.kept, contacts, static_cast<std::int64_t>(in.pairs.size())),
               limit, "use probe.method = \"dynamic\"");
}

// The largest contact force of an excluded particle over the mean contact force.
double excluded_force_ratio(const ProbeInput& in, const std::vector<char>& excluded) {
  double sum = 0.0, held = 0.0;
  std::vector<double> fmax(excluded.size(), 0.0);
  for (const auto& c : in.pairs) {
    sum += c.fn;
    fmax[c.i] = std::max(fmax[c.i], c.fn), fmax[c.j] = std::max(fmax[c.j], c.fn);
  }
  for (const auto& c : in.walls) sum += c.fn, fmax[c.i] = std::max(fmax[c.i], c.fn);
  for (std::size_t i = 0; i < excluded.size(); ++i)
    if (excluded[i]) held = std::max(held, fmax[i]);
  return held / (sum / static_cast<double>(in.pairs.size() + in.walls.size()));
}

// Collective unstable modes (negative pivots) left: remove the particles where they sit and
// solve again. Harmless when G0 does not notice; otherwise the probe's load drives an
// instability and the prepared sample is no stable equilibrium to probe.
Solution solve_stable(const ProbeInput& in, Graph& g, LinearProbeResult& res) {
  Solution sol = solve(in, res.network.index, res.network.kept);
  const double G0_first = sol.probe.G0;
  std::int64_t rounds = 0;
  while (sol.inertia.negative_pivots > 0) {
    if (sol.inertia.wall_at_negative_pivot || sol.inertia.at_negative_pivots.empty() ||
        ++rounds > 10)
      throw std::runtime_error("linear probe: the prepared sample is not a stable equilibrium (" +
                               std::to_string(sol.inertia.negative_pivots) +
                               " negative pivots of the stiffness matrix that removing loose "
                               "particles does not cure); prepare it tighter");
    for (std::int32_t i : sol.inertia.at_negative_pivots) g.excluded[i] = 1;
    res.network = g.network();
    sol = solve(in, res.network.index, res.network.kept);
  }
  const LinearProbeOptions& o = in.o;
  res.unstable_rounds = rounds;
  res.unstable_force_ratio = excluded_force_ratio(in, g.excluded);
  res.unstable_change = std::fabs(sol.probe.G0 / G0_first - 1.0);
  if (!(res.unstable_force_ratio <= o.max_unstable_force_ratio))
    throw std::runtime_error("linear probe: the prepared sample is not a stable equilibrium under "
                             "the probe's load: an unstable particle (on its own or at a negative "
                             "pivot) holds " +
                             fmt(res.unstable_force_ratio) + " x the mean contact force (limit " +
                             fmt(o.max_unstable_force_ratio) + "); prepare it tighter");
  if (!(res.unstable_change <= o.max_unstable_change))
    throw std::runtime_error("linear probe: the prepared sample is not a stable equilibrium under "
                             "the probe's load: removing the particles at negative pivots of the "
                             "stiffness matrix changes G0 by " + fmt(res.unstable_change) +
                             " (limit " + fmt(o.max_unstable_change) + "); prepare it tighter");
  return sol;
}

}  // namespace
}  // namespace linear

LinearProbeResult linear_probe(Scene& s, const Config& c, const LinearProbeOptions& o) {
  using namespace linear;
  const auto t0 = std::chrono::steady_clock::now();
  const bool cell = s.periodic_cell();
  const bool any_periodic = s.domain.periodic[0] || s.domain.periodic[1] || s.domain.periodic[2];
  if (!cell && (!s.has_walls || any_periodic))
    throw std::runtime_error("linear probe: needs six walls or a periodic cell on every axis "
                             "(sample.boundary)");
  s.update_lists();
  s.compute_forces();  // fresh overlaps and wall gaps at the prepared positions
  ProbeInput in{s, c, o, {}, {}, s.box_lengths()};
  // Sliding with zero friction is a frictionless probe; with mu > 0 no contact slides at first
  // order (|Ft| = O(strain) < mu Fn), so the elastic limit is the no-slip model.
  gather_contacts(s, !(c.probe.sliding && c.material.friction == 0.0), in.pairs, in.walls);
  Graph graph(in);
  LinearProbeResult res;
  res.solver = o.solver;
  res.network = graph.network();
  check_network(in, res.network);
  const Solution sol = solve_stable(in, graph, res);
  res.probe = sol.probe;
  res.stiffness = sol.stiffness;
  res.dofs = sol.dofs;
  res.dofs_pinned = sol.dofs_pinned;
  res.negative_pivots = sol.inertia.negative_pivots;
  res.iterations = sol.iterations;
  res.residual = sol.residual;
  ProbeResult& pr = res.probe;
  pr.strain_rate = 0.0;  // static
  pr.max_kinetic_ratio = 0.0;
  pr.max_unbalanced_ratio = unbalanced_ratio(s);  // of the state the response is taken about
  pr.quasi_static = true;  // the static limit; a state it cannot hold statically is refused above
  pr.timing.name = "probe";
  pr.timing.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

bool LinearProbeStage::step(Scene& s, History&, Progress& pr) {
  pr.update("probe", s.step_count, 0.0, 0.0, 0.0);
  res_ = linear_probe(s, c_, o_);
  return true;
}

void LinearProbeStage::report(nlohmann::json& summary) const {
  report_probe(res_.probe, summary);
  summary.update(linear_probe_summary(res_));
}

nlohmann::json linear_probe_summary(const LinearProbeResult& r) {
  nlohmann::json j;
  j["linear_solver"] = solver_name(r.solver);
  j["linear_dofs"] = r.dofs;
  j["linear_dofs_pinned"] = r.dofs_pinned;
  j["linear_particles_kept"] = r.network.kept;
  j["linear_particles_removed"] =
      r.network.removed_few_contacts + r.network.removed_in_clusters + r.network.removed_unstable;
  j["linear_particles_unstable"] = r.network.removed_unstable;
  j["linear_clusters_removed"] = r.network.clusters_removed;
  j["linear_unstable_rounds"] = r.unstable_rounds;
  j["linear_unstable_change"] = r.unstable_change;
  j["linear_iterations"] = r.iterations;
  j["linear_residual"] = r.residual;
  const DrainedStiffness& k = r.stiffness;
  j["linear_stiffness_residual"] = k.residual;
  auto field = [&](double v) { return k.valid ? nlohmann::json(v) : nlohmann::json(nullptr); };
  j["G0_x"] = field(k.G0_axis[0]);
  j["G0_y"] = field(k.G0_axis[1]);
  j["G0_z"] = field(k.G0_axis[2]);
  const auto [lo, hi] = std::minmax_element(k.G0_axis.begin(), k.G0_axis.end());
  j["G0_anisotropy"] = field((*hi - *lo) / ((k.G0_axis[0] + k.G0_axis[1] + k.G0_axis[2]) / 3.0));
  j["bulk_modulus"] = field(k.bulk_modulus);
  j["young_modulus"] = field(k.young_modulus);
  j["poisson_ratio"] = field(k.poisson_ratio);
  return j;
}

}  // namespace tamp
