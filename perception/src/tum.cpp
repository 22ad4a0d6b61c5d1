// TUM RGB-D recordings: index parsers, reader and writer.
#include "overstep/perception/tum.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace overstep::perception {
namespace {

std::string readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(p.string() + ": cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::int64_t toNs(double seconds) { return std::llround(seconds * 1e6) * 1000; }

}  // namespace

CameraIntrinsics loadIntrinsics(const std::filesystem::path& file) {
  YAML::Node n;
  try {
    n = YAML::LoadFile(file.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(file.string() + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (!n.IsMap()) throw std::runtime_error(file.string() + ": expected a map of intrinsics");
  CameraIntrinsics k;
  auto get = [&](const char* key) {
    if (!n[key]) throw std::runtime_error(file.string() + ": missing key '" + key + "'");
    try {
      return n[key].as<double>();
    } catch (const YAML::Exception&) {
      throw std::runtime_error(file.string() + ":" + std::to_string(n[key].Mark().line + 1) + ": " + key +
                               ": expected a number");
    }
  };
  const double w = get("width"), h = get("height");
  k.fx = get("fx");
  k.fy = get("fy");
  k.cx = get("cx");
  k.cy = get("cy");
  if (!(w >= 1 && w <= 16384 && h >= 1 && h <= 16384) || !(k.fx > 0) || !(k.fy > 0) || !std::isfinite(k.cx) ||
      !std::isfinite(k.cy))
    throw std::runtime_error(file.string() + ": invalid intrinsics");
  k.width = static_cast<int>(w);
  k.height = static_cast<int>(h);
  return k;
}

void saveIntrinsics(const std::filesystem::path& file, const CameraIntrinsics& k) {
  std::ofstream out(file);
  if (!out) throw std::runtime_error(file.string() + ": cannot write");
  char buf[256];
  std::snprintf(buf, sizeof buf, "# pinhole intrinsics of the registered depth/colour images (pixels)\nwidth: %d\nheight: %d\nfx: %.6f\nfy: %.6f\ncx: %.6f\ncy: %.6f\n",
                k.width, k.height, k.fx, k.fy, k.cx, k.cy);
  out << buf;
}

CameraIntrinsics tumCameraPreset(const std::string& name) {
  CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  if (name == "fr1") k.fx = 517.3, k.fy = 516.5, k.cx = 318.6, k.cy = 255.3;
  else if (name == "fr2") k.fx = 520.9, k.fy = 521.0, k.cx = 325.1, k.cy = 249.7;
  else if (name == "fr3") k.fx = 535.4, k.fy = 539.2, k.cx = 320.1, k.cy = 247.6;
  else if (name == "ros") k.fx = 525.0, k.fy = 525.0, k.cx = 319.5, k.cy = 239.5;
  else throw std::invalid_argument("camera preset '" + name + "' is not one of fr1, fr2, fr3, ros");
  return k;
}

std::string tumCameraFromFolderName(const std::string& folder) {
  for (const char* n : {"1", "2", "3"}) {
    if (folder.find(std::string("freiburg") + n) != std::string::npos) return std::string("fr") + n;
  }
  return {};
}

// ---------------------------------------------------------------------------------------------
TumSource::TumSource(std::filesystem::path dir, TumOptions options) : dir_(std::move(dir)), options_(options) {}

std::string TumSource::describe() const { return "tum:" + dir_.string(); }

void TumSource::open() {
  if (opened_) return;
  if (!std::filesystem::is_directory(dir_)) throw std::runtime_error(dir_.string() + ": recording folder not found");
  const auto depth_txt = dir_ / "depth.txt";
  if (!std::filesystem::exists(depth_txt)) throw std::runtime_error(depth_txt.string() + ": not found (not a TUM RGB-D recording?)");
  std::vector<TumParseIssue> issues;
  depth_ = parseTumIndex(readFile(depth_txt), &issues);
  for (const auto& i : issues) skip(SkipReason::MalformedIndexLine, "depth.txt:" + std::to_string(i.line) + ": " + i.message);
  issues.clear();
  if (options_.load_rgb && std::filesystem::exists(dir_ / "rgb.txt")) {
    rgb_ = parseTumIndex(readFile(dir_ / "rgb.txt"), &issues);
    for (const auto& i : issues) skip(SkipReason::MalformedIndexLine, "rgb.txt:" + std::to_string(i.line) + ": " + i.message);
    std::stable_sort(rgb_.begin(), rgb_.end(), [](const TumIndexEntry& a, const TumIndexEntry& b) { return a.stamp < b.stamp; });
  }
  issues.clear();
  warnings_.clear();
  if (std::filesystem::exists(dir_ / "groundtruth.txt")) {
    poses_ = parseTumTrajectory(readFile(dir_ / "groundtruth.txt"), &issues);
    for (const auto& i : issues)
      skip(SkipReason::MalformedIndexLine, "groundtruth.txt:" + std::to_string(i.line) + ": " + i.message);
    if (poses_.empty())
      warnings_.push_back((dir_ / "groundtruth.txt").string() + ": no pose in the file: frames come without a camera pose");
  } else if (options_.require_groundtruth) {
    throw std::runtime_error((dir_ / "groundtruth.txt").string() +
                             ": not found; the frames need camera poses (use a recording with ground truth, or "
                             "read it without poses: overstep perceive --no-poses)");
  } else {
    warnings_.push_back(dir_.string() + ": no groundtruth.txt: frames are delivered without a camera pose");
  }
  // Intrinsics: an explicit preset, camera.yaml, the folder's name, else the ROS default (loudly).
  const std::string folder = std::filesystem::absolute(dir_).lexically_normal().filename().string().empty()
                                 ? std::filesystem::absolute(dir_).lexically_normal().parent_path().filename().string()
                                 : std::filesystem::absolute(dir_).lexically_normal().filename().string();
  if (!options_.camera.empty()) {
    intrinsics_ = tumCameraPreset(options_.camera);
    intrinsics_origin_ = "preset " + options_.camera + " (option)";
  } else if (std::filesystem::exists(dir_ / "camera.yaml")) {
    intrinsics_ = loadIntrinsics(dir_ / "camera.yaml");
    intrinsics_origin_ = "camera.yaml";
  } else if (const std::string preset = tumCameraFromFolderName(folder); !preset.empty()) {
    intrinsics_ = tumCameraPreset(preset);
    intrinsics_origin_ = "preset " + preset + " (folder name)";
  } else {
    intrinsics_ = tumCameraPreset("ros");
    intrinsics_origin_ = "ROS default (no camera.yaml, folder name names no camera)";
    warnings_.push_back(dir_.string() +
                        ": no camera.yaml and the folder name names no TUM camera (freiburg1/2/3): using the ROS "
                        "default intrinsics fx = fy = 525, cx = 319.5, cy = 239.5; name the camera (fr1, fr2, fr3, "
                        "ros) or write camera.yaml");
  }
  opened_ = true;
  cursor_ = 0;
}

void TumSource::rewind() {
  cursor_ = 0;
  last_stamp_ = -1e300;
}

SourceStatus TumSource::next(RgbdFrame& frame) {
  if (!opened_) {
    stats_.last_error = "not opened";
    return SourceStatus::Error;
  }
  while (cursor_ < depth_.size()) {
    const TumIndexEntry& e = depth_[cursor_++];
    const std::string where = "depth.txt:" + std::to_string(e.line) + " (" + e.file + ")";
    if (!(e.stamp > last_stamp_)) {
      skip(SkipReason::NonMonotonicTimestamp, where + ": timestamp " + std::to_string(e.stamp) + " not after " + std::to_string(last_stamp_));
      continue;
    }
    // Pose first: it is cheaper than decoding images.
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    bool has_pose = false;
    if (!poses_.empty()) {
      bool invalid = false;
      bool gap = false;
      has_pose = interpolatePose(poses_, e.stamp, options_.max_pose_gap, pose, &invalid, options_.max_interpolation_gap, &gap);
      if (gap) {
        ++pose_gap_skips_;
        skip(SkipReason::NoPose, where + ": t=" + std::to_string(e.stamp) + " lies in a ground-truth gap longer than " +
                                     std::to_string(options_.max_interpolation_gap) + " s (not interpolated)");
        continue;
      }
      if (invalid) {
        skip(SkipReason::InvalidPose, where + ": pose at t=" + std::to_string(e.stamp) + " is NaN or not a rotation");
        continue;
      }
      if (!has_pose && options_.require_pose) {
        skip(SkipReason::NoPose, where + ": no ground-truth pose near t=" + std::to_string(e.stamp));
        continue;
      }
    }
    const auto depth_path = dir_ / e.file;
    if (!std::filesystem::is_regular_file(depth_path)) {
      skip(SkipReason::MissingFile, where + ": file not found");
      continue;
    }
    PngImage& d = depth_image_;
    std::string why;
    if (!readPng(depth_path, d, &why)) {
      skip(SkipReason::CorruptImage, where + ": not a decodable image (" + why + ")");
      continue;
    }
    if (d.bit_depth != 16 || d.channels != 1) {
      skip(SkipReason::WrongFormat, where + ": depth must be 16-bit single-channel, got " + std::to_string(d.bit_depth) +
                                        "-bit with " + std::to_string(d.channels) + " channel(s)");
      continue;
    }
    if (d.width != intrinsics_.width || d.height != intrinsics_.height) {
      skip(SkipReason::SizeMismatch, where + ": " + std::to_string(d.width) + "x" + std::to_string(d.height) + ", expected " +
                                         std::to_string(intrinsics_.width) + "x" + std::to_string(intrinsics_.height));
      continue;
    }
    // Colour: nearest in time within tolerance.
    bool rgb_ok = false;
    PngImage& c = rgb_image_;
    if (options_.load_rgb && !rgb_.empty()) {
      auto it = std::lower_bound(rgb_.begin(), rgb_.end(), e.stamp, [](const TumIndexEntry& a, double x) { return a.stamp < x; });
      const TumIndexEntry* best = nullptr;
      if (it != rgb_.end()) best = &*it;
      if (it != rgb_.begin() && (!best || e.stamp - (it - 1)->stamp < best->stamp - e.stamp)) best = &*(it - 1);
      if (best && std::abs(best->stamp - e.stamp) <= options_.max_pair_dt) {
        const std::string rwhere = "rgb.txt:" + std::to_string(best->line) + " (" + best->file + ")";
        const auto rgb_path = dir_ / best->file;
        if (!std::filesystem::is_regular_file(rgb_path)) {
          skip(SkipReason::MissingFile, rwhere + ": file not found");
          continue;
        }
        if (!readPng(rgb_path, c, &why)) {
          skip(SkipReason::CorruptImage, rwhere + ": not a decodable image (" + why + ")");
          continue;
        }
        if (c.bit_depth != 8) {
          skip(SkipReason::WrongFormat, rwhere + ": colour must be 8-bit gray/RGB/RGBA, got " + std::to_string(c.bit_depth) +
                                            "-bit with " + std::to_string(c.channels) + " channel(s)");
          continue;
        }
        if (c.width != d.width || c.height != d.height) {
          skip(SkipReason::SizeMismatch, rwhere + ": colour " + std::to_string(c.width) + "x" + std::to_string(c.height) +
                                             " differs from depth " + std::to_string(d.width) + "x" + std::to_string(d.height));
          continue;
        }
        rgb_ok = true;
      }
    }
    // Deliver.
    frame.stamp_ns = toNs(e.stamp);
    frame.sequence = sequence_++;
    frame.intrinsics = intrinsics_;
    const std::size_t n = static_cast<std::size_t>(d.width) * static_cast<std::size_t>(d.height);
    frame.depth.assign(d.data16.begin(), d.data16.end());
    if (rgb_ok) {
      // Gray (+ alpha), RGB or RGBA samples to RGB.
      frame.rgb.resize(n * 3);
      const std::size_t ch = static_cast<std::size_t>(c.channels);
      const bool gray = ch < 3;
      for (std::size_t i = 0; i < n; ++i)
        for (std::size_t k = 0; k < 3; ++k) frame.rgb[3 * i + k] = c.data8[ch * i + (gray ? 0 : k)];
    } else {
      frame.rgb.clear();
      if (options_.load_rgb) ++stats_.missing_rgb;
    }
    frame.world_T_camera = pose;
    frame.has_pose = has_pose;
    last_stamp_ = e.stamp;
    ++stats_.delivered;
    return SourceStatus::Ok;
  }
  return SourceStatus::EndOfStream;
}

// ---------------------------------------------------------------------------------------------
struct TumWriter::Impl {
  std::filesystem::path dir;
  CameraIntrinsics k;
  std::ofstream rgb, depth, gt;
};

TumWriter::TumWriter(std::filesystem::path dir, const CameraIntrinsics& k) : impl_(new Impl) {
  impl_->dir = std::move(dir);
  impl_->k = k;
  std::error_code ec;
  std::filesystem::create_directories(impl_->dir / "rgb", ec);
  std::filesystem::create_directories(impl_->dir / "depth", ec);
  if (ec || !std::filesystem::is_directory(impl_->dir / "depth")) {
    const std::string d = impl_->dir.string();
    delete impl_;
    throw std::runtime_error(d + ": cannot create recording folder: " + ec.message());
  }
  impl_->rgb.open(impl_->dir / "rgb.txt");
  impl_->depth.open(impl_->dir / "depth.txt");
  impl_->gt.open(impl_->dir / "groundtruth.txt");
  if (!impl_->rgb || !impl_->depth || !impl_->gt) {
    const std::string d = impl_->dir.string();
    delete impl_;
    throw std::runtime_error(d + ": cannot write index files");
  }
  impl_->rgb << "# color images\n# written by overstep\n# timestamp filename\n";
  impl_->depth << "# depth maps\n# written by overstep (16-bit PNG, 5000 = 1 m, 0 = no data)\n# timestamp filename\n";
  impl_->gt << "# ground truth trajectory (camera optical frame in the world)\n# written by overstep\n# timestamp tx ty tz qx qy qz qw\n";
  saveIntrinsics(impl_->dir / "camera.yaml", k);
}

TumWriter::~TumWriter() {
  if (impl_) {
    try {
      close();
    } catch (...) {
    }
    delete impl_;
  }
}

void TumWriter::close() {
  impl_->rgb.flush();
  impl_->depth.flush();
  impl_->gt.flush();
  if (!impl_->rgb || !impl_->depth || !impl_->gt) throw std::runtime_error(impl_->dir.string() + ": write error");
}

void TumWriter::write(const RgbdFrame& f) {
  const int w = f.intrinsics.width, h = f.intrinsics.height;
  if (f.depth.size() != static_cast<std::size_t>(w) * static_cast<std::size_t>(h))
    throw std::runtime_error("TumWriter: depth size does not match intrinsics");
  char ts[64];
  std::snprintf(ts, sizeof ts, "%.6f", static_cast<double>(f.stamp_ns) * 1e-9);
  const std::string dname = std::string("depth/") + ts + ".png";
  writePng(impl_->dir / dname, w, h, 1, 16, f.depth.data());
  impl_->depth << ts << ' ' << dname << '\n';
  if (!f.rgb.empty()) {
    if (f.rgb.size() != static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3)
      throw std::runtime_error("TumWriter: rgb size does not match intrinsics");
    const std::string rname = std::string("rgb/") + ts + ".png";
    writePng(impl_->dir / rname, w, h, 3, 8, f.rgb.data());
    impl_->rgb << ts << ' ' << rname << '\n';
  }
  if (f.has_pose) {
    const Eigen::Quaterniond q(f.world_T_camera.rotation());
    const Eigen::Vector3d t = f.world_T_camera.translation();
    char line[256];
    std::snprintf(line, sizeof line, "%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", ts, t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
    impl_->gt << line;
  }
  ++frames_;
}

CameraTrajectory loadTumTrajectory(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("trajectory '" + file + "': not a spec (scene, static:…, line:…) and not a readable file");
  std::ostringstream ss;
  ss << in.rdbuf();
  std::vector<TumParseIssue> issues;
  auto samples = parseTumTrajectory(ss.str(), &issues);
  if (!issues.empty())
    throw std::runtime_error(file + ":" + std::to_string(issues.front().line) + ": " + issues.front().message);
  CameraTrajectory out;
  for (const auto& s : samples) {
    if (!s.valid) throw std::runtime_error(file + ":" + std::to_string(s.line) + ": pose is NaN or not a rotation");
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = s.q.toRotationMatrix();
    T.translation() = s.t;
    out.push_back({s.stamp, T});
  }
  if (out.empty()) throw std::runtime_error(file + ": no poses");
  return out;
}

std::size_t writeTumRecording(FrameSource& source, const std::filesystem::path& dir) {
  source.open();
  TumWriter writer(dir, source.intrinsics());
  RgbdFrame f;
  while (source.next(f) == SourceStatus::Ok) writer.write(f);
  writer.close();
  return writer.frames();
}

}  // namespace overstep::perception
