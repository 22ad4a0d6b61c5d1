#pragma once
// The robot model: an immutable kinematic tree built once from a URDF (urdfdom) and the robot's
// robot.yaml, and the per-thread workspace `Data` the algorithms of kinematics.hpp / dynamics.hpp /
// task_space.hpp write into (Pinocchio-style Model/Data split).
//
// Indexing (fixed for every robot, relied upon by every other module):
//   * joints   j = 0 .. nq-1   — only movable 1-DoF joints (revolute, continuous, prismatic). Fixed
//                               URDF joints are merged into their parent link (inertia included) and
//                               the merged child links become frames. nq == nv.
//   * links    l = 0 .. nlinks-1, nlinks == nq + 1. Link 0 is the root; joint j moves link j+1
//                               (linkOfJoint(j) == j + 1, jointOfLink(l) == l - 1). Parents come
//                               before children (parent(l) < l) and every subtree is contiguous:
//                               the subtree of link l is [l, l + subtreeSize(l)).
//   * frames   f = 0 .. nframes-1 — every URDF link (also the merged ones) is a frame with the
//                               URDF link's name; robot.yaml may add more.
//   * Fixed base:     link 0 is the URDF root link, fixed at the world origin.
//   * Floating base (robot.yaml `floating_base: true`): link 0 is "world" (massless); joints 0..5
//     are the virtual joints base_x, base_y, base_z (prismatic along world x, y, z) and base_yaw,
//     base_pitch, base_roll (revolute about z, y', x'' : intrinsic ZYX), moving the massless virtual
//     links base_x_link .. base_yaw_link (links 1..5) and the URDF root link (link 6).
//     So q[0..2] is the root position and q[3..5] its yaw/pitch/roll. Virtual joints are unlimited.
//   * Joint order: depth-first over the URDF tree, children in the order their joints appear in
//     the URDF file.
#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products, AngleAxis: used with every Vec3 here

#include <array>
#include <filesystem>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/model/schema.hpp"

namespace overstep::model {

class Binder;

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using VecX = Eigen::VectorXd;
using MatX = Eigen::MatrixXd;
using Matrix3X = Eigen::Matrix<double, 3, Eigen::Dynamic>;
using Matrix6X = Eigen::Matrix<double, 6, Eigen::Dynamic>;

/// A rigid transform x_parent = R * x_child + p. Plain data, no heap.
struct Transform {
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();

  static Transform identity() { return Transform{}; }
  /// Maps a point given in the child frame to the parent frame.
  Vec3 act(const Vec3& x) const { return R * x + p; }
  /// Maps a point given in the parent frame to the child frame.
  Vec3 actInv(const Vec3& x) const { return R.transpose() * (x - p); }
  Transform operator*(const Transform& o) const { return Transform{R * o.R, R * o.p + p}; }
  Transform inverse() const { return Transform{R.transpose(), -(R.transpose() * p)}; }
};

enum class JointType : std::uint8_t {
  Revolute = 0,   ///< rotation about `axis` (URDF revolute or continuous)
  Prismatic = 1,  ///< translation along `axis`
};

/// Rigid-body inertia of a link, expressed in the link frame.
struct Inertia {
  double mass = 0.0;
  Vec3 com = Vec3::Zero();          ///< centre of mass in the link frame
  Mat3 rotational = Mat3::Zero();   ///< inertia tensor about the CoM, link-frame axes
};

/// A named frame rigidly attached to a link (soles, toe tips, camera, end effector, …).
struct Frame {
  std::string name;
  int link = 0;             ///< index of the link it is attached to
  Transform placement;      ///< pose of the frame in the link frame
};

/// RGB-D camera on the robot (robot.yaml `camera:`). The frame uses the optical convention:
/// z forward (viewing direction), x right, y down.
struct CameraInfo {
  std::string frame;            ///< frame name, e.g. "head_camera_optical"; empty if none
  int width = 640;
  int height = 480;
  double hfov = 0.0;            ///< horizontal field of view [rad]
  double vfov = 0.0;            ///< vertical field of view [rad]
  double min_range = 0.5;       ///< [m]
  double max_range = 4.0;       ///< [m]
};

/// One entry of robot.yaml `tasks:` (see task_space.hpp for the semantics).
struct TaskSpec {
  enum class Kind : std::uint8_t {
    FramePose = 0,         ///< 6 rows: position (x, y, z) then orientation (angular velocity x, y, z)
    FramePosition = 1,     ///< up to 3 rows, selected by `mask`
    FrameOrientation = 2,  ///< 3 rows (angular velocity, world axes)
    CenterOfMass = 3,      ///< up to 3 rows, selected by `mask`
    JointCoordinate = 4,   ///< 1 row: one joint coordinate
  };
  std::string name;          ///< unique, e.g. "left_foot"
  Kind kind = Kind::FramePose;
  std::string target;        ///< frame name (frame tasks) or joint name (joint task); empty for com
  std::array<bool, 3> mask{true, true, true};  ///< x, y, z rows kept (position / com tasks)
};

struct ModelOptions {
  bool floating_base = false;
  std::string name;  ///< robot name; defaults to the URDF robot name
};

/// Immutable robot description. Build with loadRobot(), Model::fromUrdfFile() or
/// Model::fromUrdfString(); all errors are thrown then (std::runtime_error naming file and element).
class Model {
 public:
  /// Parse a URDF document. `source` names it in error messages (a path or "<string>").
  static Model fromUrdfString(const std::string& urdf_xml, const ModelOptions& options = {},
                              const std::string& source = "<string>");
  static Model fromUrdfFile(const std::string& path, const ModelOptions& options = {});

  // ---- sizes ----
  int nq() const { return nq_; }
  int nv() const { return nq_; }
  int nlinks() const { return static_cast<int>(link_names_.size()); }
  int nframes() const { return static_cast<int>(frames_.size()); }
  bool floatingBase() const { return floating_base_; }
  /// Number of virtual base joints at the front of q (6 with a floating base, else 0).
  int nBaseJoints() const { return floating_base_ ? 6 : 0; }
  const std::string& name() const { return name_; }

  // ---- joints ----
  const std::vector<std::string>& jointNames() const { return joint_names_; }
  const std::string& jointName(int j) const { return joint_names_[static_cast<std::size_t>(j)]; }
  JointType jointType(int j) const { return joint_types_[static_cast<std::size_t>(j)]; }
  /// Joint axis, unit, in the frame of the moved link (linkOfJoint(j)).
  const Vec3& jointAxis(int j) const { return joint_axes_[static_cast<std::size_t>(j)]; }
  /// Pose of link linkOfJoint(j) in its parent link's frame at q_j = 0 (fixed joints folded in).
  const Transform& jointPlacement(int j) const { return joint_placements_[static_cast<std::size_t>(j)]; }
  const VecX& qLower() const { return q_lower_; }   ///< -inf for unlimited joints
  const VecX& qUpper() const { return q_upper_; }   ///< +inf for unlimited joints
  const VecX& vMax() const { return v_max_; }       ///< +inf where the URDF gives no velocity
  const VecX& effortMax() const { return effort_max_; }  ///< +inf where the URDF gives none
  /// Joint index by name; throws std::out_of_range naming the joint when unknown.
  int jointIndex(std::string_view name) const;
  /// -1 when unknown.
  int findJoint(std::string_view name) const;
  static int linkOfJoint(int j) { return j + 1; }
  static int jointOfLink(int l) { return l - 1; }

  // ---- links ----
  const std::vector<std::string>& linkNames() const { return link_names_; }
  const std::string& linkName(int l) const { return link_names_[static_cast<std::size_t>(l)]; }
  int parent(int l) const { return parents_[static_cast<std::size_t>(l)]; }  ///< -1 for link 0
  const std::vector<int>& parents() const { return parents_; }
  int subtreeSize(int l) const { return subtree_size_[static_cast<std::size_t>(l)]; }
  /// Joints that move link l, root first (the "support" of l); empty for link 0.
  const std::vector<int>& supportJoints(int l) const { return supports_[static_cast<std::size_t>(l)]; }
  /// Inertia of link l (merged fixed children included).
  const Inertia& inertia(int l) const { return inertias_[static_cast<std::size_t>(l)]; }
  double totalMass() const { return total_mass_; }
  /// Index of a kinematic link by name (merged URDF links are frames, see frameId); throws
  /// std::out_of_range naming the link when unknown.
  int linkId(std::string_view name) const;
  int findLink(std::string_view name) const;  ///< -1 when unknown

  // ---- frames ----
  const std::vector<Frame>& frames() const { return frames_; }
  const Frame& frame(int f) const { return frames_[static_cast<std::size_t>(f)]; }
  /// Frame index by name; throws std::out_of_range naming the frame when unknown.
  int frameId(std::string_view name) const;
  int findFrame(std::string_view name) const;  ///< -1 when unknown

  // ---- configurations and robot.yaml contents ----
  /// All zeros (floating base: root at the origin, upright).
  VecX neutral() const { return VecX::Zero(nq_); }
  /// Comfort pose q_cmf (robot.yaml `comfort_pose`; joints not listed are 0). For a floating
  /// base the root pose in it puts the soles on the ground (z = 0) when robot.yaml says so.
  const VecX& qComfort() const { return q_comfort_; }
  const CameraInfo& camera() const { return camera_; }
  const std::vector<TaskSpec>& taskSpecs() const { return task_specs_; }
  /// Directory of robot.yaml (empty when built from a URDF alone); collision.yaml etc. live there.
  const std::string& robotDirectory() const { return robot_dir_; }
  const std::string& urdfPath() const { return urdf_path_; }
  /// Gravity vector used by default in dynamics (robot.yaml `gravity`, default (0, 0, -9.81)).
  const Vec3& gravity() const { return gravity_; }

  /// Fast-path classification used by forwardKinematics: 0, 1, 2 when the joint axis is +-x, +-y,
  /// +-z of the link frame (sign in jointAxisSign), -1 for a general axis.
  int jointAxisKind(int j) const { return axis_kind_[static_cast<std::size_t>(j)]; }
  double jointAxisSign(int j) const { return axis_sign_[static_cast<std::size_t>(j)]; }
  /// True when jointPlacement(j).R is exactly the identity.
  bool jointPlacementIsTranslation(int j) const { return placement_translation_only_[static_cast<std::size_t>(j)] != 0; }

  /// q clamped into [qLower, qUpper].
  void clampToLimits(Eigen::Ref<VecX> q) const;
  bool withinLimits(const Eigen::Ref<const VecX>& q, double tolerance = 0.0) const;

 private:
  friend struct ModelBuilder;
  friend struct RobotFileResolver;
  friend Model loadRobot(const std::string&);
  std::string name_;
  bool floating_base_ = false;
  int nq_ = 0;
  std::vector<std::string> joint_names_;
  std::vector<JointType> joint_types_;
  std::vector<Vec3> joint_axes_;
  std::vector<Transform> joint_placements_;
  std::vector<int> axis_kind_;
  std::vector<double> axis_sign_;
  std::vector<std::uint8_t> placement_translation_only_;
  VecX q_lower_, q_upper_, v_max_, effort_max_;
  std::vector<std::string> link_names_;
  std::vector<int> parents_;
  std::vector<int> subtree_size_;
  std::vector<std::vector<int>> supports_;
  std::vector<Inertia> inertias_;
  double total_mass_ = 0.0;
  std::vector<Frame> frames_;
  VecX q_comfort_;
  CameraInfo camera_;
  std::vector<TaskSpec> task_specs_;
  std::string robot_dir_;
  std::string urdf_path_;
  Vec3 gravity_{0.0, 0.0, -9.81};
};

/// Load a robot by name or path.
///  * a name ("lola", "planar5") is robots/<name>/robot.yaml in the data lookup of data_path.hpp
///    (the working directory, OVERSTEP_DATA_DIR, <prefix>/share/overstep);
///  * a path to a robot.yaml, or to a directory holding one;
///  * a path to a .urdf file (fixed base, no tasks, comfort pose = 0).
/// robot.yaml keys: name, urdf (relative to robot.yaml), floating_base, gravity, comfort_pose
/// (map joint -> rad, plus base_z etc. for the floating base), ground_frames (floating base: the
/// comfort pose's base_z is shifted so the lowest of these frames is at z = 0), camera (frame,
/// width, height, hfov_deg, vfov_deg, min_range, max_range), tasks (name, type: frame_pose |
/// frame_position | frame_orientation | com | joint, frame / joint, mask: [x, y, z] subset),
/// frames (extra frames: name, parent frame or link, xyz, rpy). Sections owned by other modules (collision, control, planning,
/// perception, walking) are accepted and ignored here. Unknown keys are errors.
/// Throws std::runtime_error naming the file and element on any error.
Model loadRobot(const std::string& name_or_path);

/// robot.yaml as written (before it is resolved against the URDF): the schema of the file kind.
/// The member initialisers are the declared defaults.
struct RobotFile {
  struct Camera {
    bool present = false;  ///< the file has a `camera:` section
    std::string frame;
    int width = 640;
    int height = 480;
    double hfov_deg = 0.0;
    double vfov_deg = 0.0;
    double min_range = 0.5;
    double max_range = 4.0;
    SourceLocation where;
  };
  struct FrameEntry {
    std::string name, link, parent;
    std::vector<double> xyz{0.0, 0.0, 0.0}, rpy{0.0, 0.0, 0.0};
    SourceLocation where;
  };
  struct TaskEntry {
    std::string name, type, frame, joint;
    std::vector<std::string> mask;
    SourceLocation where;
  };
  std::string name;
  std::string urdf;
  bool floating_base = false;
  std::vector<double> gravity{0.0, 0.0, -9.81};
  std::vector<std::string> ground_frames;
  std::vector<std::pair<std::string, double>> comfort_pose;
  SourceLocation comfort_where, ground_where;
  Camera camera;
  std::vector<FrameEntry> frames;
  std::vector<TaskEntry> tasks;
};
/// The keys of robot.yaml bound to a RobotFile (binder.hpp).
void describe(Binder& b, RobotFile& f);
/// Reads robot.yaml (structure, types and ranges; names are resolved by loadRobot). Throws
/// ConfigError "file:line:col: key: message".
RobotFile readRobotFile(const std::string& file);

/// Resolve a robot name or path to its robot.yaml (see loadRobot), looked up from `base` (empty:
/// the working directory; the service passes its configuration file's directory). Throws when not
/// found, listing every place looked at.
std::string findRobotYaml(const std::string& name_or_path, const std::filesystem::path& base = {});

/// Per-thread workspace of every algorithm. Construct once (allocates); the algorithms then write
/// into it without allocating. Valid only for the Model it was built for.
struct Data {
  explicit Data(const Model& model);

  // --- forwardKinematics ---
  VecX q;                             ///< the configuration of the last forwardKinematics
  std::vector<Transform> link_pose;   ///< world pose of every link
  std::vector<Vec3> joint_axis;       ///< world axis of every joint (unit)
  std::vector<Vec3> joint_origin;     ///< a world point on every joint axis (the moved link origin)
  std::vector<Transform> frame_pose;  ///< world pose of every frame (updateFramePlacements)

  /// computeJointJacobians: column j is the world-aligned twist of joint j for unit speed, taken at
  /// the world origin: rows 0..2 the velocity of the (body-fixed) point at the world origin,
  /// rows 3..5 the angular velocity. Any point Jacobian follows as v + w x p (jacobianFromJoints).
  Matrix6X J;

  // --- centre of mass (centerOfMass / comJacobian / centroidalMomentumMatrix) ---
  std::vector<Vec3> link_com;         ///< world CoM of every link
  std::vector<Vec3> subtree_com;      ///< world CoM of the subtree rooted at each link
  std::vector<double> subtree_mass;   ///< mass of the subtree rooted at each link
  std::vector<Mat3> subtree_inertia;  ///< world-axes inertia of each subtree about its CoM
  Vec3 com = Vec3::Zero();            ///< whole-body CoM

  // --- dynamics scratch (rnea / contactWrench), spatial vectors [angular; linear] at world origin
  std::vector<Eigen::Matrix<double, 6, 1>> v;  ///< link spatial velocities
  std::vector<Eigen::Matrix<double, 6, 1>> a;  ///< link spatial accelerations
  std::vector<Eigen::Matrix<double, 6, 1>> f;  ///< link spatial forces
  VecX tau;                                    ///< last rnea result

  // --- scratch for derivative products (kinematics.hpp) ---
  Matrix3X tmp3;   ///< 3 x nq (comJacobianProductDerivative: subtree sums)
  Matrix3X tmp3b;  ///< 3 x nq (comJacobianProductDerivative: chain sums)
  MatX tmpNN;      ///< nq x nq
};

}  // namespace overstep::model
