// TUM RGB-D: index parsing, pose interpolation, the write → read round trip.
#include <gtest/gtest.h>

#include <unistd.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>

#include "overstep/perception/png.hpp"
#include "overstep/perception/tum.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace om = overstep::model;
namespace os = overstep::sim;
namespace op = overstep::perception;
namespace fs = std::filesystem;

namespace {
fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("overstep_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
}  // namespace

TEST(TumIndex, ParsesCommentsBlankLinesAndCrlf) {
  std::vector<op::TumParseIssue> issues;
  const auto e = op::parseTumIndex(
      "# color images\n# file: 'x.bag'\n# timestamp filename\n1305031102.175304 rgb/1305031102.175304.png\r\n\n"
      "   \n1305031102.211214 rgb/1305031102.211214.png\n", &issues);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_TRUE(issues.empty());
  EXPECT_DOUBLE_EQ(e[0].stamp, 1305031102.175304);
  EXPECT_EQ(e[0].file, "rgb/1305031102.175304.png");
  EXPECT_EQ(e[0].line, 4);
  EXPECT_EQ(e[1].line, 7);
}

TEST(TumIndex, MalformedLinesAreReportedNotFatal) {
  std::vector<op::TumParseIssue> issues;
  const auto e = op::parseTumIndex("1.0 a.png\nbanana b.png\n2.0\n3.0 c.png extra\nnan d.png\n-1 e.png\n4.0 f.png\n", &issues);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_EQ(e[1].file, "f.png");
  ASSERT_EQ(issues.size(), 5u);
  EXPECT_EQ(issues[0].line, 2);
  EXPECT_NE(issues[0].message.find("bad timestamp"), std::string::npos);
}

TEST(TumTrajectory, NanAndZeroQuaternionsAreInvalidSamples) {
  std::vector<op::TumParseIssue> issues;
  const auto s = op::parseTumTrajectory(
      "# t tx ty tz qx qy qz qw\n2.0 1 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n3.0 nan 0 0 0 0 0 1\n4.0 0 0 0 0 0 0 0\n"
      "5.0 0 0 0 0 0 0 2\n1 2 3\n", &issues);
  ASSERT_EQ(s.size(), 5u);
  EXPECT_EQ(issues.size(), 1u);
  EXPECT_DOUBLE_EQ(s[0].stamp, 1.0);  // sorted by time
  EXPECT_TRUE(s[0].valid);
  EXPECT_TRUE(s[1].valid);
  EXPECT_FALSE(s[2].valid);
  EXPECT_FALSE(s[3].valid);
  EXPECT_FALSE(s[4].valid);  // norm 2: not a unit quaternion
  Eigen::Isometry3d T;
  bool invalid = false;
  ASSERT_TRUE(op::interpolatePose(s, 1.5, 0.05, T, &invalid));
  EXPECT_NEAR(T.translation().x(), 0.5, 1e-12);
  EXPECT_FALSE(op::interpolatePose(s, 2.5, 0.05, T, &invalid));
  EXPECT_TRUE(invalid);
  EXPECT_FALSE(op::interpolatePose(s, 0.9, 0.05, T, &invalid));  // too far before the first sample
  EXPECT_FALSE(invalid);
  EXPECT_TRUE(op::interpolatePose(s, 0.97, 0.05, T, &invalid));  // clamped within max_gap
}

TEST(TumTrajectory, SlerpBetweenSamples) {
  const auto s = op::parseTumTrajectory("0 0 0 0 0 0 0 1\n1 2 0 0 0 0 0.7071067811865476 0.7071067811865476\n");
  Eigen::Isometry3d T;
  ASSERT_TRUE(op::interpolatePose(s, 0.5, 0.0, T));
  EXPECT_NEAR(T.translation().x(), 1.0, 1e-12);
  const Eigen::AngleAxisd aa(T.rotation());
  EXPECT_NEAR(aa.angle(), 3.14159265358979323846 / 4, 1e-9);
}

// The recordings' PNG images: 16-bit depth (the full range, byte order included) and 8-bit
// colour come back sample for sample; what is not a whole PNG is refused with a reason; what
// cannot be written is an error naming the file.
TEST(Png, RoundTripOfDepthAndColourAndClearErrors) {
  const fs::path dir = tempDir("png");
  const int w = 7, h = 5;  // odd sizes: no row padding hides an off-by-one
  std::vector<std::uint16_t> depth(w * h);
  std::vector<std::uint8_t> rgb(w * h * 3);
  for (std::size_t i = 0; i < depth.size(); ++i) depth[i] = static_cast<std::uint16_t>(i * 1543u + 258u);  // 0x0102, ...
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<std::uint8_t>(i * 37u);
  depth.back() = 65535;
  op::writePng(dir / "d.png", w, h, 1, 16, depth.data());
  op::writePng(dir / "c.png", w, h, 3, 8, rgb.data());
  op::PngImage d, c;
  std::string why;
  ASSERT_TRUE(op::readPng(dir / "d.png", d, &why)) << why;
  EXPECT_EQ(d.width, w);
  EXPECT_EQ(d.height, h);
  EXPECT_EQ(d.channels, 1);
  EXPECT_EQ(d.bit_depth, 16);
  EXPECT_EQ(d.data16, depth);
  EXPECT_TRUE(d.data8.empty());
  {  // PNG (and so TUM) stores 16-bit samples big-endian: a 1x1 image of 0x0102 holds, after the
     // row's filter byte (any filter leaves the first pixel of the first row as it is), 01 02.
    const std::uint16_t one = 0x0102;
    op::writePng(dir / "one.png", 1, 1, 1, 16, &one);
    std::ifstream in(dir / "one.png", std::ios::binary);
    const std::string bytes(std::istreambuf_iterator<char>(in), {});
    const std::size_t at = bytes.find("IDAT");
    ASSERT_NE(at, std::string::npos);
    const auto* len = reinterpret_cast<const unsigned char*>(bytes.data() + at - 4);
    const uLong n = (uLong{len[0]} << 24) | (uLong{len[1]} << 16) | (uLong{len[2]} << 8) | uLong{len[3]};
    unsigned char raw[8];
    uLongf raw_size = sizeof raw;
    ASSERT_EQ(uncompress(raw, &raw_size, reinterpret_cast<const Bytef*>(bytes.data() + at + 4), n), Z_OK);
    ASSERT_EQ(raw_size, 3u);
    EXPECT_EQ(raw[1], 0x01);
    EXPECT_EQ(raw[2], 0x02);
  }
  ASSERT_TRUE(op::readPng(dir / "c.png", c, &why)) << why;
  EXPECT_EQ(c.channels, 3);
  EXPECT_EQ(c.bit_depth, 8);
  EXPECT_EQ(c.data8, rgb);
  // Truncated, not a PNG, missing: refused with the reason, the image left empty.
  fs::copy_file(dir / "d.png", dir / "t.png");
  fs::resize_file(dir / "t.png", fs::file_size(dir / "t.png") / 2);
  op::PngImage t;
  EXPECT_FALSE(op::readPng(dir / "t.png", t, &why));
  EXPECT_FALSE(why.empty());
  EXPECT_EQ(t.width, 0);
  std::ofstream(dir / "x.png") << "this is not a PNG file at all";
  EXPECT_FALSE(op::readPng(dir / "x.png", t, &why));
  EXPECT_EQ(why, "not a PNG file");
  EXPECT_FALSE(op::readPng(dir / "missing.png", t, &why));
  EXPECT_EQ(why, "cannot open");
  // Bad arguments and an unwritable place name the file.
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { op::writePng(dir / "b.png", w, h, 5, 8, rgb.data()); }).find("b.png: 5 channels"),
            std::string::npos);
  EXPECT_NE(message([&] { op::writePng(dir / "b.png", w, h, 1, 12, depth.data()); }).find("b.png"), std::string::npos);
  EXPECT_NE(message([&] { op::writePng(dir / "b.png", 0, h, 1, 16, depth.data()); }).find("b.png: image size 0x5"),
            std::string::npos);
  EXPECT_NE(message([&] { op::writePng(dir / "no" / "such" / "dir.png", w, h, 1, 16, depth.data()); })
                .find("dir.png: cannot write"),
            std::string::npos);
  fs::remove_all(dir);
}

TEST(Tum, WriteReadRoundTripPreservesFramesAndPoses) {
  const os::Scene scene = os::loadScene(fs::path(OVERSTEP_SOURCE_DIR) / "config/scenes/platform.yaml");
  auto tr = os::resampleTrajectory(os::makeTrajectory("scene", scene), 5);
  os::RenderSource src(scene, tr, op::CameraIntrinsics::xtion(), os::DepthNoise{}, 3);
  src.open();
  const fs::path dir = tempDir("roundtrip");
  std::vector<op::RgbdFrame> written;
  {
    op::TumWriter w(dir, src.intrinsics());
    op::RgbdFrame f;
    while (src.next(f) == op::SourceStatus::Ok) {
      w.write(f);
      written.push_back(f);
    }
    EXPECT_EQ(w.frames(), 5u);
  }
  ASSERT_EQ(written.size(), 5u);
  for (const char* p : {"rgb.txt", "depth.txt", "groundtruth.txt", "camera.yaml"}) EXPECT_TRUE(fs::exists(dir / p)) << p;
  op::TumSource in(dir);
  in.open();
  EXPECT_EQ(in.size(), 5);
  EXPECT_TRUE(in.hasGroundTruth());
  const auto k = in.intrinsics();
  EXPECT_EQ(k.width, 640);
  EXPECT_NEAR(k.fx, src.intrinsics().fx, 1e-6);
  op::RgbdFrame r;
  for (std::size_t i = 0; i < written.size(); ++i) {
    ASSERT_EQ(in.next(r), op::SourceStatus::Ok) << i;
    EXPECT_EQ(r.stamp_ns, written[i].stamp_ns);
    EXPECT_EQ(r.sequence, i);
    EXPECT_EQ(r.depth, written[i].depth);
    EXPECT_EQ(r.rgb, written[i].rgb);
    EXPECT_TRUE(r.has_pose);
    EXPECT_TRUE(r.world_T_camera.matrix().isApprox(written[i].world_T_camera.matrix(), 1e-8));
  }
  EXPECT_EQ(in.next(r), op::SourceStatus::EndOfStream);
  EXPECT_EQ(in.stats().delivered, 5u);
  EXPECT_EQ(in.stats().skippedTotal(), 0u);
  in.rewind();
  EXPECT_EQ(in.next(r), op::SourceStatus::Ok);
  EXPECT_EQ(r.depth, written[0].depth);
  fs::remove_all(dir);
}

TEST(Tum, RenderRecordingWritesGroundTruthScene) {
  const fs::path scene_file = fs::path(OVERSTEP_SOURCE_DIR) / "config/scenes/complex_obstacle.yaml";
  const os::Scene scene = os::loadScene(scene_file);
  const fs::path dir = tempDir("recording");
  os::RecordingOptions opt;
  opt.frames = 3;
  const auto n = op::writeTumRecording(*os::recordingSource(scene, os::makeTrajectory("scene", scene), opt), dir);
  os::copySceneFiles(scene, dir);
  EXPECT_EQ(n, 3u);
  ASSERT_TRUE(fs::exists(dir / "scene.yaml"));
  ASSERT_TRUE(fs::exists(dir / "meshes/complex_obstacle.obj"));
  const os::Scene copy = os::loadScene(dir / "scene.yaml");  // the copy loads with its mesh
  EXPECT_EQ(copy.objects.size(), scene.objects.size());
  op::TumSource in(dir);
  in.open();
  EXPECT_EQ(in.size(), 3);
  fs::remove_all(dir);
}

TEST(Sources, FactoryAndOpenErrors) {
  EXPECT_THROW(op::makeSource("/nonexistent/recording/dir"), std::runtime_error);
  auto s = op::makeSource("tum:/nonexistent/recording/dir");
  ASSERT_NE(s, nullptr);
  EXPECT_THROW(s->open(), std::runtime_error);
  op::RgbdFrame f;
  EXPECT_EQ(s->next(f), op::SourceStatus::Error);
  EXPECT_EQ(s->describe(), "tum:/nonexistent/recording/dir");
  const fs::path dir = tempDir("notum");
  EXPECT_THROW(op::TumSource(dir).open(), std::runtime_error);  // no depth.txt
  fs::remove_all(dir);
}
