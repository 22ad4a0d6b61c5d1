// Robot collision model: collision.yaml loading, world-frame SSV update, self and world distances
// with joint-space gradients through the witness-point Jacobians.
#include "overstep/model/collision_model.hpp"

#include "overstep/model/binder.hpp"
#include "overstep/model/text.hpp"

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

void describe(Binder& b, CollisionFile& f) {
  b.number("activation_distance", f.activation_distance)
      .atLeast(0)
      .inUnit("m")
      .describe("Distance below which a pair of SSVs is reported (and costs).");
  b.listMap<CollisionFile::Part>("links", "Each link's swept-sphere volumes (in the link frame).", f.links,
                                 [](Binder& p, CollisionFile::Part& e) {
                                   e.where = p.at();
                                   p.choice("type", e.type, {"point", "line", "triangle"})
                                       .required()
                                       .describe("point (sphere), line (capsule) or triangle swept sphere.");
                                   p.rows("points", e.points)
                                       .required()
                                       .size(3, 3)
                                       .inUnit("m")
                                       .describe("1, 2 or 3 points [x, y, z] (point, line, triangle).");
                                   p.number("radius", e.radius).required().atLeast(0).inUnit("m").describe("Sphere radius.");
                                 });
  b.list<CollisionFile::PairGroup>("self_pairs", "Groups of links checked against each other for self-collision.",
                                   f.self_pairs, [](Binder& g, CollisionFile::PairGroup& e) {
                                     e.where = g.at();
                                     g.string("name", e.name).describe("Group name (groups of one name share an index); default groupN.");
                                     g.strings("a", e.a).required().size(1, 10000).describe("Links of one side.");
                                     g.strings("b", e.b).required().size(1, 10000).describe("Links of the other side.");
                                   });
}

struct CollisionModelBuilder {
  const Model& model;
  CollisionModel cm;

  [[noreturn]] static void fail(const SourceLocation& where, const std::string& path, const std::string& msg) {
    throw ConfigError({{where, path, msg, ""}}, ConfigError::Style::Brief);
  }

  int linkByName(const std::string& name, const SourceLocation& where, const std::string& path) const {
    const int l = model.findLink(name);
    if (l < 0) fail(where, path, "unknown link '" + name + "' (nearest: '" + nearestName(name, model.linkNames(), 1000) + "')");
    return l;
  }

  static Ssv part(const CollisionFile::Part& e, const std::string& path) {
    const int npts = e.type == "point" ? 1 : e.type == "line" ? 2 : 3;
    if (static_cast<int>(e.points.size()) != npts)
      fail(e.where, path + ".points", "a " + e.type + " needs exactly " + std::to_string(npts) + " points [x, y, z]");
    Ssv s;
    s.type = npts == 1 ? SsvType::Point : npts == 2 ? SsvType::Line : SsvType::Triangle;
    for (int i = 0; i < 3; ++i) {
      const auto& p = e.points[static_cast<std::size_t>(std::min(i, npts - 1))];
      s.p[static_cast<std::size_t>(i)] = Vec3(p[0], p[1], p[2]);
    }
    s.radius = e.radius;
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

  void addParts(const CollisionFile& f) {
    for (const auto& entry : f.links) {
      const std::string lpath = "links." + entry.name;
      const int l = linkByName(entry.name, entry.where, lpath);
      if (!cm.link_parts_[static_cast<std::size_t>(l)].empty()) fail(entry.where, lpath, "link listed twice");
      if (entry.items.empty()) fail(entry.where, lpath, "expected a non-empty list of SSVs");
      for (std::size_t i = 0; i < entry.items.size(); ++i) {
        CollisionPart part;
        part.link = l;
        part.index = static_cast<int>(i);
        part.local = CollisionModelBuilder::part(entry.items[i], lpath + "[" + std::to_string(i) + "]");
        part.name = entry.name + "[" + std::to_string(i) + "]";
        cm.link_parts_[static_cast<std::size_t>(l)].push_back(static_cast<int>(cm.parts_.size()));
        cm.parts_.push_back(std::move(part));
      }
    }
  }

  void addPairs(const CollisionFile& f) {
    std::set<std::pair<int, int>> seen;
    for (std::size_t g = 0; g < f.self_pairs.size(); ++g) {
      const auto& grp = f.self_pairs[g];
      const std::string gpath = "self_pairs[" + std::to_string(g) + "]";
      const std::string name = grp.name.empty() ? "group" + std::to_string(g) : grp.name;
      // Groups with the same name (e.g. the left and the right arm) share one index.
      auto git = std::find(cm.group_names_.begin(), cm.group_names_.end(), name);
      const int gi = static_cast<int>(git - cm.group_names_.begin());
      if (git == cm.group_names_.end()) cm.group_names_.push_back(name);
      std::vector<int> la, lb;
      for (const char* side : {"a", "b"}) {
        const auto& names = side[0] == 'a' ? grp.a : grp.b;
        for (std::size_t i = 0; i < names.size(); ++i) {
          const std::string ipath = gpath + "." + side + "[" + std::to_string(i) + "]";
          const int l = linkByName(names[i], grp.where, ipath);
          if (cm.link_parts_[static_cast<std::size_t>(l)].empty())
            fail(grp.where, ipath, "link '" + model.linkName(l) + "' has no SSVs in 'links'");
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

  void build(const CollisionFile& f) {
    cm.nq_ = model.nq();
    cm.link_parts_.assign(static_cast<std::size_t>(model.nlinks()), {});
    cm.activation_distance_ = f.activation_distance;
    addParts(f);
    addPairs(f);
  }
};

const std::vector<int>& CollisionModel::partsOfLink(int link) const {
  return link_parts_.at(static_cast<std::size_t>(link));
}

CollisionModel CollisionModel::fromYamlString(const Model& model, const std::string& yaml,
                                              const std::string& source) {
  const YAML::Node root = loadYaml(yaml, source);
  if (!root.IsMap()) {
    throw ConfigError({{locationOf(source, root), "(root)", "expected a mapping with 'links' and 'self_pairs', got " + describeNode(root), ""}},
                      ConfigError::Style::Brief);
  }
  CollisionFile f;
  Binder b(root, source);
  describe(b, f);
  b.close();
  if (!b.has("links")) b.fail("links", "missing required key");
  CollisionModelBuilder builder{model, {}};
  builder.build(f);
  builder.cm.source_ = source;
  return std::move(builder.cm);
}

CollisionModel CollisionModel::fromYamlFile(const Model& model, const std::string& path) {
  return fromYamlString(model, readTextFile(path, "collision model"), path);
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
