// libFuzzer target: the service's configuration file (overstepd.yaml) through the daemon's own
// reader — the declarative schema of every section and parseConfig. Every input either gives a
// configuration or raises an error that says what is wrong (ConfigError with at least one
// diagnostic, or another exception with a message); a crash, leak or hang is a finding.
#include <cstdint>
#include <cstdlib>
#include <exception>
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
    if (e.diagnostics().empty()) std::abort();  // a configuration error names what is wrong
  } catch (const std::exception& e) {
    if (std::string_view(e.what()).empty()) std::abort();  // any other error says what it is
  }
  return 0;
}
