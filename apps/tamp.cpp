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

// Each subcommand: the options its parser fills in, the function that declares them (in the
// order `tamp --help` lists the subcommands) and the one that runs it (*_main).
struct RunCommand {
  CLI::App* app = nullptr;
  std::string config, out;
  std::vector<std::string> set;
  tamp::RunOptions opt;
};

void add_run_command(CLI::App& app, RunCommand& c) {
  c.app = app.add_subcommand("run", "generate, prepare and probe one sample; write OUT.h5");
  c.app->add_option("config", c.config, "TOML config file")->required();
  c.app->add_option("-o,--output", c.out,
                    "result file (default: CONFIG's file name with .h5, in the current directory)");
  c.app->add_option("--set", c.set, "override a config key: section.key=value (repeatable)");
  c.app->add_option("--threads", c.opt.threads,
                    "OpenMP threads (default: the cores no other process is using, at most one per " +
                        std::to_string(tamp::kSpheresPerThread) + " spheres)");
  c.app->add_flag("--resume", c.opt.resume,
                  "continue from OUT's checkpoint (OUT.ckpt) if there is one, else start afresh");
}

int run_main(RunCommand& c) {
  if (c.opt.threads < 0) throw std::runtime_error("--threads must be >= 1");
  if (c.opt.threads == 0 && !std::getenv("OMP_NUM_THREADS")) {
    // Threads on a core another process uses wait at every barrier (3 a step), so a run
    // on more threads than free cores is many times slower than on one
    // (docs/reliability.md, "A loaded machine").
    // Results do not depend on the thread count.
    const int cores = omp_get_max_threads(), free = tamp::free_cores();
    if (free < cores)
      c.opt.start_notice = std::to_string(cores - free) + " of " + std::to_string(cores) +
                           " cores busy: running on " + std::to_string(free) + " thread" +
                           (free == 1 ? "" : "s") + " (--threads N sets the count)";
    c.opt.threads = free;
    c.opt.spheres_per_thread = tamp::kSpheresPerThread;
  }
  tamp::Config cfg = tamp::load_config(c.config, c.set);
  // In the current directory, not beside the config: an installed config's folder
  // (/usr/share/tamp/configs) is not the user's to write.
  if (c.out.empty()) c.out = std::filesystem::path(c.config).stem().string() + ".h5";
  c.opt.stop = &stop_signal;
  catch_stop_signals();
  try {
    nlohmann::json j = tamp::run_protocol(cfg, c.out, c.opt);
    std::cout << j.dump() << std::endl;
  } catch (const tamp::RunInterrupted& e) {
    std::cerr << "tamp: " << strsignal(stop_signal) << ": " << e.what() << std::endl;
    return tamp::kExitInterrupted;
  }
  return 0;
}

struct SweepCommand {
  CLI::App* app = nullptr;
  std::string grid, dir, shard = "1/1";
  tamp::SweepOptions opt;
  bool mpi = false, dry_run = false;
};

void add_sweep_command(CLI::App& app, SweepCommand& c) {
  c.app = app.add_subcommand("sweep", "run a grid of configs into DIR (resumable)");
  c.app->add_option("grid", c.grid, "sweep grid TOML: base, [set], [grid]")->required();
  c.app->add_option("-o,--output", c.dir, "output directory (default: GRID's path without .toml)");
  c.app->add_option("--jobs", c.opt.jobs, "runs at once on this machine")->capture_default_str();
  c.app->add_option("--threads-per-run", c.opt.threads_per_run, "OpenMP threads of each run")
      ->capture_default_str();
  c.app->add_option("--shard", c.shard, "only shard I of N, 1 <= I <= N (run index % N == I - 1)")
      ->capture_default_str();
  c.app->add_flag("--mpi", c.mpi, "MPI mode (automatic under mpirun with more than one process)");
  c.app->add_flag("--dry-run", c.dry_run, "list the shard's runs and their status; run nothing");
}

struct InfoCommand {
  CLI::App* app = nullptr;
  std::string path;
  bool json = false;
};

void add_info_command(CLI::App& app, InfoCommand& c) {
  c.app = app.add_subcommand("info", "print a result file's summary");
  c.app->add_option("result", c.path, "result file (.h5)")->required();
  c.app->add_flag("--json", c.json, "print one JSON object");
}

int info_main(const InfoCommand& c) {
  nlohmann::json j = tamp::result_summary(c.path);
  if (c.json) {
    std::cout << j.dump() << std::endl;
  } else {
    for (auto& [k, v] : j.items()) std::cout << k << " = " << v.dump() << "\n";
  }
  return 0;
}

struct FitCommand {
  CLI::App* app = nullptr;
  std::vector<std::string> inputs;
  std::string out;
  tamp::FitOptions opt;
  double cu_f = 0, cu_c = 0;
  CLI::Option *cu_f_option = nullptr, *cu_c_option = nullptr;
  bool no_holdout = false;
};

void add_fit_command(CLI::App& app, FitCommand& c) {
  c.app = app.add_subcommand("fit", "Cu^m fits of the paper's Eqs. (4)-(9) over results");
  c.app->add_option("results", c.inputs, "sweep directory, .h5 result files or summary.csv")
      ->required();
  c.app->add_option("-o,--output", c.out, "FIT.json (FIT.md beside it; default DIR/fit.json)");
  c.cu_f_option = c.app->add_option(
      "--cu-f", c.cu_f,
      "Cu of the fines (default: mean of the runs' Cu_fines weighted by n_fines)");
  c.cu_c_option = c.app->add_option(
      "--cu-c", c.cu_c,
      "Cu of the coarse (default: mean of the runs' Cu_coarse weighted by n_coarse)");
  c.app->add_option("--holdout", c.opt.holdout, "PSR values kept out of Eqs. (8)-(9), validated")
      ->capture_default_str();
  c.app->add_flag("--no-holdout", c.no_holdout, "hold no PSR out");
}

// The fit's options as given: a Cu only where set, no hold-out with --no-holdout.
tamp::FitOptions fit_options(const FitCommand& c) {
  tamp::FitOptions o = c.opt;
  if (*c.cu_f_option) o.cu_f = c.cu_f;
  if (*c.cu_c_option) o.cu_c = c.cu_c;
  if (c.no_holdout) o.holdout.clear();
  return o;
}

struct PredictCommand {
  CLI::App* app = nullptr;
  std::string fit;
  double psr = 0, fc = 0, cn = 0, sigma0 = 200e3, gp = 29e9;
  bool printed = false;
};

void add_predict_command(CLI::App& app, PredictCommand& c) {
  c.app = app.add_subcommand("predict", "Cu^m (Eqs. (7)-(9)) and G0 (Eq. (3)) of a mixture");
  c.app->add_option("--psr", c.psr, "coarse / fines mean diameter")->required();
  c.app->add_option("--fc", c.fc, "fines content, mass fraction 0..1")->required();
  c.app->add_option("--cn", c.cn, "mechanical coordination number CN_m")->required();
  c.app->add_option("--sigma0", c.sigma0, "confining stress, Pa")->capture_default_str();
  c.app->add_option("--gp", c.gp, "particle shear modulus, Pa")->capture_default_str();
  auto* fit = c.app->add_option("--fit", c.fit, "coefficients from a tamp fit JSON "
                                "(default: the ln(PSR) fit of the paper's Table 2)");
  c.app->add_flag("--printed", c.printed, "the paper's Eqs. (8)-(9) as printed (a and b swapped)")
      ->excludes(fit);
}

int predict_main(const PredictCommand& c) {
  const tamp::CuModel m =
      c.fit.empty() ? tamp::cu_model_paper(c.printed) : tamp::cu_model_from_fit(c.fit);
  std::cout << tamp::predict_g0(m, c.psr, c.fc, c.cn, c.sigma0, c.gp).dump() << std::endl;
  return 0;
}

struct BenchCommand {
  CLI::App* app = nullptr;
  std::string path;
  tamp::BenchOptions opt;
  bool json = false, single_grid = false;
};

void add_bench_command(CLI::App& app, BenchCommand& c) {
  c.app = app.add_subcommand("bench-scene", "time plain DEM on a packing file (periodic)");
  c.app->add_option("packing", c.path, "packing file: 'N Lx Ly Lz' then 'x y z r' lines")
      ->required();
  c.app->add_option("--steps", c.opt.steps, "time steps to run")->capture_default_str();
  c.app->add_option("--mode", c.opt.mode, "frictionless | mindlin")->capture_default_str();
  c.app->add_option("--threads", c.opt.threads, "OpenMP threads")->capture_default_str();
  c.app->add_option("--dt", c.opt.dt, "time step, s (default 0.2 x Rayleigh time of the smallest)");
  c.app->add_option("--near-factor", c.opt.near_factor,
                    "near-list skin / Verlet skin, in [0, 1) (0: kernels run over the Verlet list)")
      ->capture_default_str();
  c.app->add_flag("--json", c.json, "print one JSON object");
  c.app->add_flag("--single-grid", c.single_grid, "one cell grid sized by the largest sphere");
  c.app->add_option("--simd", c.opt.simd, "pair kernel: auto | off | sse2 | avx2 | avx512f")
      ->capture_default_str();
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
  RunCommand run;
  add_run_command(app, run);
  SweepCommand sweep;
  add_sweep_command(app, sweep);
  InfoCommand info;
  add_info_command(app, info);
  FitCommand fit;
  add_fit_command(app, fit);
  PredictCommand predict;
  add_predict_command(app, predict);
  BenchCommand bench;
  add_bench_command(app, bench);

  if (const int status = parse_command_line(app, argc, argv); status >= 0) return status;
  try {
    if (*run.app) return run_main(run);
    if (*sweep.app)
      return sweep_main(sweep.grid, sweep.dir, sweep.shard, sweep.opt, sweep.mpi, sweep.dry_run);
    if (*fit.app) return fit_main(fit.inputs, fit.out, fit_options(fit));
    if (*predict.app) return predict_main(predict);
    if (*info.app) return info_main(info);
    if (*bench.app) {
      bench.opt.multilevel = !bench.single_grid;
      return bench_scene_main(bench.path, bench.opt, bench.json);
    }
  } catch (const std::exception& e) {
    std::cerr << "tamp: " << e.what() << std::endl;
    return 1;
  }
  return 0;
}
