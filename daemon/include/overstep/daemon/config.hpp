#pragma once
// overstepd.yaml: the validated Config of model/schema.hpp, and where the service's configuration
// file is looked up.
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/daemon/schema.hpp"
#include "overstep/model/data_path.hpp"

namespace overstep::daemon {

using model::Config;
using model::ConfigError;
using model::Diagnostic;
using model::loadConfig;
using model::parseConfig;
using model::SourceLocation;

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
