#pragma once
// A validated configuration: every key of the schema with its value (from the file or the default)
// and where it came from. Loading collects every problem of a file at once; nothing is accepted
// unless the whole file is valid.
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/daemon/schema.hpp"
#include "overstep/model/data_path.hpp"

namespace overstep::daemon {

struct SourceLocation {
  std::string file;
  int line = 0;    ///< 1-based; 0 when the value is the schema default
  int column = 0;  ///< 1-based
  std::string str() const;  ///< "file:line:col" (or "file" without a position)
};

/// One problem in a configuration file.
struct Diagnostic {
  SourceLocation where;
  std::string key;         ///< dotted key path ("" for file-level problems)
  std::string message;
  std::string suggestion;  ///< nearest valid key for unknown keys, nearest choice for enums
  /// "file:line:col: error: key 'http.port': 70000 is out of range [1, 65535]"
  std::string str() const;
};

class ConfigError : public std::runtime_error {
 public:
  explicit ConfigError(std::vector<Diagnostic> diagnostics);
  const std::vector<Diagnostic>& diagnostics() const { return diagnostics_; }

 private:
  std::vector<Diagnostic> diagnostics_;
};

class Config {
 public:
  struct Entry {
    Value value;
    ValueType type = ValueType::String;
    bool set_in_file = false;
    bool reloadable = false;
    SourceLocation where;
  };

  /// All defaults of the schema (what an empty file gives).
  static Config defaults(const Schema& schema);

  /// The file it was read from ("" for defaults) and its folder (for relative paths).
  const std::filesystem::path& file() const { return file_; }

  bool has(std::string_view key) const { return entries_.find(key) != entries_.end(); }
  bool isSet(std::string_view key) const;  ///< given in the file rather than defaulted
  const Value& value(std::string_view key) const;
  const Entry& entry(std::string_view key) const;

  /// Typed access. Asking for a key the schema lacks, or with the wrong type, is a logic_error:
  /// that is a programming error, the file itself has been validated already.
  bool getBool(std::string_view key) const;
  std::int64_t getInt(std::string_view key) const;
  double getDouble(std::string_view key) const;
  const std::string& getString(std::string_view key) const;  ///< String, Enum and Path keys
  const std::vector<double>& getDoubles(std::string_view key) const;
  const std::vector<std::string>& getStrings(std::string_view key) const;
  /// A Path key resolved against the configuration file's folder (absolute paths unchanged).
  std::filesystem::path getPath(std::string_view key) const;

  /// Keys whose value differs between *this and other (both from the same schema).
  std::vector<std::string> changedKeys(const Config& other) const;

  /// What a running daemon adopts on reload: a copy of *this whose reloadable keys take next's
  /// values (the others keep the running value until a restart).
  Config reloadFrom(const Config& next) const;

  const std::map<std::string, Entry, std::less<>>& entries() const { return entries_; }

 private:
  friend Config parseConfig(const Schema&, std::string_view, const std::filesystem::path&);
  std::filesystem::path file_;
  std::map<std::string, Entry, std::less<>> entries_;
};

/// Parses and validates YAML text; `file` names it in messages and anchors relative paths.
/// Throws ConfigError listing every problem (syntax, type, range, unknown and duplicate keys).
Config parseConfig(const Schema& schema, std::string_view yaml, const std::filesystem::path& file);

/// Reads and validates a file. A missing or unreadable file is a ConfigError too.
Config loadConfig(const Schema& schema, const std::filesystem::path& file);

/// The installation's configuration directory, located from the executable like the data
/// (model::executablePrefix()): /etc/overstep when the prefix is /usr, <prefix>/etc/overstep
/// otherwise (build tree: build/etc/overstep, which does not exist). Empty when unknown.
std::filesystem::path installedConfigDir();

/// Where a configuration file named on the command line is looked up: as given (absolute, or
/// relative to the working directory), then in installedConfigDir(), then in the data directories
/// of model::dataDirs() (OVERSTEP_DATA_DIR, <prefix>/share/overstep, which holds the pristine
/// default overstepd.yaml). Only regular files count.
model::DataLookup lookupConfigFile(const std::filesystem::path& given);

/// lookupConfigFile's file, or `given` unchanged when none exists (loadConfig then reports it).
std::filesystem::path resolveConfigPath(const std::filesystem::path& given);

}  // namespace overstep::daemon
