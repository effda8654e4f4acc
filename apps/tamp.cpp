// The `tamp` command line: thin wrappers over the runtime. Every error is one line on stderr
// and a non-zero exit.
#include <omp.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <nlohmann/json.hpp>

#include "runtime/analysis/fit_report.hpp"
#include "runtime/io/config.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/run/bench_scene.hpp"
#include "runtime/run/resources.hpp"
#include "runtime/run/run.hpp"
#include "runtime/sweep/sweep.hpp"
#include "tamp_git_commit.hpp"

namespace {

// The one piece of global state: a signal handler can reach nothing else. `tamp run` polls it
// at step boundaries.
volatile std::sig_atomic_t stop_signal = 0;
// The first SIGINT or SIGTERM asks for a stop; either one after it kills at once (the last
// checkpoint stays valid): both go back to the default action (sigaction is async-signal-safe).
extern "C" void request_stop(int sig) {
  stop_signal = sig;
  struct sigaction dfl {};
  dfl.sa_handler = SIG_DFL;
  sigemptyset(&dfl.sa_mask);
  sigaction(SIGTERM, &dfl, nullptr);
  sigaction(SIGINT, &dfl, nullptr);
}

void catch_stop_signals() {
  struct sigaction sa {};
  sa.sa_handler = request_stop;
  sigemptyset(&sa.sa_mask);
  // Neither interrupts the handler of the other, so the reset above cannot be overtaken.
  sigaddset(&sa.sa_mask, SIGTERM);
  sigaddset(&sa.sa_mask, SIGINT);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
}

// The options of `tamp bench-scene` that CLI11 does not check by itself.
void check_bench_options(const tamp::BenchOptions& o) {
  if (o.mode != "frictionless" && o.mode != "mindlin")
    throw std::runtime_error("--mode must be frictionless or mindlin, got '" + o.mode + "'");
  if (o.steps < 0) throw std::runtime_error("--steps must be >= 0");
  if (o.threads < 1) throw std::runtime_error("--threads must be >= 1");
  if (!(o.near_factor >= 0 && o.near_factor < 1)) {  // NaN too
    char v[32];
    std::snprintf(v, sizeof v, "%g", o.near_factor);
    throw std::runtime_error(std::string("--near-factor must be in [0, 1), got ") + v);
  }
  if (o.simd != "auto" && o.simd != "off" && o.simd != "sse2" && o.simd != "avx2" &&
      o.simd != "avx512f")
    throw std::runtime_error("--simd must be auto, off, sse2, avx2 or avx512f, got '" + o.simd +
                             "'");
}

int bench_scene_main(const std::string& path, const tamp::BenchOptions& o, bool json) {
  tamp::Packing p = tamp::read_packing(path);
  check_bench_options(o);
  tamp::BenchResult r = tamp::run_bench_scene(p, o);
  if (json) {
    nlohmann::json j;
    j["particle_steps_per_s"] = r.particle_steps_per_s;
    j["contacts"] = r.contacts;
    j["stress"] = r.stress;
    j["n"] = r.n;
    j["steps"] = r.steps;
    j["dt"] = r.dt;
    j["rebuilds"] = r.rebuilds;
    j["near_refreshes"] = r.near_refreshes;
    j["near_pairs"] = r.near_pairs;
    j["part_moves"] = r.part_moves;
    j["wall_s"] = r.wall_s;
    j["mode"] = o.mode;
    j["threads"] = o.threads;
    j["kernel"] = r.kernel;
    std::cout << j.dump() << std::endl;
  } else {
    std::cout << "n=" << r.n << " steps=" << r.steps << " dt=" << r.dt << " contacts=" << r.contacts
              << " rebuilds=" << r.rebuilds << " near_refreshes=" << r.near_refreshes
              << " near_pairs=" << r.near_pairs << " part_moves=" << r.part_moves
              << " wall_s=" << r.wall_s << " kernel=" << r.kernel << "\n";
    std::printf("particle_steps_per_s=%.6g\n", r.particle_steps_per_s);
  }
  return 0;
}

// Checks the options and the whole grid before anything runs; with --dry-run lists the
// shard's runs and their status instead.
int sweep_main(const std::string& grid, const std::string& dir, const std::string& shard,
               tamp::SweepOptions o, bool mpi, bool dry_run) {
  if (o.jobs < 1) throw std::runtime_error("--jobs " + std::to_string(o.jobs) + ": must be >= 1");
  if (o.threads_per_run < 1)
    throw std::runtime_error("--threads-per-run " + std::to_string(o.threads_per_run) +
                             ": must be >= 1");
  o.shard = tamp::parse_shard(shard);
  const tamp::SweepPlan plan = tamp::plan_sweep(grid, dir);
  if (dry_run) {
    tamp::SweepRecord record(plan);
    record.scan();
    for (const tamp::SweepRun& r : plan.runs)
      if (tamp::in_shard(r.index, o.shard))
        std::cout << r.index << " " << r.name << " " << record.status(r.index) << "\n";
    return 0;
  }
  o.executable = std::filesystem::read_symlink("/proc/self/exe").string();
  const int failed = mpi || tamp::launched_by_mpi() ? tamp::run_sweep_mpi(plan, o)
                                                    : tamp::run_sweep(plan, o);
  if (failed > 0)
    throw std::runtime_error("sweep: " + std::to_string(failed) + " runs failed (see " +
                             plan.dir + "/manifest.json and the runs' .log files)");
  return 0;
}

// Writes FIT.json and FIT.md (default: DIR/fit.json for one directory, else ./fit.json) and
// prints the Markdown report.
int fit_main(const std::vector<std::string>& inputs, std::string out, const tamp::FitOptions& o) {
  namespace fs = std::filesystem;
  if (out.empty()) out = (fs::is_directory(inputs[0]) ? fs::path(inputs[0]) / "fit.json" : fs::path("fit.json")).string();
  tamp::check_can_write(out);  // FIT.md goes beside it
  const tamp::RunTable table = tamp::load_runs(inputs);
  nlohmann::json fit;
  try {
    fit = tamp::fit_runs(table, o);
  } catch (const tamp::FitError& e) {
    const std::string more = inputs.size() > 1 ? " (+" + std::to_string(inputs.size() - 1) + " more)" : "";
    throw std::runtime_error(inputs[0] + more + ": " + e.what());
  }
  fs::path md = out;
  md = md.extension() == ".json" ? md.replace_extension(".md") : fs::path(out + ".md");
  const std::string report = tamp::fit_markdown(fit);
  tamp::write_text_files({{out, fit.dump(2) + "\n"}, {md.string(), report}});
  // What could not be computed is said in both files, and here.
  for (const std::string part : {"ln_fit", "validation"})
    if (fit.contains(part + "_skipped"))
      std::cerr << "tamp fit: " << part << " not computed: "
                << fit[part + "_skipped"].get<std::string>() << std::endl;
  std::cout << report;
  return 0;
}

// Parses the command line. Returns -1 to go on, else the exit status: 0 after --help or
// --version, 2 (the contract's status for command-line syntax) after one line on stderr.
int parse_command_line(CLI::App& app, int argc, char** argv) {
  // The main command takes no values, so its first non-option word names the subcommand.
  // CLI11 would answer an unknown one with "A subcommand is required".
  std::string command;
  for (int i = 1; i < argc && command.empty(); ++i)
    if (argv[i][0] != '-') command = argv[i];
  const auto commands = app.get_subcommands([](const CLI::App*) { return true; });
  if (!command.empty() && std::none_of(commands.begin(), commands.end(), [&](const CLI::App* c) {
        return c->check_name(command);
      })) {
    std::string names;
    for (const CLI::App* c : commands) names += (names.empty() ? "" : ", ") + c->get_name();
    std::cerr << "tamp: unknown command '" << command << "' (" << names << ")" << std::endl;
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);  // prints the help or the version
  } catch (const CLI::ParseError& e) {
    std::string what = e.what();
    std::replace(what.begin(), what.end(), '\n', ' ');
    const std::string where = command.empty() ? "tamp" : "tamp " + command;
    std::cerr << where << ": " << what << " (" << where << " --help)" << std::endl;
    return 2;
  }
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
#if defined(__GLIBC__)
  // Arrays of 256 KiB and more come from mmap and go back to the system when freed. glibc's
  // default raises this threshold after each large free, so that the pair lists and states
  // of later rebuilds come from the heap, whose freed gaps stay resident and raise the peak
  // (docs/performance.md, "Memory per sphere").
  mallopt(M_MMAP_THRESHOLD, 256 * 1024);
#endif
  CLI::App app{"tamp: DEM engine for the small-strain stiffness of granular mixtures"};
  app.require_subcommand(1);
  // What result files record as tamp_version and git_commit.
  app.set_version_flag("--version", "tamp " TAMP_VERSION " (git commit " TAMP_GIT_COMMIT ")",
                       "print the version and git commit that result files record");

  std::string run_config, run_out;
  std::vector<std::string> run_set;
  tamp::RunOptions run_opt;
  auto* run = app.add_subcommand("run", "generate, prepare and probe one sample; write OUT.h5");
  run->add_option("config", run_config, "TOML config file")->required();
  run->add_option("-o,--output", run_out,
                  "result file (default: CONFIG's file name with .h5, in the current directory)");
  run->add_option("--set", run_set, "override a config key: section.key=value (repeatable)");
  run->add_option("--threads", run_opt.threads,
                  "OpenMP threads (default: the cores no other process is using)");
  run->add_flag("--resume", run_opt.resume,
                "continue from OUT's checkpoint (OUT.ckpt) if there is one, else start afresh");

  std::string sweep_grid, sweep_dir, sweep_shard = "1/1";
  tamp::SweepOptions sweep_opt;
  bool sweep_mpi = false, sweep_dry = false;
  auto* sweep = app.add_subcommand("sweep", "run a grid of configs into DIR (resumable)");
  sweep->add_option("grid", sweep_grid, "sweep grid TOML: base, [set], [grid]")->required();
  sweep->add_option("-o,--output", sweep_dir, "output directory (default: GRID's path without .toml)");
  sweep->add_option("--jobs", sweep_opt.jobs, "runs at once on this machine")->capture_default_str();
  sweep->add_option("--threads-per-run", sweep_opt.threads_per_run, "OpenMP threads of each run")
      ->capture_default_str();
  sweep->add_option("--shard", sweep_shard, "only shard I of N, 1 <= I <= N (run index % N == I - 1)")
      ->capture_default_str();
  sweep->add_flag("--mpi", sweep_mpi, "MPI mode (automatic under mpirun with more than one process)");
  sweep->add_flag("--dry-run", sweep_dry, "list the shard's runs and their status; run nothing");

  std::string info_path;
  bool info_json = false;
  auto* info = app.add_subcommand("info", "print a result file's summary");
  info->add_option("result", info_path, "result file (.h5)")->required();
  info->add_flag("--json", info_json, "print one JSON object");

  std::vector<std::string> fit_inputs;
  std::string fit_out;
  tamp::FitOptions fit_opt;
  double cu_f = 0, cu_c = 0;
  bool no_holdout = false;
  auto* fit = app.add_subcommand("fit", "Cu^m fits of the paper's Eqs. (4)-(9) over results");
  fit->add_option("results", fit_inputs, "sweep directory, .h5 result files or summary.csv")->required();
  fit->add_option("-o,--output", fit_out, "FIT.json (FIT.md beside it; default DIR/fit.json)");
  auto* fit_cu_f = fit->add_option("--cu-f", cu_f, "Cu of the fines (default: mean of the runs' Cu_fines weighted by n_fines)");
  auto* fit_cu_c = fit->add_option("--cu-c", cu_c, "Cu of the coarse (default: mean of the runs' Cu_coarse weighted by n_coarse)");
  fit->add_option("--holdout", fit_opt.holdout, "PSR values kept out of Eqs. (8)-(9), validated")
      ->capture_default_str();
  fit->add_flag("--no-holdout", no_holdout, "hold no PSR out");

  std::string predict_fit;
  double p_psr = 0, p_fc = 0, p_cn = 0, p_sigma0 = 200e3, p_gp = 29e9;
  bool printed = false;
  auto* predict = app.add_subcommand("predict", "Cu^m (Eqs. (7)-(9)) and G0 (Eq. (3)) of a mixture");
  predict->add_option("--psr", p_psr, "coarse / fines mean diameter")->required();
  predict->add_option("--fc", p_fc, "fines content, mass fraction 0..1")->required();
  predict->add_option("--cn", p_cn, "mechanical coordination number CN_m")->required();
  predict->add_option("--sigma0", p_sigma0, "confining stress, Pa")->capture_default_str();
  predict->add_option("--gp", p_gp, "particle shear modulus, Pa")->capture_default_str();
  auto* predict_fit_opt = predict->add_option("--fit", predict_fit, "coefficients from a tamp fit JSON "
                                              "(default: the ln(PSR) fit of the paper's Table 2)");
  predict->add_flag("--printed", printed, "the paper's Eqs. (8)-(9) as printed (a and b swapped)")
      ->excludes(predict_fit_opt);

  std::string bench_path;
  tamp::BenchOptions bo;
  bool bench_json = false, single_grid = false;
  auto* bench = app.add_subcommand("bench-scene", "time plain DEM on a packing file (periodic)");
  bench->add_option("packing", bench_path, "packing file: 'N Lx Ly Lz' then 'x y z r' lines")
      ->required();
  bench->add_option("--steps", bo.steps, "time steps to run")->capture_default_str();
  bench->add_option("--mode", bo.mode, "frictionless | mindlin")->capture_default_str();
  bench->add_option("--threads", bo.threads, "OpenMP threads")->capture_default_str();
  bench->add_option("--dt", bo.dt, "time step, s (default 0.2 x Rayleigh time of the smallest)");
  bench->add_option("--near-factor", bo.near_factor,
                    "near-list skin / Verlet skin, in [0, 1) (0: kernels run over the Verlet list)")
      ->capture_default_str();
  bench->add_flag("--json", bench_json, "print one JSON object");
  bench->add_flag("--single-grid", single_grid, "one cell grid sized by the largest sphere");
  bench->add_option("--simd", bo.simd, "pair kernel: auto | off | sse2 | avx2 | avx512f")
      ->capture_default_str();

  if (const int status = parse_command_line(app, argc, argv); status >= 0) return status;
  try {
    if (*run) {
      if (run_opt.threads < 0) throw std::runtime_error("--threads must be >= 1");
      if (run_opt.threads == 0 && !std::getenv("OMP_NUM_THREADS")) {
        // Threads on a core another process uses wait at every barrier (3 a step), so a run
        // on more threads than free cores is many times slower than on one
        // (docs/reliability.md, "A loaded machine").
        // Results do not depend on the thread count.
        const int cores = omp_get_max_threads(), free = tamp::free_cores();
        if (free < cores)
          std::fprintf(stderr, "tamp: %d of %d cores busy: running on %d thread%s (--threads N "
                       "sets the count)\n", cores - free, cores, free, free == 1 ? "" : "s");
        run_opt.threads = free;
      }
      tamp::Config cfg = tamp::load_config(run_config, run_set);
      // In the current directory, not beside the config: an installed config's folder
      // (/usr/share/tamp/configs) is not the user's to write.
      if (run_out.empty()) run_out = std::filesystem::path(run_config).stem().string() + ".h5";
      run_opt.stop = &stop_signal;
      catch_stop_signals();
      try {
        nlohmann::json j = tamp::run_protocol(cfg, run_out, run_opt);
        std::cout << j.dump() << std::endl;
      } catch (const tamp::RunInterrupted& e) {
        std::cerr << "tamp: " << strsignal(stop_signal) << ": " << e.what() << std::endl;
        return tamp::kExitInterrupted;
      }
      return 0;
    }
    if (*sweep) return sweep_main(sweep_grid, sweep_dir, sweep_shard, sweep_opt, sweep_mpi, sweep_dry);
    if (*fit) {
      if (*fit_cu_f) fit_opt.cu_f = cu_f;
      if (*fit_cu_c) fit_opt.cu_c = cu_c;
      if (no_holdout) fit_opt.holdout.clear();
      return fit_main(fit_inputs, fit_out, fit_opt);
    }
    if (*predict) {
      const tamp::CuModel m = predict_fit.empty() ? tamp::cu_model_paper(printed) : tamp::cu_model_from_fit(predict_fit);
      std::cout << tamp::predict_g0(m, p_psr, p_fc, p_cn, p_sigma0, p_gp).dump() << std::endl;
      return 0;
    }
    if (*info) {
      nlohmann::json j = tamp::result_summary(info_path);
      if (info_json) {
        std::cout << j.dump() << std::endl;
      } else {
        for (auto& [k, v] : j.items()) std::cout << k << " = " << v.dump() << "\n";
      }
      return 0;
    }
    if (*bench) {
      bo.multilevel = !single_grid;
      return bench_scene_main(bench_path, bo, bench_json);
    }
  } catch (const std::exception& e) {
    std::cerr << "tamp: " << e.what() << std::endl;
    return 1;
  }
  return 0;
}
