#pragma once
// The sources of RGB-D frames perception opens itself: TUM recordings (tum.hpp) and OpenNI2
// cameras / .oni files (openni2.hpp). The frame and the FrameSource interface are the sensor
// contract of model/ (overstep/model/rgbd.hpp); the synthetic renderer (sim/) implements it too.
#include <memory>
#include <string>

#include "overstep/perception/frame.hpp"

namespace overstep::perception {

/// What a source spec names (see makeSource), before anything is opened or looked up.
enum class SourceKind { Tum, OniFile, OpenNI2Device };
struct SourceSpec {
  SourceKind kind = SourceKind::Tum;
  /// Tum: the folder; OniFile: the .oni file; OpenNI2Device: the device URI ("" = first device).
  std::string target;
  /// The spec that opens it again (e.g. after `target` was resolved to a full path).
  std::string toString() const;
};
/// Classifies a spec: "openni2", "openni2:URI" (a device), "oni:FILE" or "*.oni" (a recording
/// file), "tum:DIR" or anything else (a TUM folder). Never throws.
SourceSpec parseSourceSpec(const std::string& spec);

/// Opens a source from a URI-like spec:
///   "tum:DIR" or a directory       → TumSource
///   "oni:FILE.oni" or "*.oni"       → OpenNI2 recording (when built with OpenNI2)
///   "openni2" / "openni2:URI"       → live OpenNI2 device
/// The synthetic renderer needs a scene and a trajectory; construct sim::RenderSource directly.
/// Throws std::runtime_error for unknown specs. The source is returned not yet opened.
std::unique_ptr<FrameSource> makeSource(const std::string& spec);

}  // namespace overstep::perception
