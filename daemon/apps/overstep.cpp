// overstep — the command-line tool. `overstep <command> [args]`; `overstep help` lists commands.
#include <cstdio>
#include <cstring>
#include <string_view>

#include "../cli/command.hpp"

namespace {

void usage(std::FILE* out) {
  std::fprintf(out, "usage: overstep <command> [options]\n\ncommands:\n");
  for (const auto& c : overstep::cli::commands()) {
    std::fprintf(out, "  %-14s %s\n", c.name.c_str(), c.summary.c_str());
  }
  std::fprintf(out, "\n`overstep <command> --help` describes one command.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  std::string_view cmd = argv[1];
  if (cmd == "help" || cmd == "--help" || cmd == "-h") {
    usage(stdout);
    return 0;
  }
  for (const auto& c : overstep::cli::commands()) {
    if (c.name == cmd) return c.run(argc - 1, argv + 1);
  }
  std::fprintf(stderr, "overstep: unknown command '%s'\n\n", argv[1]);
  usage(stderr);
  return 2;
}
