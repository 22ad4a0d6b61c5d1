// URDF (urdfdom) + robot.yaml -> immutable Model; Data allocation.
#include "overstep/model/robot.hpp"

#include "overstep/model/binder.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/model/text.hpp"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <cctype>
#include <sstream>
#include <stdexcept>

namespace overstep::model {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw std::runtime_error(source + ": " + what);
}

/// Collects urdfdom's console_bridge messages while parsing, so errors name the element.
class CaptureHandler : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) {
      if (!messages.empty()) messages += "; ";
      messages += text;
    }
  }
  std::string messages;
};

std::mutex& parseMutex() {
  static std::mutex m;
  return m;
}

Transform toTransform(const urdf::Pose& p) {
  Transform t;
  Eigen::Quaterniond q(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z);
  if (q.norm() < 1e-12) q = Eigen::Quaterniond::Identity();
  t.R = q.normalized().toRotationMatrix();
  t.p = Vec3(p.position.x, p.position.y, p.position.z);
  return t;
}

bool finite3(const Vec3& v) { return v.allFinite(); }

/// Joint names in the order of their first `<joint ... name="...">` tag in the document (urdfdom
/// keeps joints in a name-sorted map, so the file order is recovered from the text).
std::vector<std::string> jointOrderInText(const std::string& xml) {
  std::vector<std::string> names;
  std::size_t pos = 0;
  while ((pos = xml.find("<joint", pos)) != std::string::npos) {
    pos += 6;
    if (pos >= xml.size() || !(std::isspace(static_cast<unsigned char>(xml[pos])) || xml[pos] == '>')) continue;
    const std::size_t end = xml.find('>', pos);
    if (end == std::string::npos) break;
    const std::string tag = xml.substr(pos, end - pos);
    std::size_t n = 0;
    while ((n = tag.find("name", n)) != std::string::npos) {
      const bool word_start = n == 0 || std::isspace(static_cast<unsigned char>(tag[n - 1]));
      std::size_t k = n + 4;
      while (k < tag.size() && std::isspace(static_cast<unsigned char>(tag[k]))) ++k;
      if (!word_start || k >= tag.size() || tag[k] != '=') {
        n += 4;
        continue;
      }
      ++k;
      while (k < tag.size() && std::isspace(static_cast<unsigned char>(tag[k]))) ++k;
      if (k >= tag.size() || (tag[k] != '"' && tag[k] != '\'')) break;
      const char quote = tag[k];
      const std::size_t close = tag.find(quote, k + 1);
      if (close == std::string::npos) break;
      std::string name = tag.substr(k + 1, close - k - 1);
      if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(std::move(name));
      break;
    }
    pos = end;
  }
  return names;
}

// Edit distance for "did you mean" suggestions.
using overstep::model::editDistance;

std::string suggest(const std::string& key, const std::vector<std::string>& valid) {
  std::string best;
  std::size_t bd = 1000;
  for (const auto& v : valid) {
    std::size_t d = editDistance(key, v);
    if (d < bd) { bd = d; best = v; }
  }
  if (!best.empty() && bd <= std::max<std::size_t>(2, key.size() / 3)) return " (did you mean '" + best + "'?)";
  return "";
}

}  // namespace

// Builds a Model; a friend of Model.
struct ModelBuilder {
  static void addInertia(std::vector<std::vector<Inertia>>& parts, int body,
                         const urdf::InertialSharedPtr& in, const Transform& link_in_body,
                         const std::string& source, const std::string& link_name) {
    if (!in) return;
    if (!(in->mass >= 0.0) || !std::isfinite(in->mass))
      fail(source, "link '" + link_name + "': <inertial><mass> must be finite and >= 0");
    Transform io = link_in_body * toTransform(in->origin);
    Mat3 I;
    I << in->ixx, in->ixy, in->ixz, in->ixy, in->iyy, in->iyz, in->ixz, in->iyz, in->izz;
    if (!I.allFinite()) fail(source, "link '" + link_name + "': <inertial><inertia> is not finite");
    Inertia part;
    part.mass = in->mass;
    part.com = io.p;
    part.rotational = io.R * I * io.R.transpose();
    parts[static_cast<std::size_t>(body)].push_back(part);
  }

  static Inertia combine(const std::vector<Inertia>& parts) {
    Inertia out;
    for (const auto& p : parts) out.mass += p.mass;
    if (out.mass <= 0.0) return out;
    Vec3 c = Vec3::Zero();
    for (const auto& p : parts) c += p.mass * p.com;
    out.com = c / out.mass;
    Mat3 I = Mat3::Zero();
    for (const auto& p : parts) {
      Vec3 d = p.com - out.com;
      I += p.rotational + p.mass * (d.squaredNorm() * Mat3::Identity() - d * d.transpose());
    }
    out.rotational = 0.5 * (I + I.transpose());
    return out;
  }

  static Model build(const std::string& xml, const ModelOptions& options, const std::string& source) {
    urdf::ModelInterfaceSharedPtr urdf;
    std::string messages;
    {
      std::lock_guard<std::mutex> lock(parseMutex());
      CaptureHandler handler;
      console_bridge::useOutputHandler(&handler);
      try {
        urdf = urdf::parseURDF(xml);
      } catch (const std::exception& e) {
        console_bridge::restorePreviousOutputHandler();
        fail(source, std::string("malformed URDF: ") + e.what());
      }
      console_bridge::restorePreviousOutputHandler();
      messages = handler.messages;
    }
    if (!urdf) fail(source, "malformed URDF: " + (messages.empty() ? std::string("parse failed") : messages));
    auto root = urdf->getRoot();
    if (!root) fail(source, "URDF has no root link");

    Model m;
    m.name_ = options.name.empty() ? urdf->getName() : options.name;
    m.floating_base_ = options.floating_base;

    // Order of joints in the file (children visited in this order).
    const auto order = jointOrderInText(xml);
    auto rank = [&](const std::string& joint_name) {
      auto it = std::find(order.begin(), order.end(), joint_name);
      return it == order.end() ? order.size() : static_cast<std::size_t>(it - order.begin());
    };

    std::vector<std::vector<Inertia>> parts;
    auto newLink = [&](const std::string& name, int parent) {
      m.link_names_.push_back(name);
      m.parents_.push_back(parent);
      parts.emplace_back();
      return static_cast<int>(m.link_names_.size()) - 1;
    };
    auto newJoint = [&](const std::string& name, JointType type, const Vec3& axis, const Transform& placement,
                        double lo, double hi, double vel, double eff) {
      m.joint_names_.push_back(name);
      m.joint_types_.push_back(type);
      m.joint_axes_.push_back(axis);
      m.joint_placements_.push_back(placement);
      return std::array<double, 4>{lo, hi, vel, eff};
    };
    std::vector<std::array<double, 4>> lims;

    int root_body = 0;
    if (m.floating_base_) {
      newLink("world", -1);
      const char* names[6] = {"base_x", "base_y", "base_z", "base_yaw", "base_pitch", "base_roll"};
      const Vec3 axes[6] = {Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ(), Vec3::UnitZ(), Vec3::UnitY(), Vec3::UnitX()};
      for (int i = 0; i < 6; ++i) {
        lims.push_back(newJoint(names[i], i < 3 ? JointType::Prismatic : JointType::Revolute, axes[i],
                                Transform{}, -kInf, kInf, kInf, kInf));
        if (i < 5) newLink(std::string(names[i]) + "_link", i);
      }
      root_body = newLink(root->name, 5);
    } else {
      root_body = newLink(root->name, -1);
    }
    // Frames for the kinematic links created so far.
    for (int l = 0; l < static_cast<int>(m.link_names_.size()); ++l)
      m.frames_.push_back(Frame{m.link_names_[static_cast<std::size_t>(l)], l, Transform{}});
    addInertia(parts, root_body, root->inertial, Transform{}, source, root->name);

    // Depth-first over the URDF tree; every subtree is numbered completely before the next sibling.
    descend(m, urdf, root, root_body, Transform{}, rank, parts, lims, newLink, newJoint, source);
    finish(m, parts, lims, source);
    return m;
  }

  template <class Rank, class NewLink, class NewJoint>
  static void descend(Model& m, const urdf::ModelInterfaceSharedPtr& urdf, const urdf::LinkConstSharedPtr& link,
                      int body, const Transform& in_body, const Rank& rank, std::vector<std::vector<Inertia>>& parts,
                      std::vector<std::array<double, 4>>& lims, const NewLink& newLink, const NewJoint& newJoint,
                      const std::string& source) {
    std::vector<urdf::JointSharedPtr> children = link->child_joints;
    std::sort(children.begin(), children.end(),
              [&](const urdf::JointSharedPtr& a, const urdf::JointSharedPtr& b) { return rank(a->name) < rank(b->name); });
    for (const auto& j : children) {
      auto child = urdf->getLink(j->child_link_name);
      if (!child) fail(source, "joint '" + j->name + "': child link '" + j->child_link_name + "' not found");
      Transform origin = toTransform(j->parent_to_joint_origin_transform);
      if (!finite3(origin.p) || !origin.R.allFinite()) fail(source, "joint '" + j->name + "': <origin> not finite");
      if (j->type == urdf::Joint::FIXED) {
        Transform tb = in_body * origin;
        m.frames_.push_back(Frame{child->name, body, tb});
        addInertia(parts, body, child->inertial, tb, source, child->name);
        descend(m, urdf, child, body, tb, rank, parts, lims, newLink, newJoint, source);
        continue;
      }
      JointType type = JointType::Revolute;
      double lo = -kInf, hi = kInf, vel = kInf, eff = kInf;
      switch (j->type) {
        case urdf::Joint::REVOLUTE: type = JointType::Revolute; break;
        case urdf::Joint::CONTINUOUS: type = JointType::Revolute; break;
        case urdf::Joint::PRISMATIC: type = JointType::Prismatic; break;
        case urdf::Joint::FLOATING:
          fail(source, "joint '" + j->name + "': type 'floating' is not supported (set floating_base: true in robot.yaml)");
        case urdf::Joint::PLANAR:
          fail(source, "joint '" + j->name + "': type 'planar' is not supported (only revolute, continuous, prismatic, fixed)");
        default:
          fail(source, "joint '" + j->name + "': unknown joint type");
      }
      Vec3 axis(j->axis.x, j->axis.y, j->axis.z);
      if (!finite3(axis) || axis.norm() < 1e-9) fail(source, "joint '" + j->name + "': <axis> must be a non-zero vector");
      axis.normalize();
      if (j->limits && j->type != urdf::Joint::CONTINUOUS) {
        lo = j->limits->lower;
        hi = j->limits->upper;
        if (!(lo <= hi)) fail(source, "joint '" + j->name + "': <limit> lower > upper");
      }
      if (j->limits) {
        if (j->limits->velocity > 0.0) vel = j->limits->velocity;
        if (j->limits->effort > 0.0) eff = j->limits->effort;
      }
      lims.push_back(newJoint(j->name, type, axis, in_body * origin, lo, hi, vel, eff));
      int child_body = newLink(child->name, body);
      m.frames_.push_back(Frame{child->name, child_body, Transform{}});
      addInertia(parts, child_body, child->inertial, Transform{}, source, child->name);
      descend(m, urdf, child, child_body, Transform{}, rank, parts, lims, newLink, newJoint, source);
    }
  }

  static void finish(Model& m, std::vector<std::vector<Inertia>>& parts, const std::vector<std::array<double, 4>>& lims,
                     const std::string& source) {
    m.nq_ = static_cast<int>(m.joint_names_.size());
    const int nl = static_cast<int>(m.link_names_.size());
    if (nl != m.nq_ + 1) fail(source, "internal: nlinks != nq + 1");
    m.q_lower_.resize(m.nq_);
    m.q_upper_.resize(m.nq_);
    m.v_max_.resize(m.nq_);
    m.effort_max_.resize(m.nq_);
    for (int j = 0; j < m.nq_; ++j) {
      m.q_lower_[j] = lims[static_cast<std::size_t>(j)][0];
      m.q_upper_[j] = lims[static_cast<std::size_t>(j)][1];
      m.v_max_[j] = lims[static_cast<std::size_t>(j)][2];
      m.effort_max_[j] = lims[static_cast<std::size_t>(j)][3];
    }
    m.inertias_.resize(static_cast<std::size_t>(nl));
    m.total_mass_ = 0.0;
    for (int l = 0; l < nl; ++l) {
      m.inertias_[static_cast<std::size_t>(l)] = combine(parts[static_cast<std::size_t>(l)]);
      m.total_mass_ += m.inertias_[static_cast<std::size_t>(l)].mass;
    }
    // Supports and subtree sizes (parents come first).
    m.supports_.assign(static_cast<std::size_t>(nl), {});
    m.subtree_size_.assign(static_cast<std::size_t>(nl), 1);
    for (int l = 1; l < nl; ++l) {
      int p = m.parents_[static_cast<std::size_t>(l)];
      if (p < 0 || p >= l) fail(source, "internal: link order");
      m.supports_[static_cast<std::size_t>(l)] = m.supports_[static_cast<std::size_t>(p)];
      m.supports_[static_cast<std::size_t>(l)].push_back(Model::jointOfLink(l));
    }
    for (int l = nl - 1; l > 0; --l) m.subtree_size_[static_cast<std::size_t>(m.parents_[static_cast<std::size_t>(l)])] += m.subtree_size_[static_cast<std::size_t>(l)];
    // Unique frame names.
    for (std::size_t a = 0; a < m.frames_.size(); ++a)
      for (std::size_t b = a + 1; b < m.frames_.size(); ++b)
        if (m.frames_[a].name == m.frames_[b].name) fail(source, "duplicate link/frame name '" + m.frames_[a].name + "'");
    m.q_comfort_ = VecX::Zero(m.nq_);
    // Fast paths of forwardKinematics.
    m.axis_kind_.assign(static_cast<std::size_t>(m.nq_), -1);
    m.axis_sign_.assign(static_cast<std::size_t>(m.nq_), 1.0);
    m.placement_translation_only_.assign(static_cast<std::size_t>(m.nq_), 0);
    for (int j = 0; j < m.nq_; ++j) {
      const auto sj = static_cast<std::size_t>(j);
      const Vec3& a = m.joint_axes_[sj];
      for (int k = 0; k < 3; ++k) {
        if (std::abs(std::abs(a[k]) - 1.0) < 1e-15 && std::abs(a[(k + 1) % 3]) < 1e-15 && std::abs(a[(k + 2) % 3]) < 1e-15) {
          m.axis_kind_[sj] = k;
          m.axis_sign_[sj] = a[k] > 0 ? 1.0 : -1.0;
          m.joint_axes_[sj] = Vec3::Zero();
          m.joint_axes_[sj][k] = m.axis_sign_[sj];
        }
      }
      m.placement_translation_only_[sj] = m.joint_placements_[sj].R == Mat3::Identity() ? 1 : 0;
    }
  }
};

Model Model::fromUrdfString(const std::string& urdf_xml, const ModelOptions& options, const std::string& source) {
  return ModelBuilder::build(urdf_xml, options, source);
}

Model Model::fromUrdfFile(const std::string& path, const ModelOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open URDF file");
  std::ostringstream os;
  os << in.rdbuf();
  Model m = ModelBuilder::build(os.str(), options, path);
  m.urdf_path_ = path;
  return m;
}

int Model::findJoint(std::string_view name) const {
  for (std::size_t i = 0; i < joint_names_.size(); ++i)
    if (joint_names_[i] == name) return static_cast<int>(i);
  return -1;
}
int Model::jointIndex(std::string_view name) const {
  int i = findJoint(name);
  if (i < 0) throw std::out_of_range("robot '" + name_ + "': unknown joint '" + std::string(name) + "'" + suggest(std::string(name), joint_names_));
  return i;
}
int Model::findLink(std::string_view name) const {
  for (std::size_t i = 0; i < link_names_.size(); ++i)
    if (link_names_[i] == name) return static_cast<int>(i);
  return -1;
}
int Model::linkId(std::string_view name) const {
  int i = findLink(name);
  if (i < 0) throw std::out_of_range("robot '" + name_ + "': unknown link '" + std::string(name) + "'" + suggest(std::string(name), link_names_));
  return i;
}
int Model::findFrame(std::string_view name) const {
  for (std::size_t i = 0; i < frames_.size(); ++i)
    if (frames_[i].name == name) return static_cast<int>(i);
  return -1;
}
int Model::frameId(std::string_view name) const {
  int i = findFrame(name);
  if (i < 0) {
    std::vector<std::string> names;
    for (const auto& f : frames_) names.push_back(f.name);
    throw std::out_of_range("robot '" + name_ + "': unknown frame '" + std::string(name) + "'" + suggest(std::string(name), names));
  }
  return i;
}

void Model::clampToLimits(Eigen::Ref<VecX> q) const { q = q.cwiseMax(q_lower_).cwiseMin(q_upper_); }

bool Model::withinLimits(const Eigen::Ref<const VecX>& q, double tolerance) const {
  for (int j = 0; j < nq_; ++j)
    if (q[j] < q_lower_[j] - tolerance || q[j] > q_upper_[j] + tolerance) return false;
  return true;
}

// ------------------------------------------------------------------------------------------------
// Robot lookup and robot.yaml.

std::string findRobotYaml(const std::string& name_or_path, const std::filesystem::path& base) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path p(name_or_path);
  const bool looks_like_path = name_or_path.find('/') != std::string::npos || p.has_extension();
  if (!looks_like_path) {
    // A robot name: robots/<name>/robot.yaml in the data lookup (data_path.hpp).
    DataLookup r = lookupData(fs::path("robots") / p / "robot.yaml", base);
    if (!r.found()) throw DataNotFound("robot", name_or_path, std::move(r.tried));
    return r.path.string();
  }
  const fs::path found = findData(p, "robot", base);
  if (!fs::is_directory(found, ec)) return found.string();
  if (fs::is_regular_file(found / "robot.yaml", ec)) return (found / "robot.yaml").string();
  throw std::runtime_error(found.string() + ": directory has no robot.yaml");
}

void describe(Binder& b, RobotFile& f) {
  b.string("name", f.name).describe("Robot name; empty: the URDF's robot name.");
  b.string("urdf", f.urdf).required().describe("The URDF file, relative to robot.yaml.");
  b.boolean("floating_base", f.floating_base)
      .describe("Prepend 6 virtual joints base_x, base_y, base_z, base_yaw, base_pitch, base_roll.");
  b.numbers("gravity", f.gravity).size(3, 3).inUnit("m/s²").describe("Gravity in the world frame.");
  b.strings("ground_frames", f.ground_frames)
      .describe("Floating base: the comfort pose's base_z puts the lowest of these frames at z = 0.");
  if (b.reading()) f.ground_where = b.at("ground_frames");
  b.numberMap("comfort_pose", "Comfort pose q_cmf: joint -> value [rad or m]; unlisted joints are 0.", f.comfort_pose);
  if (b.reading()) f.comfort_where = b.at("comfort_pose");
  b.section("camera", "The RGB-D camera (optical frame: z forward, x right, y down).", [&](Binder& c) {
    f.camera.present = c.reading() && c.node().IsDefined() && !c.node().IsNull();
    f.camera.where = c.at();
    c.string("frame", f.camera.frame).describe("Frame of the camera (required when the section is given).");
    c.integer("width", f.camera.width).range(1, 100000).inUnit("px").describe("Image width.");
    c.integer("height", f.camera.height).range(1, 100000).inUnit("px").describe("Image height.");
    c.number("hfov_deg", f.camera.hfov_deg).range(0, 360).inUnit("deg").describe("Horizontal field of view (> 0).");
    c.number("vfov_deg", f.camera.vfov_deg).range(0, 360).inUnit("deg").describe("Vertical field of view (> 0).");
    c.number("min_range", f.camera.min_range).atLeast(0).inUnit("m").describe("Nearest valid depth.");
    c.number("max_range", f.camera.max_range).atLeast(0).inUnit("m").describe("Farthest valid depth.");
  });
  b.list<RobotFile::TaskEntry>("tasks", "The task space w (paper §4.2), in row order.", f.tasks, [](Binder& t, RobotFile::TaskEntry& e) {
    e.where = t.at();
    t.string("name", e.name).required().describe("Unique task name.");
    t.choice("type", e.type, {"frame_pose", "frame_position", "frame_orientation", "com", "joint"})
        .required()
        .describe("frame_pose (6 rows), frame_position, frame_orientation (3), com, joint (1).");
    t.string("frame", e.frame).describe("Frame of a frame task.");
    t.string("joint", e.joint).describe("Joint of a joint task.");
    t.strings("mask", e.mask).size(0, 3).describe("Rows kept of frame_position and com tasks: a subset of x, y, z\n(empty: all three).");
  });
  b.list<RobotFile::FrameEntry>("frames", "Extra frames fixed to a link or to another frame.", f.frames,
                                [](Binder& t, RobotFile::FrameEntry& e) {
                                  e.where = t.at();
                                  t.string("name", e.name).required().describe("New frame's name.");
                                  t.string("link", e.link).describe("Link it is fixed to (or give parent).");
                                  t.string("parent", e.parent).describe("Frame it is fixed to (or give link).");
                                  t.numbers("xyz", e.xyz).size(3, 3).inUnit("m").describe("Offset in the parent.");
                                  t.numbers("rpy", e.rpy).size(3, 3).inUnit("rad").describe("Roll, pitch, yaw in the parent.");
                                });
  for (const char* owned : {"collision", "control", "planning", "perception", "walking", "costs"}) b.ignore(owned);
}

RobotFile readRobotFile(const std::string& file) {
  const YAML::Node root = loadYaml(readTextFile(file, "robot.yaml"), file);
  if (!root.IsMap()) {
    throw ConfigError({{locationOf(file, root), "", "robot.yaml must be a mapping, got " + describeNode(root), ""}},
                      ConfigError::Style::Brief);
  }
  RobotFile f;
  readInto(root, file, f, describe);
  return f;
}

namespace {

[[noreturn]] void failAt(const SourceLocation& where, const std::string& key, const std::string& what) {
  throw ConfigError({{where, key, what, ""}}, ConfigError::Style::Brief);
}

Transform rpyTransform(const std::vector<double>& xyz, const std::vector<double>& rpy) {
  Transform t;
  t.R = (Eigen::AngleAxisd(rpy[2], Vec3::UnitZ()) * Eigen::AngleAxisd(rpy[1], Vec3::UnitY()) *
         Eigen::AngleAxisd(rpy[0], Vec3::UnitX()))
            .toRotationMatrix();
  t.p = Vec3(xyz[0], xyz[1], xyz[2]);
  return t;
}

}  // namespace

// The steps that resolve a RobotFile against the model built from its URDF, one job each.
struct RobotFileResolver {
  Model& m;
  const RobotFile& f;

  void addFrames() {
    for (std::size_t i = 0; i < f.frames.size(); ++i) {
      const auto& e = f.frames[i];
      const std::string key = "frames[" + std::to_string(i) + "]";
      if (e.link.empty() == e.parent.empty())
        failAt(e.where, key, "a frames entry needs 'parent' (a frame) or 'link', one of them");
      if (m.findFrame(e.name) >= 0) failAt(e.where, key + ".name", "frame '" + e.name + "' exists already");
      Frame fr;
      fr.name = e.name;
      Transform base;
      if (!e.parent.empty()) {
        const int pf = m.findFrame(e.parent);
        if (pf < 0) failAt(e.where, key + ".parent", "unknown frame '" + e.parent + "'");
        fr.link = m.frames_[static_cast<std::size_t>(pf)].link;
        base = m.frames_[static_cast<std::size_t>(pf)].placement;
      } else {
        const int l = m.findLink(e.link);
        if (l < 0) failAt(e.where, key + ".link", "unknown link '" + e.link + "'" + suggest(e.link, m.link_names_));
        fr.link = l;
      }
      fr.placement = base * rpyTransform(e.xyz, e.rpy);
      m.frames_.push_back(fr);
    }
  }

  void applyComfortPose() {
    for (const auto& [jn, v] : f.comfort_pose) {
      const int j = m.findJoint(jn);
      if (j < 0) failAt(f.comfort_where, "comfort_pose." + jn, "unknown joint '" + jn + "'" + suggest(jn, m.joint_names_));
      if (v < m.q_lower_[j] || v > m.q_upper_[j])
        failAt(f.comfort_where, "comfort_pose." + jn, std::to_string(v) + " outside the joint limits");
      m.q_comfort_[j] = v;
    }
  }

  /// z of a frame in the comfort pose, by forward kinematics along its chain (no Data needed).
  double comfortHeight(int frame) const {
    const Frame& fr = m.frames_[static_cast<std::size_t>(frame)];
    Transform T = fr.placement;
    for (int l = fr.link; l > 0; l = m.parents_[static_cast<std::size_t>(l)]) {
      const int j = Model::jointOfLink(l);
      const auto sj = static_cast<std::size_t>(j);
      Transform motion;
      if (m.joint_types_[sj] == JointType::Revolute)
        motion.R = Eigen::AngleAxisd(m.q_comfort_[j], m.joint_axes_[sj]).toRotationMatrix();
      else
        motion.p = m.q_comfort_[j] * m.joint_axes_[sj];
      T = m.joint_placements_[sj] * motion * T;
    }
    return T.p.z();
  }

  /// Floating base: shift base_z so that the lowest ground frame is at z = 0 in the comfort pose.
  void placeOnGround() {
    if (f.ground_frames.empty()) return;
    if (!m.floating_base_) failAt(f.ground_where, "ground_frames", "needs floating_base: true");
    double zmin = kInf;
    for (const auto& fn : f.ground_frames) {
      const int fr = m.findFrame(fn);
      if (fr < 0) failAt(f.ground_where, "ground_frames", "unknown frame '" + fn + "'");
      zmin = std::min(zmin, comfortHeight(fr));
    }
    m.q_comfort_[2] -= zmin;
  }

  void setCamera() {
    const auto& c = f.camera;
    if (!c.present) return;
    if (c.frame.empty()) failAt(c.where, "camera.frame", "missing required key");
    if (m.findFrame(c.frame) < 0) failAt(c.where, "camera.frame", "unknown frame '" + c.frame + "'");
    if (!(c.hfov_deg > 0) || !(c.vfov_deg > 0)) failAt(c.where, "camera", "hfov_deg and vfov_deg must be > 0");
    constexpr double kDeg = 3.14159265358979323846 / 180.0;
    m.camera_.frame = c.frame;
    m.camera_.width = c.width;
    m.camera_.height = c.height;
    m.camera_.hfov = c.hfov_deg * kDeg;
    m.camera_.vfov = c.vfov_deg * kDeg;
    m.camera_.min_range = c.min_range;
    m.camera_.max_range = c.max_range;
  }

  TaskSpec task(const RobotFile::TaskEntry& e, const std::string& key) const {
    static const std::vector<std::string> kTypes = {"frame_pose", "frame_position", "frame_orientation", "com", "joint"};
    TaskSpec s;
    s.name = e.name;
    for (const auto& o : m.task_specs_)
      if (o.name == s.name) failAt(e.where, key + ".name", "duplicate task '" + s.name + "'");
    s.kind = static_cast<TaskSpec::Kind>(std::find(kTypes.begin(), kTypes.end(), e.type) - kTypes.begin());
    const bool frame_task = s.kind == TaskSpec::Kind::FramePose || s.kind == TaskSpec::Kind::FramePosition ||
                            s.kind == TaskSpec::Kind::FrameOrientation;
    if (frame_task) {
      if (e.frame.empty()) failAt(e.where, key + ".frame", "task '" + s.name + "': missing key 'frame'");
      if (m.findFrame(e.frame) < 0) failAt(e.where, key + ".frame", "task '" + s.name + "': unknown frame '" + e.frame + "'");
      s.target = e.frame;
    } else if (s.kind == TaskSpec::Kind::JointCoordinate) {
      if (e.joint.empty()) failAt(e.where, key + ".joint", "task '" + s.name + "': missing key 'joint'");
      if (m.findJoint(e.joint) < 0) failAt(e.where, key + ".joint", "task '" + s.name + "': unknown joint '" + e.joint + "'");
      s.target = e.joint;
    }
    if (!e.mask.empty()) {
      if (s.kind != TaskSpec::Kind::FramePosition && s.kind != TaskSpec::Kind::CenterOfMass)
        failAt(e.where, key + ".mask", "task '" + s.name + "': 'mask' only for frame_position and com");
      s.mask = {false, false, false};
      for (const auto& ax : e.mask) {
        if (ax != "x" && ax != "y" && ax != "z") failAt(e.where, key + ".mask", "entries must be x, y or z");
        s.mask[static_cast<std::size_t>(ax[0] - 'x')] = true;
      }
    }
    return s;
  }

  void addTasks() {
    for (std::size_t i = 0; i < f.tasks.size(); ++i) m.task_specs_.push_back(task(f.tasks[i], "tasks[" + std::to_string(i) + "]"));
  }
};

Model loadRobot(const std::string& name_or_path) {
  namespace fs = std::filesystem;
  const std::string file = findRobotYaml(name_or_path);
  if (fs::path(file).extension() == ".urdf") return Model::fromUrdfFile(file);
  const RobotFile f = readRobotFile(file);
  ModelOptions opt;
  opt.name = f.name;
  opt.floating_base = f.floating_base;
  const fs::path dir = fs::path(file).parent_path();
  fs::path urdf_path(f.urdf);
  if (urdf_path.is_relative()) urdf_path = dir / urdf_path;
  Model m = Model::fromUrdfFile(urdf_path.string(), opt);
  m.robot_dir_ = dir.string();
  m.gravity_ = Vec3(f.gravity[0], f.gravity[1], f.gravity[2]);
  RobotFileResolver r{m, f};
  r.addFrames();
  r.applyComfortPose();
  r.placeOnGround();
  r.setCamera();
  r.addTasks();
  return m;
}

// ------------------------------------------------------------------------------------------------

Data::Data(const Model& model) {
  const auto nl = static_cast<std::size_t>(model.nlinks());
  const int nq = model.nq();
  q = VecX::Zero(nq);
  link_pose.assign(nl, Transform{});
  joint_axis.assign(static_cast<std::size_t>(nq), Vec3::UnitZ());
  joint_origin.assign(static_cast<std::size_t>(nq), Vec3::Zero());
  frame_pose.assign(static_cast<std::size_t>(model.nframes()), Transform{});
  link_com.assign(nl, Vec3::Zero());
  subtree_com.assign(nl, Vec3::Zero());
  subtree_mass.assign(nl, 0.0);
  subtree_inertia.assign(nl, Mat3::Zero());
  v.assign(nl, Eigen::Matrix<double, 6, 1>::Zero());
  a.assign(nl, Eigen::Matrix<double, 6, 1>::Zero());
  f.assign(nl, Eigen::Matrix<double, 6, 1>::Zero());
  tau = VecX::Zero(nq);
  J = Matrix6X::Zero(6, nq);
  tmp3 = Matrix3X::Zero(3, nq);
  tmp3b = Matrix3X::Zero(3, nq);
  tmpNN = MatX::Zero(nq, nq);
}

}  // namespace overstep::model
