#include <cstdio>

#include "args.hpp"
#include "command.hpp"
#include "overstep/version.hpp"

namespace {
int runVersion(int argc, char** argv) {
  overstep::cli::App app("version", "Print the version.");
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  std::printf("overstep %s\n", overstep::kVersion);
  return 0;
}
}  // namespace

OVERSTEP_COMMAND("version", "print the version", runVersion);
