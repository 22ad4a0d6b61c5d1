#include <cstdio>

#include "command.hpp"
#include "overstep/version.hpp"

namespace {
int runVersion(int, char**) {
  std::printf("overstep %s\n", overstep::kVersion);
  return 0;
}
}  // namespace

OVERSTEP_COMMAND("version", "print the version", runVersion);
