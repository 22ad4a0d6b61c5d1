// Wavefront OBJ reader (geometry only) and TriangleMesh helpers.
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "overstep/sim/scene.hpp"

namespace overstep::sim {

void TriangleMesh::append(const TriangleMesh& other, std::int32_t object_index) {
  const auto base = static_cast<std::uint32_t>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  for (const auto& t : other.triangles) {
    triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
    object.push_back(object_index);
  }
}

double TriangleMesh::volume() const {
  double v = 0.0;
  for (const auto& t : triangles) v += vertices[t[0]].dot(vertices[t[1]].cross(vertices[t[2]]));
  return v / 6.0;
}

namespace {

[[noreturn]] void objFail(const std::string& name, int line, const std::string& msg) {
  throw std::runtime_error(name + ":" + std::to_string(line) + ": " + msg);
}

bool parseDouble(const std::string& s, double& v) {
  if (s.empty()) return false;
  std::size_t used = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    return false;
  }
  return used == s.size() && std::isfinite(v);
}

}  // namespace

TriangleMesh parseObj(std::string_view text, const std::string& name) {
  TriangleMesh m;
  std::size_t pos = 0;
  int line_no = 0;
  std::vector<std::uint32_t> face;
  constexpr std::size_t kMaxVertices = 10'000'000;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string line(text.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream in(line);
    std::string tag;
    if (!(in >> tag)) continue;
    if (tag == "v") {
      std::string a, b, c;
      double x, y, z;
      if (!(in >> a >> b >> c) || !parseDouble(a, x) || !parseDouble(b, y) || !parseDouble(c, z))
        objFail(name, line_no, "vertex needs three finite numbers");
      if (m.vertices.size() >= kMaxVertices) objFail(name, line_no, "too many vertices");
      m.vertices.emplace_back(x, y, z);
    } else if (tag == "f") {
      face.clear();
      std::string tok;
      while (in >> tok) {
        std::string idx = tok.substr(0, tok.find('/'));
        long k = 0;
        std::size_t used = 0;
        try {
          k = std::stol(idx, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != idx.size()) objFail(name, line_no, "bad face index '" + tok + "'");
        const long n = static_cast<long>(m.vertices.size());
        long i = k > 0 ? k - 1 : n + k;  // negative indices count back from the last vertex
        if (k == 0 || i < 0 || i >= n) objFail(name, line_no, "face index " + std::to_string(k) + " out of range");
        face.push_back(static_cast<std::uint32_t>(i));
      }
      if (face.size() < 3) objFail(name, line_no, "face needs at least three vertices");
      for (std::size_t j = 1; j + 1 < face.size(); ++j) {
        m.triangles.push_back({face[0], face[j], face[j + 1]});
        m.object.push_back(-1);
      }
    }
    // vt, vn, o, g, s, usemtl, mtllib, l, ...: not geometry we need.
  }
  return m;
}

TriangleMesh loadObj(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) throw std::runtime_error(file.string() + ": not a regular file");
  const auto bytes = std::filesystem::file_size(file, ec);
  if (ec || bytes > (256u << 20)) throw std::runtime_error(file.string() + ": unreadable or larger than 256 MiB");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot open mesh file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parseObj(ss.str(), file.string());
}

}  // namespace overstep::sim
