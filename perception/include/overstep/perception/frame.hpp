#pragma once
// Perception consumes the sensor contract of model/ (overstep/model/rgbd.hpp); these are its names
// in perception's namespace (declarations only, the types are model's).
#include "overstep/model/rgbd.hpp"

namespace overstep::perception {

using model::CameraIntrinsics;
using model::CameraTrajectory;
using model::FrameSource;
using model::kSkipReasonCount;
using model::RgbdFrame;
using model::SkipReason;
using model::SourceStats;
using model::SourceStatus;
using model::StampedPose;
using model::toString;

}  // namespace overstep::perception
