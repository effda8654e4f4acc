#include "runtime/run/run.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "runtime/io/checkpoint.hpp"
#include "runtime/io/packing.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/measure/measure.hpp"
#include "runtime/run/resources.hpp"
#include "runtime/scene/inertia.hpp"
#include "runtime/scene/mixture.hpp"
#include "runtime/scene/scene.hpp"
#include "runtime/scene/scene_builder.hpp"
#include "runtime/stages/compress.hpp"
#include "runtime/stages/fire.hpp"
#include "runtime/stages/linear_probe/linear_probe.hpp"
#include "runtime/stages/probe.hpp"
#include "runtime/stages/relax.hpp"
#include "runtime/stages/time_step.hpp"
#include "tamp_git_commit.hpp"

namespace tamp {
namespace {

struct Built {
  Scene scene;
  bool generated = true;
  double achieved_fc = 0.0;
  long n_coarse = 0, n_fines = 0;
};

Built sample_scene(const Config& cfg) {
  Built b;
  const SampleConfig& sc = cfg.sample;
  std::vector<double> x, y, z, r;
  std::vector<std::int32_t> frac;
  std::array<double, 3> box{};
  if (!sc.packing.empty()) {
    Packing p;
    try {
      p = read_packing(sc.packing);
    } catch (const std::exception& e) {
      throw std::runtime_error(cfg.source + ": sample.packing: " + e.what());
    }
    x = p.x, y = p.y, z = p.z, r = p.r;
    box = p.box;
    // Fractions from the size gap: fines are spheres below the geometric mean of the
    // smallest and largest diameter when they differ by more than the in-fraction spread (2x).
    const auto [mn, mx] = std::minmax_element(r.begin(), r.end());
    const double cut = (*mx / *mn > 2.0) ? std::sqrt(*mn * *mx) : 0.0;
    frac.resize(r.size());
    double mf = 0.0, mt = 0.0;
    for (std::size_t i = 0; i < r.size(); ++i) {
      frac[i] = r[i] < cut ? 1 : 0;
      const double m = r[i] * r[i] * r[i];
      mt += m;
      if (frac[i]) mf += m, ++b.n_fines;
      else ++b.n_coarse;
    }
    b.achieved_fc = mf / mt;
    b.generated = false;
  } else {
    Mixture m;
    MixtureSpec spec;
    try {
      spec = mixture_spec(sc);
      m = generate_mixture(spec);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(cfg.source + ": sample: " + e.what());
    }
    // Missing the request by the paper's FC step (0.1) is another mixture: too few particles
    // for the size ratio, as one coarse sphere weighs about psr^3 fines.
    if (std::fabs(m.achieved_fc - sc.fines_content) > 0.1) {
      std::ostringstream msg;
      msg << cfg.source << ": sample.fines_content = " << sc.fines_content
          << " cannot be reached with sample.particles = " << spec.particles
          << " at sample.psr = " << sc.psr << " (the closest is " << m.achieved_fc
          << "); raise sample.particles or lower sample.psr";
      throw std::runtime_error(msg.str());
    }
    x = m.x, y = m.y, z = m.z, r = m.radius, frac = m.fraction;
    box = {m.box_edge, m.box_edge, m.box_edge};
    b.achieved_fc = m.achieved_fc;
    b.n_coarse = m.n_coarse;
    b.n_fines = m.n_fines;
  }
  SceneSpec spec;
  spec.box = box;
  spec.boundary = sc.boundary == "periodic" ? Boundary::PeriodicCell : Boundary::Walls;
  set_material(spec, cfg.material);
  spec.skin = cfg.prepare.skin;
  try {
    b.scene = build_scene({x, y, z, r, frac}, spec);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(cfg.source + ": sample.boundary: " + e.what() +
                             "; use more particles (sample.particles) or \"walls\"");
  }
  return b;
}

template <class T>
std::vector<T> in_user_order(const Scene& s, const AlignedVector<T>& a) {
  std::vector<T> out(static_cast<std::size_t>(s.ps.n));
  for (std::int64_t i = 0; i < s.ps.n; ++i) out[s.ps.id[i]] = a[i];
  return out;
}

// Settings that hold only together (the config reader checks each key alone).
void check_prepare_masses(const Config& cfg) {
  if (cfg.prepare.masses == "stiffness" && cfg.prepare.method != "fire")
    throw std::runtime_error(cfg.source + ": prepare.masses: \"stiffness\" needs "
                             "prepare.method = \"fire\" (it is \"" + cfg.prepare.method + "\")");
}

// Summary fields fixed by the generation.
void record_generation(const Built& b, nlohmann::json& j) {
  j["fines_content"] = b.achieved_fc;
  j["n_coarse"] = b.n_coarse;
  j["n_fines"] = b.n_fines;
}

// Measurements of the prepared sample, taken before the probe.
void record_prepared(const Scene& s, const SampleConfig& sc, nlohmann::json& j) {
  const ContactCounts cc = contact_counts(s);
  const SampleState st = sample_state(s);
  j["void_ratio"] = st.void_ratio;
  j["CN_m"] = cc.cn_m;
  j["CN_rattler_free"] = cc.cn_rattler_free;
  j["n_rattlers"] = cc.n_rattlers;
  j["Nc"] = cc.nc;
  j["Np"] = cc.np;
  j["Np0"] = cc.np0;
  j["Np1"] = cc.np1;
  j["Np0_coarse"] = cc.np0_by_fraction[0];
  j["Np0_fines"] = cc.np0_by_fraction[1];
  j["Np1_coarse"] = cc.np1_by_fraction[0];
  j["Np1_fines"] = cc.np1_by_fraction[1];
  j["contacts_coarse_coarse"] = cc.coarse_coarse;
  j["contacts_coarse_fine"] = cc.coarse_fine;
  j["contacts_fine_fine"] = cc.fine_fine;
  j["mean_stress"] = st.mean_stress;
  // A periodic cell has no walls: its stress is the contact (Love-Weber) stress.
  const bool cell = s.periodic_cell();
  j["stress_xx"] = cell ? st.contact_stress[0][0] : st.wall_stress[0];
  j["stress_yy"] = cell ? st.contact_stress[1][1] : st.wall_stress[1];
  j["stress_zz"] = cell ? st.contact_stress[2][2] : st.wall_stress[2];
  // Edge lengths of the prepared sample (m): the walls' gaps or the periodic cell's edges.
  const auto box = s.box_lengths();
  j["box_lx"] = box[0];
  j["box_ly"] = box[1];
  j["box_lz"] = box[2];
  std::vector<double> d(static_cast<std::size_t>(s.ps.n));
  for (std::int64_t i = 0; i < s.ps.n; ++i) d[i] = 2.0 * s.ps.radius[i];
  const SampleSize size = sample_size(d, box, {sc.rev_box_dmax, sc.rev_box_d50});
  j["box_over_dmax"] = size.box_over_dmax;
  j["box_over_d50"] = size.box_over_d50;
  j["warnings"] = size.warnings;
  j["contact_mean_stress"] =
      (st.contact_stress[0][0] + st.contact_stress[1][1] + st.contact_stress[2][2]) / 3.0;
  j["unbalanced_ratio"] = st.unbalanced_ratio;
  j["dt"] = s.dt;
}

// The fields of the config and of the final state; the PSD does not depend on the store order.
void record_final(const Config& cfg, const Scene& s, const PsdStats& psd, nlohmann::json& j) {
  j["fines_content_requested"] = cfg.sample.fines_content;
  j["psr"] = cfg.sample.psr;
  j["seed"] = cfg.sample.seed;
  j["d10"] = psd.d10;
  j["d30"] = psd.d30;
  j["d50"] = psd.d50;
  j["d60"] = psd.d60;
  j["Cu"] = psd.cu_defined ? nlohmann::json(psd.cu) : nlohmann::json(nullptr);
  j["cu_note"] = psd.cu_note;
  // Cu of each fraction alone: Cu,c and Cu,f of the paper's Eq. (7); null when it is empty.
  for (const std::int32_t f : {0, 1}) {
    std::vector<double> d;
    for (std::int64_t i = 0; i < s.ps.n; ++i)
      if (s.ps.fraction[i] == f) d.push_back(2.0 * s.ps.radius[i]);
    const PsdStats pf = psd_stats(d);
    j[f == 0 ? "Cu_coarse" : "Cu_fines"] = pf.cu_defined ? nlohmann::json(pf.cu) : nlohmann::json(nullptr);
  }
  j["confining_stress"] = cfg.prepare.confining_stress;
  j["density"] = s.density;  // the material's: every mass after the preparation comes from it
  // The dry sample's bulk density and shear-wave velocity Vs = sqrt(G0 / rho_bulk).
  if (j.contains("G0") && j["G0"].is_number() && j.contains("void_ratio")) {
    const double rho_bulk = s.density / (1.0 + j["void_ratio"].get<double>());
    j["bulk_density"] = rho_bulk;
    j["Vs"] = std::sqrt(j["G0"].get<double>() / rho_bulk);
  }
  j["mass_scaling"] = cfg.prepare.mass_scaling;
  j["masses"] = cfg.prepare.masses;
  j["boundary"] = cfg.sample.boundary;
  j["shear_modulus_particle"] = cfg.material.shear_modulus;
  j["steps"] = s.step_count;
  j["rebuilds"] = s.rebuilds;
  j["threads"] = omp_get_max_threads();
}

// The box of the scene's current state: per axis the periodic cell's lo and edge, or the
// lower wall and the walls' gap (the summary's box_l* of the prepared state, to the bit).
StateBox state_box(const Scene& s) {
  StateBox b;
  b.stored = true;
  b.length = s.box_lengths();
  for (int a = 0; a < 3; ++a)
    b.lo[a] = s.domain.periodic[a] ? s.domain.lo[a] : s.walls.position[2 * a];
  return b;
}

// The prepared state in the user's order, kept for /prepared.
struct PreparedState {
  std::vector<double> x, y, z;
  StateBox box;
};

ResultData result_data(const Config& cfg, const Scene& s, const History& hist,
                       const PsdStats& psd, const nlohmann::json& j,
                       const PreparedState& prepared) {
  ResultData out;
  out.version = TAMP_VERSION;
  out.git_commit = TAMP_GIT_COMMIT;
  out.config_text = cfg.text;
  for (auto& [k, v] : j.items()) {
    if (v.is_number()) out.scalars.emplace_back(k, v.get<double>());
    else if (v.is_boolean()) out.scalars.emplace_back(k, v.get<bool>() ? 1.0 : 0.0);
    else if (v.is_string()) out.strings.emplace_back(k, v.get<std::string>());
    else if (v.is_null()) out.scalars.emplace_back(k, std::nan(""));
  }
  std::string warn;
  for (const auto& w : j["warnings"]) warn += (warn.empty() ? "" : "; ") + w.get<std::string>();
  out.strings.emplace_back("warnings", warn);
  out.x = in_user_order(s, s.ps.x);
  out.y = in_user_order(s, s.ps.y);
  out.z = in_user_order(s, s.ps.z);
  out.radius = in_user_order(s, s.ps.radius);
  out.fraction = in_user_order(s, s.ps.fraction);
  out.box = state_box(s);
  out.state = cfg.probe.method == "linear" ? "prepared" : "probe_end";
  out.prepared_x = prepared.x;
  out.prepared_y = prepared.y;
  out.prepared_z = prepared.z;
  out.prepared_box = prepared.box;
  for (std::int64_t p = 0; p < s.list.size(); ++p) {
    if (s.state.fn[p] <= 0.0) continue;
    const std::int32_t i = s.list.pair_i[p], jj = s.list.pair_j[p];
    out.ci.push_back(s.ps.id[i]);
    out.cj.push_back(s.ps.id[jj]);
    out.normal_force.push_back(s.state.fn[p]);
    const bool t = !s.state.sx.empty();
    out.tangential_force.push_back(t ? s.state.sx[p] : 0.0);
    out.tangential_force.push_back(t ? s.state.sy[p] : 0.0);
    out.tangential_force.push_back(t ? s.state.sz[p] : 0.0);
  }
  for (std::size_t c = 0; c < hist.names.size(); ++c)
    out.history.emplace_back(hist.names[c], hist.columns[c]);
  out.psd.emplace_back("diameter", psd.diameter);
  out.psd.emplace_back("passing", psd.passing);
  return out;
}

// A run between two steps: with each stage's loop state, everything a checkpoint holds.
struct RunState {
  Scene scene;
  History history;
  nlohmann::json summary;  // the result fields known so far
  PreparedState prepared;  // once the preparation is done
  std::uint64_t stage = 0; // index of the stage in progress
  double wall_s = 0.0;     // s, wall time of the earlier sessions of a resumed run
  double cpu_s = 0.0;      // s, CPU time (all threads) of the earlier sessions
};

void run_state_io(StateIO& a, std::string& config_text, RunState& r,
                  const std::vector<Stage*>& stages) {
  a("config", config_text);
  std::string version = TAMP_VERSION, commit = TAMP_GIT_COMMIT;  // on loading: read, unused
  a("tamp_version", version);
  a("git_commit", commit);
  // nlohmann writes doubles as the shortest text that reads back to the same bits.
  std::string summary = r.summary.dump();
  a("summary", summary);
  if (!a.saving()) r.summary = nlohmann::json::parse(summary);
  a("stage", r.stage);
  a("wall_s", r.wall_s);
  if (a.saving() || a.has("cpu_s")) a("cpu_s", r.cpu_s);
  r.scene.io(a);
  // Absent from checkpoints written before /prepared existed: the result then has none.
  if (a.saving() || a.has("prepared.x")) {
    a("prepared.x", r.prepared.x);
    a("prepared.y", r.prepared.y);
    a("prepared.z", r.prepared.z);
    a("prepared.box_lo", r.prepared.box.lo);
    a("prepared.box_length", r.prepared.box.length);
    r.prepared.box.stored = !r.prepared.x.empty();
  }
  for (std::size_t c = 0; c < r.history.names.size(); ++c)
    a("history." + r.history.names[c], r.history.columns[c]);
  for (Stage* st : stages) {
    const std::string& name = st->timing.name;
    a(name + ".started", st->started);
    a(name + ".steps", st->timing.steps);
    a(name + ".wall_s", st->timing.wall_s);
    st->io(a);
  }
}

// Keys a resumed run may change: they change no result (a step budget only decides whether
// the run stops unconverged).
bool result_neutral(const std::string& difference) {
  if (is_step_budget(difference)) return true;
  for (const char* key : {"output.progress ", "output.checkpoint_interval ",
                          "output.checkpoint_steps "})
    if (difference.rfind(key, 0) == 0) return true;
  return false;
}

// Loads the checkpoint into r and the stages; refuses one whose config differs from cfg.
void resume(const std::string& path, const Config& cfg, RunState& r,
            const std::vector<Stage*>& stages) {
  StateIO a = StateIO::load(path);
  std::string text;
  a("config", text);
  std::string differ;
  for (const std::string& d : differing_keys(parse_config(text, path + " (config)"), cfg))
    if (!result_neutral(d)) differ += (differ.empty() ? "" : ", ") + d;
  if (!differ.empty())
    throw std::runtime_error(path + ": checkpoint does not match " + cfg.source +
                             ": differing keys " + differ +
                             " (checkpoint vs config); delete it or run without --resume");
  std::string version, commit;
  a("tamp_version", version);
  a("git_commit", commit);
  if (version != TAMP_VERSION || commit != TAMP_GIT_COMMIT)
    std::fprintf(stderr, "tamp: warning: %s was written by tamp %s (commit %s), this is %s (%s): "
                 "the result may differ in the last bits from an uninterrupted run\n",
                 path.c_str(), version.c_str(), commit.c_str(), TAMP_VERSION, TAMP_GIT_COMMIT);
  run_state_io(a, text, r, stages);
  // stage == stages.size(): every stage done, the result file not yet written.
  if (r.stage > stages.size())
    throw std::runtime_error(path + ": checkpoint names stage " + std::to_string(r.stage) +
                             " of " + std::to_string(stages.size()));
}

// The protocol's stages for cfg, in the order they run.
struct Protocol {
  RelaxStage relax;
  CompressStage compress;
  FireStage fire;
  ProbeStage probe;
  LinearProbeStage linear;
  std::vector<Stage*> stages;

  explicit Protocol(const Config& cfg)
      : relax(cfg.prepare), compress(cfg.prepare), fire(cfg.prepare), probe(cfg), linear(cfg) {
    // A packing is taken as it is: no overlap relaxation.
    if (cfg.sample.packing.empty() && cfg.prepare.relax_steps > 0) stages.push_back(&relax);
    if (cfg.prepare.method == "fire") stages.push_back(&fire);
    else stages.push_back(&compress);
    if (cfg.probe.method == "linear") stages.push_back(&linear);
    else stages.push_back(&probe);
  }
  Protocol(const Protocol&) = delete;  // stages points at the members
  Protocol& operator=(const Protocol&) = delete;
};

// The checkpoint of a run writing out_path ("" when it writes no result file); refuses an
// out_path that is its own checkpoint or cannot be written (not only once the run is done).
std::string checked_checkpoint_path(const std::string& out_path) {
  const std::string ckpt = out_path.empty() ? "" : checkpoint_path(out_path);
  if (!ckpt.empty() && ckpt == out_path)
    throw std::runtime_error(out_path + ": a result file must not have the extension .ckpt");
  if (!out_path.empty()) check_can_write(out_path);
  return ckpt;
}

// r from the checkpoint ckpt where resume_requested and it exists, else a new sample; stderr
// says which, and when a fresh start will replace an old checkpoint.
void start_or_resume(const Config& cfg, const std::string& ckpt, bool resume_requested,
                     RunState& r, const std::vector<Stage*>& stages) {
  r.history.interval = cfg.output.history_interval;
  bool resumed = false;
  if (resume_requested && !ckpt.empty()) {
    if (std::filesystem::exists(ckpt)) {
      resume(ckpt, cfg, r, stages);
      resumed = true;
      std::fprintf(stderr, "tamp: resuming %s at step %lld (%s)\n", ckpt.c_str(),
                   static_cast<long long>(r.scene.step_count),
                   r.stage < stages.size() ? stages[r.stage]->timing.name.c_str()
                                           : "every stage done: writing the result");
    } else {
      std::fprintf(stderr, "tamp: no checkpoint %s; starting from the beginning\n", ckpt.c_str());
    }
  } else if (!ckpt.empty() && std::filesystem::exists(ckpt)) {
    std::fprintf(stderr, "tamp: starting afresh; %s will be replaced (--resume continues it)\n",
                 ckpt.c_str());
  }
  if (!resumed) {
    Built b = sample_scene(cfg);
    r.scene = std::move(b.scene);
    if (cfg.prepare.mass_scaling > 1.0 && cfg.prepare.masses == "true")
      set_inertia(r.scene, cfg.prepare.mass_scaling);
    record_generation(b, r.summary);
  }
}

// Wall and CPU time (all threads) of this session, s, from its construction.
struct SessionClock {
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  std::clock_t c0 = std::clock();

  double wall_s() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  double cpu_s() const { return static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC; }
};

// Checkpoints at step boundaries: every checkpoint_steps steps, every checkpoint_interval s
// of wall time, and when a stop is requested (then the run ends with RunInterrupted).
class Checkpoints {
 public:
  Checkpoints(const Config& cfg, const RunOptions& opt, const std::string& path, RunState& r,
              const std::vector<Stage*>& stages, const SessionClock& clock)
      : cfg_(cfg), opt_(opt), path_(path), r_(r), stages_(stages), clock_(clock) {}

  // Writes the run's state to the checkpoint, the times of this session included.
  void save() {
    const double before = r_.wall_s, cpu_before = r_.cpu_s;
    r_.wall_s += clock_.wall_s();
    r_.cpu_s += clock_.cpu_s();
    StateIO a;
    std::string text = cfg_.text;
    run_state_io(a, text, r_, stages_);
    r_.wall_s = before;
    r_.cpu_s = cpu_before;
    a.write(path_);
    last_save_ = std::chrono::steady_clock::now();
    last_saved_step_ = r_.scene.step_count;
  }

  // What run_stage calls at every step boundary.
  void at_boundary() {
    if (path_.empty()) return;
    const Scene& s = r_.scene;
    const bool stop = (opt_.stop && *opt_.stop != 0) ||
                      (opt_.stop_at_step >= 0 && s.step_count >= opt_.stop_at_step);
    if (stop) {
      save();
      throw RunInterrupted("stopped at step " + std::to_string(s.step_count) + " (" +
                           stages_[r_.stage]->timing.name + "); checkpoint " + path_ +
                           " written; continue with --resume");
    }
    const long every = cfg_.output.checkpoint_steps;
    const double interval = cfg_.output.checkpoint_interval;
    const bool due =
        (every > 0 && s.step_count % every == 0 && s.step_count != last_saved_step_) ||
        (interval > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                                       last_save_).count() >= interval);
    if (!due) return;
    try {
      save();
    } catch (const std::runtime_error& e) {
      // A failed periodic checkpoint costs only insurance: the previous one stays valid.
      std::fprintf(stderr, "tamp: warning: checkpoint not written: %s\n", e.what());
      last_save_ = std::chrono::steady_clock::now();
    }
  }

 private:
  const Config& cfg_;
  const RunOptions& opt_;
  const std::string& path_;
  RunState& r_;
  const std::vector<Stage*>& stages_;
  const SessionClock& clock_;
  std::chrono::steady_clock::time_point last_save_ = std::chrono::steady_clock::now();
  std::int64_t last_saved_step_ = -1;
};

// What a finished stage adds to the run: after the preparation (true masses again, at their
// time step) the prepared sample's measurements and positions; after every stage its result
// fields, steps and wall time.
void record_stage(const Stage& stage, const Config& cfg, RunState& r) {
  Scene& s = r.scene;
  if (stage.kind == StageKind::Compress) {
    if (s.mass_scaling > 1.0 || s.stiffness_masses) {
      // Density scaling ends with the preparation: the probe runs with the true masses, at
      // their time step (the equilibrium reached does not depend on the masses).
      set_inertia(s, 1.0);
      update_time_step(s, cfg.prepare.time_step_safety, cfg.prepare.confining_stress);
    }
    // The stage ended with forces computed for its final positions (criteria_hold_now):
    // the state measured here is the one kept, stored and probed.
    record_prepared(s, cfg.sample, r.summary);
    r.prepared = {in_user_order(s, s.ps.x), in_user_order(s, s.ps.y), in_user_order(s, s.ps.z),
                  state_box(s)};
  }
  stage.report(r.summary);
  r.summary["steps_" + stage.timing.name] = stage.timing.steps;
  r.summary["wall_s_" + stage.timing.name] = stage.timing.wall_s;
}

// The PSD of the scene's spheres (by diameter).
PsdStats scene_psd(const Scene& s) {
  std::vector<double> diam(static_cast<std::size_t>(s.ps.n));
  for (std::int64_t i = 0; i < s.ps.n; ++i) diam[i] = 2.0 * s.ps.radius[i];
  return psd_stats(diam);
}

// Writes the result file, then removes the checkpoint; where the result cannot be written, the
// computed state goes to the checkpoint if it can, and the error says where it is.
void write_run_result(const Config& cfg, const std::string& out_path, const RunState& r,
                      const PsdStats& psd, Checkpoints& checkpoints, const std::string& ckpt) {
  try {
    write_result(out_path, result_data(cfg, r.scene, r.history, psd, r.summary, r.prepared));
  } catch (const std::runtime_error& e) {
    // Keep what was computed (a full disk may have room for the checkpoint once the partial
    // result is gone): then --resume only writes the result.
    std::string kept;
    try {
      checkpoints.save();
      kept = "; the computed state is in " + ckpt + ": rerun with --resume to write the result";
    } catch (const std::runtime_error& c) {
      kept = std::string("; nor could the computed state be saved (") + c.what() + ")" +
             (std::filesystem::exists(ckpt) ? "; " + ckpt + " holds the last checkpoint" : "");
    }
    throw std::runtime_error(e.what() + kept);
  }
  // Only once the result is in place: a kill in between leaves both, and a resume redoes
  // the tail and writes the same result.
  std::filesystem::remove(ckpt);
  std::filesystem::remove(ckpt + ".tmp");
}

}  // namespace

nlohmann::json run_protocol(const Config& cfg, const std::string& out_path, int threads) {
  RunOptions o;
  o.threads = threads;
  return run_protocol(cfg, out_path, o);
}

nlohmann::json run_protocol(const Config& cfg, const std::string& out_path,
                            const RunOptions& opt) {
  const SessionClock clock;
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  check_run_memory(cfg, machine_memory_limit());  // before anything is read or allocated
  check_prepare_masses(cfg);
  Protocol protocol(cfg);
  const std::vector<Stage*>& stages = protocol.stages;
  const std::string ckpt = checked_checkpoint_path(out_path);
  RunState r;
  start_or_resume(cfg, ckpt, opt.resume, r, stages);
  std::string notice = opt.start_notice;
  if (opt.spheres_per_thread > 0) {
    const int now = omp_get_max_threads();
    const int k = threads_for_size(r.scene.ps.n, now, opt.spheres_per_thread);
    if (k < now) {
      omp_set_num_threads(k);
      notice = std::to_string(r.scene.ps.n) + " spheres: running on " + std::to_string(k) +
               " thread" + (k == 1 ? "" : "s") + ", at most one per " +
               std::to_string(opt.spheres_per_thread) + " spheres (--threads N sets the count)";
    }
  }
  if (!notice.empty()) std::fprintf(stderr, "tamp: %s\n", notice.c_str());
  Progress progress(cfg.output.progress);
  Checkpoints checkpoints(cfg, opt, ckpt, r, stages, clock);
  for (; r.stage < stages.size(); ++r.stage) {
    Stage& stage = *stages[r.stage];
    run_stage(stage, r.scene, r.history, progress, [&] { checkpoints.at_boundary(); });
    record_stage(stage, cfg, r);
  }
  progress.done();

  const PsdStats psd = scene_psd(r.scene);
  record_final(cfg, r.scene, psd, r.summary);
  r.summary["wall_s"] = r.wall_s + clock.wall_s();
  // What a run costs on a shared machine: wall time grows with the load, CPU time much less.
  r.summary["cpu_s"] = r.cpu_s + clock.cpu_s();
  if (!out_path.empty()) write_run_result(cfg, out_path, r, psd, checkpoints, ckpt);
  return r.summary;
}

nlohmann::json result_summary(const std::string& path) {
  ResultData r = read_result(path, false);
  nlohmann::json j;
  for (auto& [k, v] : r.scalars) j[k] = std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  for (auto& [k, v] : r.strings) j[k] = v;
  j["tamp_version"] = r.version;
  j["git_commit"] = r.git_commit;
  return j;
}

}  // namespace tamp
