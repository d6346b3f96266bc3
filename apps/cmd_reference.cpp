// gameplan schema and gameplan commands: the references of the scenario file and of the command
// line, printed from the data the parser and the flags are made of (docs/scenarios.md and
// docs/cli.md are their --markdown output, and a test keeps them so).
#include <fmt/format.h>

#include <cstdio>
#include <map>

#include "cli_common.hpp"
#include "gameplan/io/schema.hpp"

namespace gameplan::cli {

namespace {

struct CommandDoc {
  const char* name;
  const char* example;  // run from the project's folder by the documentation test
  const char* page;     // where the concepts behind it are explained
};

// One example per command; the test that runs every command of the docs runs these too.
const std::vector<CommandDoc>& command_docs() {
  static const std::vector<CommandDoc> docs = {
      {"lq-check", "gameplan lq-check --samples 20", "how-it-works.md"},
      {"analyze", "gameplan analyze examples/three_unicycles.yaml", "how-it-works.md"},
      {"solve", "gameplan solve examples/four_unicycles.yaml --out result.json", "guide.md"},
      {"verify", "gameplan verify examples/four_unicycles.yaml result.json", "certificate.md"},
      {"equilibria", "gameplan equilibria examples/four_unicycles.yaml --starts 8", "guide.md"},
      {"plot", "gameplan plot result.json -o crossing.png", "guide.md"},
      {"generate", "gameplan generate crowd --agents 8 -o crowd.yaml", "solvers.md"},
      {"bench", "gameplan bench examples/four_unicycles.yaml --samples 10", "benchmarks.md"},
      {"mpc", "gameplan mpc examples/quadrotors_rod_humans.yaml", "guide.md"},
      {"fit", "gameplan fit examples/fit/three_unicycles.yaml examples/fit/three_unicycles_observed.csv", "people.md"},
      {"predict", "gameplan predict data/eth_ucy/biwi_hotel.txt --stride 40", "people.md"},
      {"schema", "gameplan schema", "scenarios.md"},
      {"commands", "gameplan commands", "cli.md"},
  };
  return docs;
}

const CommandDoc* doc_of(const std::string& name) {
  for (const auto& d : command_docs())
    if (name == d.name) return &d;
  return nullptr;
}

std::string cell(std::string s) {
  std::string out;
  for (char c : s) out += c == '|' ? std::string("\\|") : c == '\n' ? std::string(" ") : std::string(1, c);
  return out;
}

/// A flag's names as the user types them: "--out, -o" or the positional's name.
std::string flag_names(const CLI::Option* o) {
  if (o->get_positional() && o->get_lnames().empty() && o->get_snames().empty()) return o->get_name();
  std::string out;
  for (const auto& l : o->get_lnames()) out += (out.empty() ? "--" : ", --") + l;
  for (const auto& s : o->get_snames()) out += (out.empty() ? "-" : ", -") + s;
  return out;
}

/// The value a flag takes, as CLI11 describes it (its type and its checks: "INT:INT in [1 - 1000]").
std::string flag_value(const CLI::Option* o) {
  if (o->get_type_size() == 0) return "";  // a flag
  std::string t = o->get_type_name();
  return t;
}

void command_markdown(const CLI::App& c, const std::string& prefix, std::string& out) {
  const std::string name = prefix.empty() ? c.get_name() : prefix + " " + c.get_name();
  out += "\n## " + name + "\n\n" + c.get_description() + "\n\n";
  std::vector<const CLI::Option*> positionals, flags;
  for (const CLI::Option* o : c.get_options()) {
    if (o->get_name() == "--help" || flag_names(o) == "--help, -h") continue;
    (o->get_positional() && o->get_lnames().empty() ? positionals : flags).push_back(o);
  }
  std::string usage = "gameplan " + name;
  for (const auto* p : positionals) usage += p->get_required() ? " " + p->get_name() : " [" + p->get_name() + "]";
  const auto subs = c.get_subcommands({});
  if (!subs.empty()) usage += " SUBCOMMAND";
  if (!flags.empty()) usage += " [flags]";
  out += "    " + usage + "\n\n";
  if (!positionals.empty() || !flags.empty()) {
    out += "| argument | value | default | meaning |\n|---|---|---|---|\n";
    for (const auto* o : positionals)
      out += "| `" + flag_names(o) + "` | " + cell(flag_value(o)) + " | " + (o->get_required() ? "**required**" : "") +
             " | " + cell(o->get_description()) + " |\n";
    for (const auto* o : flags)
      out += "| `" + flag_names(o) + "` | " + cell(flag_value(o)) + " | " + cell(o->get_default_str()) + " | " +
             cell(o->get_description()) + (o->get_required() ? " (required)" : "") + " |\n";
  }
  if (const CommandDoc* d = doc_of(c.get_name()); d && prefix.empty()) {
    out += "\nExample:\n\n```sh\n" + std::string(d->example) + "\n```\n\nMore: [" + d->page + "](" + d->page + ").\n";
  }
  for (const CLI::App* s : subs) command_markdown(*s, name, out);
}

std::string commands_markdown(const CLI::App& app) {
  std::string out =
      "# The command line\n\n"
      "[Back to the README](../README.md). Every command, its arguments and flags, printed by `gameplan commands "
      "--markdown` from the flags' own definitions (a test fails when this page and the program differ); "
      "`gameplan COMMAND --help` prints the same.\n\n"
      "Exit codes, for every command: `0` success; `1` the run worked but the asked-for result does not hold "
      "(not a WCPDG, not converged, not certified, a robot collided, LQ differences above tolerance); `2` bad "
      "input or usage (the message names the file, the line and the key, or the flag). Every command takes "
      "`--json` where it has a summary (a non-finite number is written as the string `\"NaN\"`, `\"Infinity\"` or "
      "`\"-Infinity\"`); files are written whole or not at all. Work that takes more than half a second shows one "
      "line of progress on stderr when it is a terminal.\n";
  for (const CLI::App* c : app.get_subcommands({})) command_markdown(*c, "", out);
  return out;
}

std::string commands_text(const CLI::App& app) {
  std::string out = "gameplan's commands (gameplan COMMAND --help for its flags; --markdown: docs/cli.md):\n";
  for (const CLI::App* c : app.get_subcommands({})) {
    const CommandDoc* d = doc_of(c->get_name());
    out += fmt::format("\n  {:<12}{}\n", c->get_name(), c->get_description());
    if (d) out += fmt::format("  {:<12}e.g. {}\n", "", d->example);
  }
  return out;
}

}  // namespace

void add_help_footers(CLI::App& app) {
  app.footer("Start with docs/guide.md; every command: docs/cli.md (gameplan commands).");
  for (CLI::App* c : app.get_subcommands({})) {
    const CommandDoc* d = doc_of(c->get_name());
    if (!d) continue;
    c->footer(fmt::format("Example: {}\nMore: docs/{} and docs/cli.md#{}", d->example, d->page, c->get_name()));
  }
}

void register_reference(CLI::App& app, int& exit_code) {
  auto markdown = std::make_shared<bool>(false);
  CLI::App* s = app.add_subcommand(
      "schema", "Print the scenario file's reference: every section's keys with their type, default, range, unit "
                "and meaning (the table the parser checks files with).");
  s->add_flag("--markdown", *markdown, "print it as the reference page (docs/scenarios.md)");
  s->callback([markdown, &exit_code] {
    std::fputs((*markdown ? schema_markdown() : schema_text()).c_str(), stdout);
    exit_code = kOk;
  });
  auto cmd_markdown = std::make_shared<bool>(false);
  CLI::App* c = app.add_subcommand(
      "commands", "Print every command with its arguments and flags (from their own definitions).");
  c->add_flag("--markdown", *cmd_markdown, "print it as the reference page (docs/cli.md)");
  c->callback([cmd_markdown, &app, &exit_code] {
    std::fputs((*cmd_markdown ? commands_markdown(app) : commands_text(app)).c_str(), stdout);
    exit_code = kOk;
  });
}

}  // namespace gameplan::cli
