#include "overstep/daemon/config.hpp"

#include "overstep/model/data_path.hpp"

namespace overstep::daemon {

std::filesystem::path installedConfigDir() {
  const std::filesystem::path prefix = model::executablePrefix();
  if (prefix.empty()) return {};
  // GNU rule, as the install rules use it (cmake/OverstepInstall.cmake): /usr -> /etc.
  if (prefix == "/usr") return "/etc/overstep";
  return prefix / "etc" / "overstep";
}

model::DataLookup lookupConfigFile(const std::filesystem::path& given) {
  namespace fs = std::filesystem;
  model::DataLookup data = model::lookupData(given);  // as given, OVERSTEP_DATA_DIR, share/overstep
  if (given.empty() || given.is_absolute() || data.tried.empty()) return data;
  model::DataLookup r;
  r.tried.push_back(data.tried.front());
  if (const fs::path etc = installedConfigDir(); !etc.empty()) r.tried.push_back((etc / given).lexically_normal());
  r.tried.insert(r.tried.end(), data.tried.begin() + 1, data.tried.end());
  std::error_code ec;
  for (const auto& c : r.tried) {
    if (fs::is_regular_file(c, ec)) {
      r.path = c;
      break;
    }
  }
  return r;
}

std::filesystem::path resolveConfigPath(const std::filesystem::path& given) {
  model::DataLookup r = lookupConfigFile(given);
  return r.found() ? r.path : given;
}

}  // namespace overstep::daemon
