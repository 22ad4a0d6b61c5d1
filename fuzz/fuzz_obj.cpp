// libFuzzer target: the OBJ mesh reader.
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

#include "overstep/sim/scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    auto m = overstep::sim::parseObj(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.obj");
    for (const auto& t : m.triangles)
      for (auto i : t)
        if (i >= m.vertices.size()) std::abort();
    (void)m.volume();
  } catch (const std::runtime_error&) {
  }
  return 0;
}
