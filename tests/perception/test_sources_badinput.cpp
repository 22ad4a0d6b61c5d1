// Bad input never stops the stream: each broken frame of a recording is skipped with a counted
// reason and the frames after it are still delivered.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "overstep/perception/openni2.hpp"
#include "overstep/perception/png.hpp"
#include "overstep/perception/source.hpp"
#include "overstep/sim/accuracy.hpp"
#include "overstep/perception/tum.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"

namespace om = overstep::model;
namespace os = overstep::sim;
namespace op = overstep::perception;
namespace fs = std::filesystem;
using op::SkipReason;

namespace {

struct Recording {
  fs::path dir;
  std::vector<std::string> depth_files, rgb_files;
  std::vector<double> stamps;
};

/// Renders n small frames (160×120) of the box scene into a fresh TUM folder.
Recording makeRecording(const std::string& name, std::size_t n) {
  Recording r;
  r.dir = fs::temp_directory_path() / ("overstep_bad_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(r.dir);
  const os::Scene scene = os::parseScene(R"(
name: box
objects:
  - {type: box, name: box, centre: [2.0, 0.0], size: [0.4, 0.4, 0.3]}
)", "box.yaml");
  op::CameraIntrinsics k;
  k.width = 160;
  k.height = 120;
  k.fx = k.fy = 142.6;
  k.cx = 79.5;
  k.cy = 59.5;
  op::CameraTrajectory tr;
  for (std::size_t i = 0; i < n; ++i)
    tr.push_back({1.0 + 0.1 * static_cast<double>(i), os::cameraPose(0.05 * static_cast<double>(i), 0, 1.5, 0, 0.6)});
  os::RenderSource src(scene, tr, k, os::DepthNoise{}, 1);
  src.open();
  op::TumWriter w(r.dir, k);
  op::RgbdFrame f;
  while (src.next(f) == op::SourceStatus::Ok) w.write(f);
  w.close();
  for (const auto& e : op::parseTumIndex([&] {
         std::ifstream in(r.dir / "depth.txt");
         return std::string(std::istreambuf_iterator<char>(in), {});
       }())) {
    r.depth_files.push_back(e.file);
    r.stamps.push_back(e.stamp);
  }
  for (const auto& e : op::parseTumIndex([&] {
         std::ifstream in(r.dir / "rgb.txt");
         return std::string(std::istreambuf_iterator<char>(in), {});
       }()))
    r.rgb_files.push_back(e.file);
  return r;
}

void truncateFile(const fs::path& p, double keep) {
  const auto size = fs::file_size(p);
  fs::resize_file(p, static_cast<std::uintmax_t>(static_cast<double>(size) * keep));
}

void writeText(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

std::string readText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// Reads everything; returns the sequence of delivered stamps (ns).
std::vector<std::int64_t> drain(op::FrameSource& s) {
  std::vector<std::int64_t> out;
  op::RgbdFrame f;
  for (int guard = 0; guard < 1000; ++guard) {
    const auto st = s.next(f);
    if (st != op::SourceStatus::Ok) break;
    out.push_back(f.stamp_ns);
  }
  return out;
}

std::int64_t ns(double t) { return std::llround(t * 1e6) * 1000; }

}  // namespace

TEST(BadInput, EveryBrokenFrameIsSkippedWithItsReasonAndTheStreamContinues) {
  Recording r = makeRecording("mixed", 12);
  ASSERT_EQ(r.depth_files.size(), 12u);
  // 1: truncated depth PNG; 2: garbage bytes; 3: 8-bit depth; 4: missing depth file;
  // 5: 16-bit 3-channel depth; 6: wrong size; 7: corrupt colour PNG; 8: NaN pose.
  truncateFile(r.dir / r.depth_files[1], 0.4);
  writeText(r.dir / r.depth_files[2], "this is not a PNG file at all");
  const std::vector<std::uint8_t> gray8(160 * 120, 100);
  const std::vector<std::uint16_t> rgb16(160 * 120 * 3, 1000), small16(80 * 60, 5000);
  op::writePng(r.dir / r.depth_files[3], 160, 120, 1, 8, gray8.data());
  fs::remove(r.dir / r.depth_files[4]);
  op::writePng(r.dir / r.depth_files[5], 160, 120, 3, 16, rgb16.data());
  op::writePng(r.dir / r.depth_files[6], 80, 60, 1, 16, small16.data());
  truncateFile(r.dir / r.rgb_files[7], 0.3);
  {
    // Replace frame 8's ground-truth line with NaNs.
    std::string gt = readText(r.dir / "groundtruth.txt"), out;
    std::istringstream in(gt);
    std::string line;
    int k = 0;
    while (std::getline(in, line)) {
      if (!line.empty() && line[0] != '#') {
        if (k == 8) line = line.substr(0, line.find(' ')) + " nan nan nan 0 0 0 1";
        ++k;
      }
      out += line + "\n";
    }
    writeText(r.dir / "groundtruth.txt", out);
  }
  op::TumSource s(r.dir);
  s.open();
  const auto got = drain(s);
  const std::vector<std::int64_t> expected{ns(r.stamps[0]), ns(r.stamps[9]), ns(r.stamps[10]), ns(r.stamps[11])};
  EXPECT_EQ(got, expected);
  const auto& st = s.stats();
  EXPECT_EQ(st.delivered, 4u);
  EXPECT_EQ(st.skippedFor(SkipReason::CorruptImage), 3u);  // truncated, garbage, corrupt colour
  EXPECT_EQ(st.skippedFor(SkipReason::WrongFormat), 2u);   // 8-bit, 3-channel
  EXPECT_EQ(st.skippedFor(SkipReason::MissingFile), 1u);
  EXPECT_EQ(st.skippedFor(SkipReason::SizeMismatch), 1u);
  EXPECT_EQ(st.skippedFor(SkipReason::InvalidPose), 1u);
  EXPECT_EQ(st.skippedTotal(), 8u);
  EXPECT_FALSE(st.last_skip.empty());
  fs::remove_all(r.dir);
}

TEST(BadInput, NonMonotonicTimestampsAndMalformedIndexLines) {
  Recording r = makeRecording("order", 6);
  std::string idx = "# depth maps\n";
  auto line = [&](std::size_t i) {
    char b[64];
    std::snprintf(b, sizeof b, "%.6f ", r.stamps[i]);
    return std::string(b) + r.depth_files[i] + "\n";
  };
  // Order: 0, 1, 3, 2 (goes back), 3 (repeat), garbage, 4, 5.
  idx += line(0) + line(1) + line(3) + line(2) + line(3) + "not a line\n" + line(4) + line(5);
  writeText(r.dir / "depth.txt", idx);
  op::TumSource s(r.dir);
  s.open();
  EXPECT_EQ(s.stats().skippedFor(SkipReason::MalformedIndexLine), 1u);
  const auto got = drain(s);
  const std::vector<std::int64_t> expected{ns(r.stamps[0]), ns(r.stamps[1]), ns(r.stamps[3]), ns(r.stamps[4]), ns(r.stamps[5])};
  EXPECT_EQ(got, expected);
  EXPECT_EQ(s.stats().skippedFor(SkipReason::NonMonotonicTimestamp), 2u);
  fs::remove_all(r.dir);
}

TEST(BadInput, FramesWithoutPoseAndWithoutColour) {
  Recording r = makeRecording("nopose", 5);
  // Ground truth only covers the first three frames; the colour of frame 1 is not listed.
  std::string gt = readText(r.dir / "groundtruth.txt"), out;
  std::istringstream in(gt);
  std::string l;
  int k = 0;
  while (std::getline(in, l)) {
    if (!l.empty() && l[0] != '#' && k++ >= 3) continue;
    out += l + "\n";
  }
  writeText(r.dir / "groundtruth.txt", out);
  std::string rgb = readText(r.dir / "rgb.txt");
  const auto pos = rgb.find(r.rgb_files[1]);
  ASSERT_NE(pos, std::string::npos);
  const auto start = rgb.rfind('\n', pos) + 1;
  rgb.erase(start, rgb.find('\n', pos) + 1 - start);
  writeText(r.dir / "rgb.txt", rgb);
  {
    op::TumSource s(r.dir);
    s.open();
    EXPECT_EQ(drain(s).size(), 3u);
    EXPECT_EQ(s.stats().skippedFor(SkipReason::NoPose), 2u);
    EXPECT_EQ(s.stats().missing_rgb, 1u);  // delivered depth-only, counted
  }
  {
    op::TumOptions opt;
    opt.require_pose = false;
    op::TumSource s(r.dir, opt);
    s.open();
    op::RgbdFrame f;
    std::size_t n = 0, without = 0;
    while (s.next(f) == op::SourceStatus::Ok) {
      ++n;
      without += f.has_pose ? 0 : 1;
    }
    EXPECT_EQ(n, 5u);
    EXPECT_EQ(without, 2u);
  }
  fs::remove_all(r.dir);
}

TEST(BadInput, EveryFrameBrokenEndsTheStreamCleanly) {
  Recording r = makeRecording("allbad", 4);
  for (const auto& f : r.depth_files) writeText(r.dir / f, "");
  op::TumSource s(r.dir);
  s.open();
  op::RgbdFrame f;
  EXPECT_EQ(s.next(f), op::SourceStatus::EndOfStream);
  EXPECT_EQ(s.stats().skippedFor(SkipReason::CorruptImage), 4u);
  fs::remove_all(r.dir);
}

TEST(BadInput, RenderSourceSkipsNonFinitePoses) {
  const os::Scene scene = os::parseScene("name: empty\n", "e.yaml");
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = std::nan("");
  os::RenderSource s(scene, {{0.0, os::cameraPose(0, 0, 1, 0, 0.5)}, {0.1, bad}, {0.2, os::cameraPose(0, 0, 1, 0, 0.5)}});
  s.open();
  EXPECT_EQ(drain(s).size(), 2u);
  EXPECT_EQ(s.stats().skippedFor(SkipReason::InvalidPose), 1u);
}

#ifdef OVERSTEP_HAVE_OPENNI2
TEST(OpenNI2, MissingRecordingIsAClearOpenError) {
  EXPECT_TRUE(op::haveOpenNI2());
  op::OpenNI2Source s("/nonexistent/file.oni");
  try {
    s.open();
    FAIL() << "opened a missing file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/file.oni"), std::string::npos) << e.what();
  }
  op::RgbdFrame f;
  EXPECT_EQ(s.next(f), op::SourceStatus::Error);
  auto viaFactory = op::makeSource("oni:/nonexistent/other.oni");
  EXPECT_THROW(viaFactory->open(), std::runtime_error);
}
#endif

// ---- published TUM folders as they are (issue #17) --------------------------------------------

namespace {
// Removes the ground-truth samples whose index (in time order) is in [from, to).
void dropPoses(const fs::path& dir, int from, int to) {
  std::string gt = readText(dir / "groundtruth.txt"), out;
  std::istringstream in(gt);
  std::string l;
  int k = 0;
  while (std::getline(in, l)) {
    if (!l.empty() && l[0] != '#') {
      const int i = k++;
      if (i >= from && i < to) continue;
    }
    out += l + "\n";
  }
  writeText(dir / "groundtruth.txt", out);
}
}  // namespace

TEST(BadInput, AGapInTheGroundTruthIsNotInterpolatedAcross) {
  Recording r = makeRecording("gap", 8);  // frames 0.1 s apart, one pose each
  dropPoses(r.dir, 2, 6);                 // 0.5 s without motion capture
  {
    op::TumSource s(r.dir);  // default limit 0.25 s
    s.open();
    EXPECT_EQ(drain(s).size(), 4u);
    EXPECT_EQ(s.poseGapSkips(), 4u);
    EXPECT_EQ(s.stats().skippedFor(SkipReason::NoPose), 4u);
  }
  {
    op::TumOptions o;
    o.max_interpolation_gap = 1.0;  // configurable: a 0.5 s gap is then accepted
    op::TumSource s(r.dir, o);
    s.open();
    EXPECT_EQ(drain(s).size(), 8u);
    EXPECT_EQ(s.poseGapSkips(), 0u);
  }
  fs::remove_all(r.dir);
}

TEST(BadInput, AMissingGroundTruthIsAnErrorUnlessPosesAreNotNeeded) {
  Recording r = makeRecording("nogt", 3);
  fs::remove(r.dir / "groundtruth.txt");
  op::TumSource s(r.dir);
  try {
    s.open();
    ADD_FAILURE() << "opened a folder without groundtruth.txt";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("groundtruth.txt: not found"), std::string::npos) << e.what();
  }
  op::TumOptions o;
  o.require_groundtruth = false;
  op::TumSource t(r.dir, o);
  t.open();
  ASSERT_FALSE(t.warnings().empty());
  EXPECT_NE(t.warnings()[0].find("without a camera pose"), std::string::npos);
  op::RgbdFrame f;
  std::size_t n = 0;
  while (t.next(f) == op::SourceStatus::Ok) {
    ++n;
    EXPECT_FALSE(f.has_pose);
  }
  EXPECT_EQ(n, 3u);
  fs::remove_all(r.dir);
}

TEST(TumIntrinsics, CameraYamlPresetsFolderNameAndALoudDefault) {
  Recording r = makeRecording("intr", 1);
  {
    op::TumSource s(r.dir);
    s.open();
    EXPECT_EQ(s.intrinsicsOrigin(), "camera.yaml");
    EXPECT_DOUBLE_EQ(s.intrinsics().fx, 142.6);
    EXPECT_TRUE(s.warnings().empty());
  }
  fs::remove(r.dir / "camera.yaml");
  {
    op::TumSource s(r.dir);  // the folder's name names no camera
    s.open();
    EXPECT_DOUBLE_EQ(s.intrinsics().fx, 525.0);
    EXPECT_DOUBLE_EQ(s.intrinsics().cy, 239.5);
    ASSERT_EQ(s.warnings().size(), 1u);
    EXPECT_NE(s.warnings()[0].find("no camera.yaml"), std::string::npos) << s.warnings()[0];
  }
  {
    op::TumOptions o;
    o.camera = "fr1";
    op::TumSource s(r.dir, o);
    s.open();
    EXPECT_DOUBLE_EQ(s.intrinsics().fx, 517.3);
    EXPECT_EQ(s.intrinsicsOrigin(), "preset fr1 (option)");
  }
  const fs::path named = r.dir.parent_path() / ("rgbd_dataset_freiburg2_overstep_" + std::to_string(::getpid()));
  fs::remove_all(named);
  fs::rename(r.dir, named);
  {
    op::TumSource s(named);
    s.open();
    EXPECT_DOUBLE_EQ(s.intrinsics().fx, 520.9);
    EXPECT_DOUBLE_EQ(s.intrinsics().cx, 325.1);
    EXPECT_EQ(s.intrinsicsOrigin(), "preset fr2 (folder name)");
    EXPECT_TRUE(s.warnings().empty());
  }
  EXPECT_DOUBLE_EQ(op::tumCameraPreset("fr3").fy, 539.2);
  EXPECT_THROW(op::tumCameraPreset("kinect"), std::invalid_argument);
  EXPECT_EQ(op::tumCameraFromFolderName("rgbd_dataset_freiburg3_long_office_household"), "fr3");
  EXPECT_EQ(op::tumCameraFromFolderName("cluttered_course"), "");
  fs::remove_all(named);
}

TEST(Sources, SpecsAreClassifiedBeforeAnyLookup) {
  using op::SourceKind;
  EXPECT_EQ(op::parseSourceSpec("openni2").kind, SourceKind::OpenNI2Device);
  EXPECT_EQ(op::parseSourceSpec("openni2").target, "");
  EXPECT_EQ(op::parseSourceSpec("openni2:1d27/0601@2/3").kind, SourceKind::OpenNI2Device);
  EXPECT_EQ(op::parseSourceSpec("openni2:1d27/0601@2/3").target, "1d27/0601@2/3");
  EXPECT_EQ(op::parseSourceSpec("take.oni").kind, SourceKind::OniFile);
  EXPECT_EQ(op::parseSourceSpec("oni:take.oni").target, "take.oni");
  EXPECT_EQ(op::parseSourceSpec("openni2:take.oni").kind, SourceKind::OniFile);
  EXPECT_EQ(op::parseSourceSpec("tum:rec").kind, SourceKind::Tum);
  EXPECT_EQ(op::parseSourceSpec("recordings/cluttered_course").kind, SourceKind::Tum);
  EXPECT_EQ(op::parseSourceSpec("openni2:X").toString(), "openni2:X");
  EXPECT_EQ(op::parseSourceSpec("rec").toString(), "tum:rec");
}

// With no camera attached, selecting the live camera fails and says so (OpenNI2 builds).
TEST(Sources, Openni2WithoutADeviceSaysSo) {
  if (!op::haveOpenNI2()) GTEST_SKIP() << "built without OpenNI2";
  auto s = op::makeSource("openni2");
  try {
    s->open();
    GTEST_SKIP() << "a camera is attached to this machine";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_TRUE(m.find("no OpenNI2 device attached") != std::string::npos ||
                m.find("OpenNI2 initialisation failed") != std::string::npos)
        << m;
    EXPECT_EQ(m.find("recording folder"), std::string::npos) << m;
  }
}

TEST(Accuracy, NothingMeasuredIsNotAHundredPercent) {
  os::AccuracyReport empty;
  const std::string s = empty.summary("accuracy");
  EXPECT_NE(s.find("detected 0/0 (n/a)"), std::string::npos) << s;
  EXPECT_EQ(s.find("100.0 %"), std::string::npos) << s;
}
