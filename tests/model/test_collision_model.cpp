// Robot collision model: collision.yaml for lola and planar5, self-collision and world distances,
// their joint-space gradients against central finite differences (random configurations, relative
// error <= 1e-6), zero allocations, and clear errors for malformed files.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <string>

#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "support/alloc_counter.hpp"

namespace om = overstep::model;
using om::Ssv;
using om::Vec3;
using om::VecX;

namespace {

VecX randomConfiguration(const om::Model& m, std::mt19937_64& g) {
  VecX q(m.nq());
  for (int j = 0; j < m.nq(); ++j) {
    double lo = m.qLower()[j], hi = m.qUpper()[j];
    if (!std::isfinite(lo) || !std::isfinite(hi)) {
      lo = -0.4;
      hi = 0.4;
    }
    q[j] = std::uniform_real_distribution<double>(lo, hi)(g);
  }
  return q;
}

struct Robot {
  om::Model model;
  om::CollisionModel cmodel;
  explicit Robot(const std::string& name)
      : model(om::loadRobot(name)), cmodel(om::CollisionModel::load(model)) {}
};

double relErr(const Eigen::RowVectorXd& g, const Eigen::RowVectorXd& fd) {
  return (g - fd).norm() / std::max(g.norm(), 1e-3);
}

/// Self-pair distance k at configuration q (fresh evaluation).
double selfDistanceAt(const Robot& r, om::Data& data, om::CollisionData& cd, const VecX& q, int k) {
  om::forwardKinematics(r.model, data, q);
  om::updateCollisionGeometry(r.cmodel, r.model, data, cd);
  const om::SelfPair& p = r.cmodel.selfPairs()[static_cast<std::size_t>(k)];
  return om::distance(cd.world[static_cast<std::size_t>(p.a)], cd.world[static_cast<std::size_t>(p.b)]).distance;
}

void checkSelfGradients(const std::string& name, int configurations) {
  Robot r(name);
  om::Data data(r.model), data2(r.model);
  om::CollisionData cd(r.cmodel), cd2(r.cmodel);
  std::mt19937_64 g(99);
  const double h = 1e-6;
  int checked = 0;
  double worst = 0.0;
  for (int c = 0; c < configurations; ++c) {
    const VecX q = randomConfiguration(r.model, g);
    om::forwardKinematics(r.model, data, q);
    om::updateCollisionGeometry(r.cmodel, r.model, data, cd);
    om::computeSelfDistances(r.cmodel, r.model, data, cd, true);
    for (int k = 0; k < r.cmodel.npairs(); ++k) {
      const om::SsvDistance& d = cd.self[static_cast<std::size_t>(k)];
      const om::SelfPair& p = r.cmodel.selfPairs()[static_cast<std::size_t>(k)];
      const double skeleton = d.distance + r.cmodel.part(p.a).local.radius + r.cmodel.part(p.b).local.radius;
      if (skeleton < 1e-3) continue;  // skeletons touching: the distance has a kink there
      Eigen::RowVectorXd fd(r.model.nq());
      for (int j = 0; j < r.model.nq(); ++j) {
        VecX qp = q, qm = q;
        qp[j] += h;
        qm[j] -= h;
        fd[j] = (selfDistanceAt(r, data2, cd2, qp, k) - selfDistanceAt(r, data2, cd2, qm, k)) / (2 * h);
      }
      // The contracted gradient equals the one formed from two pointJacobian calls.
      Eigen::RowVectorXd viaJ(r.model.nq());
      om::distanceGradient(r.model, data, r.cmodel.part(p.a).link, d.witness_a, r.cmodel.part(p.b).link,
                           d.witness_b, d.normal, cd, viaJ);
      EXPECT_LE((viaJ - cd.self_gradient.row(k)).norm(), 1e-12 * std::max(1.0, viaJ.norm()));
      const double e = relErr(cd.self_gradient.row(k), fd);
      worst = std::max(worst, e);
      EXPECT_LE(e, 1e-6) << name << " pair " << r.cmodel.part(p.a).name << "-" << r.cmodel.part(p.b).name
                         << " config " << c << "\n analytic " << cd.self_gradient.row(k) << "\n fd " << fd;
      ++checked;
    }
  }
  EXPECT_GT(checked, configurations * r.cmodel.npairs() / 2);
  ::testing::Test::RecordProperty("worst_relative_error", std::to_string(worst));
}

om::CollisionWorld obstaclesAround(std::mt19937_64& g, const Vec3& centre, double spread, int n) {
  om::CollisionWorld w;
  std::uniform_real_distribution<double> u(-spread, spread), rad(0.02, 0.1);
  for (int i = 0; i < n; ++i) {
    const Vec3 c = centre + Vec3(u(g), u(g), u(g));
    om::Obstacle o;
    o.id = static_cast<std::uint32_t>(i + 1);
    switch (i % 3) {
      case 0:
        o.parts.push_back(Ssv::point(c, rad(g)));
        break;
      case 1:
        o.parts.push_back(Ssv::line(c, c + Vec3(u(g), u(g), u(g)) * 0.3, rad(g)));
        break;
      default:
        o.parts.push_back(Ssv::triangle(c, c + Vec3(u(g), u(g), u(g)) * 0.3, c + Vec3(u(g), u(g), u(g)) * 0.3, rad(g)));
    }
    w.setObstacle(o);
  }
  return w;
}

void checkWorldGradients(const std::string& name, const Vec3& centre, double spread, int configurations) {
  Robot r(name);
  om::Data data(r.model), data2(r.model);
  om::CollisionData cd(r.cmodel), cd2(r.cmodel);
  std::mt19937_64 g(5);
  const om::CollisionWorld world = obstaclesAround(g, centre, spread, 60);
  const double h = 1e-6;
  int checked = 0;
  for (int c = 0; c < configurations; ++c) {
    const VecX q = randomConfiguration(r.model, g);
    om::forwardKinematics(r.model, data, q);
    om::updateCollisionGeometry(r.cmodel, r.model, data, cd);
    const int n = om::computeWorldDistances(r.cmodel, r.model, data, world, 0.3, cd, true);
    ASSERT_FALSE(cd.world_overflow);
    for (int k = 0; k < n; ++k) {
      const om::RobotWorldDistance& hit = cd.world_hits[static_cast<std::size_t>(k)];
      EXPECT_LE(hit.distance.distance, 0.3);
      const Ssv& obstacle = world.findObstacle(hit.obstacle_id)->parts[hit.obstacle_part];
      const double skeleton = hit.distance.distance + r.cmodel.part(hit.part).local.radius + obstacle.radius;
      if (skeleton < 1e-3) continue;
      Eigen::RowVectorXd fd(r.model.nq());
      for (int j = 0; j < r.model.nq(); ++j) {
        VecX qp = q, qm = q;
        qp[j] += h;
        qm[j] -= h;
        om::forwardKinematics(r.model, data2, qp);
        om::updateCollisionGeometry(r.cmodel, r.model, data2, cd2);
        const double dp = om::distance(cd2.world[static_cast<std::size_t>(hit.part)], obstacle).distance;
        om::forwardKinematics(r.model, data2, qm);
        om::updateCollisionGeometry(r.cmodel, r.model, data2, cd2);
        const double dm = om::distance(cd2.world[static_cast<std::size_t>(hit.part)], obstacle).distance;
        fd[j] = (dp - dm) / (2 * h);
      }
      Eigen::RowVectorXd viaJ(r.model.nq());
      om::distanceGradient(r.model, data, r.cmodel.part(hit.part).link, hit.distance.witness_a, -1,
                           hit.distance.witness_b, hit.distance.normal, cd, viaJ);
      EXPECT_LE((viaJ - cd.world_gradient.row(k)).norm(), 1e-12 * std::max(1.0, viaJ.norm()));
      EXPECT_LE(relErr(cd.world_gradient.row(k), fd), 1e-6)
          << name << " part " << r.cmodel.part(hit.part).name << " obstacle " << hit.obstacle_id;
      ++checked;
    }
  }
  EXPECT_GT(checked, 20);
}

}  // namespace

TEST(CollisionModel, Planar5ModelAndPairs) {
  Robot r("planar5");
  EXPECT_EQ(r.cmodel.nparts(), 5);
  EXPECT_EQ(r.cmodel.npairs(), 6);  // (1,3) (1,4) (1,5) (2,4) (2,5) (3,5)
  std::set<std::pair<std::string, std::string>> got;
  for (const auto& p : r.cmodel.selfPairs())
    got.insert({r.model.linkName(r.cmodel.part(p.a).link), r.model.linkName(r.cmodel.part(p.b).link)});
  const std::set<std::pair<std::string, std::string>> expect{{"link1", "link3"}, {"link1", "link4"}, {"link1", "link5"},
                                                             {"link2", "link4"}, {"link2", "link5"}, {"link3", "link5"}};
  EXPECT_EQ(got, expect);
}

TEST(CollisionModel, LolaModelCoversTheRobotAndComfortPoseIsFree) {
  Robot r("lola");
  EXPECT_GE(r.cmodel.nparts(), 18);
  EXPECT_GE(r.cmodel.npairs(), 20);
  EXPECT_LE(r.cmodel.npairs(), 40);
  std::set<std::string> groups(r.cmodel.pairGroupNames().begin(), r.cmodel.pairGroupNames().end());
  for (const char* g : {"arm-hip", "arm-torso", "leg-leg", "foot-foot"}) EXPECT_TRUE(groups.count(g)) << g;
  // No pair of adjacent links, no pair within one link.
  for (const auto& p : r.cmodel.selfPairs()) {
    const int la = r.cmodel.part(p.a).link, lb = r.cmodel.part(p.b).link;
    EXPECT_NE(la, lb);
    EXPECT_NE(r.model.parent(la), lb);
    EXPECT_NE(r.model.parent(lb), la);
  }
  om::Data data(r.model);
  om::CollisionData cd(r.cmodel);
  om::forwardKinematics(r.model, data, r.model.qComfort());
  om::updateCollisionGeometry(r.cmodel, r.model, data, cd);
  const double dmin = om::computeSelfDistances(r.cmodel, r.model, data, cd);
  EXPECT_GT(dmin, 0.0) << "comfort pose in self collision: "
                       << r.cmodel.part(r.cmodel.selfPairs()[cd.self_min_pair].a).name << " - "
                       << r.cmodel.part(r.cmodel.selfPairs()[cd.self_min_pair].b).name;
  // The feet cover the 0.26 m sole and reach the ground plane: lowest SSV point at z ~ 0.
  double zmin = INFINITY, xmin = INFINITY, xmax = -INFINITY;
  for (int i = 0; i < r.cmodel.nparts(); ++i) {
    const std::string& ln = r.model.linkName(r.cmodel.part(i).link);
    Vec3 lo, hi;
    om::aabb(cd.world[i], lo, hi);
    zmin = std::min(zmin, lo.z());
    if (ln == "l_foot" || ln == "l_toe_link") {
      xmin = std::min(xmin, lo.x());
      xmax = std::max(xmax, hi.x());
    }
  }
  EXPECT_NEAR(zmin, 0.0, 0.01);
  EXPECT_NEAR(xmax - xmin, 0.26, 0.015);
  // The head SSV contains the camera frame.
  const int cam = r.model.findFrame("head_camera");
  ASSERT_GE(cam, 0);
  om::updateFramePlacements(r.model, data);
  const Vec3 cam_p = data.frame_pose[cam].p;
  bool inside = false;
  for (int i : r.cmodel.partsOfLink(r.model.linkId("head"))) inside |= om::contains(cd.world[i], cam_p);
  EXPECT_TRUE(inside);
}

TEST(CollisionModel, Planar5ComfortPoseIsFree) {
  Robot r("planar5");
  om::Data data(r.model);
  om::CollisionData cd(r.cmodel);
  om::forwardKinematics(r.model, data, r.model.qComfort());
  om::updateCollisionGeometry(r.cmodel, r.model, data, cd);
  EXPECT_GT(om::computeSelfDistances(r.cmodel, r.model, data, cd), 0.0);
}

TEST(CollisionModel, SelfGradientsMatchFiniteDifferencesPlanar5) { checkSelfGradients("planar5", 40); }
TEST(CollisionModel, SelfGradientsMatchFiniteDifferencesLola) { checkSelfGradients("lola", 8); }
TEST(CollisionModel, WorldGradientsMatchFiniteDifferencesPlanar5) {
  checkWorldGradients("planar5", Vec3(0.4, 0, 0.8), 0.8, 20);
}
TEST(CollisionModel, WorldGradientsMatchFiniteDifferencesLola) {
  checkWorldGradients("lola", Vec3(0.1, 0, 0.9), 0.7, 6);
}

TEST(CollisionModel, WorldDistancesMatchBruteForce) {
  Robot r("lola");
  std::mt19937_64 g(17);
  const om::CollisionWorld world = obstaclesAround(g, Vec3(0.1, 0, 0.9), 0.8, 120);
  om::Data data(r.model);
  om::CollisionData cd(r.cmodel, 1024);
  om::forwardKinematics(r.model, data, r.model.qComfort());
  om::updateCollisionGeometry(r.cmodel, r.model, data, cd);
  const double act = 0.15;
  const int n = om::computeWorldDistances(r.cmodel, r.model, data, world, act, cd, false);
  int brute = 0;
  double bmin = INFINITY;
  for (int i = 0; i < r.cmodel.nparts(); ++i)
    for (std::uint32_t id : world.obstacleIds())
      for (const Ssv& s : world.findObstacle(id)->parts) {
        const double d = om::distance(cd.world[i], s).distance;
        bmin = std::min(bmin, d);
        if (d <= act) ++brute;
      }
  EXPECT_EQ(n, brute);
  EXPECT_GT(n, 0);
  EXPECT_DOUBLE_EQ(cd.world_min, bmin);
}

TEST(CollisionModel, HotPathDoesNotAllocate) {
  Robot r("lola");
  std::mt19937_64 g(3);
  const om::CollisionWorld world = obstaclesAround(g, Vec3(0.1, 0, 0.9), 0.8, 100);
  om::Data data(r.model);
  om::CollisionData cd(r.cmodel);
  const VecX q = r.model.qComfort();
  om::forwardKinematics(r.model, data, q);
  overstep::test::AllocationCounter counter;
  for (int rep = 0; rep < 3; ++rep) {
    om::updateCollisionGeometry(r.cmodel, r.model, data, cd);
    om::computeSelfDistances(r.cmodel, r.model, data, cd, true);
    om::computeWorldDistances(r.cmodel, r.model, data, world, 0.2, cd, true);
  }
  EXPECT_EQ(counter.count(), 0u);
}

TEST(CollisionModel, OverflowIsReportedNotFatal) {
  Robot r("lola");
  std::mt19937_64 g(4);
  const om::CollisionWorld world = obstaclesAround(g, Vec3(0.1, 0, 0.9), 0.5, 100);
  om::Data data(r.model);
  om::CollisionData cd(r.cmodel, 2);
  om::forwardKinematics(r.model, data, r.model.qComfort());
  om::updateCollisionGeometry(r.cmodel, r.model, data, cd);
  EXPECT_EQ(om::computeWorldDistances(r.cmodel, r.model, data, world, 1.0, cd), 2);
  EXPECT_TRUE(cd.world_overflow);
}

// ---- malformed collision.yaml ---------------------------------------------------------------------

namespace {
std::string loadError(const std::string& yaml) {
  static const om::Model model = om::loadRobot("planar5");
  try {
    om::CollisionModel::fromYamlString(model, yaml, "bad.yaml");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(CollisionModelErrors, NameFileAndElement) {
  const std::string part = "{type: line, points: [[0,0,0],[0,0,0.3]], radius: 0.04}";
  std::string e = loadError("links:\n  link9:\n    - " + part + "\n");
  EXPECT_NE(e.find("bad.yaml:2:"), std::string::npos) << e;
  EXPECT_NE(e.find("links.link9"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown link 'link9'"), std::string::npos) << e;

  e = loadError("links:\n  link1:\n    - {type: cone, points: [[0,0,0]], radius: 0.1}\n");
  EXPECT_NE(e.find("links.link1[0].type"), std::string::npos) << e;
  EXPECT_NE(e.find("cone"), std::string::npos) << e;

  e = loadError("links:\n  link1:\n    - {type: triangle, points: [[0,0,0],[1,0,0]], radius: 0.1}\n");
  EXPECT_NE(e.find("links.link1[0].points"), std::string::npos) << e;
  EXPECT_NE(e.find("exactly 3 points"), std::string::npos) << e;

  e = loadError("links:\n  link1:\n    - {type: point, points: [[0,0,0]], radius: -0.1}\n");
  EXPECT_NE(e.find("links.link1[0].radius"), std::string::npos) << e;

  e = loadError("links:\n  link1:\n    - {type: point, points: [[0,0,x]], radius: 0.1}\n");
  EXPECT_NE(e.find("links.link1[0].points[0][2]"), std::string::npos) << e;

  e = loadError("links:\n  link1:\n    - {type: point, points: [[0,0,0]], radius: 0.1, radus: 2}\n");
  EXPECT_NE(e.find("did you mean 'radius'"), std::string::npos) << e;

  e = loadError("link:\n  link1: []\n");
  EXPECT_NE(e.find("did you mean 'links'"), std::string::npos) << e;

  e = loadError("links:\n  link1:\n    - " + part + "\nself_pairs:\n  - {a: [link1], b: [link4]}\n");
  EXPECT_NE(e.find("self_pairs[0].b[0]"), std::string::npos) << e;
  EXPECT_NE(e.find("no SSVs"), std::string::npos) << e;

  e = loadError("links: [unclosed\n");
  EXPECT_NE(e.find("bad.yaml:"), std::string::npos) << e;
  EXPECT_NE(e.find("syntax"), std::string::npos) << e;

  const om::Model model = om::loadRobot("planar5");
  try {
    om::CollisionModel::fromYamlFile(model, "/nonexistent/collision.yaml");
    ADD_FAILURE() << "no error for a missing file";
  } catch (const std::runtime_error& ex) {
    EXPECT_NE(std::string(ex.what()).find("/nonexistent/collision.yaml"), std::string::npos);
  }
}
