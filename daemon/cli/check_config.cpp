// overstep check-config FILE... — validate overstepd configuration files against the schema.
#include <cstring>
#include <iostream>

#include "command.hpp"
#include "overstep/daemon/daemon.hpp"
#include "overstep/daemon/daemon_schema.hpp"

namespace {
int runCheckConfig(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    std::ostream& o = argc < 2 ? std::cerr : std::cout;
    o << "usage: overstep check-config FILE...   validate overstepd configuration files\n"
         "       overstep check-config --defaults print every key with its documented default\n"
         "Exit code 0 when every file is valid, 2 otherwise; errors read FILE:LINE:COL: error: ...\n";
    return argc < 2 ? 2 : 0;
  }
  if (std::strcmp(argv[1], "--defaults") == 0) {
    std::cout << overstep::daemon::overstepdSchema().renderDefaults(
        "overstepd configuration: every key with its default");
    return 0;
  }
  int rc = 0;
  for (int i = 1; i < argc; ++i) {
    if (overstep::daemon::checkConfigFile(argv[i], std::cout, std::cerr) != 0) rc = 2;
  }
  return rc;
}
}  // namespace

OVERSTEP_COMMAND("check-config", "validate overstepd configuration files", runCheckConfig);
