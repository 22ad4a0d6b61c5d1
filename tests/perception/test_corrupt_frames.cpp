// Issue 15 point 2, "corrupt frames": frames a source could hand the pipeline directly (a camera, the
// head camera) — every depth pixel missing, a pose or intrinsics with NaN, a size that does not
// match the intrinsics — are rejected or give an empty world, never a NaN in a snapshot, and the
// runner counts what it skipped. (Broken files of a recording and time going backwards are the
// source's: test_sources_badinput.cpp.)
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <thread>

#include "overstep/perception/pipeline.hpp"
#include "percep_fixture.hpp"

namespace overstep::perception {
namespace {

using test::RenderedScene;
using test::sceneYaml;

bool finite(const WorldSnapshot& s) {
  for (const auto& o : s.obstacles)
    for (const auto& part : o.parts) {
      if (!std::isfinite(part.radius)) return false;
      for (const auto& p : part.p)
        if (!p.allFinite()) return false;
    }
  for (const auto& f : s.surfaces) {
    if (!f.normal.allFinite() || !std::isfinite(f.offset)) return false;
    for (const auto& v : f.polygon)
      if (!v.allFinite()) return false;
  }
  return true;
}

TEST(CorruptFrames, RejectedOrEmptyNeverNaNAndCounted) {
  RenderedScene rs(sceneYaml("  - {type: box, name: b, centre: [1.6, 0.1], size: [0.3, 0.4, 0.2]}\n"));
  PipelineParams params;
  params.fusion.threaded = false;
  Pipeline pl(params);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<RgbdFrame> bad;
  RgbdFrame f = rs.frame(0, 0, 0);
  std::fill(f.depth.begin(), f.depth.end(), std::uint16_t{0});  // no depth at all
  bad.push_back(f);
  f = rs.frame(1, 0, 0);
  f.world_T_camera.translation().x() = nan;  // a pose with NaN
  bad.push_back(f);
  f = rs.frame(2, 0, 0);
  f.world_T_camera.linear()(0, 0) = nan;
  bad.push_back(f);
  f = rs.frame(3, 0, 0);
  f.intrinsics.fx = nan;  // intrinsics with NaN
  bad.push_back(f);
  f = rs.frame(4, 0, 0);
  f.intrinsics.fy = 0.0;
  bad.push_back(f);
  f = rs.frame(5, 0, 0);
  f.depth.resize(f.depth.size() / 2);  // wrong size
  bad.push_back(f);
  f = rs.frame(6, 0, 0);
  std::fill(f.depth.begin(), f.depth.end(), std::uint16_t{65535});  // everything at 13 m
  bad.push_back(f);
  for (std::size_t i = 0; i < bad.size(); ++i) {
    WorldSnapshot snap;
    const FrameStatus st = pl.process(bad[i], snap);
    if (st == FrameStatus::Ok) {
      EXPECT_TRUE(finite(snap)) << "frame " << i;
      EXPECT_TRUE(snap.obstacles.empty()) << "frame " << i << ": " << snap.obstacles.size() << " obstacles";
    }
  }
  // The pipeline still works afterwards.
  WorldSnapshot snap;
  for (std::uint64_t i = 10; i < 14; ++i) ASSERT_EQ(pl.process(rs.frame(i, 0, 0), snap), FrameStatus::Ok);
  EXPECT_TRUE(finite(snap));

  // Through the runner: what is skipped is counted.
  Pipeline pl2(params);
  SnapshotChannel ch;
  PerceptionRunner runner(pl2, ch);
  runner.start();
  for (const RgbdFrame& b : bad) {
    const auto before = runner.processed() + runner.skipped();
    RgbdFrame copy = b;  // push() takes the frame (swaps it in)
    runner.input().push(copy);
    for (int k = 0; k < 1000 && runner.processed() + runner.skipped() == before; ++k)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  runner.stop();
  EXPECT_EQ(runner.processed() + runner.skipped(), bad.size());
  EXPECT_GE(runner.skipped(), 1u);  // the wrong size at least
  EXPECT_EQ(ch.published(), runner.processed());
  if (auto s = ch.latest()) {
    EXPECT_TRUE(finite(*s));
  }
}

}  // namespace
}  // namespace overstep::perception
