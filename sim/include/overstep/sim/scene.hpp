#pragma once
// Scene files: the one description of the simulated world that drives perception (the synthetic
// renderer), the footstep planner's tests and the simulator.
//
// A scene is a YAML file (config/scenes/*.yaml) with a floor, a list of objects (box, cylinder,
// sphere, platform, stairs, mesh), the robot's start and goal pose and a suggested camera path.
// The format is documented in config/scenes/README.md. loadScene() validates everything: wrong
// types, unknown keys (the nearest valid key is suggested) and bad values raise std::runtime_error
// with "file:line:col: key.path: message".
//
// From a loaded Scene come
//  - the triangle mesh of the whole scene (for the Embree renderer and tests),
//  - its ground truth as the collision world uses it: obstacles enclosed by SSVs (never smaller
//    than the object) and step surfaces (floor, platform tops, stair treads, steppable box tops)
//    with ids that are stable for the same file,
//  - per-object kind, height and footprint (for accuracy metrics) and a point-inside test.
#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <limits>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/model/binder.hpp"
#include "overstep/model/geometry.hpp"
#include "overstep/model/ssv.hpp"
#include "overstep/model/world.hpp"

namespace overstep::sim {

using model::Obstacle;
using model::Ssv;
using model::StepSurface;
using model::Vec2;
using model::Vec3;

/// Planar pose on the floor: position and heading (rad, about +z).
struct Pose2D {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
};

/// An indexed triangle mesh. `object` (when filled) names, per triangle, the index of the
/// SceneObject it belongs to, or -1 for the floor.
struct TriangleMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  std::vector<std::int32_t> object;

  void append(const TriangleMesh& other, std::int32_t object_index);
  /// Enclosed volume (signed, by the divergence theorem); meaningful for closed meshes.
  double volume() const;
};

/// Reads a Wavefront OBJ file (v and f records; polygons are fan-triangulated; vt/vn/usemtl and
/// other records ignored). Throws std::runtime_error "file:line: message" on malformed input.
TriangleMesh loadObj(const std::filesystem::path& file);
/// Same, from text already in memory; `name` is used in error messages.
TriangleMesh parseObj(std::string_view text, const std::string& name);

enum class ObjectKind : std::uint8_t { Box, Cylinder, Sphere, Platform, Stairs, Mesh };
const char* toString(ObjectKind k);

/// One object of a scene. Which fields are meaningful depends on `kind`; all are in SI units and
/// in the world frame (x forward, z up).
struct SceneObject {
  std::string name;
  ObjectKind kind = ObjectKind::Box;
  bool steppable = false;  ///< its top is a step surface (always true for platforms and stairs)
  /// Object frame in the world. Box/platform/sphere/cylinder: origin at the centre.
  /// Stairs: origin at the middle of the first step's front edge on the floor, x up the stairs.
  /// Mesh: the mesh's own origin (after scaling).
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Vec3 size = Vec3::Zero();      ///< box/platform: full extents along the object's x, y, z
  double radius = 0.0;           ///< cylinder, sphere
  double length = 0.0;           ///< cylinder: length along its axis
  Vec3 axis = Vec3::UnitZ();     ///< cylinder: unit axis in the world
  int count = 0;                 ///< stairs: number of steps
  double rise = 0.0, run = 0.0, width = 0.0;  ///< stairs: per-step rise and run, stair width
  std::filesystem::path mesh_file;  ///< mesh: resolved path of the OBJ file
  Vec3 scale = Vec3::Ones();        ///< mesh: scale applied before the pose
  TriangleMesh local_mesh;          ///< mesh: triangles in the object frame, scaled
  std::array<float, 3> color{0.6f, 0.6f, 0.6f};  ///< for the renderer, linear RGB in [0, 1]
  /// Time window [appears_at, vanishes_at) in seconds since the start of a run (scene keys
  /// `appears_at`, `vanishes_at`): an object that appears or disappears while the robot walks.
  double appears_at = 0.0;
  double vanishes_at = std::numeric_limits<double>::infinity();
  bool existsAt(double t) const { return t >= appears_at && t < vanishes_at; }
  bool timed() const { return appears_at > 0.0 || std::isfinite(vanishes_at); }
};

/// The rectangular floor at height z (top surface) from x_min..x_max, y_min..y_max.
struct SceneFloor {
  double x_min = -1.0, x_max = 5.0, y_min = -2.0, y_max = 2.0, z = 0.0;
  bool present = true;
};

/// The suggested camera path: the head camera moves along the waypoints (x, y, heading) at
/// `speed`, `height` above the floor, pitched down by `pitch` (rad), sampled at `rate` Hz.
struct CameraPath {
  std::vector<Pose2D> waypoints;  ///< at least one; a single waypoint means a static camera
  double height = 1.25;
  double pitch = 0.6;
  double speed = 0.3;
  double rate = 30.0;
  double duration() const;  ///< seconds to walk the path at `speed` (0 for a static camera)
};

/// Object kind, footprint and height: what accuracy metrics compare perception against.
struct ObjectTruth {
  std::uint32_t obstacle_id = 0;  ///< id of the matching ground-truth Obstacle
  std::string name;
  ObjectKind kind = ObjectKind::Box;
  double height = 0.0;            ///< top z of the object above the floor (m)
  double bottom = 0.0;            ///< lowest z of the object (world)
  double top = 0.0;               ///< highest z of the object (world)
  std::vector<Vec2> footprint;    ///< convex hull of the xy projection, counter-clockwise
  double volume = 0.0;            ///< true volume (m^3)
  double ssv_volume = 0.0;        ///< volume of the union of its ground-truth SSVs (estimate)
};

/// Options of the ground-truth SSV cover.
struct GroundTruthOptions {
  /// Boxes are covered by slabs: rectangles (two triangle-SSVs) swept by a sphere of radius
  /// half the slab thickness. Slabs are added until the sweep radius is <= max_inflation
  /// (or max_slabs is reached), so the cover overshoots each face by at most about that much.
  double max_inflation = 0.05;
  int max_slabs = 4;
  /// Meshes are split into columns of about this size on the floor, each covered like a box.
  double mesh_cell = 0.10;
  int cylinder_segments = 48;  ///< tessellation of cylinders in triangleMesh()
  int sphere_segments = 24;
};

class Scene {
 public:
  std::string name;
  std::string description;
  std::filesystem::path file;      ///< the file it was loaded from (empty when parsed from text)
  SceneFloor floor;
  Pose2D start;
  Pose2D goal;
  CameraPath camera;
  std::vector<SceneObject> objects;
  GroundTruthOptions options;

  /// Triangle mesh of the whole scene, floor included (object index -1), in the world frame.
  TriangleMesh triangleMesh() const;
  /// Triangle mesh of one object in the world frame.
  TriangleMesh objectMesh(std::size_t index) const;

  /// Ground-truth obstacles: one per object (floor excluded), id = object index + 1. Every point
  /// of the object lies inside the union of its SSVs.
  std::vector<Obstacle> obstacles() const;
  /// The SSV cover of one object.
  std::vector<Ssv> objectSsvs(std::size_t index) const;
  /// Step surfaces: floor (id 1), then the top of every steppable object in file order
  /// (stairs: one per tread, bottom to top). Ids only depend on the file's content.
  std::vector<StepSurface> stepSurfaces() const;
  /// Kind, footprint, height (and volumes) per object, in object order.
  std::vector<ObjectTruth> objectTruth() const;

  /// Index of the object containing point x (world), if any (the floor is not an object).
  std::optional<std::size_t> objectAt(const Vec3& x) const;
  /// True when x lies inside object `index` (or within `tolerance` of it).
  bool insideObject(std::size_t index, const Vec3& x, double tolerance = 0.0) const;

  /// Highest surface z under (x, y): floor or object tops (for the simulator's feet and tests).
  double heightAt(double x, double y) const;

  /// The scene as it is at time t: only the objects that exist then (see SceneObject::existsAt).
  /// Object indices (and so ground-truth ids) change when objects are left out.
  Scene at(double t) const;
  /// True when some object appears or vanishes.
  bool timed() const;

  /// Index of the object named `name`, if any.
  std::optional<std::size_t> find(std::string_view object_name) const;
};

/// A scene file as written (before objects are placed and meshes loaded): the schema of the file
/// kind. The defaults come from SceneFloor, CameraPath and Pose2D.
struct SceneFile {
  struct Object {
    std::string type, name;
    std::vector<double> color;  ///< empty: the palette colour of its index
    std::vector<double> centre, origin, position, size, scale3;
    std::vector<double> axis{0.0, 0.0, 1.0};
    double yaw = 0.0, radius = 0.0, length = 0.0, rise = 0.0, run = 0.0, width = 0.0, scale = 1.0;
    int count = 0;
    bool steppable = false;
    bool steppable_given = false;
    double appears_at = 0.0;                                         ///< s
    double vanishes_at = 0.0;                                        ///< s; 0: never
    std::string file;
    model::SourceLocation where;
  };
  std::string name, description;
  bool floor_present = true;
  std::vector<double> floor_x{SceneFloor{}.x_min, SceneFloor{}.x_max};
  std::vector<double> floor_y{SceneFloor{}.y_min, SceneFloor{}.y_max};
  double floor_z = SceneFloor{}.z;
  Pose2D start;
  Pose2D goal;
  bool goal_given = false;
  CameraPath camera;
  std::vector<std::vector<double>> camera_path;  ///< waypoints [x, y(, yaw)]; empty: start -> goal
  std::vector<Object> objects;
  model::SourceLocation floor_where;
};
/// The keys of a scene file bound to a SceneFile (model/binder.hpp).
void describe(model::Binder& b, SceneFile& f);

/// Loads and validates a scene file; mesh paths are relative to the scene file's folder.
Scene loadScene(const std::filesystem::path& file);
/// Same from text; `name` is used in error messages and relative mesh paths resolve against
/// `base_dir`.
Scene parseScene(std::string_view yaml, const std::string& name,
                 const std::filesystem::path& base_dir = {});

/// The ids of the step surfaces and obstacles are stable: these are the first ids.
inline constexpr std::uint32_t kFloorSurfaceId = 1;

}  // namespace overstep::sim
