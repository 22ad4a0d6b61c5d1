// libFuzzer target: the TUM RGB-D index and trajectory parsers must never crash, hang or throw.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "overstep/perception/tum.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::vector<overstep::perception::TumParseIssue> issues;
  auto idx = overstep::perception::parseTumIndex(text, &issues);
  for (const auto& e : idx)
    if (!std::isfinite(e.stamp) || e.file.empty() || e.line < 1) std::abort();
  auto poses = overstep::perception::parseTumTrajectory(text, &issues);
  for (std::size_t i = 1; i < poses.size(); ++i)
    if (poses[i].stamp < poses[i - 1].stamp) std::abort();  // sorted
  if (!poses.empty()) {
    Eigen::Isometry3d T;
    bool invalid = false;
    for (double t : {poses.front().stamp, 0.5 * (poses.front().stamp + poses.back().stamp), poses.back().stamp + 0.01}) {
      if (overstep::perception::interpolatePose(poses, t, 0.05, T, &invalid) && !T.matrix().allFinite()) std::abort();
      bool gap = false;  // with the gap limit: never a pose across a longer gap
      if (overstep::perception::interpolatePose(poses, t, 0.05, T, &invalid, 0.25, &gap) && (gap || !T.matrix().allFinite()))
        std::abort();
    }
  }
  return 0;
}
