// libFuzzer target: scene files. Any input either parses into a scene whose geometry can be built,
// or raises std::runtime_error; nothing else (crash, hang, other exception) is acceptable.
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <string_view>

#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string scenes = std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes";  // meshes are found here
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    overstep::sim::Scene s = overstep::sim::parseScene(text, "fuzz.yaml", scenes);
    auto mesh = s.triangleMesh();
    for (const auto& t : mesh.triangles)
      for (auto i : t)
        if (i >= mesh.vertices.size()) std::abort();
    auto obstacles = s.obstacles();
    if (obstacles.size() != s.objects.size()) std::abort();
    auto surfaces = s.stepSurfaces();
    (void)surfaces;
    for (std::size_t i = 0; i < s.objects.size(); ++i) (void)s.insideObject(i, s.objects[i].pose.translation());
  } catch (const std::runtime_error&) {
  }
  return 0;
}
