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

using model::Binder;

[[noreturn]] void fail(const model::SourceLocation& where, const std::string& path, const std::string& msg) {
  throw model::ConfigError({{where, path.empty() ? std::string("(root)") : path, msg, ""}},
                           model::ConfigError::Style::Brief);
}

/// A list of numbers whose length is one of `sizes` ("expected 2 or 3 numbers, got 4").
model::Key& lengths(model::Key& k, std::vector<std::size_t> sizes, bool may_be_empty = false) {
  k.range(-1e6, 1e6);
  return k.check([sizes, may_be_empty](const model::Value& v) -> std::optional<std::string> {
    const auto n = std::get<std::vector<double>>(v).size();
    if ((may_be_empty && n == 0) || std::find(sizes.begin(), sizes.end(), n) != sizes.end()) return std::nullopt;
    std::string want;
    for (auto s : sizes) want += (want.empty() ? "" : " or ") + std::to_string(s);
    return "expected " + want + " numbers, got " + std::to_string(n);
  });
}

/// A number in (0, upper].
model::Key& positive(model::Key& k, double upper) {
  return k.check([upper](const model::Value& v) -> std::optional<std::string> {
    const double x = std::get<double>(v);
    if (!(x > 0.0)) return "must be > 0";
    if (x > upper) return "must be <= " + std::to_string(upper);
    return std::nullopt;
  });
}

/// A pose as [x, y] / [x, y, yaw] or {x, y, yaw}.
void pose(Binder& b, const char* key, Pose2D& p, const std::string& doc) {
  if (b.reading() && b.node(key).IsMap()) {
    b.section(key, doc, [&](Binder& s) {
      s.number("x", p.x).required().range(-1e6, 1e6);
      s.number("y", p.y).required().range(-1e6, 1e6);
      s.number("yaw", p.yaw).range(-1e6, 1e6);
    });
    return;
  }
  std::vector<double> v{p.x, p.y, p.yaw};
  lengths(b.numbers(key, v), {2, 3}).describe(doc + " [x, y, yaw] (or {x, y, yaw}).");
  b.apply();
  if (b.has(key)) p = Pose2D{v[0], v[1], v.size() > 2 ? v[2] : 0.0};
}

const std::vector<std::string> kKinds = {"box", "cylinder", "sphere", "platform", "stairs", "mesh"};

void describeObject(Binder& o, SceneFile::Object& e) {
  e.where = o.at();
  o.choice("type", e.type, kKinds).required().describe("box, cylinder, sphere, platform, stairs or mesh.");
  o.apply();
  const bool all = !o.reading();  // declaring: the keys of every type
  const auto is = [&](std::initializer_list<const char*> types) {
    return all || std::any_of(types.begin(), types.end(), [&](const char* t) { return e.type == t; });
  };
  o.string("name", e.name).describe("Unique object name; default <type>_<index>.");
  o.number("appears_at", e.appears_at)
      .range(0.0, 1e9)
      .inUnit("s")
      .describe("The object exists from this time of a run on (rendered, judged); default 0: always.");
  o.number("vanishes_at", e.vanishes_at)
      .range(0.0, 1e9)
      .inUnit("s")
      .describe("The object is gone from this time on (after appears_at); default 0: never.");
  lengths(o.numbers("color", e.color), {3}, true).describe("Linear RGB in [0, 1]; default: a palette colour.");
  if (is({"box", "platform", "cylinder", "sphere"}))
    lengths(o.numbers("centre", e.centre), {2, 3})
        .required()
        .inUnit("m")
        .describe("box, platform, cylinder, sphere: [x, y] rests it on the floor, [x, y, z] places it.");
  if (is({"box", "platform"}))
    lengths(o.numbers("size", e.size), {3}).required().inUnit("m").describe("box, platform: extents x, y, z in (0, 100].");
  if (is({"box", "platform", "stairs", "mesh"})) o.number("yaw", e.yaw).range(-1e6, 1e6).inUnit("rad").describe("Heading.");
  if (is({"box", "platform", "mesh"}))
    o.boolean("steppable", e.steppable).describe("Its top is a step surface (platforms always; default for boxes, meshes: false).");
  if (is({"cylinder", "sphere"})) positive(o.number("radius", e.radius), 50.0).required().inUnit("m").describe("cylinder, sphere.");
  if (is({"cylinder"})) {
    positive(o.number("length", e.length), 100.0).required().inUnit("m").describe("cylinder: along its axis.");
    lengths(o.numbers("axis", e.axis), {3}).describe("cylinder: axis direction (normalised).");
  }
  if (is({"stairs"})) {
    lengths(o.numbers("origin", e.origin), {2, 3})
        .required()
        .inUnit("m")
        .describe("stairs: middle of the first step's front edge ([x, y] on the floor).");
    o.integer("count", e.count).required().range(1, 100).describe("stairs: number of steps.");
    positive(o.number("rise", e.rise), 1.0).required().inUnit("m").describe("stairs: rise per step.");
    positive(o.number("run", e.run), 5.0).required().inUnit("m").describe("stairs: run per step.");
    positive(o.number("width", e.width), 50.0).required().inUnit("m").describe("stairs: width.");
  }
  if (is({"mesh"})) {
    o.file("file", e.file).required().describe("mesh: OBJ file, relative to the scene file.");
    lengths(o.numbers("position", e.position), {2, 3})
        .required()
        .inUnit("m")
        .describe("mesh: [x, y] rests its lowest vertex on the floor, [x, y, z] places its origin.");
    if (o.reading() && o.node("scale").IsSequence())
      lengths(o.numbers("scale", e.scale3), {3});
    else
      o.number("scale", e.scale).range(-1e6, 1e6).describe("mesh: scale factor in (0, 1000] (or [sx, sy, sz]).");
  }
  o.apply();
  e.steppable_given = o.has("steppable");
}

}  // namespace

void describe(Binder& b, SceneFile& f) {
  b.string("name", f.name).required().describe("Scene name.");
  b.string("description", f.description).describe("Free text.");
  if (b.reading() && b.node("floor").IsScalar() && (b.node("floor").Scalar() == "none" || b.node("floor").Scalar() == "false")) {
    f.floor_present = false;
    b.ignore("floor");
  } else {
    b.section("floor", "The rectangular floor (`floor: none`: no floor).", [&](Binder& s) {
      f.floor_where = s.at();
      lengths(s.numbers("x", f.floor_x), {2}).inUnit("m").describe("[min, max] along x.");
      lengths(s.numbers("y", f.floor_y), {2}).inUnit("m").describe("[min, max] along y.");
      s.number("z", f.floor_z).range(-1e6, 1e6).inUnit("m").describe("Height of its top.");
    });
  }
  pose(b, "start", f.start, "Robot start pose");
  pose(b, "goal", f.goal, "Goal pose (default: the start)");
  f.goal_given = b.has("goal");
  b.section("camera", "The suggested head-camera path.", [&](Binder& s) {
    positive(s.number("height", f.camera.height), 10.0).inUnit("m").describe("Above the floor.");
    s.number("pitch", f.camera.pitch).range(-1.5707963, 1.5707963).inUnit("rad").describe("Tilted down.");
    positive(s.number("speed", f.camera.speed), 10.0).inUnit("m/s").describe("Along the path.");
    positive(s.number("rate", f.camera.rate), 1000.0).inUnit("Hz").describe("Frame rate.");
    s.rows("path", f.camera_path).size(2, 3).range(-1e6, 1e6).describe("Waypoints [x, y, yaw]; default: start -> goal.");
  });
  b.list<SceneFile::Object>("objects", "The objects, in file order (their ids follow it).", f.objects, describeObject);
}

namespace {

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

Vec3 at3(const std::vector<double>& v, double rest_z) { return Vec3(v[0], v[1], v.size() == 3 ? v[2] : rest_z); }

SceneObject placeObject(const SceneFile::Object& e, const std::string& path, std::size_t index, const SceneFloor& floor,
                        const std::filesystem::path& base_dir) {
  SceneObject o;
  o.name = e.name.empty() ? e.type + "_" + std::to_string(index) : e.name;
  if (o.name.empty()) fail(e.where, path + ".name", "must not be empty");
  o.color = e.color.empty() ? defaultColor(index)
                            : std::array<float, 3>{static_cast<float>(e.color[0]), static_cast<float>(e.color[1]),
                                                   static_cast<float>(e.color[2])};
  for (double x : e.color)
    if (x < 0.0 || x > 1.0) fail(e.where, path + ".color", "components must be in [0, 1]");
  const double fz = floor.z;
  const std::string& type = e.type;
  if (type == "box" || type == "platform") {
    o.kind = type == "box" ? ObjectKind::Box : ObjectKind::Platform;
    for (int i = 0; i < 3; ++i)
      if (!(e.size[static_cast<std::size_t>(i)] > 0.0) || e.size[static_cast<std::size_t>(i)] > 100.0)
        fail(e.where, path + ".size", "extents must be in (0, 100] m");
    o.size = Vec3(e.size[0], e.size[1], e.size[2]);
    const Vec3 c = at3(e.centre, fz + o.size.z() / 2);
    o.pose = planarPose(c.x(), c.y(), c.z(), e.yaw);
    o.steppable = e.steppable_given ? e.steppable : o.kind == ObjectKind::Platform;
    if (o.kind == ObjectKind::Platform && !o.steppable)
      fail(e.where, path + ".steppable", "a platform is always steppable (use a box)");
  } else if (type == "cylinder") {
    o.kind = ObjectKind::Cylinder;
    o.radius = e.radius;
    o.length = e.length;
    const Vec3 ax(e.axis[0], e.axis[1], e.axis[2]);
    if (ax.norm() < 1e-9) fail(e.where, path + ".axis", "must not be zero");
    o.axis = ax.normalized();
    const double az = std::abs(o.axis.z());
    const double half_h = o.radius * std::sqrt(std::max(0.0, 1.0 - az * az)) + 0.5 * o.length * az;
    o.pose = Eigen::Isometry3d::Identity();
    o.pose.linear() = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), o.axis).toRotationMatrix();
    o.pose.translation() = at3(e.centre, fz + half_h);
  } else if (type == "sphere") {
    o.kind = ObjectKind::Sphere;
    o.radius = e.radius;
    const Vec3 c = at3(e.centre, fz + o.radius);
    o.pose = planarPose(c.x(), c.y(), c.z(), 0.0);
  } else if (type == "stairs") {
    o.kind = ObjectKind::Stairs;
    o.steppable = true;
    o.count = e.count;
    o.rise = e.rise;
    o.run = e.run;
    o.width = e.width;
    const Vec3 origin = at3(e.origin, fz);
    o.pose = planarPose(origin.x(), origin.y(), origin.z(), e.yaw);
  } else {  // mesh (the schema admits no other type)
    o.kind = ObjectKind::Mesh;
    std::filesystem::path p(e.file);
    if (p.is_relative()) p = base_dir / p;
    o.mesh_file = p;
    o.scale = e.scale3.empty() ? Vec3::Constant(e.scale) : Vec3(e.scale3[0], e.scale3[1], e.scale3[2]);
    for (int i = 0; i < 3; ++i)
      if (!(o.scale[i] > 0.0) || o.scale[i] > 1e3) fail(e.where, path + ".scale", "must be in (0, 1000]");
    o.steppable = e.steppable;
    TriangleMesh m;
    try {
      m = loadObj(p);
    } catch (const std::exception& ex) {
      fail(e.where, path + ".file", ex.what());
    }
    if (m.triangles.empty()) fail(e.where, path + ".file", "mesh has no faces");
    for (auto& v : m.vertices) {
      v = v.cwiseProduct(o.scale);
      if (!(v.cwiseAbs().maxCoeff() <= 1e4)) fail(e.where, path + ".file", "mesh vertex beyond 10 km after scaling");
    }
    o.local_mesh = std::move(m);
    double zmin = 1e300;
    for (const auto& v : o.local_mesh.vertices) zmin = std::min(zmin, v.z());
    const Vec3 c = at3(e.position, fz - zmin);
    o.pose = planarPose(c.x(), c.y(), c.z(), e.yaw);
  }
  // Time window (s since the start of a run): the object exists from appears_at (default: always)
  // until vanishes_at (default: never); the renderer and the ground truth at a time honour it.
  o.appears_at = e.appears_at;
  if (e.vanishes_at > 0.0) {
    if (!(e.vanishes_at > e.appears_at)) fail(e.where, path + ".vanishes_at", "must be after appears_at");
    o.vanishes_at = e.vanishes_at;
  }
  return o;
}

Scene build(const SceneFile& f, const std::string& name, const std::filesystem::path& base_dir) {
  Scene s;
  s.name = f.name;
  s.description = f.description;
  s.floor.present = f.floor_present;
  if (f.floor_present) {
    if (!(f.floor_x[1] > f.floor_x[0])) fail(f.floor_where, "floor.x", "must be [min, max] with min < max");
    if (!(f.floor_y[1] > f.floor_y[0])) fail(f.floor_where, "floor.y", "must be [min, max] with min < max");
    s.floor.x_min = f.floor_x[0];
    s.floor.x_max = f.floor_x[1];
    s.floor.y_min = f.floor_y[0];
    s.floor.y_max = f.floor_y[1];
    s.floor.z = f.floor_z;
  }
  s.start = f.start;
  s.goal = f.goal_given ? f.goal : f.start;
  s.camera = f.camera;
  for (const auto& w : f.camera_path) s.camera.waypoints.push_back(Pose2D{w[0], w[1], w.size() > 2 ? w[2] : 0.0});
  if (s.camera.waypoints.empty()) {
    s.camera.waypoints.push_back(s.start);
    if (std::hypot(s.goal.x - s.start.x, s.goal.y - s.start.y) > 1e-9) s.camera.waypoints.push_back(s.goal);
  }
  std::set<std::string> names;
  for (std::size_t i = 0; i < f.objects.size(); ++i) {
    const std::string path = "objects[" + std::to_string(i) + "]";
    SceneObject o = placeObject(f.objects[i], path, i, s.floor, base_dir);
    if (!names.insert(o.name).second) fail(f.objects[i].where, path + ".name", "duplicate object name '" + o.name + "'");
    s.objects.push_back(std::move(o));
  }
  (void)name;
  return s;
}

}  // namespace

Scene parseScene(std::string_view yaml, const std::string& name, const std::filesystem::path& base_dir) {
  const YAML::Node root = model::loadYaml(yaml, name);
  if (!root.IsDefined() || root.IsNull()) fail(model::locationOf(name, root), "", "empty scene file");
  SceneFile f;
  model::readInto(root, name, f, describe);
  return build(f, name, base_dir);
}

Scene loadScene(const std::filesystem::path& file) {
  Scene s = parseScene(model::readTextFile(file, "scene file"), file.string(), file.parent_path());
  s.file = file;
  return s;
}

}  // namespace overstep::sim
