#pragma once
// The `overstep` command-line tool is git-like: one subcommand per file in daemon/cli/, each
// registering itself with OVERSTEP_COMMAND. Those files are compiled straight into the executable
// (not into a static library), so the static registrations are never dropped by the linker.
#include <string>
#include <vector>

namespace overstep::cli {

/// A subcommand's entry point: argv[0] is the subcommand's name. Returns the process exit code:
/// 0 success, 2 bad usage or bad input, 1 runtime failure.
using CommandFn = int (*)(int argc, char** argv);

struct Command {
  std::string name;
  std::string summary;
  CommandFn run;
};

int registerCommand(Command c);
const std::vector<Command>& commands();

}  // namespace overstep::cli

#define OVERSTEP_CLI_CONCAT2(a, b) a##b
#define OVERSTEP_CLI_CONCAT(a, b) OVERSTEP_CLI_CONCAT2(a, b)
#define OVERSTEP_COMMAND(name, summary, fn)                                              \
  static const int OVERSTEP_CLI_CONCAT(overstep_cli_registered_, __LINE__) [[maybe_unused]] = \
      ::overstep::cli::registerCommand({name, summary, fn})
