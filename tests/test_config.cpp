#include "scratch_dir.hpp"
#include "runtime/io/config.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace tamp {
namespace {

namespace fs = std::filesystem;

// The message of the ConfigError that f throws ("" and a test failure if it throws none).
template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a ConfigError";
  return "";
}

// Errors are one line (the app prints them as is) naming the file and the key.
void expect_message(const std::string& message, const std::vector<std::string>& fragments) {
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  for (const std::string& f : fragments)
    EXPECT_NE(message.find(f), std::string::npos) << "'" << f << "' not in: " << message;
}

std::string parse_error(const std::string& text) {
  return error_of([&] { parse_config(text, "bad.toml"); });
}

void write_file(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

// A fresh directory per test, removed afterwards.
class ConfigFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = tamp::test::unique_temp_dir("tamp_test_config");
  }
  void TearDown() override { fs::remove_all(dir); }
  fs::path dir;
};

TEST(Config, DefaultsFromEmptyText) {
  const Config c = parse_config("", "<string>");
  const Config defaults;
  EXPECT_EQ(c.material, defaults.material);
  EXPECT_EQ(c.sample, defaults.sample);
  EXPECT_EQ(c.prepare, defaults.prepare);
  EXPECT_EQ(c.probe, defaults.probe);
  EXPECT_EQ(c.output, defaults.output);
  EXPECT_EQ(c.source, "<string>");
  EXPECT_EQ(c.text, config_to_toml(c));
  // The contract's values.
  EXPECT_EQ(c.material.density, 2650.0);
  EXPECT_EQ(c.material.shear_modulus, 29.0e9);
  EXPECT_EQ(c.sample.particles, 20000);
  EXPECT_EQ(c.sample.boundary, "walls");
  EXPECT_EQ(c.prepare.confining_stress, 200.0e3);
  EXPECT_EQ(c.probe.shear_strain, 1.0e-5);
  EXPECT_TRUE(c.output.progress);
}

constexpr const char* every_key = R"(
[material]
density = 2500.0
shear_modulus = 30e9
poisson_ratio = 0.2
friction = 0.5
normal_damping = 0.05
tangential_damping = 0.02

[sample]
fines_content = 0.4
psr = 3
coarse_diameter = 0.01
size_range = [0.8, 1.2]
particles = 4000
seed = 7
boundary = "periodic"
packing = "/data/pack.txt"
initial_solid_fraction = 0.4
rev_box_dmax = 6
rev_box_d50 = 12.0
rev_solid_fraction = 0.7

[prepare]
confining_stress = 100e3
local_damping = 0.5
unbalanced_ratio = 1e-4
stress_tolerance = 1e-2
relax_steps = 500
relax_reset_interval = 5
time_step_safety = 0.2
max_steps = 1000
servo_gain = 0.25
max_wall_speed = 0.1
skin = 1e-4
method = "fire"
check_interval = 50

[probe]
shear_strain = 2e-5
sliding = true
strain_rate = 0.5
method = "linear"
max_steps = 3000

[output]
history_interval = 20
progress = false
)";

TEST(Config, EveryKeyParses) {
  const Config c = parse_config(every_key, "all.toml");
  EXPECT_EQ(c.material.density, 2500.0);
  EXPECT_EQ(c.material.shear_modulus, 30e9);
  EXPECT_EQ(c.material.poisson_ratio, 0.2);
  EXPECT_EQ(c.material.friction, 0.5);
  EXPECT_EQ(c.material.normal_damping, 0.05);
  EXPECT_EQ(c.material.tangential_damping, 0.02);
  EXPECT_EQ(c.sample.fines_content, 0.4);
  EXPECT_EQ(c.sample.psr, 3.0);  // an integer where a double is expected
  EXPECT_EQ(c.sample.coarse_diameter, 0.01);
  EXPECT_EQ(c.sample.size_range[0], 0.8);
  EXPECT_EQ(c.sample.size_range[1], 1.2);
  EXPECT_EQ(c.sample.particles, 4000);
  EXPECT_EQ(c.sample.seed, 7);
  EXPECT_EQ(c.sample.boundary, "periodic");
  EXPECT_EQ(c.sample.packing, "/data/pack.txt");
  EXPECT_EQ(c.sample.initial_solid_fraction, 0.4);
  EXPECT_EQ(c.sample.rev_box_dmax, 6.0);
  EXPECT_EQ(c.sample.rev_box_d50, 12.0);
  EXPECT_EQ(c.sample.rev_solid_fraction, 0.7);
  EXPECT_EQ(c.prepare.confining_stress, 100e3);
  EXPECT_EQ(c.prepare.local_damping, 0.5);
  EXPECT_EQ(c.prepare.unbalanced_ratio, 1e-4);
  EXPECT_EQ(c.prepare.stress_tolerance, 1e-2);
  EXPECT_EQ(c.prepare.relax_steps, 500);
  EXPECT_EQ(c.prepare.relax_reset_interval, 5);
  EXPECT_EQ(c.prepare.time_step_safety, 0.2);
  EXPECT_EQ(c.prepare.max_steps, 1000);
  EXPECT_EQ(c.prepare.servo_gain, 0.25);
  EXPECT_EQ(c.prepare.max_wall_speed, 0.1);
  EXPECT_EQ(c.prepare.skin, 1e-4);
  EXPECT_EQ(c.prepare.method, "fire");
  EXPECT_EQ(c.prepare.check_interval, 50);
  EXPECT_EQ(c.probe.shear_strain, 2e-5);
  EXPECT_TRUE(c.probe.sliding);
  EXPECT_EQ(c.probe.strain_rate, 0.5);
  EXPECT_EQ(c.probe.method, "linear");
  EXPECT_EQ(c.probe.max_steps, 3000);
  EXPECT_EQ(c.output.history_interval, 20);
  EXPECT_FALSE(c.output.progress);
}

TEST(Config, UnknownKeysAndSections) {
  expect_message(parse_error("[sample]\ncolour = 1\n"), {"bad.toml: sample.colour: unknown key"});
  // A key no longer read is refused like any other (a config of an earlier build).
  expect_message(parse_error("[probe]\nrelax_steps = 20000\n"),
                 {"bad.toml: probe.relax_steps: unknown key"});
  expect_message(parse_error("[prep]\nx = 1\n"), {"bad.toml: prep: unknown section"});
  expect_message(parse_error("particles = 10\n"), {"bad.toml: particles: unknown key"});
  // A sweep grid where a run config belongs says so; a lone base key is only unknown.
  expect_message(parse_error("base = \"b.toml\"\n[grid]\nsample.seed = [1, 2]\n"),
                 {"bad.toml: base: this is a sweep grid, not a run config"});
  expect_message(parse_error("base = \"b.toml\"\n"), {"bad.toml: base: unknown key"});
  expect_message(parse_error("sample = 3\n"), {"bad.toml: sample: expected a table, got integer"});
  expect_message(parse_error("[sample.extra]\nx = 1\n"), {"bad.toml: sample.extra: unknown key"});
  // The first problem in the file is the one reported.
  expect_message(parse_error("[sample]\nb = 1\na = 2\n"), {"sample.b: unknown key"});
}

TEST(Config, WrongTypes) {
  expect_message(parse_error("[sample]\nparticles = \"many\"\n"),
                 {"bad.toml: sample.particles: expected an integer or \"rev\", got string"});
  expect_message(parse_error("[sample]\nparticles = 2e4\n"),
                 {"bad.toml: sample.particles: expected an integer or \"rev\", got float"});
  expect_message(parse_error("[material]\ndensity = \"heavy\"\n"),
                 {"bad.toml: material.density: expected a number, got string"});
  expect_message(parse_error("[probe]\nsliding = 1\n"),
                 {"bad.toml: probe.sliding: expected a boolean, got integer"});
  expect_message(parse_error("[sample]\nboundary = 1\n"),
                 {"bad.toml: sample.boundary: expected a string, got integer"});
  expect_message(parse_error("[sample]\nsize_range = 1.0\n"),
                 {"bad.toml: sample.size_range: expected an array of 2 numbers"});
  expect_message(parse_error("[sample]\nsize_range = [0.5, 1.0, 1.5]\n"),
                 {"bad.toml: sample.size_range: expected an array of 2 numbers", "of 3"});
  expect_message(parse_error("[sample]\nsize_range = [0.5, \"x\"]\n"),
                 {"bad.toml: sample.size_range: entry 2: expected a number, got string"});
}

TEST(Config, ParticlesRevReadsAndWritesBack) {
  const Config c = parse_config("[sample]\nparticles = \"rev\"\nrev_box_dmax = 7\n", "rev.toml");
  EXPECT_EQ(c.sample.particles, kRevParticles);
  EXPECT_EQ(c.sample.rev_box_dmax, 7.0);
  EXPECT_NE(c.text.find("particles = \"rev\"\n"), std::string::npos) << c.text;
  EXPECT_EQ(parse_config(c.text, "<string>").sample, c.sample);
  EXPECT_EQ(parse_config("", "<string>", {"sample.particles=rev"}).sample.particles, kRevParticles);
  // Only the word, and not the number it is stored as.
  expect_message(parse_error("[sample]\nparticles = \"REV\"\n"),
                 {"bad.toml: sample.particles: expected an integer or \"rev\", got string"});
  expect_message(parse_error("[sample]\nparticles = 0\n"),
                 {"bad.toml: sample.particles: must be in [2, 50000000], got 0"});
  expect_message(parse_error("[sample]\nrev_solid_fraction = 1\n"),
                 {"bad.toml: sample.rev_solid_fraction: must be in (0, 1), got 1"});
}

TEST(Config, IntegersAcceptedForDoubles) {
  const Config c = parse_config("[sample]\nsize_range = [1, 2]\n[material]\ndensity = 2000\n", "x");
  EXPECT_EQ(c.sample.size_range[0], 1.0);
  EXPECT_EQ(c.sample.size_range[1], 2.0);
  EXPECT_EQ(c.material.density, 2000.0);
}

TEST(Config, ClosedSetsOfStrings) {
  expect_message(parse_error("[sample]\nboundary = \"wall\"\n"),
                 {"bad.toml: sample.boundary: must be \"walls\" or \"periodic\", got \"wall\""});
  expect_message(parse_error("[prepare]\nmethod = \"linear\"\n"), {"prepare.method: must be"});
  expect_message(parse_error("[probe]\nmethod = \"fire\"\n"), {"probe.method: must be"});
}

TEST(Config, NonFiniteRejected) {
  expect_message(parse_error("[material]\ndensity = nan\n"),
                 {"bad.toml: material.density: must be finite"});
  expect_message(parse_error("[prepare]\nconfining_stress = inf\n"),
                 {"bad.toml: prepare.confining_stress: must be finite"});
  expect_message(parse_error("[material]\nfriction = -inf\n"), {"material.friction: must be finite"});
  expect_message(parse_error("[sample]\nsize_range = [nan, 1.0]\n"),
                 {"bad.toml: sample.size_range:", "must be finite"});
  expect_message(parse_error("[sample]\nparticles = inf\n"),
                 {"bad.toml: sample.particles: must be finite"});
}

// Every numeric key of the schema, not a hand list: config_to_toml writes each key of the table
// in config.cpp, so a key added there is covered here. Each one refuses nan, inf and -inf (each
// entry of an array key too), in a file and through --set.
TEST(Config, NonFiniteRejectedForEveryNumericKey) {
  std::istringstream all(config_to_toml(Config{}));
  std::string line, section;
  int scalars = 0, arrays = 0;
  while (std::getline(all, line)) {
    if (line.empty()) continue;
    if (line.front() == '[') {
      section = line.substr(1, line.find(']') - 1);
      continue;
    }
    const std::string name = line.substr(0, line.find(" = "));
    const std::string value = line.substr(line.find(" = ") + 3);
    const std::string key = section + "." + name;
    const bool array = value.front() == '[';
    const char first = array ? value[1] : value[0];
    if (!(std::isdigit(static_cast<unsigned char>(first)) || first == '-')) continue;  // string, bool
    (array ? arrays : scalars)++;
    for (const std::string bad : {"nan", "inf", "-inf", "+nan"}) {
      const std::vector<std::string> texts =
          array ? std::vector<std::string>{"[" + bad + ", 1.0]", "[1.0, " + bad + "]"}
                : std::vector<std::string>{bad};
      for (const std::string& text : texts) {
        SCOPED_TRACE(key + " = " + text);
        expect_message(parse_error("[" + section + "]\n" + name + " = " + text + "\n"),
                       {"bad.toml: " + key + ":", "must be finite"});
        expect_message(error_of([&] { parse_config("", "<string>", {key + "=" + text}); }),
                       {"--set " + key + "=" + text + ": ", "must be finite"});
      }
    }
  }
  // The table holds 32 numeric keys, one of them an array (sample.size_range) as of this test;
  // fewer found means the parsing above went wrong, not that the keys went away.
  EXPECT_GE(scalars, 31);
  EXPECT_EQ(arrays, 1);
}

TEST(Config, SyntaxErrorNamesFileAndLine) {
  const std::string m = parse_error("[sample]\npsr = \n");
  expect_message(m, {"bad.toml:2: TOML syntax error: "});
  EXPECT_GT(m.size(), std::string("bad.toml:2: TOML syntax error: ").size());
  expect_message(parse_error("[sample]\npsr = 1\npsr = 2\n"), {"bad.toml:3: TOML syntax error:"});
}

TEST(Config, MissingFile) {
  const std::string m = error_of([] { load_config("missing.toml"); });
  EXPECT_EQ(m, "missing.toml: cannot open config file");
  expect_message(error_of([] { load_sweep_grid("missing_grid.toml"); }),
                 {"missing_grid.toml: cannot open"});
}

// Each range-checked key, one value just outside its range, and the range as reported.
struct OutOfRange {
  std::string key, value, message;
};

class ConfigRange : public ::testing::TestWithParam<OutOfRange> {};

TEST_P(ConfigRange, RejectedWithKeyAndRange) {
  const OutOfRange& p = GetParam();
  const auto dot = p.key.find('.');
  const std::string text =
      "[" + p.key.substr(0, dot) + "]\n" + p.key.substr(dot + 1) + " = " + p.value + "\n";
  expect_message(parse_error(text), {"bad.toml: " + p.key + ": " + p.message});
  // The same check guards --set.
  expect_message(error_of([&] { parse_config("", "<string>", {p.key + "=" + p.value}); }),
                 {"--set " + p.key + "=" + p.value + ": " + p.message});
}

INSTANTIATE_TEST_SUITE_P(
    EveryRangedKey, ConfigRange,
    ::testing::Values(
        OutOfRange{"material.density", "0", "must be > 0, got 0"},
        OutOfRange{"material.shear_modulus", "-1.0", "must be > 0, got -1"},
        OutOfRange{"material.poisson_ratio", "0.5", "must be in (-1, 0.5), got 0.5"},
        OutOfRange{"material.friction", "-0.1", "must be >= 0, got -0.1"},
        OutOfRange{"material.normal_damping", "1.5", "must be in [0, 1], got 1.5"},
        OutOfRange{"material.tangential_damping", "-0.5", "must be in [0, 1], got -0.5"},
        OutOfRange{"sample.fines_content", "1.5", "must be in [0, 1], got 1.5"},
        OutOfRange{"sample.psr", "0.9", "must be >= 1, got 0.9"},
        OutOfRange{"sample.coarse_diameter", "0.0", "must be > 0, got 0"},
        OutOfRange{"sample.size_range", "[0.0, 1.0]", "entries must be > 0, got [0.0, 1.0]"},
        OutOfRange{"sample.size_range", "[1.5, 0.5]", "must have lo <= hi, got [1.5, 0.5]"},
        OutOfRange{"sample.particles", "1", "must be in [2, 50000000], got 1"},
        OutOfRange{"sample.particles", "50000001", "must be in [2, 50000000], got 50000001"},
        OutOfRange{"sample.seed", "-1", "must be >= 0, got -1"},
        OutOfRange{"sample.initial_solid_fraction", "0.74", "must be in (0, 0.74), got 0.74"},
        OutOfRange{"sample.initial_solid_fraction", "0", "must be in (0, 0.74), got 0"},
        OutOfRange{"prepare.confining_stress", "-200e3", "must be > 0, got -200000"},
        OutOfRange{"prepare.local_damping", "1.0", "must be in [0, 1), got 1"},
        OutOfRange{"prepare.unbalanced_ratio", "0", "must be > 0, got 0"},
        OutOfRange{"prepare.stress_tolerance", "-1e-3", "must be > 0, got -0.001"},
        OutOfRange{"prepare.relax_steps", "-1", "must be >= 0, got -1"},
        OutOfRange{"prepare.relax_reset_interval", "0", "must be >= 1, got 0"},
        OutOfRange{"prepare.time_step_safety", "2.5", "must be in (0, 2], got 2.5"},
        OutOfRange{"prepare.time_step_safety", "0", "must be in (0, 2], got 0"},
        OutOfRange{"prepare.max_steps", "0", "must be >= 1, got 0"},
        OutOfRange{"prepare.servo_gain", "0", "must be > 0, got 0"},
        OutOfRange{"prepare.max_wall_speed", "-1", "must be >= 0, got -1"},
        OutOfRange{"prepare.skin", "-1e-5", "must be >= 0, got -1e-05"},
        OutOfRange{"prepare.check_interval", "0", "must be >= 1, got 0"},
        OutOfRange{"probe.shear_strain", "0.01", "must be in (0, 0.01), got 0.01"},
        OutOfRange{"probe.shear_strain", "0", "must be in (0, 0.01), got 0"},
        OutOfRange{"probe.strain_rate", "-1", "must be >= 0, got -1"},
        OutOfRange{"probe.max_steps", "0", "must be >= 1, got 0"},
        OutOfRange{"output.history_interval", "0", "must be >= 1, got 0"}));

// The edges of the closed ends are accepted.
TEST(Config, RangeEdgesAccepted) {
  const Config c = parse_config(
      "[material]\nfriction = 0\nnormal_damping = 1\n"
      "[sample]\nfines_content = 1.0\npsr = 1\nsize_range = [1.0, 1.0]\nparticles = 2\nseed = 0\n"
      "[prepare]\nlocal_damping = 0\ntime_step_safety = 2\nrelax_steps = 0\n",
      "edges.toml");
  EXPECT_EQ(c.sample.fines_content, 1.0);
  EXPECT_EQ(c.prepare.time_step_safety, 2.0);
  EXPECT_EQ(c.sample.particles, 2);
  EXPECT_EQ(parse_config("[sample]\nfines_content = 0\nparticles = 50000000\n", "e").sample.particles,
            50000000);
}

TEST(Config, OverridesApply) {
  const Config c = parse_config("[sample]\npsr = 3.0\n", "base.toml",
                                {"sample.psr=4.45", "sample.particles=4000", "probe.sliding=true",
                                 "sample.boundary=\"periodic\"", "prepare.method=fire",
                                 "sample.size_range=[0.5, 1.5]", "material.density = 2000",
                                 "sample.packing=runs/pack 1.txt", "sample.seed=3",
                                 "sample.seed=4"});
  EXPECT_EQ(c.sample.psr, 4.45);
  EXPECT_EQ(c.sample.particles, 4000);
  EXPECT_TRUE(c.probe.sliding);
  EXPECT_EQ(c.sample.boundary, "periodic");
  EXPECT_EQ(c.prepare.method, "fire");  // a bare word is a string
  EXPECT_EQ(c.sample.size_range[0], 0.5);
  EXPECT_EQ(c.sample.size_range[1], 1.5);
  EXPECT_EQ(c.material.density, 2000.0);
  EXPECT_EQ(c.sample.packing, "runs/pack 1.txt");  // taken as given, relative to the cwd
  EXPECT_EQ(c.sample.seed, 4);                     // later overrides win
  // The text as run holds the overrides.
  EXPECT_EQ(parse_config(c.text, "again").sample, c.sample);
  // An empty value is the empty string.
  EXPECT_EQ(parse_config("[sample]\npacking = \"/p.txt\"\n", "x", {"sample.packing="}).sample.packing,
            "");
}

TEST(Config, BadOverrides) {
  const auto set = [](const std::string& item) {
    return error_of([&] { parse_config("", "<string>", {item}); });
  };
  expect_message(set("sample.psr"), {"--set sample.psr: expected section.key=value"});
  expect_message(set("sample.colour=3"), {"--set sample.colour=3: unknown key"});
  expect_message(set("samples.psr=3"), {"--set samples.psr=3: unknown section"});
  expect_message(set("psr=3"), {"--set psr=3: unknown key"});
  expect_message(set("sample=3"), {"--set sample=3: expected section.key"});
  expect_message(set("sample.psr=abc"), {"--set sample.psr=abc: expected a number, got string"});
  expect_message(set("sample.particles=1e4"),
                 {"--set sample.particles=1e4: expected an integer or \"rev\", got float"});
  expect_message(set("sample.psr=nan"), {"--set sample.psr=nan: must be finite"});
  expect_message(set("sample.boundary=box"), {"--set sample.boundary=box: must be"});
  // A bad override is reported as the override, not as the file.
  const std::string m = error_of([] { parse_config("", "good.toml", {"sample.psr=0.5"}); });
  EXPECT_EQ(m.find("good.toml"), std::string::npos) << m;
}

TEST(Config, ToTomlRoundTrips) {
  // Values whose shortest text matters: thirds, tiny and huge numbers, awkward strings.
  const Config c = parse_config(every_key, "all.toml",
                                {"sample.psr=4.45", "sample.size_range=[0.6667, 1.3333]",
                                 "material.friction=0.1", "prepare.skin=1.2345678901234567e-7",
                                 "material.shear_modulus=123456789012.5",
                                 "sample.packing=\"dir/a \\\"b\\\"\\\\c\\n.txt\""});
  EXPECT_EQ(c.sample.packing, "dir/a \"b\"\\c\n.txt");
  const Config back = parse_config(config_to_toml(c), "<string>");
  EXPECT_EQ(back.material, c.material);
  EXPECT_EQ(back.sample, c.sample);
  EXPECT_EQ(back.prepare, c.prepare);
  EXPECT_EQ(back.probe, c.probe);
  EXPECT_EQ(back.output, c.output);
  EXPECT_EQ(back.text, c.text);
  // Defaults too, and the canonical text names every key once.
  const Config d = parse_config("", "<string>");
  EXPECT_EQ(parse_config(d.text, "<string>"), d);
  EXPECT_NE(d.text.find("[material]\ndensity = 2650.0\n"), std::string::npos) << d.text;
  EXPECT_NE(d.text.find("particles = 20000\n"), std::string::npos) << d.text;
  EXPECT_NE(d.text.find("size_range = [0.6667, 1.3333]\n"), std::string::npos) << d.text;
  EXPECT_NE(d.text.find("[output]\nhistory_interval = 100\nprogress = true\n"), std::string::npos);
}

TEST_F(ConfigFiles, LoadsFileAndResolvesRelativePacking) {
  write_file(dir / "cfg" / "run.toml", "[sample]\npacking = \"packs/p.txt\"\nparticles = 100\n");
  const std::string path = (dir / "cfg" / "run.toml").string();
  const Config c = load_config(path, {"sample.seed=9"});
  EXPECT_EQ(c.source, path);
  EXPECT_EQ(c.sample.particles, 100);
  EXPECT_EQ(c.sample.seed, 9);
  EXPECT_EQ(fs::path(c.sample.packing), (dir / "cfg" / "packs" / "p.txt").lexically_normal());
  // An absolute path is kept, and parse_config resolves against base_dir.
  write_file(dir / "abs.toml", "[sample]\npacking = \"/data/p.txt\"\n");
  EXPECT_EQ(load_config((dir / "abs.toml").string()).sample.packing, "/data/p.txt");
  EXPECT_EQ(parse_config("[sample]\npacking = \"../p.txt\"\n", "s", {}, "a/b").sample.packing,
            "a/p.txt");
  // Errors in a file name the file.
  write_file(dir / "bad.toml", "[sample]\nfines_content = 1.5\n");
  const std::string bad = (dir / "bad.toml").string();
  EXPECT_EQ(error_of([&] { load_config(bad); }),
            bad + ": sample.fines_content: must be in [0, 1], got 1.5");
  expect_message(error_of([&] { load_config(dir.string()); }), {": cannot open config file"});
}

constexpr const char* contract_grid = R"(base = "../default.toml"          # relative to this file
[set]
"sample.particles" = 4000
[grid]
"sample.psr" = [2.0, 3.0, 4.45, 6.0, 7.5]
"sample.fines_content" = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
"sample.seed" = [1, 2]
)";

TEST_F(ConfigFiles, SweepGridExpandsInFileOrder) {
  write_file(dir / "default.toml", "[sample]\npsr = 1.5\n");
  write_file(dir / "grids" / "paper.toml", contract_grid);
  const SweepGrid g = load_sweep_grid((dir / "grids" / "paper.toml").string());
  EXPECT_EQ(fs::path(g.base_path), (dir / "default.toml").lexically_normal());
  ASSERT_EQ(g.fixed, std::vector<std::string>{"sample.particles=4000"});
  ASSERT_EQ(g.axes.size(), 3u);
  EXPECT_EQ(g.axes[0].first, "sample.psr");
  EXPECT_EQ(g.axes[1].first, "sample.fines_content");
  EXPECT_EQ(g.axes[2].first, "sample.seed");
  EXPECT_EQ(g.axes[0].second, (std::vector<std::string>{"2.0", "3.0", "4.45", "6.0", "7.5"}));

  const auto runs = expand_grid(g);
  ASSERT_EQ(runs.size(), 5u * 11u * 2u);
  const std::vector<std::string> first = {"sample.particles=4000", "sample.psr=2.0",
                                          "sample.fines_content=0.0", "sample.seed=1"};
  EXPECT_EQ(runs[0], first);
  EXPECT_EQ(runs[1].back(), "sample.seed=2");  // last axis fastest
  EXPECT_EQ(runs[2][2], "sample.fines_content=0.1");
  const std::vector<std::string> last = {"sample.particles=4000", "sample.psr=7.5",
                                         "sample.fines_content=1.0", "sample.seed=2"};
  EXPECT_EQ(runs.back(), last);

  // Each run's overrides apply to the base config.
  const Config c = load_config(g.base_path, runs[23]);
  EXPECT_EQ(c.sample.particles, 4000);
  EXPECT_EQ(c.sample.psr, 3.0);
  EXPECT_EQ(c.sample.fines_content, 0.0);
  EXPECT_EQ(c.sample.seed, 2);
}

TEST_F(ConfigFiles, SweepGridDottedKeysAndLiterals) {
  write_file(dir / "g.toml",
             "base = \"/abs/base.toml\"\n[set]\nsample.boundary = \"periodic\"\n"
             "[grid]\nmaterial.friction = [0, 0.5]\nsample.size_range = [[0.5, 1.5], [1, 1]]\n");
  const SweepGrid g = load_sweep_grid((dir / "g.toml").string());
  EXPECT_EQ(g.base_path, "/abs/base.toml");
  EXPECT_EQ(g.fixed, std::vector<std::string>{"sample.boundary=\"periodic\""});
  ASSERT_EQ(g.axes.size(), 2u);
  EXPECT_EQ(g.axes[0].first, "material.friction");
  EXPECT_EQ(g.axes[0].second, (std::vector<std::string>{"0.0", "0.5"}));
  EXPECT_EQ(g.axes[1].second, (std::vector<std::string>{"[0.5, 1.5]", "[1.0, 1.0]"}));
  EXPECT_EQ(expand_grid(g).size(), 4u);
  const Config c = parse_config("", "<string>", expand_grid(g)[3]);
  EXPECT_EQ(c.material.friction, 0.5);
  EXPECT_EQ(c.sample.size_range[0], 1.0);
  EXPECT_EQ(c.sample.boundary, "periodic");
  // No axes: one run with the fixed overrides.
  EXPECT_EQ(expand_grid(SweepGrid{"b", {"sample.seed=1"}, {}, {}, 0}).size(), 1u);
}

TEST_F(ConfigFiles, SweepGridErrors) {
  const auto grid_error = [&](const std::string& text) {
    write_file(dir / "grid.toml", text);
    return error_of([&] { load_sweep_grid((dir / "grid.toml").string()); });
  };
  const std::string base = "base = \"b.toml\"\n";
  expect_message(grid_error(base + "[grid]\n\"sample.colour\" = [1]\n"),
                 {"grid.toml: grid.sample.colour: unknown key"});
  expect_message(grid_error(base + "[grid]\n\"samples.psr\" = [1]\n"),
                 {"grid.toml: grid.samples.psr: unknown section"});
  expect_message(grid_error(base + "[set]\n\"sample.colour\" = 1\n"),
                 {"grid.toml: set.sample.colour: unknown key"});
  expect_message(grid_error(base + "[grid]\n\"sample.psr\" = []\n"),
                 {"grid.toml: grid.sample.psr: expected a non-empty list"});
  expect_message(grid_error(base + "[grid]\n\"sample.psr\" = 2.0\n"),
                 {"grid.toml: grid.sample.psr: expected a non-empty list"});
  expect_message(grid_error(base + "[grid]\n\"sample.psr\" = [2.0, 0.5]\n"),
                 {"grid.toml: grid.sample.psr: must be >= 1, got 0.5"});
  expect_message(grid_error(base + "[set]\n\"sample.particles\" = \"many\"\n"),
                 {"grid.toml: set.sample.particles: expected an integer or \"rev\", got string"});
  expect_message(grid_error(base + "[set]\n\"sample.psr\" = 2\n[grid]\n\"sample.psr\" = [3]\n"),
                 {"grid.toml: grid.sample.psr: also in [set]"});
  expect_message(grid_error("[grid]\n\"sample.psr\" = [3]\n"), {"grid.toml: base: missing"});
  expect_message(grid_error("base = 3\n"), {"grid.toml: base: expected a string, got integer"});
  expect_message(grid_error(base + "[runs]\nx = 1\n"), {"grid.toml: runs: unknown section"});
  expect_message(grid_error(base + "jobs = 4\n"), {"grid.toml: jobs: unknown key"});
  expect_message(grid_error(base + "[grid\n"), {"grid.toml:2: TOML syntax error:"});
  // [more_seeds]: seeds added where the [grid] seeds' G0 spread.
  const std::string seeds = base + "[grid]\n\"sample.psr\" = [2.0]\n\"sample.seed\" = [1, 2]\n";
  const SweepGrid ok = [&] {
    write_file(dir / "grid.toml",
               seeds + "[more_seeds]\n\"sample.seed\" = [4, 3]\ng0_spread = 0.05\n");
    return load_sweep_grid((dir / "grid.toml").string());
  }();
  EXPECT_EQ(ok.more_seeds, (std::vector<std::string>{"4", "3"}));
  EXPECT_EQ(ok.g0_spread, 0.05);
  EXPECT_EQ(expand_grid(ok).size(), 2u);  // the [grid]'s runs only
  expect_message(grid_error(seeds + "[more_seeds]\ng0_spread = 0.05\n"),
                 {"grid.toml: more_seeds.sample.seed: missing"});
  expect_message(grid_error(seeds + "[more_seeds]\n\"sample.seed\" = [3]\n"),
                 {"grid.toml: more_seeds.g0_spread: missing"});
  expect_message(grid_error(seeds + "[more_seeds]\n\"sample.seed\" = [3]\ng0_spread = 0\n"),
                 {"grid.toml: more_seeds.g0_spread: must be > 0, got 0"});
  expect_message(grid_error(seeds + "[more_seeds]\n\"sample.seed\" = [3]\ng0_spread = \"5 %\"\n"),
                 {"grid.toml: more_seeds.g0_spread: expected a number, got string"});
  expect_message(grid_error(seeds + "[more_seeds]\n\"sample.seed\" = []\ng0_spread = 0.05\n"),
                 {"grid.toml: more_seeds.sample.seed: expected a non-empty list of seeds"});
  expect_message(grid_error(seeds + "[more_seeds]\n\"sample.seed\" = [2.5]\ng0_spread = 0.05\n"),
                 {"grid.toml: more_seeds.sample.seed: expected an integer, got float"});
  expect_message(grid_error(seeds + "[more_seeds]\n\"sample.seed\" = [2]\ng0_spread = 0.05\n"),
                 {"grid.toml: more_seeds.sample.seed: seed 2 given twice"});
  expect_message(grid_error(seeds + "[more_seeds]\n\"sample.seed\" = [3, 3]\ng0_spread = 0.05\n"),
                 {"grid.toml: more_seeds.sample.seed: seed 3 given twice"});
  expect_message(grid_error(seeds + "[more_seeds]\n\"sample.psr\" = [3.0]\ng0_spread = 0.05\n"),
                 {"grid.toml: more_seeds.sample.psr: unknown key"});
  expect_message(grid_error(base + "more_seeds = 3\n[grid]\n\"sample.seed\" = [1, 2]\n"),
                 {"grid.toml: more_seeds: expected a table, got integer"});
  expect_message(grid_error(base + "[grid]\n\"sample.seed\" = [1]\n[more_seeds]\n"
                                   "\"sample.seed\" = [3]\ng0_spread = 0.05\n"),
                 {"grid.toml: more_seeds: needs at least two seeds in grid.\"sample.seed\""});
  expect_message(grid_error(base + "[grid]\n\"sample.psr\" = [2.0, 3.0]\n[more_seeds]\n"
                                   "\"sample.seed\" = [3]\ng0_spread = 0.05\n"),
                 {"grid.toml: more_seeds: needs at least two seeds"});
}

// Every config the repository ships loads: each run config as it is, each sweep grid in every
// run it expands to (its base with the run's overrides). A key renamed in the schema, a value
// out of range or a grid whose base is itself a grid fails here, not in a user's first run.
TEST(ShippedConfigs, EveryRunConfigAndEveryGridRunLoads) {
  int runs = 0, grids = 0;
  for (const auto& e : fs::recursive_directory_iterator(std::string(TAMP_SOURCE_DIR) + "/configs")) {
    if (e.path().extension() != ".toml") continue;
    std::ifstream in(e.path());
    std::stringstream text;
    text << in.rdbuf();
    const bool grid = ("\n" + text.str()).find("\n[grid]") != std::string::npos;
    SCOPED_TRACE(e.path().string());
    try {
      if (!grid) {
        load_config(e.path().string());
        ++runs;
        continue;
      }
      const SweepGrid g = load_sweep_grid(e.path().string());
      for (const auto& overrides : expand_grid(g)) load_config(g.base_path, overrides);
      ++grids;
    } catch (const ConfigError& err) {
      ADD_FAILURE() << err.what();
    }
  }
  EXPECT_GE(runs, 8);
  EXPECT_GE(grids, 30);
}

}  // namespace
}  // namespace tamp
