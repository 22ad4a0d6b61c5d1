// overstep check-config FILE... — validate overstepd configuration files against the schema.
#include <cstring>
#include <iostream>

#include "args.hpp"
#include "command.hpp"
#include "overstep/daemon/daemon.hpp"
#include "overstep/daemon/file_kinds.hpp"

namespace {
int runCheckConfig(int argc, char** argv) {
  std::vector<std::string> files;
  bool defaults = false;
  overstep::cli::App app(
      "check-config",
      "Validate overstepd configuration files against the schema. Exit code 0 when every file is\n"
      "valid, 2 otherwise; errors read FILE:LINE:COL: error: ... (other file kinds: overstep config).");
  app.add_option("files", files, "overstepd configuration files")->type_name("FILE");
  app.add_flag("--defaults", defaults, "Print every key with its documented default (overstep config --print-defaults overstepd)");
  app.require_option();  // at least one
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  if (defaults) {
    const auto* k = overstep::daemon::findFileKind("overstepd");
    std::cout << k->schema().renderDefaults(k->title);
    return 0;
  }
  int rc = 0;
  for (const auto& f : files) {
    if (overstep::daemon::checkConfigFile(f, std::cout, std::cerr) != 0) rc = 2;
  }
  return rc;
}
}  // namespace

OVERSTEP_COMMAND("check-config", "validate overstepd configuration files", runCheckConfig);
