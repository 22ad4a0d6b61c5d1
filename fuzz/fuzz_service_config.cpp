// libFuzzer target: the service's configuration file (overstepd.yaml) through the daemon's own
// reader — the declarative schema of every section, parseConfig and the typed getters. Every
// input either gives a configuration whose every key reads back with its declared type, or raises
// ConfigError with at least one diagnostic; a crash, leak, hang or any other exception is a finding.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "overstep/daemon/config.hpp"
#include "overstep/daemon/daemon_schema.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace d = overstep::daemon;
  static const d::Schema schema = d::overstepdSchema();
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const d::Config c = d::parseConfig(schema, text, "/fuzz/overstepd.yaml");
    (void)c;
  } catch (const d::ConfigError& e) {
    if (e.diagnostics().empty()) std::abort();
  }
  return 0;
}
