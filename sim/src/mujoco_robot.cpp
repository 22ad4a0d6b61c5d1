#include "overstep/sim/mujoco_robot.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "overstep/control/contact_estimate.hpp"
#include "overstep/model/kinematics.hpp"

namespace overstep::sim {
namespace {

using model::Vec3;

std::string v3(const Vec3& v) {
  std::ostringstream s;
  s << std::setprecision(12) << v.x() << ' ' << v.y() << ' ' << v.z();
  return s.str();
}

std::string quat(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  std::ostringstream s;
  s << std::setprecision(12) << q.w() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z();
  return s.str();
}

/// Rotation taking the z axis onto `axis` (unit).
Eigen::Matrix3d zTo(const Vec3& axis) {
  return Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), axis.normalized()).toRotationMatrix();
}

int requireLink(const model::Model& m, const std::string& name, const char* key) {
  const int l = m.findLink(name);
  if (l < 0) throw std::invalid_argument(std::string("mujoco: ") + key + ": no link '" + name + "' in robot " + m.name());
  return l;
}

int requireFrame(const model::Model& m, const std::string& name, const char* key) {
  const int f = m.findFrame(name);
  if (f < 0) throw std::invalid_argument(std::string("mujoco: ") + key + ": no frame '" + name + "' in robot " + m.name());
  return f;
}

/// Geoms of one link from its collision parts (see the header: spheres, capsules, one box for the
/// triangles). The box stops at the axis of a revolute child joint that lies inside it, on the side of
/// the child's parts: a sole box reaching past the toe joint would put its front edge ahead of and
/// below the axis, so that edge digs into the floor when the heel lifts, the toe never carries the
/// load in toe-off and the foot rocks on a sharp edge instead of rolling on the toe.
void linkGeoms(const model::Model& m, const model::CollisionModel& cm, int link, const std::vector<int>& children,
               std::ostream& x) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  bool have_box = false;
  for (int i : cm.partsOfLink(link)) {
    const model::Ssv& s = cm.part(i).local;
    const std::string name = "part" + std::to_string(i);
    switch (s.type) {
      case model::SsvType::Point:
        x << "<geom name=\"" << name << "\" type=\"sphere\" size=\"" << s.radius << "\" pos=\"" << v3(s.p[0]) << "\"/>\n";
        break;
      case model::SsvType::Line:
        if ((s.p[1] - s.p[0]).norm() < 1e-9)
          x << "<geom name=\"" << name << "\" type=\"sphere\" size=\"" << s.radius << "\" pos=\"" << v3(s.p[0]) << "\"/>\n";
        else
          x << "<geom name=\"" << name << "\" type=\"capsule\" size=\"" << s.radius << "\" fromto=\"" << v3(s.p[0]) << ' '
            << v3(s.p[1]) << "\"/>\n";
        break;
      case model::SsvType::Triangle:
        for (const Vec3& p : s.p) {
          lo = lo.cwiseMin(p - Vec3::Constant(s.radius));
          hi = hi.cwiseMax(p + Vec3::Constant(s.radius));
        }
        have_box = true;
        break;
    }
  }
  if (!have_box) return;
  for (int c : children) {
    const int j = model::Model::jointOfLink(c);
    if (m.jointType(j) != model::JointType::Revolute || cm.partsOfLink(c).empty()) continue;
    const model::Transform& T = m.jointPlacement(j);
    const Vec3 a = (T.R * m.jointAxis(j)).normalized();
    if (((T.p - lo).array() <= 0.0).any() || ((hi - T.p).array() <= 0.0).any()) continue;  // axis outside the box
    Vec3 centre = Vec3::Zero();
    int n = 0;
    for (int i : cm.partsOfLink(c)) {
      const model::Ssv& s = cm.part(i).local;
      for (int k = 0; k < s.pointCount(); ++k, ++n) centre += T.R * s.p[static_cast<std::size_t>(k)] + T.p;
    }
    Vec3 d = centre / std::max(n, 1) - T.p;
    d -= a * a.dot(d);
    int k = 0;
    d.cwiseAbs().maxCoeff(&k);
    if (std::abs(d[k]) < 1e-6) continue;
    if (d[k] > 0) hi[k] = T.p[k];
    else lo[k] = T.p[k];
  }
  x << "<geom name=\"box" << link << "\" type=\"box\" size=\"" << v3((hi - lo) / 2) << "\" pos=\"" << v3((hi + lo) / 2)
    << "\"/>\n";
}

void inertial(const model::Inertia& in, double scale, const Vec3& com_offset, std::ostream& x) {
  // MuJoCo rejects moving bodies without mass: massless links get a negligible one.
  const double mass = std::max(in.mass * scale, 1e-4);
  const Eigen::Matrix3d I = in.mass > 1e-6 ? Eigen::Matrix3d(in.rotational * scale) : Eigen::Matrix3d::Identity() * 1e-8;
  x << std::setprecision(12) << "<inertial pos=\"" << v3(in.com + com_offset) << "\" mass=\"" << mass << "\" fullinertia=\""
    << std::max(I(0, 0), 1e-9) << ' ' << std::max(I(1, 1), 1e-9) << ' ' << std::max(I(2, 2), 1e-9) << ' ' << I(0, 1)
    << ' ' << I(0, 2) << ' ' << I(1, 2) << "\"/>\n";
}

struct XmlBuilder {
  const model::Model& m;
  const model::CollisionModel& cm;
  const MujocoParams& p;
  std::vector<std::vector<int>> children;
  int ft[2], imu, sole_frame[2], com_link;

  void body(int l, std::ostream& x) const {
    x << "<body name=\"" << m.linkName(l) << "\"";
    const int root = m.nBaseJoints();
    if (l != root) {
      const model::Transform& T = m.jointPlacement(model::Model::jointOfLink(l));
      x << " pos=\"" << v3(T.p) << "\" quat=\"" << quat(T.R) << "\"";
    }
    x << ">\n";
    if (l == root) {
      x << "<freejoint name=\"root\"/>\n";
    } else {
      const int j = model::Model::jointOfLink(l);
      x << std::setprecision(12) << "<joint name=\"" << m.jointName(j) << "\" type=\""
        << (m.jointType(j) == model::JointType::Prismatic ? "slide" : "hinge") << "\" axis=\"" << v3(m.jointAxis(j))
        << "\" armature=\"" << p.armature << "\" damping=\"" << p.damping << "\"";
      if (std::isfinite(m.qLower()[j]) && std::isfinite(m.qUpper()[j]))
        x << " limited=\"true\" range=\"" << m.qLower()[j] << ' ' << m.qUpper()[j] << "\"";
      x << "/>\n";
    }
    inertial(m.inertia(l), p.mass_scale, l == com_link ? p.com_offset : Vec3::Zero(), x);
    linkGeoms(m, cm, l, children[static_cast<std::size_t>(l)], x);
    for (int s = 0; s < 2; ++s) {
      if (ft[s] == l) x << "<site name=\"ft" << s << "\"/>\n";
      const model::Frame& f = m.frame(sole_frame[s]);
      if (f.link == l) x << "<site name=\"sole" << s << "\" pos=\"" << v3(f.placement.p) << "\" quat=\"" << quat(f.placement.R) << "\"/>\n";
    }
    if (imu == l) x << "<site name=\"imu\"/>\n";
    for (int c : children[static_cast<std::size_t>(l)]) body(c, x);
    x << "</body>\n";
  }
};

void sceneGeoms(const Scene& scene, std::ostream& x) {
  x << std::setprecision(12);
  if (scene.floor.present)
    x << "<geom name=\"floor\" type=\"plane\" size=\"0 0 1\" pos=\"0 0 " << scene.floor.z << "\" class=\"world\"/>\n";
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    const std::string name = "object" + std::to_string(i);
    const Vec3 pos = o.pose.translation();
    const Eigen::Matrix3d R = o.pose.rotation();
    switch (o.kind) {
      case ObjectKind::Box:
      case ObjectKind::Platform:
        x << "<geom name=\"" << name << "\" type=\"box\" size=\"" << v3(o.size / 2) << "\" pos=\"" << v3(pos)
          << "\" quat=\"" << quat(R) << "\" class=\"world\"/>\n";
        break;
      case ObjectKind::Sphere:
        x << "<geom name=\"" << name << "\" type=\"sphere\" size=\"" << o.radius << "\" pos=\"" << v3(pos)
          << "\" class=\"world\"/>\n";
        break;
      case ObjectKind::Cylinder:
        x << "<geom name=\"" << name << "\" type=\"cylinder\" size=\"" << o.radius << ' ' << o.length / 2 << "\" pos=\""
          << v3(pos) << "\" quat=\"" << quat(zTo(o.axis)) << "\" class=\"world\"/>\n";
        break;
      case ObjectKind::Stairs:
        for (int k = 0; k < o.count; ++k) {
          const Vec3 c((k + 0.5) * o.run, 0.0, (k + 1) * o.rise / 2);
          const Vec3 half(o.run / 2, o.width / 2, (k + 1) * o.rise / 2);
          x << "<geom name=\"" << name << "_" << k << "\" type=\"box\" size=\"" << v3(half) << "\" pos=\""
            << v3(o.pose * c) << "\" quat=\"" << quat(R) << "\" class=\"world\"/>\n";
        }
        break;
      case ObjectKind::Mesh: {
        // Collision with the convex hull of the mesh (MuJoCo's mesh collision).
        x << "<geom name=\"" << name << "\" type=\"mesh\" mesh=\"mesh" << i << "\" pos=\"" << v3(pos) << "\" quat=\""
          << quat(R) << "\" class=\"world\"/>\n";
        break;
      }
    }
  }
}

void meshAssets(const Scene& scene, std::ostream& x) {
  bool any = false;
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    if (o.kind != ObjectKind::Mesh || o.local_mesh.vertices.empty()) continue;
    if (!any) x << "<asset>\n";
    any = true;
    x << "<mesh name=\"mesh" << i << "\" vertex=\"";
    for (const auto& v : o.local_mesh.vertices) x << v3(v.cast<double>()) << ' ';
    x << "\"/>\n";
  }
  if (any) x << "</asset>\n";
}

}  // namespace

void validate(const MujocoParams& p) {
  auto positive = [](double v, const char* key) {
    if (!(v > 0.0) || !std::isfinite(v))
      throw std::invalid_argument(std::string("mujoco: ") + key + " must be positive and finite (got " + std::to_string(v) + ")");
  };
  auto nonneg = [](double v, const char* key) {
    if (!(v >= 0.0) || !std::isfinite(v))
      throw std::invalid_argument(std::string("mujoco: ") + key + " must be >= 0 and finite (got " + std::to_string(v) + ")");
  };
  positive(p.timestep, "timestep");
  if (p.timestep > 0.01) throw std::invalid_argument("mujoco: timestep must not exceed 0.01 s");
  positive(p.stiffness, "stiffness");
  nonneg(p.damping, "damping");
  nonneg(p.armature, "armature");
  nonneg(p.motor_time_constant, "motor_time_constant");
  nonneg(p.integral_time, "integral_time");
  nonneg(p.integral_limit, "integral_limit");
  positive(p.friction, "friction");
  positive(p.solref[0], "solref[0] (time constant)");
  positive(p.solref[1], "solref[1] (damping ratio)");
  if (p.solref[0] < 2 * p.timestep)
    throw std::invalid_argument("mujoco: solref time constant must be at least twice the timestep");
  if (!(p.solimp[0] > 0 && p.solimp[0] < 1 && p.solimp[1] > 0 && p.solimp[1] < 1 && p.solimp[2] > 0))
    throw std::invalid_argument("mujoco: solimp needs 0 < d0, dwidth < 1 and width > 0");
  nonneg(p.record_seconds, "record_seconds");
  positive(p.mass_scale, "mass_scale");
  if (!p.com_offset.allFinite()) throw std::invalid_argument("mujoco: com_offset must be finite");
  if (!p.push_force.allFinite() || !std::isfinite(p.push_time)) throw std::invalid_argument("mujoco: push must be finite");
  nonneg(p.push_duration, "push_duration");
}

std::string mujocoXml(const model::Model& m, const model::CollisionModel& cm, const Scene& scene, const MujocoParams& p) {
  validate(p);
  if (!m.floatingBase()) throw std::invalid_argument("mujoco: robot " + m.name() + " has no floating base");
  XmlBuilder b{m, cm, p, {}, {}, 0, {}, -1};
  if (p.com_offset.squaredNorm() > 0.0) b.com_link = requireLink(m, p.com_offset_link, "com_offset_link");
  b.ft[0] = requireLink(m, p.left_foot, "left_foot");
  b.ft[1] = requireLink(m, p.right_foot, "right_foot");
  b.imu = requireLink(m, p.imu_link, "imu_link");
  b.sole_frame[0] = requireFrame(m, p.left_sole, "left_sole");
  b.sole_frame[1] = requireFrame(m, p.right_sole, "right_sole");
  if (!p.left_toe.empty()) requireLink(m, p.left_toe, "left_toe");
  if (!p.right_toe.empty()) requireLink(m, p.right_toe, "right_toe");
  b.children.resize(static_cast<std::size_t>(m.nlinks()));
  for (int l = m.nBaseJoints() + 1; l < m.nlinks(); ++l) b.children[static_cast<std::size_t>(m.parent(l))].push_back(l);
  std::ostringstream x;
  x << std::setprecision(12);
  x << "<mujoco model=\"" << m.name() << "\">\n"
    << "<compiler angle=\"radian\" inertiafromgeom=\"false\" boundmass=\"1e-4\" boundinertia=\"1e-9\"/>\n"
    << "<option timestep=\"" << p.timestep << "\" gravity=\"" << v3(m.gravity()) << "\" integrator=\"Euler\"/>\n"
    << "<size njmax=\"3000\" nconmax=\"600\"/>\n"
    << "<default>\n"
    << "<geom contype=\"1\" conaffinity=\"0\" condim=\"3\" friction=\"" << p.friction << " 0.005 0.0001\" solref=\""
    << p.solref[0] << ' ' << p.solref[1] << "\" solimp=\"" << p.solimp[0] << ' ' << p.solimp[1] << ' ' << p.solimp[2]
    << ' ' << p.solimp[3] << ' ' << p.solimp[4] << "\"/>\n"
    << "<default class=\"world\"><geom contype=\"0\" conaffinity=\"1\"/></default>\n"
    << "</default>\n";
  meshAssets(scene, x);
  x << "<worldbody>\n";
  sceneGeoms(scene, x);
  b.body(m.nBaseJoints(), x);
  x << "</worldbody>\n<sensor>\n";
  for (int s = 0; s < 2; ++s) x << "<force site=\"ft" << s << "\"/>\n<torque site=\"ft" << s << "\"/>\n";
  x << "<framequat objtype=\"site\" objname=\"imu\"/>\n<gyro site=\"imu\"/>\n<accelerometer site=\"imu\"/>\n"
    << "</sensor>\n</mujoco>\n";
  return x.str();
}

MujocoRobot::MujocoRobot(const model::Model& model, const model::CollisionModel& collision, const Scene& scene,
                         std::vector<control::JointSpec> joints, const Eigen::VectorXd& q0, const MujocoParams& params)
    : HardwareComponent(std::move(joints)), params_(params), xml_(mujocoXml(model, collision, scene, params)) {
  if (q0.size() != model.nq())
    throw std::invalid_argument("mujoco: initial state has " + std::to_string(q0.size()) + " entries, the model " +
                                std::to_string(model.nq()));
  // Load from memory through MuJoCo's virtual file system.
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* fname = "overstep_robot.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), fname, static_cast<int>(xml_.size())) != 0)
    throw std::runtime_error("mujoco: cannot create the in-memory model file");
  const int idx = mj_findFileVFS(vfs.get(), fname);
  std::memcpy(vfs->filedata[idx], xml_.data(), xml_.size());
  char err[1000] = "";
  m_ = mj_loadXML(fname, vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  if (m_ == nullptr) throw std::runtime_error(std::string("mujoco: model does not compile: ") + err);
  d_ = mj_makeData(m_);
  q0_full_ = q0;

  const int n = numJoints();
  qpos_adr_.resize(static_cast<std::size_t>(n));
  dof_adr_.resize(static_cast<std::size_t>(n));
  kp_.setConstant(n, params_.stiffness);
  kd_.setConstant(n, params_.damping);
  tau_max_.setConstant(n, std::numeric_limits<double>::infinity());
  tau_.setZero(n);
  q_d_.setZero(n);
  qd_d_.setZero(n);
  for (int i = 0; i < n; ++i) {
    const std::string& name = this->joints()[static_cast<std::size_t>(i)].name;
    const int jid = mj_name2id(m_, mjOBJ_JOINT, name.c_str());
    const int mj = model.findJoint(name);
    if (jid < 0 || mj < 0) throw std::invalid_argument("mujoco: hardware joint '" + name + "' is not a robot joint");
    qpos_adr_[static_cast<std::size_t>(i)] = m_->jnt_qposadr[jid];
    dof_adr_[static_cast<std::size_t>(i)] = m_->jnt_dofadr[jid];
    if (params_.effort_limits && std::isfinite(model.effortMax()[mj]) && model.effortMax()[mj] > 0)
      tau_max_[i] = model.effortMax()[mj];
    q_d_[i] = q0[mj];
  }
  // Integral action: ∫e bounded so that kp/T_i ∫e stays within the integral torque's bound.
  integral_.setZero(n);
  integral_max_.setZero(n);
  if (params_.integral_time > 0.0)
    for (int i = 0; i < n; ++i) {
      const double cap = params_.integral_limit * (std::isfinite(tau_max_[i]) ? tau_max_[i] : kp_[i] * 0.01);
      integral_max_[i] = cap * params_.integral_time / kp_[i];
    }
  // Root pose of q0 from the model's forward kinematics.
  model::Data data(model);
  model::forwardKinematics(model, data, q0);
  const model::Transform& root = data.link_pose[static_cast<std::size_t>(model.nBaseJoints())];
  root_pos0_ = root.p;
  root_quat0_ = Eigen::Quaterniond(root.R);
  root_body_ = mj_name2id(m_, mjOBJ_BODY, model.linkName(model.nBaseJoints()).c_str());
  for (int s = 0; s < 2; ++s) {
    const std::string ft = "ft" + std::to_string(s), sole = "sole" + std::to_string(s);
    ft_site_[static_cast<std::size_t>(s)] = mj_name2id(m_, mjOBJ_SITE, ft.c_str());
    sole_site_[static_cast<std::size_t>(s)] = mj_name2id(m_, mjOBJ_SITE, sole.c_str());
  }
  imu_site_ = mj_name2id(m_, mjOBJ_SITE, "imu");
  // Sensor addresses, in the order mujocoXml declares them.
  force_adr_ = {m_->sensor_adr[0], m_->sensor_adr[2]};
  torque_adr_ = {m_->sensor_adr[1], m_->sensor_adr[3]};
  quat_adr_ = m_->sensor_adr[4];
  gyro_adr_ = m_->sensor_adr[5];
  acc_adr_ = m_->sensor_adr[6];
  // Which geoms belong to which foot.
  const int foot_body[2] = {mj_name2id(m_, mjOBJ_BODY, params_.left_foot.c_str()),
                            mj_name2id(m_, mjOBJ_BODY, params_.right_foot.c_str())};
  const int toe_body[2] = {params_.left_toe.empty() ? -2 : mj_name2id(m_, mjOBJ_BODY, params_.left_toe.c_str()),
                           params_.right_toe.empty() ? -2 : mj_name2id(m_, mjOBJ_BODY, params_.right_toe.c_str())};
  for (int f = 0; f < 2; ++f) {
    foot_body_[static_cast<std::size_t>(f)] = foot_body[f];
    toe_body_[static_cast<std::size_t>(f)] = toe_body[f] >= 0 ? toe_body[f] : -1;
  }
  geom_foot_.assign(static_cast<std::size_t>(m_->ngeom), -2);
  geom_toe_.assign(static_cast<std::size_t>(m_->ngeom), 0);
  for (int g = 0; g < m_->ngeom; ++g) {
    const int bd = m_->geom_bodyid[g];
    if (bd == 0) continue;
    int f = -1;
    for (int s = 0; s < 2; ++s) {
      if (bd == foot_body[s] || bd == toe_body[s]) f = s;
      if (bd == toe_body[s]) geom_toe_[static_cast<std::size_t>(g)] = 1;
    }
    geom_foot_[static_cast<std::size_t>(g)] = f;
  }
  // Timed scene objects: contact only inside their window.
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    if (!o.timed()) continue;
    const std::string prefix = "object" + std::to_string(i);
    for (int g = 0; g < m_->ngeom; ++g) {
      const char* nm = mj_id2name(m_, mjOBJ_GEOM, g);
      if (nm == nullptr) continue;
      const std::string s(nm);
      if (s == prefix || s.rfind(prefix + "_", 0) == 0) timed_.push_back({g, o.appears_at, o.vanishes_at});
    }
  }
  reset();
  if (params_.push_time >= 0.0) {
    push_force_ = params_.push_force;
    push_from_ = params_.push_time;
    push_until_ = params_.push_time + params_.push_duration;
  }
  // Sole footprint (sole-frame xy) and sensor heights from the compiled geometry at q0.
  sole_lo_ = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  sole_hi_ = -sole_lo_;
  for (int s = 0; s < 2; ++s) {
    const int ss = sole_site_[static_cast<std::size_t>(s)];
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Rs(d_->site_xmat + 9 * ss);
    const Eigen::Map<const Vec3> ps(d_->site_xpos + 3 * ss);
    const int fs = ft_site_[static_cast<std::size_t>(s)];
    ft_height_[static_cast<std::size_t>(s)] = (Rs.transpose() * (Eigen::Map<const Vec3>(d_->site_xpos + 3 * fs) - ps)).z();
    if (s == 1) continue;  // both feet are alike; the footprint is taken from the left one
    for (int g = 0; g < m_->ngeom; ++g) {
      if (geom_foot_[static_cast<std::size_t>(g)] != s) continue;
      const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Rg(d_->geom_xmat + 9 * g);
      const Vec3 pg(d_->geom_xpos[3 * g], d_->geom_xpos[3 * g + 1], d_->geom_xpos[3 * g + 2]);
      const Vec3 sz(m_->geom_size[3 * g], m_->geom_size[3 * g + 1], m_->geom_size[3 * g + 2]);
      const int type = m_->geom_type[g];
      for (int c = 0; c < 8; ++c) {
        Vec3 local;
        if (type == mjGEOM_BOX) local = Vec3((c & 1 ? 1 : -1) * sz.x(), (c & 2 ? 1 : -1) * sz.y(), (c & 4 ? 1 : -1) * sz.z());
        else if (type == mjGEOM_CAPSULE) local = Vec3((c & 1 ? 1 : -1) * sz.x(), (c & 2 ? 1 : -1) * sz.x(), (c & 4 ? 1 : -1) * (sz.y() + sz.x()));
        else local = Vec3((c & 1 ? 1 : -1) * sz.x(), (c & 2 ? 1 : -1) * sz.x(), (c & 4 ? 1 : -1) * sz.x());
        const Vec3 w = Rs.transpose() * (pg + Rg * local - ps);
        if (w.z() > 0.01) continue;  // only what reaches down to the sole
        sole_lo_ = sole_lo_.cwiseMin(w.head<2>());
        sole_hi_ = sole_hi_.cwiseMax(w.head<2>());
      }
    }
  }
  const std::size_t capacity = static_cast<std::size_t>(params_.record_seconds * 1000.0) + 1;
  samples_.reserve(capacity);
}

MujocoRobot::~MujocoRobot() {
  if (d_ != nullptr) mj_deleteData(d_);
  if (m_ != nullptr) mj_deleteModel(m_);
}

double MujocoRobot::totalMass() const {
  double s = 0.0;
  for (int b = 1; b < m_->nbody; ++b) s += m_->body_mass[b];
  return s;
}

void MujocoRobot::reset() noexcept {
  mj_resetData(m_, d_);
  for (int k = 0; k < 3; ++k) d_->qpos[k] = root_pos0_[k];
  d_->qpos[3] = root_quat0_.w();
  d_->qpos[4] = root_quat0_.x();
  d_->qpos[5] = root_quat0_.y();
  d_->qpos[6] = root_quat0_.z();
  for (int i = 0; i < numJoints(); ++i) d_->qpos[qpos_adr_[static_cast<std::size_t>(i)]] = q_d_[i];
  tau_.setZero();
  integral_.setZero();
  t_ = 0.0;
  mj_forward(m_, d_);
}

control::HardwareStatus MujocoRobot::onActivate() {
  samples_.clear();
  dropped_ = 0;
  return control::HardwareStatus::Ok;
}

void MujocoRobot::step() noexcept {
  const double h = m_->opt.timestep;
  const double lag = params_.motor_time_constant > 0.0 ? 1.0 - std::exp(-h / params_.motor_time_constant) : 1.0;
  for (int i = 0; i < numJoints(); ++i) {
    const int qa = qpos_adr_[static_cast<std::size_t>(i)], da = dof_adr_[static_cast<std::size_t>(i)];
    const double v = d_->qvel[da];
    // The motor's torque is the whole PD law, limited as a whole: its damping is part of what
    // the motor delivers, not a passive brake beyond its effort limit.
    const double e = q_d_[i] - d_->qpos[qa];
    double cmd = kp_[i] * e + kd_[i] * (qd_d_[i] - v);
    if (params_.integral_time > 0.0) {
      const double ki = kp_[i] / params_.integral_time;
      const double with = cmd + ki * integral_[i];
      // Anti-windup: the integral advances only while the servo is not saturated.
      if (std::abs(with) < tau_max_[i]) integral_[i] = std::clamp(integral_[i] + e * h, -integral_max_[i], integral_max_[i]);
      cmd += ki * integral_[i];
    }
    cmd = std::clamp(cmd, -tau_max_[i], tau_max_[i]);
    tau_[i] += (cmd - tau_[i]) * lag;
    // The joint's damping −kd q̇ is integrated implicitly by MuJoCo (stable for light links at any
    // kd); +kd q̇ here hands that part back to the motor, so the applied torque is tau_ while it
    // is unsaturated up to the implicit step, and exactly the limit when saturated.
    d_->qfrc_applied[da] = tau_[i] + kd_[i] * v;
  }
  for (int k = 0; k < 6; ++k) d_->xfrc_applied[6 * root_body_ + k] = 0.0;
  if (t_ >= push_from_ && t_ < push_until_)
    for (int k = 0; k < 3; ++k) d_->xfrc_applied[6 * root_body_ + k] = push_force_[k];
  for (const TimedGeom& g : timed_)
    m_->geom_conaffinity[g.geom] = (t_ >= g.from && t_ < g.to) ? 1 : 0;
  mj_step(m_, d_);
  cycle_iterations_ = std::max(cycle_iterations_, d_->solver_iter);
  t_ += h;
  ++steps_;
}

void MujocoRobot::simulate(double seconds) noexcept {
  const int n = std::max(0, static_cast<int>(std::ceil(seconds / m_->opt.timestep - 1e-9)));
  for (int k = 0; k < n; ++k) step();
}

void MujocoRobot::push(const Eigen::Vector3d& force, double duration) noexcept {
  push_force_ = force;
  push_from_ = t_;
  push_until_ = t_ + duration;
}

void MujocoRobot::sense(control::JointState& out) const noexcept {
  for (int i = 0; i < numJoints(); ++i) {
    out.q[i] = d_->qpos[qpos_adr_[static_cast<std::size_t>(i)]];
    out.qd[i] = d_->qvel[dof_adr_[static_cast<std::size_t>(i)]];
  }
  for (int s = 0; s < 2; ++s) {
    control::ForceTorqueReading& ft = out.ft[static_cast<std::size_t>(s)];
    // MuJoCo's force sensor: the interaction force of the site's body with its parent in the
    // site frame, pointing from the child (foot) to the parent (leg): the force on the leg.
    const int fa = force_adr_[static_cast<std::size_t>(s)], ta = torque_adr_[static_cast<std::size_t>(s)];
    ft.force = -Vec3(d_->sensordata[fa], d_->sensordata[fa + 1], d_->sensordata[fa + 2]);
    ft.torque = -Vec3(d_->sensordata[ta], d_->sensordata[ta + 1], d_->sensordata[ta + 2]);
    ft.valid = true;
  }
  out.imu.orientation = Eigen::Quaterniond(d_->sensordata[quat_adr_], d_->sensordata[quat_adr_ + 1],
                                           d_->sensordata[quat_adr_ + 2], d_->sensordata[quat_adr_ + 3]);
  out.imu.angular_velocity = Vec3(d_->sensordata[gyro_adr_], d_->sensordata[gyro_adr_ + 1], d_->sensordata[gyro_adr_ + 2]);
  out.imu.linear_acceleration = Vec3(d_->sensordata[acc_adr_], d_->sensordata[acc_adr_ + 1], d_->sensordata[acc_adr_ + 2]);
  out.imu.valid = true;
}

void MujocoRobot::record() noexcept {
  const int iterations = cycle_iterations_;
  cycle_iterations_ = 0;
  if (samples_.size() >= samples_.capacity()) {
    ++dropped_;
    return;
  }
  PhysicsSample s;
  s.t = t_;
  s.base = Vec3(d_->xpos[3 * root_body_], d_->xpos[3 * root_body_ + 1], d_->xpos[3 * root_body_ + 2]);
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Ri(d_->site_xmat + 9 * imu_site_);
  s.inclination = std::acos(std::clamp(Ri(2, 2), -1.0, 1.0));
  auto rollPitch = [](const auto& R) {
    return Eigen::Vector2d(std::atan2(R(2, 1), R(2, 2)), std::asin(std::clamp(-R(2, 0), -1.0, 1.0)));
  };
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Rb(d_->xmat + 9 * root_body_);
  s.base_rp = rollPitch(Rb);
  s.sole_bottom = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  for (int g = 0; g < m_->ngeom; ++g) {
    const int f = geom_foot_[static_cast<std::size_t>(g)];
    if (f < 0) continue;
    // Lowest point of the geom: its centre minus its extent along the world z axis.
    const mjtNum* R = d_->geom_xmat + 9 * g;  // row-major: R[6..8] is the world z row
    const mjtNum* sz = m_->geom_size + 3 * g;
    double ext = 0.0;
    switch (m_->geom_type[g]) {
      case mjGEOM_BOX: ext = std::abs(R[6]) * sz[0] + std::abs(R[7]) * sz[1] + std::abs(R[8]) * sz[2]; break;
      case mjGEOM_CAPSULE: ext = std::abs(R[8]) * sz[1] + sz[0]; break;
      default: ext = sz[0]; break;
    }
    double& lo = s.sole_bottom[static_cast<std::size_t>(f)];
    lo = std::min(lo, d_->geom_xpos[3 * g + 2] - ext);
  }
  for (int i = 0; i < numJoints(); ++i) {
    const double e = std::abs(q_d_[i] - d_->qpos[qpos_adr_[static_cast<std::size_t>(i)]]);
    if (e > s.max_tracking_error) {
      s.max_tracking_error = e;
      s.worst_joint = i;
    }
    if (std::isfinite(tau_max_[i]) && std::abs(tau_[i]) >= tau_max_[i] * (1.0 - 1e-9)) ++s.saturated;
  }
  double fz_sum = 0.0;
  Eigen::Vector2d cop_sum = Eigen::Vector2d::Zero(), sensor_sum = Eigen::Vector2d::Zero();
  double sensor_fz = 0.0;
  for (int f = 0; f < 2; ++f) {
    const std::size_t fi = static_cast<std::size_t>(f);
    const int ss = sole_site_[fi];
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Rs(d_->site_xmat + 9 * ss);
    s.sole[fi] = Vec3(d_->site_xpos[3 * ss], d_->site_xpos[3 * ss + 1], d_->site_xpos[3 * ss + 2]);
    s.sole_yaw[fi] = std::atan2(Rs(1, 0), Rs(0, 0));
    s.sole_rp[fi] = rollPitch(Rs);
    // The contact wrench the sensor implies (a robot's model-based compensation of what lies below
    // its ankle sensor, exact here): the sensor reads the force and moment on the leg, C + Σ m g −
    // Σ m a and the like for the foot and toe bodies, so C = F + Σ m (a − g) and, about the sensor
    // point p, M = τ + Σ [(c − p) × m (a − g) + I α] (the gyroscopic ω × I ω is neglected).
    // Without it a swing foot's inertia reads up to ±60 N, and the CoP of a foot whose sensor
    // force is small (touch-down, toe-off) is far off.
    const int fa = force_adr_[fi], ta = torque_adr_[fi], fs = ft_site_[fi];
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Rf(d_->site_xmat + 9 * fs);
    const Vec3 pf(d_->site_xpos[3 * fs], d_->site_xpos[3 * fs + 1], d_->site_xpos[3 * fs + 2]);
    Vec3 Cw = Rf * -Vec3(d_->sensordata[fa], d_->sensordata[fa + 1], d_->sensordata[fa + 2]);
    Vec3 Mw = Rf * -Vec3(d_->sensordata[ta], d_->sensordata[ta + 1], d_->sensordata[ta + 2]);
    for (int b : {foot_body_[fi], toe_body_[fi]}) {
      if (b < 0) continue;
      mjtNum acc[6];
      // At the body's CoM, world axes, (rot, lin); MuJoCo's accelerations include −g (an
      // accelerometer's reading: +g at rest), so lin is a − g.
      mj_objectAcceleration(m_, d_, mjOBJ_BODY, b, acc, 0);
      const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Ri(d_->ximat + 9 * b);
      const Vec3 I(m_->body_inertia[3 * b], m_->body_inertia[3 * b + 1], m_->body_inertia[3 * b + 2]);
      const Vec3 alpha(acc[0], acc[1], acc[2]);
      const Vec3 c(d_->xipos[3 * b], d_->xipos[3 * b + 1], d_->xipos[3 * b + 2]);
      control::addBodyLoad(Cw, Mw, pf, m_->body_mass[b], c, Vec3(acc[3], acc[4], acc[5]));
      Mw += Ri * I.cwiseProduct(Ri.transpose() * alpha);
    }
    s.sensor_force[fi] = Cw.z();
    // CoP of this foot (sensor frame = foot link frame at the ankle; the sole lies ft_height below
    // it): p_x = (−τ_y − d f_x) / f_z, p_y = (τ_x − d f_y) / f_z.
    const Vec3 F = Rf.transpose() * Cw, T = Rf.transpose() * Mw;
    const double dz = ft_height_[fi];
    if (F.z() > 1.0) {
      const Vec3 local((-T.y() - dz * F.x()) / F.z(), (T.x() - dz * F.y()) / F.z(), -dz);
      s.sensor_cop[fi] = (pf + Rf * local).head<2>();
      sensor_sum += F.z() * s.sensor_cop[fi];
      sensor_fz += F.z();
    } else {
      s.sensor_cop[fi] = s.sole[fi].head<2>();
    }
  }
  for (int k = 0; k < d_->ncon; ++k) {
    const mjContact& c = d_->contact[k];
    mjtNum f6[6];
    mj_contactForce(m_, d_, k, f6);
    const double fn = std::abs(f6[0]);
    const int a = geom_foot_[static_cast<std::size_t>(c.geom1)], b = geom_foot_[static_cast<std::size_t>(c.geom2)];
    const int robot = a != -2 ? a : b;
    if (robot >= 0) {
      s.normal_force[static_cast<std::size_t>(robot)] += fn;
      if (geom_toe_[static_cast<std::size_t>(a != -2 ? c.geom1 : c.geom2)] != 0) s.toe_force[static_cast<std::size_t>(robot)] += fn;
      cop_sum += fn * Eigen::Vector2d(c.pos[0], c.pos[1]);
      fz_sum += fn;
    } else {
      s.other_contact_force += fn;
    }
  }
  s.cop = fz_sum > 1e-6 ? Eigen::Vector2d(cop_sum / fz_sum) : Eigen::Vector2d(s.base.head<2>());
  s.sensor_total_cop = sensor_fz > 1e-6 ? Eigen::Vector2d(sensor_sum / sensor_fz) : s.cop;
  s.contacts = d_->ncon;
  s.constraints = d_->nefc;
  s.solver_iterations = iterations;
  samples_.push_back(s);
}

control::HardwareStatus MujocoRobot::onRead(std::int64_t now_ns, std::int64_t period_ns, control::JointState& out) noexcept {
  const double period = static_cast<double>(std::max<std::int64_t>(period_ns, 0)) * 1e-9;
  const int n = std::max(1, static_cast<int>(std::ceil(period / m_->opt.timestep - 1e-9)));
  if (have_targets_) {
    // n equal steps covering the period (the timestep stays the configured one when it divides it).
    const double h0 = m_->opt.timestep;
    m_->opt.timestep = period > 0.0 ? period / n : h0;
    for (int k = 0; k < n; ++k) step();
    m_->opt.timestep = h0;
  } else {
    mj_forward(m_, d_);  // the first read reports the initial state
  }
  sense(out);
  out.stamp_ns = now_ns;
  out.fresh = true;
  out.estop = false;
  out.hold = false;
  if (have_targets_) record();
  // Physics blew up (NaN): report it; the safety filter latches its e-stop on a bad reading.
  for (int i = 0; i < numJoints(); ++i)
    if (!std::isfinite(out.q[i])) return fail("mujoco: simulation diverged (non-finite joint state)");
  return control::HardwareStatus::Ok;
}

control::HardwareStatus MujocoRobot::onWrite(std::int64_t, const control::JointCommand& cmd) noexcept {
  q_d_ = cmd.q_d;
  qd_d_ = cmd.qd_d;
  have_targets_ = true;
  return control::HardwareStatus::Ok;
}

}  // namespace overstep::sim
