#pragma once
// overstepd: the service. overstepdMain() is the whole program (apps/overstepd.cpp only calls it).
//
//   overstepd [--config FILE] [--check-config] [--print-defaults] [--version] [--help]
//
// Exit codes: 0 clean stop, 2 bad usage or bad configuration, 1 runtime failure (port in use, ...).
#include <filesystem>
#include <iosfwd>

namespace overstep::daemon {

/// The configuration used without --config, looked up as daemon::lookupConfigFile() says (the
/// working directory, /etc/overstep when installed under /usr, the data directories).
inline constexpr const char* kDefaultConfig = "overstepd.yaml";

int overstepdMain(int argc, char** argv);

/// Validates a configuration file against overstepdSchema(): prints "FILE: ok" to out, or every
/// diagnostic to err. Returns 0 when valid, 2 otherwise. (overstepd --check-config, overstep
/// check-config.)
int checkConfigFile(const std::filesystem::path& file, std::ostream& out, std::ostream& err);

}  // namespace overstep::daemon
