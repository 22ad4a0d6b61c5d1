// The source factory: which FrameSource a spec names.
#include "overstep/perception/source.hpp"

#include <filesystem>
#include <stdexcept>

#include "overstep/perception/openni2.hpp"
#include "overstep/perception/tum.hpp"

namespace overstep::perception {

SourceSpec parseSourceSpec(const std::string& spec) {
  auto starts = [&](const char* p) { return spec.rfind(p, 0) == 0; };
  const bool ends_oni = spec.size() > 4 && spec.compare(spec.size() - 4, 4, ".oni") == 0;
  if (spec == "openni2") return {SourceKind::OpenNI2Device, ""};
  if (starts("openni2:")) {
    std::string uri = spec.substr(8);
    const bool oni = uri.size() > 4 && uri.compare(uri.size() - 4, 4, ".oni") == 0;
    return {oni ? SourceKind::OniFile : SourceKind::OpenNI2Device, uri};
  }
  if (starts("oni:")) return {SourceKind::OniFile, spec.substr(4)};
  if (starts("tum:")) return {SourceKind::Tum, spec.substr(4)};
  if (ends_oni) return {SourceKind::OniFile, spec};
  return {SourceKind::Tum, spec};
}

std::string SourceSpec::toString() const {
  switch (kind) {
    case SourceKind::Tum: return "tum:" + target;
    case SourceKind::OniFile: return "oni:" + target;
    case SourceKind::OpenNI2Device: return target.empty() ? "openni2" : "openni2:" + target;
  }
  return target;
}

std::unique_ptr<FrameSource> makeSource(const std::string& spec_text) {
  const SourceSpec spec = parseSourceSpec(spec_text);
  if (spec.kind == SourceKind::Tum) {
    if (spec_text.rfind("tum:", 0) == 0 || std::filesystem::is_directory(spec.target))
      return std::make_unique<TumSource>(spec.target);
    throw std::runtime_error("source '" + spec_text +
                             "': not a recording folder; use tum:DIR, oni:FILE.oni, openni2 or openni2:URI");
  }
#ifdef OVERSTEP_HAVE_OPENNI2
  return std::make_unique<OpenNI2Source>(spec.target);
#else
  throw std::runtime_error("source '" + spec_text + "': overstep was built without OpenNI2 (install libopenni2-dev)");
#endif
}

}  // namespace overstep::perception
