// The source factory: which FrameSource a spec names.
#include "overstep/perception/source.hpp"

#include <filesystem>
#include <stdexcept>

#include "overstep/perception/openni2.hpp"
#include "overstep/perception/tum.hpp"

namespace overstep::perception {

std::unique_ptr<FrameSource> makeSource(const std::string& spec) {
  auto starts = [&](const char* p) { return spec.rfind(p, 0) == 0; };
  if (starts("tum:")) return std::make_unique<TumSource>(spec.substr(4));
  auto ends_oni = spec.size() > 4 && spec.compare(spec.size() - 4, 4, ".oni") == 0;
  if (starts("oni:") || starts("openni2") || ends_oni) {
#ifdef OVERSTEP_HAVE_OPENNI2
    if (starts("oni:")) return std::make_unique<OpenNI2Source>(spec.substr(4));
    if (starts("openni2:")) return std::make_unique<OpenNI2Source>(spec.substr(8));
    if (spec == "openni2") return std::make_unique<OpenNI2Source>(std::string());
    return std::make_unique<OpenNI2Source>(spec);
#else
    throw std::runtime_error("source '" + spec + "': overstep was built without OpenNI2 (install libopenni2-dev)");
#endif
  }
  if (std::filesystem::is_directory(spec)) return std::make_unique<TumSource>(spec);
  throw std::runtime_error("source '" + spec +
                           "': not a recording folder; use tum:DIR, oni:FILE.oni or openni2[:URI]");
}

}  // namespace overstep::perception
