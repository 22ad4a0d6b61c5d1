// Robot collision model: collision.yaml loading, world-frame SSV update, self and world distances
// with joint-space gradients through the witness-point Jacobians.
#include "overstep/model/text.hpp"
#include "overstep/model/collision_model.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "overstep/model/kinematics.hpp"

namespace overstep::model {

struct CollisionModelBuilder {
  std::string source;
  const Model& model;
  CollisionModel cm;

  [[noreturn]] void fail(const YAML::Node& node, const std::string& path, const std::string& msg) const {
    std::ostringstream os;
    os << source;
    if (node.IsDefined() && node.Mark().line >= 0)
      os << ":" << node.Mark().line + 1 << ":" << node.Mark().column + 1;
    os << ": " << path << ": " << msg;
    throw std::runtime_error(os.str());
  }

  static std::size_t editDistance(const std::string& a, const std::string& b) {
    return model::editDistance(a, b);
  }

  static std::string nearest(const std::string& key, const std::vector<std::string>& valid) {
    std::string best;
    std::size_t bd = std::string::npos;
    for (const std::string& v : valid) {
      const std::size_t d = editDistance(key, v);
      if (d < bd) {
        bd = d;
        best = v;
      }
    }
    return best;
  }

  void checkKeys(const YAML::Node& map, const std::string& path, const std::vector<std::string>& valid) const {
    for (const auto& kv : map) {
      const std::string key = kv.first.as<std::string>();
      if (std::find(valid.begin(), valid.end(), key) == valid.end()) {
        fail(kv.first, path.empty() ? key : path + "." + key,
             "unknown key (did you mean '" + nearest(key, valid) + "'?)");
      }
    }
  }

  double number(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) fail(n, path, "expected a number");
    double v;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(n, path, "expected a number, got '" + n.Scalar() + "'");
    }
    if (!std::isfinite(v)) fail(n, path, "must be finite");
    return v;
  }

  int linkByName(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) fail(n, path, "expected a link name");
    const std::string name = n.as<std::string>();
    const int l = model.findLink(name);
    if (l < 0) {
      fail(n, path, "unknown link '" + name + "' (nearest: '" + nearest(name, model.linkNames()) + "')");
    }
    return l;
  }

  Ssv parsePart(const YAML::Node& e, const std::string& path) const {
    if (!e.IsMap()) fail(e, path, "expected a map {type, points, radius}");
    checkKeys(e, path, {"type", "points", "radius"});
    const YAML::Node t = e["type"];
    if (!t) fail(e, path + ".type", "missing");
    const std::string ts = t.as<std::string>();
    int npts;
    SsvType type;
    if (ts == "point") {
      type = SsvType::Point;
      npts = 1;
    } else if (ts == "line") {
      type = SsvType::Line;
      npts = 2;
    } else if (ts == "triangle") {
      type = SsvType::Triangle;
      npts = 3;
    } else {
      fail(t, path + ".type", "unknown SSV type '" + ts + "' (expected point, line or triangle; nearest: '" +
                                  nearest(ts, {"point", "line", "triangle"}) + "')");
    }
    const YAML::Node pts = e["points"];
    if (!pts) fail(e, path + ".points", "missing");
    if (!pts.IsSequence() || static_cast<int>(pts.size()) != npts)
      fail(pts, path + ".points", "a " + ts + " needs exactly " + std::to_string(npts) + " points [x, y, z]");
    Ssv s;
    s.type = type;
    for (int i = 0; i < npts; ++i) {
      const YAML::Node p = pts[static_cast<std::size_t>(i)];
      const std::string pp = path + ".points[" + std::to_string(i) + "]";
      if (!p.IsSequence() || p.size() != 3) fail(p, pp, "expected [x, y, z]");
      for (int k = 0; k < 3; ++k)
        s.p[static_cast<std::size_t>(i)][k] = number(p[static_cast<std::size_t>(k)], pp + "[" + std::to_string(k) + "]");
    }
    for (int i = npts; i < 3; ++i) s.p[static_cast<std::size_t>(i)] = s.p[static_cast<std::size_t>(npts - 1)];
    const YAML::Node r = e["radius"];
    if (!r) fail(e, path + ".radius", "missing");
    s.radius = number(r, path + ".radius");
    if (s.radius < 0.0) fail(r, path + ".radius", "must be >= 0");
    return s;
  }

  /// Links directly connected, or connected only through links that carry no SSV.
  bool adjacent(int a, int b) const {
    auto up = [&](int from, int to) {
      int l = model.parent(from);
      while (l >= 0) {
        if (l == to) return true;
        if (!cm.link_parts_[static_cast<std::size_t>(l)].empty()) return false;
        l = model.parent(l);
      }
      return false;
    };
    return up(a, b) || up(b, a);
  }

  void build(const YAML::Node& root) {
    if (!root.IsMap()) fail(root, "<root>", "expected a map with 'links' and 'self_pairs'");
    checkKeys(root, "", {"links", "self_pairs", "activation_distance"});
    cm.nq_ = model.nq();
    cm.link_parts_.assign(static_cast<std::size_t>(model.nlinks()), {});
    const YAML::Node links = root["links"];
    if (!links) fail(root, "links", "missing");
    if (!links.IsMap()) fail(links, "links", "expected a map link_name -> list of SSVs");
    for (const auto& kv : links) {
      const std::string lname = kv.first.as<std::string>();
      const std::string lpath = "links." + lname;
      const int l = linkByName(kv.first, lpath);
      if (!cm.link_parts_[static_cast<std::size_t>(l)].empty()) fail(kv.first, lpath, "link listed twice");
      if (!kv.second.IsSequence() || kv.second.size() == 0)
        fail(kv.second, lpath, "expected a non-empty list of SSVs");
      for (std::size_t i = 0; i < kv.second.size(); ++i) {
        CollisionPart part;
        part.link = l;
        part.index = static_cast<int>(i);
        part.local = parsePart(kv.second[i], lpath + "[" + std::to_string(i) + "]");
        part.name = lname + "[" + std::to_string(i) + "]";
        cm.link_parts_[static_cast<std::size_t>(l)].push_back(static_cast<int>(cm.parts_.size()));
        cm.parts_.push_back(std::move(part));
      }
    }
    if (const YAML::Node ad = root["activation_distance"]) {
      cm.activation_distance_ = number(ad, "activation_distance");
      if (cm.activation_distance_ < 0.0) fail(ad, "activation_distance", "must be >= 0");
    }
    const YAML::Node groups = root["self_pairs"];
    if (!groups) return;
    if (!groups.IsSequence()) fail(groups, "self_pairs", "expected a list of {name, a, b}");
    std::set<std::pair<int, int>> seen;
    for (std::size_t g = 0; g < groups.size(); ++g) {
      const YAML::Node grp = groups[g];
      const std::string gpath = "self_pairs[" + std::to_string(g) + "]";
      if (!grp.IsMap()) fail(grp, gpath, "expected a map {name, a, b}");
      checkKeys(grp, gpath, {"name", "a", "b"});
      std::string name = grp["name"] ? grp["name"].as<std::string>() : "group" + std::to_string(g);
      // Groups with the same name (e.g. the left and the right arm) share one index.
      auto git = std::find(cm.group_names_.begin(), cm.group_names_.end(), name);
      const int gi = static_cast<int>(git - cm.group_names_.begin());
      if (git == cm.group_names_.end()) cm.group_names_.push_back(name);
      std::vector<int> la, lb;
      for (const char* side : {"a", "b"}) {
        const YAML::Node s = grp[side];
        const std::string spath = gpath + "." + side;
        if (!s) fail(grp, spath, "missing");
        if (!s.IsSequence() || s.size() == 0) fail(s, spath, "expected a non-empty list of link names");
        for (std::size_t i = 0; i < s.size(); ++i) {
          const std::string ipath = spath + "[" + std::to_string(i) + "]";
          const int l = linkByName(s[i], ipath);
          if (cm.link_parts_[static_cast<std::size_t>(l)].empty())
            fail(s[i], ipath, "link '" + model.linkName(l) + "' has no SSVs in 'links'");
          (side[0] == 'a' ? la : lb).push_back(l);
        }
      }
      for (int a : la)
        for (int b : lb) {
          if (a == b || adjacent(a, b)) continue;
          for (int pa : cm.link_parts_[static_cast<std::size_t>(a)])
            for (int pb : cm.link_parts_[static_cast<std::size_t>(b)]) {
              const std::pair<int, int> key(std::min(pa, pb), std::max(pa, pb));
              if (!seen.insert(key).second) continue;
              cm.pairs_.push_back(SelfPair{pa, pb, gi});
            }
        }
    }
  }
};

const std::vector<int>& CollisionModel::partsOfLink(int link) const {
  return link_parts_.at(static_cast<std::size_t>(link));
}

CollisionModel CollisionModel::fromYamlString(const Model& model, const std::string& yaml,
                                              const std::string& source) {
  CollisionModelBuilder b{source, model, {}};
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    std::ostringstream os;
    os << source << ":" << e.mark.line + 1 << ":" << e.mark.column + 1 << ": YAML syntax error: " << e.msg;
    throw std::runtime_error(os.str());
  }
  try {
    b.build(root);
  } catch (const YAML::Exception& e) {
    std::ostringstream os;
    os << source << ":" << e.mark.line + 1 << ":" << e.mark.column + 1 << ": " << e.msg;
    throw std::runtime_error(os.str());
  }
  b.cm.source_ = source;
  return std::move(b.cm);
}

CollisionModel CollisionModel::fromYamlFile(const Model& model, const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open collision model");
  std::stringstream ss;
  ss << in.rdbuf();
  return fromYamlString(model, ss.str(), path);
}

CollisionModel CollisionModel::load(const Model& model) {
  if (model.robotDirectory().empty())
    throw std::runtime_error("robot '" + model.name() +
                             "' was not loaded from a robot directory: no collision.yaml to read");
  return fromYamlFile(model, model.robotDirectory() + "/collision.yaml");
}

CollisionData::CollisionData(const CollisionModel& cmodel, int world_capacity)
    : world(static_cast<std::size_t>(cmodel.nparts())),
      part_lo(static_cast<std::size_t>(cmodel.nparts()), Vec3::Zero()),
      part_hi(static_cast<std::size_t>(cmodel.nparts()), Vec3::Zero()),
      self(static_cast<std::size_t>(cmodel.npairs())),
      self_gradient(MatX::Zero(cmodel.npairs(), cmodel.nq())),
      world_hits(static_cast<std::size_t>(std::max(world_capacity, 0))),
      world_gradient(MatX::Zero(std::max(world_capacity, 0), cmodel.nq())),
      Ja(MatX::Zero(3, cmodel.nq())),
      Jb(MatX::Zero(3, cmodel.nq())),
      hit_buffer(static_cast<std::size_t>(std::max(world_capacity, 0))) {
  for (int i = 0; i < cmodel.nparts(); ++i) world[static_cast<std::size_t>(i)] = cmodel.part(i).local;
}

void updateCollisionGeometry(const CollisionModel& cmodel, const Model& /*model*/, const Data& data,
                             CollisionData& cdata) {
  const int n = cmodel.nparts();
  for (int i = 0; i < n; ++i) {
    const CollisionPart& part = cmodel.part(i);
    const Transform& T = data.link_pose[static_cast<std::size_t>(part.link)];
    Ssv& w = cdata.world[static_cast<std::size_t>(i)];
    w.type = part.local.type;
    w.radius = part.local.radius;
    for (int k = 0; k < 3; ++k) w.p[static_cast<std::size_t>(k)] = T.act(part.local.p[static_cast<std::size_t>(k)]);
    aabb(w, cdata.part_lo[static_cast<std::size_t>(i)], cdata.part_hi[static_cast<std::size_t>(i)]);
  }
}

void distanceGradient(const Model& model, const Data& data, int link_a, const Vec3& w_a, int link_b,
                      const Vec3& w_b, const Vec3& n, CollisionData& cdata,
                      Eigen::Ref<Eigen::RowVectorXd, 0, Eigen::InnerStride<>> out) {
  pointJacobian(model, data, link_a, w_a, cdata.Ja);
  if (link_b >= 0) {
    pointJacobian(model, data, link_b, w_b, cdata.Jb);
    out.noalias() = n.transpose() * (cdata.Jb - cdata.Ja);
  } else {
    out.noalias() = -(n.transpose() * cdata.Ja);
  }
}

namespace {

/// out[j] += sign * n^T J_link(w)[:, j] for the joints of `link` from position `from` of its
/// support on: the columns of pointJacobian (a x (w - o) for revolute joints, a for prismatic
/// ones) contracted with n without forming J.
template <class Row>
inline void addNormalJacobian(const Model& model, const Data& data, int link, const Vec3& w, const Vec3& n,
                              double sign, std::size_t from, Row&& out) {
  const std::vector<int>& support = model.supportJoints(link);
  for (std::size_t k = from; k < support.size(); ++k) {
    const int j = support[k];
    const Vec3& axis = data.joint_axis[static_cast<std::size_t>(j)];
    const double v = model.jointType(j) == JointType::Revolute
                         ? axis.dot((w - data.joint_origin[static_cast<std::size_t>(j)]).cross(n))
                         : axis.dot(n);
    out(j) += sign * v;
  }
}

/// Length of the common prefix of two supports (the joints moving both links).
inline std::size_t commonSupport(const Model& model, int a, int b) {
  const std::vector<int>& sa = model.supportJoints(a);
  const std::vector<int>& sb = model.supportJoints(b);
  std::size_t k = 0;
  while (k < sa.size() && k < sb.size() && sa[k] == sb[k]) ++k;
  return k;
}

}  // namespace

double computeSelfDistances(const CollisionModel& cmodel, const Model& model, const Data& data,
                            CollisionData& cdata, bool gradients, double gradient_cutoff) {
  double dmin = std::numeric_limits<double>::infinity();
  int imin = -1;
  const int np = cmodel.npairs();
  for (int k = 0; k < np; ++k) {
    const SelfPair& pr = cmodel.selfPairs()[static_cast<std::size_t>(k)];
    const SsvDistance d = distance(cdata.world[static_cast<std::size_t>(pr.a)], cdata.world[static_cast<std::size_t>(pr.b)]);
    cdata.self[static_cast<std::size_t>(k)] = d;
    if (d.distance < dmin) {
      dmin = d.distance;
      imin = k;
    }
    if (gradients && d.distance < gradient_cutoff) {
      // n^T (J_b(w_b) - J_a(w_a)). Joints moving both links contribute n^T (a x (w_b - w_a)) = 0
      // because n is parallel to w_b - w_a (or w_b == w_a at contact), so they are skipped.
      const int la = cmodel.part(pr.a).link, lb = cmodel.part(pr.b).link;
      const std::size_t common = commonSupport(model, la, lb);
      auto row = cdata.self_gradient.row(k);
      row.setZero();
      addNormalJacobian(model, data, lb, d.witness_b, d.normal, 1.0, common, row);
      addNormalJacobian(model, data, la, d.witness_a, d.normal, -1.0, common, row);
    }
  }
  cdata.self_min = dmin;
  cdata.self_min_pair = imin;
  return dmin;
}

void worldDistanceGradient(const CollisionModel& cmodel, const Model& model, const Data& data,
                           const RobotWorldDistance& hit,
                           Eigen::Ref<Eigen::RowVectorXd, 0, Eigen::InnerStride<>> out) {
  out.setZero();
  addNormalJacobian(model, data, cmodel.part(hit.part).link, hit.distance.witness_a, hit.distance.normal, -1.0, 0,
                    out);
}

int computeWorldDistances(const CollisionModel& cmodel, const Model& model, const Data& data,
                          const CollisionWorld& world, double activation, CollisionData& cdata,
                          bool gradients) {
  const int capacity = static_cast<int>(cdata.world_hits.size());
  int count = 0;
  bool overflow = false;
  double dmin = std::numeric_limits<double>::infinity();
  std::span<WorldHit> buffer(cdata.hit_buffer.data(), cdata.hit_buffer.size());
  for (int i = 0; i < cmodel.nparts(); ++i) {
    const std::size_t found = world.partsNear(cdata.world[static_cast<std::size_t>(i)], activation, buffer);
    const std::size_t kept = std::min(found, buffer.size());
    if (found > kept) overflow = true;
    for (std::size_t h = 0; h < kept; ++h) {
      const WorldHit& hit = buffer[h];
      if (hit.distance.distance < dmin) dmin = hit.distance.distance;
      if (count >= capacity) {
        overflow = true;
        continue;
      }
      RobotWorldDistance& r = cdata.world_hits[static_cast<std::size_t>(count)];
      r.part = i;
      r.obstacle_id = hit.obstacle_id;
      r.obstacle_part = hit.part;
      r.distance = hit.distance;
      if (gradients) {
        auto row = cdata.world_gradient.row(count);
        row.setZero();
        addNormalJacobian(model, data, cmodel.part(i).link, hit.distance.witness_a, hit.distance.normal, -1.0, 0,
                          row);
      }
      ++count;
    }
  }
  cdata.world_count = count;
  cdata.world_overflow = overflow;
  cdata.world_min = dmin;
  return count;
}

std::array<int, 3> ssvTypeCounts(const CollisionModel& cmodel) {
  std::array<int, 3> c{0, 0, 0};
  for (const CollisionPart& p : cmodel.parts()) ++c[static_cast<std::size_t>(p.local.type)];
  return c;
}

}  // namespace overstep::model
