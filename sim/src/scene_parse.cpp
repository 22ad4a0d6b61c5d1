// Scene file parser: YAML → sim::Scene, with validation errors that name file:line:col and the
// key path, and the nearest valid key for unknown keys.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "overstep/model/text.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::sim {
namespace {

struct Ctx {
  std::string file;
  std::filesystem::path base_dir;
};

std::string where(const Ctx& c, const YAML::Mark& m) {
  std::ostringstream s;
  s << c.file;
  if (m.line >= 0) s << ':' << (m.line + 1) << ':' << (m.column + 1);
  return s.str();
}

[[noreturn]] void fail(const Ctx& c, const YAML::Node& n, const std::string& path,
                       const std::string& msg) {
  YAML::Mark m = n.IsDefined() ? n.Mark() : YAML::Mark::null_mark();
  throw std::runtime_error(where(c, m) + ": " + (path.empty() ? std::string("(root)") : path) + ": " + msg);
}

using overstep::model::editDistance;

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

std::string describeNode(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "null";
    case YAML::NodeType::Scalar: return "'" + n.Scalar() + "'";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Map: return "a map";
    default: return "nothing";
  }
}

void expectMap(const Ctx& c, const YAML::Node& n, const std::string& path) {
  if (!n.IsMap()) fail(c, n, path, "expected a map, got " + describeNode(n));
}

/// Rejects unknown and duplicate keys; suggests the nearest allowed key.
void checkKeys(const Ctx& c, const YAML::Node& n, const std::string& path,
               std::initializer_list<const char*> allowed) {
  expectMap(c, n, path);
  std::set<std::string> seen;
  for (auto it = n.begin(); it != n.end(); ++it) {
    if (!it->first.IsScalar()) fail(c, it->first, path, "map keys must be plain strings");
    const std::string key = it->first.Scalar();
    if (!seen.insert(key).second) fail(c, it->first, join(path, key), "duplicate key");
    bool ok = false;
    std::string best;
    std::size_t best_d = ~std::size_t{0};
    for (const char* a : allowed) {
      if (key == a) { ok = true; break; }
      std::size_t d = editDistance(key, a);
      if (d < best_d) { best_d = d; best = a; }
    }
    if (!ok) {
      std::string msg = "unknown key '" + key + "'";
      if (!best.empty() && best_d <= std::max<std::size_t>(2, key.size() / 3))
        msg += " (did you mean '" + best + "'?)";
      else {
        msg += " (valid keys:";
        for (const char* a : allowed) msg += std::string(" ") + a;
        msg += ")";
      }
      fail(c, it->first, join(path, key), msg);
    }
  }
}

double toDouble(const Ctx& c, const YAML::Node& n, const std::string& path) {
  if (!n.IsScalar()) fail(c, n, path, "expected a number, got " + describeNode(n));
  const std::string& s = n.Scalar();
  for (const char* special : {".nan", ".NaN", ".NAN", ".inf", ".Inf", ".INF", "-.inf", "-.Inf", "-.INF", "+.inf"})
    if (s == special) fail(c, n, path, "must be finite, got '" + s + "'");
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != s.size()) fail(c, n, path, "expected a number, got '" + s + "'");
  if (!std::isfinite(v)) fail(c, n, path, "must be finite, got '" + s + "'");
  if (std::abs(v) > 1e6) fail(c, n, path, "out of range (|value| > 1e6), got '" + s + "'");
  return v;
}

double getDouble(const Ctx& c, const YAML::Node& parent, const std::string& path, const char* key,
                 std::optional<double> def = std::nullopt) {
  YAML::Node n = parent[key];
  if (!n.IsDefined()) {
    if (def) return *def;
    fail(c, parent, join(path, key), "missing required key");
  }
  return toDouble(c, n, join(path, key));
}

double positive(const Ctx& c, const YAML::Node& parent, const std::string& path, const char* key,
                std::optional<double> def = std::nullopt, double upper = 1e3) {
  double v = getDouble(c, parent, path, key, def);
  if (!(v > 0.0)) fail(c, parent[key], join(path, key), "must be > 0");
  if (v > upper) fail(c, parent[key], join(path, key), "must be <= " + std::to_string(upper));
  return v;
}

int getInt(const Ctx& c, const YAML::Node& parent, const std::string& path, const char* key,
           int lo, int hi) {
  YAML::Node n = parent[key];
  if (!n.IsDefined()) fail(c, parent, join(path, key), "missing required key");
  if (!n.IsScalar()) fail(c, n, join(path, key), "expected an integer, got " + describeNode(n));
  const std::string& s = n.Scalar();
  std::size_t used = 0;
  long v = 0;
  try {
    v = std::stol(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != s.size()) fail(c, n, join(path, key), "expected an integer, got '" + s + "'");
  if (v < lo || v > hi)
    fail(c, n, join(path, key), "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return static_cast<int>(v);
}

bool getBool(const Ctx& c, const YAML::Node& parent, const std::string& path, const char* key, bool def) {
  YAML::Node n = parent[key];
  if (!n.IsDefined()) return def;
  if (!n.IsScalar()) fail(c, n, join(path, key), "expected true or false, got " + describeNode(n));
  const std::string& s = n.Scalar();
  if (s == "true" || s == "True" || s == "yes") return true;
  if (s == "false" || s == "False" || s == "no") return false;
  fail(c, n, join(path, key), "expected true or false, got '" + s + "'");
}

std::string getString(const Ctx& c, const YAML::Node& parent, const std::string& path, const char* key,
                      std::optional<std::string> def = std::nullopt) {
  YAML::Node n = parent[key];
  if (!n.IsDefined()) {
    if (def) return *def;
    fail(c, parent, join(path, key), "missing required key");
  }
  if (!n.IsScalar()) fail(c, n, join(path, key), "expected a string, got " + describeNode(n));
  return n.Scalar();
}

/// A list of numbers whose length is one of `sizes`.
std::vector<double> getList(const Ctx& c, const YAML::Node& n, const std::string& path,
                            std::initializer_list<std::size_t> sizes) {
  if (!n.IsSequence()) fail(c, n, path, "expected a list of numbers, got " + describeNode(n));
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) out.push_back(toDouble(c, n[i], path + "[" + std::to_string(i) + "]"));
  if (std::find(sizes.begin(), sizes.end(), out.size()) == sizes.end()) {
    std::string want;
    for (auto s : sizes) want += (want.empty() ? "" : " or ") + std::to_string(s);
    fail(c, n, path, "expected " + want + " numbers, got " + std::to_string(out.size()));
  }
  return out;
}

Pose2D getPose2D(const Ctx& c, const YAML::Node& n, const std::string& path) {
  Pose2D p;
  if (n.IsSequence()) {
    auto v = getList(c, n, path, {2, 3});
    p.x = v[0];
    p.y = v[1];
    p.yaw = v.size() > 2 ? v[2] : 0.0;
    return p;
  }
  checkKeys(c, n, path, {"x", "y", "yaw"});
  p.x = getDouble(c, n, path, "x");
  p.y = getDouble(c, n, path, "y");
  p.yaw = getDouble(c, n, path, "yaw", 0.0);
  return p;
}

std::array<float, 3> getColor(const Ctx& c, const YAML::Node& parent, const std::string& path,
                              std::array<float, 3> def) {
  YAML::Node n = parent["color"];
  if (!n.IsDefined()) return def;
  auto v = getList(c, n, join(path, "color"), {3});
  for (double x : v)
    if (x < 0.0 || x > 1.0) fail(c, n, join(path, "color"), "components must be in [0, 1]");
  return {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
}

Eigen::Isometry3d planarPose(double x, double y, double z, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix();
  T.translation() = Vec3(x, y, z);
  return T;
}

std::array<float, 3> defaultColor(std::size_t i) {
  static const std::array<std::array<float, 3>, 6> palette{{{0.80f, 0.35f, 0.25f},
                                                            {0.25f, 0.55f, 0.80f},
                                                            {0.85f, 0.70f, 0.25f},
                                                            {0.40f, 0.70f, 0.35f},
                                                            {0.65f, 0.40f, 0.75f},
                                                            {0.55f, 0.55f, 0.55f}}};
  return palette[i % palette.size()];
}

SceneObject parseObject(const Ctx& c, const YAML::Node& n, const std::string& path, std::size_t index,
                        const SceneFloor& floor) {
  expectMap(c, n, path);
  const std::string type = getString(c, n, path, "type");
  SceneObject o;
  o.name = getString(c, n, path, "name", type + "_" + std::to_string(index));
  if (o.name.empty()) fail(c, n["name"], join(path, "name"), "must not be empty");
  o.color = getColor(c, n, path, defaultColor(index));
  const double fz = floor.z;

  // Position: [x, y] rests the object on the floor, [x, y, z] places it.
  auto position = [&](const char* key, double rest_half_height) {
    if (!n[key].IsDefined()) fail(c, n, join(path, key), "missing required key");
    auto v = getList(c, n[key], join(path, key), {2, 3});
    return Vec3(v[0], v[1], v.size() == 3 ? v[2] : fz + rest_half_height);
  };
  auto need = [&](const char* key) {
    if (!n[key].IsDefined()) fail(c, n, join(path, key), "missing required key");
  };

  if (type == "box" || type == "platform") {
    checkKeys(c, n, path, {"type", "name", "centre", "size", "yaw", "steppable", "color", "appears_at", "vanishes_at"});
    o.kind = type == "box" ? ObjectKind::Box : ObjectKind::Platform;
    need("size");
    auto s = getList(c, n["size"], join(path, "size"), {3});
    for (int i = 0; i < 3; ++i)
      if (!(s[i] > 0.0) || s[i] > 100.0) fail(c, n["size"], join(path, "size"), "extents must be in (0, 100] m");
    o.size = Vec3(s[0], s[1], s[2]);
    need("centre");
    Vec3 centre = position("centre", o.size.z() / 2);
    o.pose = planarPose(centre.x(), centre.y(), centre.z(), getDouble(c, n, path, "yaw", 0.0));
    o.steppable = getBool(c, n, path, "steppable", o.kind == ObjectKind::Platform);
    if (o.kind == ObjectKind::Platform && !o.steppable)
      fail(c, n["steppable"], join(path, "steppable"), "a platform is always steppable (use a box)");
  } else if (type == "cylinder") {
    checkKeys(c, n, path, {"type", "name", "centre", "radius", "length", "axis", "color", "appears_at", "vanishes_at"});
    o.kind = ObjectKind::Cylinder;
    o.radius = positive(c, n, path, "radius", std::nullopt, 50.0);
    o.length = positive(c, n, path, "length", std::nullopt, 100.0);
    if (n["axis"].IsDefined()) {
      auto a = getList(c, n["axis"], join(path, "axis"), {3});
      Vec3 ax(a[0], a[1], a[2]);
      if (ax.norm() < 1e-9) fail(c, n["axis"], join(path, "axis"), "must not be zero");
      o.axis = ax.normalized();
    }
    const double az = std::abs(o.axis.z());
    const double half_h = o.radius * std::sqrt(std::max(0.0, 1.0 - az * az)) + 0.5 * o.length * az;
    need("centre");
    Vec3 centre = position("centre", half_h);
    o.pose = Eigen::Isometry3d::Identity();
    o.pose.linear() = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), o.axis).toRotationMatrix();
    o.pose.translation() = centre;
  } else if (type == "sphere") {
    checkKeys(c, n, path, {"type", "name", "centre", "radius", "color", "appears_at", "vanishes_at"});
    o.kind = ObjectKind::Sphere;
    o.radius = positive(c, n, path, "radius", std::nullopt, 50.0);
    need("centre");
    Vec3 centre = position("centre", o.radius);
    o.pose = planarPose(centre.x(), centre.y(), centre.z(), 0.0);
  } else if (type == "stairs") {
    checkKeys(c, n, path, {"type", "name", "origin", "yaw", "count", "rise", "run", "width", "color", "appears_at", "vanishes_at"});
    o.kind = ObjectKind::Stairs;
    o.steppable = true;
    o.count = getInt(c, n, path, "count", 1, 100);
    o.rise = positive(c, n, path, "rise", std::nullopt, 1.0);
    o.run = positive(c, n, path, "run", std::nullopt, 5.0);
    o.width = positive(c, n, path, "width", std::nullopt, 50.0);
    need("origin");
    Vec3 origin = position("origin", 0.0);
    o.pose = planarPose(origin.x(), origin.y(), origin.z(), getDouble(c, n, path, "yaw", 0.0));
  } else if (type == "mesh") {
    checkKeys(c, n, path, {"type", "name", "file", "position", "yaw", "scale", "steppable", "color", "appears_at", "vanishes_at"});
    o.kind = ObjectKind::Mesh;
    const std::string file = getString(c, n, path, "file");
    std::filesystem::path p(file);
    if (p.is_relative()) p = c.base_dir / p;
    o.mesh_file = p;
    if (n["scale"].IsDefined()) {
      YAML::Node s = n["scale"];
      if (s.IsScalar()) {
        double k = toDouble(c, s, join(path, "scale"));
        o.scale = Vec3::Constant(k);
      } else {
        auto v = getList(c, s, join(path, "scale"), {3});
        o.scale = Vec3(v[0], v[1], v[2]);
      }
      for (int i = 0; i < 3; ++i)
        if (!(o.scale[i] > 0.0) || o.scale[i] > 1e3) fail(c, s, join(path, "scale"), "must be in (0, 1000]");
    }
    o.steppable = getBool(c, n, path, "steppable", false);
    TriangleMesh m;
    try {
      m = loadObj(p);
    } catch (const std::exception& e) {
      fail(c, n["file"], join(path, "file"), e.what());
    }
    if (m.triangles.empty()) fail(c, n["file"], join(path, "file"), "mesh has no faces");
    for (auto& v : m.vertices) {
      v = v.cwiseProduct(o.scale);
      if (!(v.cwiseAbs().maxCoeff() <= 1e4))
        fail(c, n["file"], join(path, "file"), "mesh vertex beyond 10 km after scaling");
    }
    o.local_mesh = std::move(m);
    double zmin = 1e300;
    for (const auto& v : o.local_mesh.vertices) zmin = std::min(zmin, v.z());
    need("position");
    auto pv = getList(c, n["position"], join(path, "position"), {2, 3});
    const double z = pv.size() == 3 ? pv[2] : fz - zmin;
    o.pose = planarPose(pv[0], pv[1], z, getDouble(c, n, path, "yaw", 0.0));
  } else {
    static const char* kinds[] = {"box", "cylinder", "sphere", "platform", "stairs", "mesh"};
    std::string best;
    std::size_t best_d = ~std::size_t{0};
    for (const char* k : kinds) {
      std::size_t d = editDistance(type, k);
      if (d < best_d) { best_d = d; best = k; }
    }
    std::string msg = "unknown object type '" + type + "'";
    if (best_d <= 2) msg += " (did you mean '" + best + "'?)";
    else msg += " (valid: box cylinder sphere platform stairs mesh)";
    fail(c, n["type"], join(path, "type"), msg);
  }
  // Time window (s since the start of a run): the object exists from appears_at (default: always)
  // until vanishes_at (default: never); the renderer and the ground truth at a time honour it.
  if (n["appears_at"].IsDefined()) {
    o.appears_at = getDouble(c, n, path, "appears_at");
    if (o.appears_at < 0.0) fail(c, n["appears_at"], join(path, "appears_at"), "must be >= 0 s");
  }
  if (n["vanishes_at"].IsDefined()) {
    o.vanishes_at = getDouble(c, n, path, "vanishes_at");
    if (!(o.vanishes_at > o.appears_at))
      fail(c, n["vanishes_at"], join(path, "vanishes_at"), "must be after appears_at");
  }
  return o;
}

Scene parseRoot(const Ctx& c, const YAML::Node& root) {
  if (!root.IsDefined() || root.IsNull()) fail(c, root, "", "empty scene file");
  checkKeys(c, root, "", {"name", "description", "floor", "start", "goal", "camera", "objects"});
  Scene s;
  s.name = getString(c, root, "", "name");
  s.description = getString(c, root, "", "description", std::string());
  if (YAML::Node f = root["floor"]; f.IsDefined()) {
    if (f.IsScalar() && (f.Scalar() == "none" || f.Scalar() == "false")) {
      s.floor.present = false;
    } else {
      checkKeys(c, f, "floor", {"x", "y", "z"});
      auto x = getList(c, f["x"], "floor.x", {2});
      auto y = getList(c, f["y"], "floor.y", {2});
      if (!(x[1] > x[0])) fail(c, f["x"], "floor.x", "must be [min, max] with min < max");
      if (!(y[1] > y[0])) fail(c, f["y"], "floor.y", "must be [min, max] with min < max");
      s.floor.x_min = x[0]; s.floor.x_max = x[1];
      s.floor.y_min = y[0]; s.floor.y_max = y[1];
      s.floor.z = getDouble(c, f, "floor", "z", 0.0);
    }
  }
  if (root["start"].IsDefined()) s.start = getPose2D(c, root["start"], "start");
  if (root["goal"].IsDefined()) s.goal = getPose2D(c, root["goal"], "goal");
  else s.goal = s.start;

  if (YAML::Node cam = root["camera"]; cam.IsDefined()) {
    checkKeys(c, cam, "camera", {"height", "pitch", "speed", "rate", "path"});
    s.camera.height = positive(c, cam, "camera", "height", s.camera.height, 10.0);
    s.camera.pitch = getDouble(c, cam, "camera", "pitch", s.camera.pitch);
    if (std::abs(s.camera.pitch) > 1.5707963) fail(c, cam["pitch"], "camera.pitch", "must be within ±pi/2");
    s.camera.speed = positive(c, cam, "camera", "speed", s.camera.speed, 10.0);
    s.camera.rate = positive(c, cam, "camera", "rate", s.camera.rate, 1000.0);
    if (YAML::Node p = cam["path"]; p.IsDefined()) {
      if (!p.IsSequence() || p.size() == 0) fail(c, p, "camera.path", "expected a non-empty list of [x, y, yaw]");
      for (std::size_t i = 0; i < p.size(); ++i)
        s.camera.waypoints.push_back(getPose2D(c, p[i], "camera.path[" + std::to_string(i) + "]"));
    }
  }
  if (s.camera.waypoints.empty()) {
    s.camera.waypoints.push_back(s.start);
    if (std::hypot(s.goal.x - s.start.x, s.goal.y - s.start.y) > 1e-9) s.camera.waypoints.push_back(s.goal);
  }

  if (YAML::Node objs = root["objects"]; objs.IsDefined() && !objs.IsNull()) {
    if (!objs.IsSequence()) fail(c, objs, "objects", "expected a list, got " + describeNode(objs));
    std::set<std::string> names;
    for (std::size_t i = 0; i < objs.size(); ++i) {
      const std::string path = "objects[" + std::to_string(i) + "]";
      SceneObject o = parseObject(c, objs[i], path, i, s.floor);
      if (!names.insert(o.name).second) fail(c, objs[i]["name"], join(path, "name"), "duplicate object name '" + o.name + "'");
      s.objects.push_back(std::move(o));
    }
  }
  return s;
}

}  // namespace

Scene parseScene(std::string_view yaml, const std::string& name, const std::filesystem::path& base_dir) {
  Ctx c{name, base_dir};
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    std::ostringstream s;
    s << where(c, e.mark) << ": " << e.msg;
    throw std::runtime_error(s.str());
  }
  try {
    return parseRoot(c, root);
  } catch (const YAML::Exception& e) {
    // Conversions yaml-cpp refuses (e.g. nodes of unexpected shape) still get a position.
    std::ostringstream s;
    s << where(c, e.mark) << ": " << e.msg;
    throw std::runtime_error(s.str());
  }
}

Scene loadScene(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot open scene file");
  std::ostringstream ss;
  ss << in.rdbuf();
  Scene s = parseScene(ss.str(), file.string(), file.parent_path());
  s.file = file;
  return s;
}

}  // namespace overstep::sim
