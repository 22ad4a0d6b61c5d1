#pragma once
// The sources of RGB-D frames perception opens itself: TUM recordings (tum.hpp) and OpenNI2
// cameras / .oni files (openni2.hpp). The frame and the FrameSource interface are the sensor
// contract of model/ (overstep/model/rgbd.hpp); the synthetic renderer (sim/) implements it too.
#include <memory>
#include <string>

#include "overstep/perception/frame.hpp"

namespace overstep::perception {

/// Opens a source from a URI-like spec:
///   "tum:DIR" or a directory       → TumSource
///   "oni:FILE.oni" or "*.oni"       → OpenNI2 recording (when built with OpenNI2)
///   "openni2" / "openni2:URI"       → live OpenNI2 device
/// The synthetic renderer needs a scene and a trajectory; construct sim::RenderSource directly.
/// Throws std::runtime_error for unknown specs. The source is returned not yet opened.
std::unique_ptr<FrameSource> makeSource(const std::string& spec);

}  // namespace overstep::perception
