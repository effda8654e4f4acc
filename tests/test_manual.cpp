// docs/manual.md against the commands' own --help: every long option of every `tamp` command
// (CLI11) and of every installed tool (argparse) is documented in the manual's paragraph for that
// command, the bullet that starts with "- `CMD`". The synopsis block does not count: it names an
// option without saying what it does.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.hpp"

namespace {

const std::string kManual = std::string(TAMP_SOURCE_DIR) + "/docs/manual.md";

// The long options a --help text names (--help itself left out), in order of first mention.
std::vector<std::string> long_options(const std::string& help) {
  static const std::regex option("--[a-z0-9][a-z0-9-]*");
  std::vector<std::string> found;
  for (auto it = std::sregex_iterator(help.begin(), help.end(), option);
       it != std::sregex_iterator(); ++it) {
    const std::string name = it->str();
    if (name != "--help" && std::find(found.begin(), found.end(), name) == found.end())
      found.push_back(name);
  }
  return found;
}

// The subcommands that `tamp --help` lists under "Subcommands:", one per line.
std::vector<std::string> subcommands(const std::string& help) {
  std::vector<std::string> names;
  std::istringstream in(help.substr(help.find("Subcommands:")));
  std::string line, name;
  std::getline(in, line);
  while (std::getline(in, line) && std::istringstream(line) >> name) names.push_back(name);
  return names;
}

// The bullet of `manual` that starts with "- `command`", with its indented continuation lines;
// empty when there is none.
std::string paragraph(const std::string& manual, const std::string& command) {
  const std::string head = "- `" + command + "`";
  std::istringstream in(manual);
  std::string line, text;
  bool inside = false;
  while (std::getline(in, line)) {
    if (inside && line.rfind("  ", 0) != 0) break;
    if (line.rfind(head, 0) == 0) inside = true;
    if (inside) text += line + "\n";
  }
  return text;
}

// The options of `help` that `text` does not name (as a whole option: --threads is not named
// by --threads-per-run).
std::vector<std::string> undocumented(const std::string& help, const std::string& text) {
  std::vector<std::string> missing;
  for (const std::string& name : long_options(help)) {
    const std::regex named(name + "(?![a-z0-9-])");
    if (!std::regex_search(text, named)) missing.push_back(name);
  }
  return missing;
}

std::string help_of(const std::string& command) {
  const tamp::test::CliResult r =
      command.rfind("tools/", 0) == 0
          ? tamp::test::run_command("/usr/bin/python3 " + std::string(TAMP_SOURCE_DIR) + "/" +
                                    command + " --help")
          : tamp::test::run_tamp(command + " --help");
  EXPECT_EQ(r.status, 0) << command << " --help: " << r.err;
  return r.out;
}

// Every command-line script of tools/: each *.py run by /usr/bin/python3 (its first line), not
// the module the others import nor the ParaView script (pvbatch).
std::vector<std::string> tools() {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(std::string(TAMP_SOURCE_DIR) + "/tools"))
    if (e.path().extension() == ".py" &&
        tamp::test::slurp(e.path().string()).rfind("#!/usr/bin/python3\n", 0) == 0)
      out.push_back("tools/" + e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST(Manual, EveryOptionOfEveryCommandIsDocumented) {
  const std::string manual = tamp::test::slurp(kManual);
  ASSERT_FALSE(manual.empty()) << kManual;
  const std::string top = help_of("");
  std::vector<std::string> commands = subcommands(top);
  ASSERT_GE(commands.size(), 6u) << top;
  const std::vector<std::string> scripts = tools();
  ASSERT_GE(scripts.size(), 6u);
  commands.insert(commands.end(), scripts.begin(), scripts.end());
  for (const std::string& command : commands) {
    SCOPED_TRACE(command);
    const std::string text = paragraph(manual, command);
    if (text.empty()) {
      ADD_FAILURE() << "docs/manual.md: no paragraph starting \"- `" << command << "`\"";
      continue;
    }
    EXPECT_EQ(undocumented(help_of(command), text), std::vector<std::string>{});
  }
  // The main command's own options (--version) each have a paragraph.
  for (const std::string& name : long_options(top.substr(0, top.find("Subcommands:"))))
    EXPECT_FALSE(paragraph(manual, name).empty()) << "docs/manual.md: no paragraph for " << name;
}

// The check itself: a manual whose `run` paragraph lost --resume is caught, and --threads in
// another word does not count.
TEST(Manual, CheckFindsAnUndocumentedOption) {
  const std::string help = help_of("run");
  const std::string text =
      "- `run` writes OUT (`-o`/`--output`), `--set` a key, `--threads-per-run N`\n"
      "  and nothing else.\n"
      "- `sweep` --resume --threads\n";
  EXPECT_EQ(undocumented(help, paragraph(text, "run")),
            (std::vector<std::string>{"--threads", "--resume"}));
}
