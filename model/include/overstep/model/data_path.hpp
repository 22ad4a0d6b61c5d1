#pragma once
// Where overstep finds its data at run time: robots, scenes and their meshes, scenarios,
// recordings, the dashboard's assets, the default configuration. The one lookup, used by the CLI,
// the service and the libraries alike. For a path P:
//
//   1. P when it is absolute (an explicit path in the configuration or on the command line); only
//      that.
//   2. <base>/P: the directory of the configuration file that names P, or the working directory
//      for a path given on the command line (base empty).
//   3. <dir>/P for each directory of the environment variable OVERSTEP_DATA_DIR (colon-separated),
//      e.g. OVERSTEP_DATA_DIR=$PWD/config to run against a source tree's data.
//   4. <prefix>/share/overstep/P, where <prefix> is the parent of the directory that holds the
//      running executable (/proc/self/exe): /usr/bin/overstepd -> /usr/share/overstep, an
//      installation under DIR -> DIR/share/overstep, and in a build tree
//      build/daemon/overstepd -> build/share/overstep (the build mirrors the installed layout there).
//
// No path of the machine that built the program is compiled in. The data directory's layout is the
// installed one: robots/<name>/ (robot.yaml, URDF, collision/walking/control YAML), scenes/ (and
// scenes/meshes/), scenarios/, recordings/, web/ (dashboard), overstepd.yaml (the default
// configuration, pristine).
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace overstep::model {

/// The result of a lookup: the first candidate that exists, and every candidate looked at.
struct DataLookup {
  std::filesystem::path path;                ///< empty when nothing was found
  std::vector<std::filesystem::path> tried;  ///< the candidates in lookup order

  bool found() const { return !path.empty(); }
  /// "a, b, c": for messages that say where the lookup looked.
  std::string triedList() const;
};

/// Thrown by findData: "<what> 'P' not found (looked in a, b, c)".
class DataNotFound : public std::runtime_error {
 public:
  DataNotFound(std::string_view what, const std::filesystem::path& given, std::vector<std::filesystem::path> tried);
  const std::vector<std::filesystem::path>& tried() const { return tried_; }

 private:
  std::vector<std::filesystem::path> tried_;
};

/// The running executable's installation prefix: the parent of the directory that holds it
/// (/proc/self/exe). Empty when the link cannot be read.
std::filesystem::path executablePrefix();

/// <executablePrefix()>/share/overstep (empty when the prefix is unknown), whether it exists or not.
std::filesystem::path executableDataDir();

/// The data directories searched after the caller's base (steps 3 and 4 above), in order.
std::vector<std::filesystem::path> dataDirs();

/// Looks `given` up in the order above. `base` empty: the working directory. An empty `given` finds
/// nothing. Candidates are files or directories; the paths tried are absolute and normalised.
DataLookup lookupData(const std::filesystem::path& given, const std::filesystem::path& base = {});

/// lookupData, throwing DataNotFound (naming `what`, e.g. "walking.scene") when nothing exists.
std::filesystem::path findData(const std::filesystem::path& given, std::string_view what,
                               const std::filesystem::path& base = {});

}  // namespace overstep::model
