// libFuzzer target: the files that describe a robot — <robot>.urdf, robot.yaml, collision.yaml,
// walking.yaml and control.yaml — through the loaders the programs use (model::loadRobot,
// model::CollisionModel::load, planning::loadWalkingConfig, runtime::loadControlFile). The first
// byte of an input picks the file it replaces in a copy of the shipped robot lola;
// the rest is that file's text. Every input either loads or raises std::exception
// (std::runtime_error with the file and key for the project's own readers); a crash, leak, hang or
// any other exception is a finding.
#include <unistd.h>

#include <array>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "overstep/model/collision_model.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/planning/walking_config.hpp"
#include "overstep/runtime/walk_options.hpp"
#include "support/build_paths.hpp"

namespace fs = std::filesystem;

namespace {
const std::array<const char*, 5> kFiles = {"robot.yaml", "URDF", "collision.yaml", "walking.yaml", "control.yaml"};

struct RobotCopy {
  fs::path dir;
  std::string urdf;  // the URDF's file name in dir
  RobotCopy() {
    const fs::path src = fs::path(OVERSTEP_SOURCE_DIR) / "config/robots/lola";
    std::string tmpl = (fs::temp_directory_path() / "overstep-fuzz-robot-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) std::abort();
    dir = tmpl;
    for (const auto& e : fs::directory_iterator(src)) {
      if (!e.is_regular_file()) continue;
      fs::copy_file(e.path(), dir / e.path().filename());
      if (e.path().extension() == ".urdf") urdf = e.path().filename().string();
    }
    if (urdf.empty()) std::abort();
  }
  ~RobotCopy() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  fs::path path(std::size_t which) const {
    return dir / (which == 1 ? urdf : std::string(kFiles[which]));
  }
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void spit(const fs::path& p, const char* data, std::size_t size) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(data, static_cast<std::streamsize>(size));
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static RobotCopy robot;
  static const std::array<std::string, 5> originals = [] {
    std::array<std::string, 5> o;
    for (std::size_t i = 0; i < o.size(); ++i) o[i] = slurp(robot.path(i));
    return o;
  }();
  if (size < 1) return 0;
  const std::size_t which = data[0] % kFiles.size();
  const fs::path file = robot.path(which);
  spit(file, reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    const overstep::model::Model model = overstep::model::loadRobot((robot.dir / "robot.yaml").string());
    if (model.nq() <= 0) std::abort();
    const auto collision = overstep::model::CollisionModel::load(model);
    (void)collision;
    const auto walking = overstep::planning::loadWalkingConfig((robot.dir / "walking.yaml").string());
    (void)walking;
    overstep::runtime::WalkOptions o;
    overstep::runtime::loadControlFile((robot.dir / "control.yaml").string(), o);
  } catch (const std::exception&) {
    // A clear error is the expected outcome of bad input.
  }
  spit(file, originals[which].data(), originals[which].size());
  return 0;
}
