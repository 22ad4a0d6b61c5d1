#pragma once
// The robot's collision model (Model/Data split, like the kinematics):
//   CollisionModel  immutable: per-link SSVs in link coordinates, read from
//                   config/robots/<name>/collision.yaml, and the self-collision pair list;
//   CollisionData   preallocated per-thread workspace: world-frame SSVs, self distances and their
//                   gradients, robot–world distances and their gradients.
//
// collision.yaml schema:
//   links:                      # link name -> list of SSVs in that link's frame
//     l_shank:
//       - {type: line, points: [[0, 0, -0.04], [0, 0, -0.40]], radius: 0.055}
//     l_foot:
//       - {type: triangle, points: [[..], [..], [..]], radius: 0.03}
//       - {type: point, points: [[..]], radius: 0.1}
//   self_pairs:                 # groups: every link of `a` against every link of `b`
//     - {name: arm-torso, a: [l_upper_arm, l_forearm], b: [torso]}
//   activation_distance: 0.1    # optional default for world queries [m]
// Every SSV of a link in `a` is paired with every SSV of a link in `b`. Pairs of the same link and
// pairs of adjacent links (directly connected, or connected only through links without SSVs) are
// skipped; duplicate pairs are listed once. Errors (std::runtime_error) name the file, the element
// (e.g. "links.l_foot[1].points") and, where yaml-cpp knows it, line and column.
//
// Gradients: for a pair (a on link A, b on link B) with witness points w_a, w_b and unit normal n
// from a to b,  d(distance)/dq = n^T (J_B(w_b) − J_A(w_a)),  J_X(p) = pointJacobian(model, data, X, p).
// For the world (static obstacles) it is −n^T J_A(w_a).
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "overstep/model/binder.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/ssv.hpp"

namespace overstep::model {

/// One SSV of the robot, rigidly attached to a link.
struct CollisionPart {
  int link = 0;        ///< link index in the kinematic Model
  int index = 0;       ///< position in the link's list in collision.yaml
  Ssv local;           ///< in link coordinates
  std::string name;    ///< "<link>[<index>]", for messages and telemetry
};

/// A self-collision pair: parts[a] against parts[b].
struct SelfPair {
  int a = 0;
  int b = 0;
  int group = 0;  ///< index into CollisionModel::pairGroupNames()
};

/// collision.yaml as written: the schema of the file kind (member initialisers: the defaults).
struct CollisionFile {
  struct Part {
    std::string type;                         ///< point, line, triangle
    std::vector<std::vector<double>> points;  ///< 1, 2 or 3 points [x, y, z] in the link frame
    double radius = 0.0;
    SourceLocation where;
  };
  struct PairGroup {
    std::string name;
    std::vector<std::string> a, b;
    SourceLocation where;
  };
  double activation_distance = 0.1;  ///< [m]
  std::vector<Binder::NamedList<Part>> links;
  std::vector<PairGroup> self_pairs;
};
/// The keys of collision.yaml bound to a CollisionFile (binder.hpp).
void describe(Binder& b, CollisionFile& f);

class CollisionModel {
 public:
  /// Loads model.robotDirectory()/collision.yaml.
  static CollisionModel load(const Model& model);
  static CollisionModel fromYamlFile(const Model& model, const std::string& path);
  /// `source` names the document in error messages.
  static CollisionModel fromYamlString(const Model& model, const std::string& yaml,
                                       const std::string& source = "<string>");

  int nq() const { return nq_; }
  int nparts() const { return static_cast<int>(parts_.size()); }
  int npairs() const { return static_cast<int>(pairs_.size()); }
  const std::vector<CollisionPart>& parts() const { return parts_; }
  const CollisionPart& part(int i) const { return parts_[static_cast<std::size_t>(i)]; }
  const std::vector<SelfPair>& selfPairs() const { return pairs_; }
  const std::vector<std::string>& pairGroupNames() const { return group_names_; }
  /// Indices of the parts of one link (empty when the link has none).
  const std::vector<int>& partsOfLink(int link) const;
  /// Default activation distance for world queries (collision.yaml `activation_distance`, 0.1 m).
  double activationDistance() const { return activation_distance_; }
  const std::string& source() const { return source_; }

 private:
  int nq_ = 0;
  std::vector<CollisionPart> parts_;
  std::vector<SelfPair> pairs_;
  std::vector<std::string> group_names_;
  std::vector<std::vector<int>> link_parts_;
  double activation_distance_ = CollisionFile{}.activation_distance;
  std::string source_;
  friend struct CollisionModelBuilder;
};

/// One robot–world distance: robot part `part` against obstacle part (obstacle_id, obstacle_part).
/// `distance.witness_a` is on the robot part, `distance.witness_b` on the obstacle.
struct RobotWorldDistance {
  int part = 0;
  std::uint32_t obstacle_id = 0;
  std::uint32_t obstacle_part = 0;
  SsvDistance distance;
};

/// Preallocated workspace; construct once per thread. `world_capacity` bounds the number of
/// robot–world distances kept per call (the closest are not selected: the first found are kept
/// and `world_overflow` is set).
struct CollisionData {
  explicit CollisionData(const CollisionModel& cmodel, int world_capacity = 256);

  std::vector<Ssv> world;             ///< world-frame SSV of every part (updateCollisionGeometry)
  std::vector<Vec3> part_lo, part_hi; ///< world AABB of every part

  std::vector<SsvDistance> self;      ///< one per self pair (computeSelfDistances)
  MatX self_gradient;                 ///< npairs x nq, row k = d(self[k].distance)/dq
  double self_min = std::numeric_limits<double>::infinity();
  int self_min_pair = -1;

  std::vector<RobotWorldDistance> world_hits;  ///< size() == capacity; first world_count valid
  MatX world_gradient;                         ///< capacity x nq, first world_count rows valid
  int world_count = 0;
  bool world_overflow = false;
  double world_min = std::numeric_limits<double>::infinity();

  // scratch
  MatX Ja, Jb;                          ///< 3 x nq
  std::vector<WorldHit> hit_buffer;     ///< per-part broadphase results
};

/// World-frame SSVs (and AABBs) of every part from data.link_pose (after forwardKinematics).
void updateCollisionGeometry(const CollisionModel& cmodel, const Model& model, const Data& data,
                             CollisionData& cdata);

/// Distances of every self pair (needs updateCollisionGeometry); with gradients also
/// cdata.self_gradient. Returns the minimum distance. No allocation.
/// `gradient_cutoff`: gradient rows are computed only for pairs closer than it; the rows of the
/// other pairs are not written (they keep stale values). The collision cost passes its activation
/// distance, beyond which a pair's gradient is never read.
double computeSelfDistances(const CollisionModel& cmodel, const Model& model, const Data& data,
                            CollisionData& cdata, bool gradients = true,
                            double gradient_cutoff = std::numeric_limits<double>::infinity());

/// Distances from every robot part to every obstacle part of `world` closer than `activation`
/// (needs updateCollisionGeometry); with gradients cdata.world_gradient. Returns the number of
/// distances (cdata.world_count). No allocation.
int computeWorldDistances(const CollisionModel& cmodel, const Model& model, const Data& data,
                          const CollisionWorld& world, double activation, CollisionData& cdata,
                          bool gradients = true);

/// Gradient row d(distance)/dq (1 x nq) of one robot–world distance of computeWorldDistances
/// (the row it writes into cdata.world_gradient with gradients = true), for callers that keep the
/// rows elsewhere: computeWorldDistances(..., gradients = false) and then this for the rows needed.
void worldDistanceGradient(const CollisionModel& cmodel, const Model& model, const Data& data,
                           const RobotWorldDistance& hit,
                           Eigen::Ref<Eigen::RowVectorXd, 0, Eigen::InnerStride<>> out);

/// Gradient d(distance)/dq of one distance between a point-pair on links link_a (w_a) and link_b
/// (w_b) with normal n; link_b < 0 means a static world point. Forms both point Jacobians with
/// pointJacobian (cdata.Ja / cdata.Jb). computeSelfDistances / computeWorldDistances contract the
/// same columns with n directly (and skip the joints moving both links, whose contribution is
/// zero), which is several times faster; the tests check both against finite differences.
void distanceGradient(const Model& model, const Data& data, int link_a, const Vec3& w_a, int link_b,
                      const Vec3& w_b, const Vec3& n, CollisionData& cdata,
                      Eigen::Ref<Eigen::RowVectorXd, 0, Eigen::InnerStride<>> out);

/// Summary counts of the collision model by SSV type: {points, lines, triangles}.
std::array<int, 3> ssvTypeCounts(const CollisionModel& cmodel);

}  // namespace overstep::model
