// The one run-time lookup of data files (data_path.hpp).
#include "overstep/model/data_path.hpp"

#include <cstdlib>
#include <system_error>

namespace overstep::model {

namespace fs = std::filesystem;

std::string DataLookup::triedList() const {
  std::string s;
  for (const auto& p : tried) s += (s.empty() ? "" : ", ") + p.string();
  return s.empty() ? std::string("nowhere") : s;
}

namespace {

std::string notFoundMessage(std::string_view what, const fs::path& given, const std::vector<fs::path>& tried) {
  DataLookup l;
  l.tried = tried;
  return std::string(what) + " '" + given.string() + "' not found (looked in " + l.triedList() + ")";
}

fs::path normalised(const fs::path& p) {
  std::error_code ec;
  fs::path a = fs::absolute(p, ec);
  return (ec ? p : a).lexically_normal();
}

}  // namespace

DataNotFound::DataNotFound(std::string_view what, const fs::path& given, std::vector<fs::path> tried)
    : std::runtime_error(notFoundMessage(what, given, tried)), tried_(std::move(tried)) {}

fs::path executablePrefix() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec || exe.empty()) return {};
  return exe.parent_path().parent_path();
}

fs::path executableDataDir() {
  const fs::path prefix = executablePrefix();
  return prefix.empty() ? fs::path() : prefix / "share" / "overstep";
}

std::vector<fs::path> dataDirs() {
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("OVERSTEP_DATA_DIR")) {
    const std::string_view s(env);
    std::size_t start = 0;
    while (start <= s.size()) {
      std::size_t end = s.find(':', start);
      if (end == std::string_view::npos) end = s.size();
      if (end > start) dirs.emplace_back(std::string(s.substr(start, end - start)));
      start = end + 1;
    }
  }
  if (fs::path d = executableDataDir(); !d.empty()) dirs.push_back(std::move(d));
  return dirs;
}

DataLookup lookupData(const fs::path& given, const fs::path& base) {
  DataLookup r;
  if (given.empty()) return r;
  if (given.is_absolute()) {
    r.tried.push_back(given.lexically_normal());
  } else {
    r.tried.push_back(normalised(base.empty() ? given : base / given));
    for (const auto& d : dataDirs()) r.tried.push_back(normalised(d / given));
  }
  std::error_code ec;
  for (const auto& c : r.tried) {
    if (fs::exists(c, ec)) {
      r.path = c;
      break;
    }
  }
  return r;
}

fs::path findData(const fs::path& given, std::string_view what, const fs::path& base) {
  DataLookup r = lookupData(given, base);
  if (!r.found()) throw DataNotFound(what, given, std::move(r.tried));
  return r.path;
}

}  // namespace overstep::model
