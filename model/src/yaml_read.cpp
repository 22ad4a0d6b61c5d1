#include "overstep/model/yaml_read.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace overstep::model::yaml {

void fail(const std::string& source, const YAML::Node& n, const std::string& key,
          const std::string& what) {
  std::ostringstream os;
  os << source;
  if (n.Mark().line >= 0) os << ':' << n.Mark().line + 1 << ':' << n.Mark().column + 1;
  os << ": " << key << ": " << what;
  throw std::runtime_error(os.str());
}

double readDouble(const std::string& source, const YAML::Node& n, const std::string& key, double lo,
                  double hi) {
  double v = 0.0;
  try {
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    fail(source, n, key, "expected a number");
  }
  if (!std::isfinite(v) || v < lo || v > hi) {
    std::ostringstream os;
    os << "value " << v << " out of range [" << lo << ", " << hi << "]";
    fail(source, n, key, os.str());
  }
  return v;
}

}  // namespace overstep::model::yaml
