#pragma once
// Footstep planner: weighted anytime A* (restarting weighted A*: a first solution with the
// heuristic weight of IHMC's planner, 1.5, then passes with lower weights while the time budget
// lasts) over a lattice of step primitives relative to the stance foot (forward, backward,
// sideways, turning; the foothold height is snapped onto the step surfaces, so steps up and down
// onto them come out of the same primitives).
//
// A foothold is valid when the sole polygon lies on one step surface (min. area fraction, the
// surface near horizontal, no higher surface cutting into the foot), the foot's SSVs clear every
// obstacle, and the step respects the leg's reach. A step's cost adds a clearance cost for a
// foothold near an obstacle (plans keep off the covers). The search starts from the scheduled
// swing foot; where that finds no plan, also from the other one at planner.repeat_step_cost (a
// corrective step of the foot that has just landed). A step whose swing corridor crosses an
// obstacle is allowed when the obstacle is low and short enough to be stepped over; dz_step then
// comes from the obstacle height plus a margin, and p_SF keeps the foot high above it.
//
// Configuration errors throw; plan() never throws for a bad world or goal, it returns a status.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/geometry.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/ssv.hpp"
#include "overstep/model/world.hpp"
#include "overstep/planning/step.hpp"
#include "overstep/planning/walking_config.hpp"

namespace overstep::planning {

enum class PlanStatus : std::uint8_t {
  Success = 0,       ///< goal reached, complete plan
  Partial,           ///< budget or expansion cap hit before the goal: best plan towards it
  Unreachable,       ///< search space exhausted: no step sequence reaches the goal
  NoSurfaces,        ///< the world has no step surface at all
  StartInCollision,  ///< a start foot intersects an obstacle
  StartUnsupported,  ///< a start foot is not on a step surface
  GoalInCollision,   ///< both goal footholds intersect an obstacle
  GoalUnsupported,   ///< the goal footholds are not on any step surface
  InvalidRequest,    ///< non-finite numbers, bad step counts
};
const char* toString(PlanStatus s);

/// A goal: a target pose of the robot (the midpoint between the feet, heading), or a walking
/// velocity held for `velocity_steps` steps.
struct FootstepGoal {
  enum class Type : std::uint8_t { Pose, Velocity } type = Type::Pose;
  double x = 0.0, y = 0.0, yaw = 0.0;     ///< Pose
  double vx = 0.0, vy = 0.0, wz = 0.0;    ///< Velocity [m/s, m/s, rad/s]
  int velocity_steps = 10;                ///< Velocity: horizon in steps

  static FootstepGoal pose(double x, double y, double yaw) {
    FootstepGoal g;
    g.x = x; g.y = y; g.yaw = yaw;
    return g;
  }
  static FootstepGoal velocity(double vx, double vy, double wz, int steps) {
    FootstepGoal g;
    g.type = Type::Velocity;
    g.vx = vx; g.vy = vy; g.wz = wz; g.velocity_steps = steps;
    return g;
  }
};

/// A foothold region a plan must not use: footholds of `foot` whose sole centre lies within
/// `radius` of `centre` (world xy). Receding-horizon walking excludes a foothold its kinematic
/// evaluation still judged infeasible after re-initialisation, and plans around it.
struct ExcludedRegion {
  Foot foot = Foot::Left;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0.0;
  bool contains(const Foothold& f) const {
    return f.foot == foot && (f.position.head<2>() - centre).squaredNorm() <= radius * radius;
  }
};

struct FootstepRequest {
  Stance start;                            ///< feet before the committed steps
  std::vector<StepParameters> committed;   ///< steps already committed (replanning starts after them)
  FootstepGoal goal;
  double time_budget = 0.0;                ///< [s]; <= 0: the configured budget
  int max_expansions = 0;                  ///< <= 0: the configured cap
  std::vector<ExcludedRegion> excluded;    ///< no step of the plan lands in one of these
  /// The start feet stand there (a walking robot's committed stance, known by contact): a start
  /// foot within the collision margin of an obstacle, or inside its cover (a perceived cover
  /// over-approximates what was seen), is planned away from instead of refused
  /// (StartInCollision). Support is still required.
  bool start_in_contact = false;
  /// Towards a goal the world may not hold yet (a perceived world: what lies beyond the view is
  /// unknown): goal footholds the planner refuses are no error (the search aims at the nominal
  /// goal stance), and when the search space is exhausted before the goal the plan to the stance
  /// nearest to it (lowest cost-to-go estimate, nearer than the start) is returned as Partial —
  /// walk it, look, plan again. Unreachable only when no step brings the robot nearer.
  bool best_effort = false;
  /// Which foot the plan's first step moves: either (the scheduled swing foot start.next_swing;
  /// where that finds no plan, also the other one at planner.repeat_step_cost), only the scheduled
  /// one, or only the other one
  /// (a corrective step of the foot that has just landed, e.g. its leg collided in the step
  /// evaluated before; then at no extra cost).
  enum class FirstStep : std::uint8_t { Either, Scheduled, Other } first_step = FirstStep::Either;
};

/// Why the search refused successor steps (the planner's own diagnostics of an unreachable goal):
/// counts per reason, and the obstacle behind the last collision and the last blocked swing.
struct StepRefusals {
  int reach = 0;            ///< outside the step limits (reach, width, yaw, height, soles overlapping)
  int unsupported = 0;      ///< foothold on no step surface (or too little of the sole on one)
  int too_tilted = 0;
  int surface_above = 0;    ///< a higher surface cuts into the sole
  int collision = 0;        ///< foot volume within the collision margin of an obstacle
  int excluded = 0;         ///< in an excluded region
  int swing_too_high = 0;   ///< the swing corridor holds an obstacle higher than step_over_max_height
  int swing_too_deep = 0;   ///< ... deeper along the step than step_over_max_depth
  int swing_no_room = 0;    ///< ... starting at the lifting foot or ending at the landing one (no arc over it)
  std::int64_t collision_obstacle = -1;  ///< closest obstacle of the nearest collision refused
  double collision_clearance = INFINITY;  ///< [m] its clearance
  std::int64_t swing_obstacle = -1;      ///< the last blocked swing's SwingCheck::obstacle_id (>= 0 an obstacle, -1 - id a surface)
  int total() const {
    return reach + unsupported + too_tilted + surface_above + collision + excluded + swing_too_high + swing_too_deep +
           swing_no_room;
  }
  /// "3 unsupported, 12 collision (obstacle 5 at 0.012 m), ..." (only the non-zero reasons).
  std::string str() const;
};

struct PlannerStats {
  int expansions = 0;
  int generated = 0;          ///< successor steps evaluated
  int foothold_checks = 0;    ///< footholds evaluated (not from the cache)
  int passes = 0;             ///< anytime passes started
  int solutions = 0;          ///< improving solutions found
  double final_weight = 0.0;  ///< heuristic weight of the pass that produced the plan
  double time = 0.0;          ///< wall-clock planning time [s]
  double first_solution_time = -1.0;  ///< [s], -1 when none
  double cost = 0.0;          ///< cost of the returned plan
  int root_successors = 0;    ///< lattice steps generated from the start (first pass)
  StepRefusals root_refused;  ///< why those were refused (first pass)
  /// The same from the other start (the foot that has just landed steps first; searched only
  /// where the scheduled foot finds no plan, or when asked for).
  int repeat_root_successors = 0;
  StepRefusals repeat_root_refused;
  StepRefusals refused;       ///< over the whole search
};

struct FootstepPlan {
  PlanStatus status = PlanStatus::InvalidRequest;
  std::string message;               ///< human-readable reason for the status
  Stance start;                      ///< feet after the committed steps (where `steps` start)
  std::vector<StepParameters> steps; ///< the new steps (committed ones not repeated)
  Stance goal_stance;                ///< the goal footholds the planner aimed at
  PlannerStats stats;
  bool ok() const { return status == PlanStatus::Success; }
};

/// Why a foothold is or is not valid.
enum class FootholdVerdict : std::uint8_t { Valid = 0, Unsupported, TooTilted, SurfaceAbove, Collision };
const char* toString(FootholdVerdict v);

struct FootholdCheck {
  FootholdVerdict verdict = FootholdVerdict::Unsupported;
  Foothold foothold;              ///< snapped (height, normal, surface id)
  double support_fraction = 0.0;  ///< of the best surface
  /// min distance of the foot volume to obstacles, looked at up to the collision margin or, with a
  /// clearance cost, up to planner.clearance_distance (inf: none that near)
  double clearance = 0.0;
  std::int64_t obstacle_id = -1;  ///< closest obstacle, -1 when none
  /// the supporting surface's height uncertainty [m] (perceived surfaces); foothold.height_sigmas
  /// of it widen the level comparisons of this check
  double height_sigma = 0.0;
  bool valid() const { return verdict == FootholdVerdict::Valid; }
};

/// The swing corridor of one step and what it implies.
struct SwingCheck {
  enum class Block : std::uint8_t { None = 0, TooHigh, TooDeep, NoRoom };
  bool feasible = true;           ///< false: an obstacle too high or too deep lies in the way
  Block block = Block::None;      ///< why not
  bool step_over = false;         ///< an obstacle must be stepped over
  double dz_step = 0.0;           ///< required swing height above the higher foothold [m]
  double obstacle_top = 0.0;      ///< highest obstacle point in the corridor (world z) [m]
  double depth = 0.0;             ///< extent of the stepped-over obstacle along the step [m]
  double s_begin = 0.0, s_end = 0.0;  ///< obstacle interval along the step (m from lift-off)
  std::int64_t obstacle_id = -1;
};

/// The foot's collision volume as SSVs in the sole frame. default: the sole box of `geometry`
/// (two triangle-swept spheres whose radius is half the foot height).
std::vector<model::Ssv> defaultFootSsvs(const FootGeometry& geometry);

/// Lola's foot SSVs from the robot's collision model, in the sole frame: the parts of the links
/// `links` (e.g. l_foot, l_toe_link) at the configuration q (toe joints as in q), expressed in
/// frame `sole_frame`. Throws std::runtime_error for unknown names or a foot without parts.
std::vector<model::Ssv> footSsvsFromCollisionModel(const model::Model& model, const model::CollisionModel& cmodel,
                                                   const std::string& sole_frame, const std::vector<std::string>& links,
                                                   const Eigen::VectorXd& q);

/// The foot of any robot from its collision model, in the sole frame `sole_frame` (frame index):
/// the parts of the link carrying that frame and of every link below it (a toe), at q. Empty when
/// those links have no collision parts.
std::vector<model::Ssv> footSsvsFromCollisionModel(const model::Model& model, const model::CollisionModel& cmodel,
                                                   int sole_frame, const Eigen::VectorXd& q);

/// The four corners of a sole (counter-clockwise from above, world xy) at a foothold.
std::vector<Eigen::Vector2d> solePolygon(const FootGeometry& geometry, const Foothold& f);

/// Area of the intersection of two convex polygons (counter-clockwise): the geometry core's.
using model::convexIntersectionArea;

/// Nominal standing stance at a pose (midpoint x, y, heading yaw) at height z.
Stance standingStance(const WalkingConfig& config, double x, double y, double yaw, double z = 0.0,
                      Foot first_swing = Foot::Left);

class FootstepPlanner {
 public:
  /// foot_ssvs: the foot's collision model in the sole frame (robot collision model, or
  /// defaultFootSsvs). Throws std::invalid_argument for an inconsistent configuration.
  explicit FootstepPlanner(WalkingConfig config, std::vector<model::Ssv> foot_ssvs = {});

  /// Replaces the world (copies it into the planner's CollisionWorld, whose FCL broadphase
  /// answers every obstacle query).
  void setWorld(const std::vector<model::StepSurface>& surfaces, const std::vector<model::Obstacle>& obstacles);
  /// Same from a collision world (perception's snapshot).
  void setWorld(const model::CollisionWorld& world);

  /// Plans from the request's start (after its committed steps) to its goal. Never throws for
  /// bad input; the status says what went wrong.
  FootstepPlan plan(const FootstepRequest& request);

  /// Validity of a foothold at (x, y, yaw) for `foot`; the height is snapped onto the surfaces
  /// reachable from `reference_z` (within the step-up / step-down limits).
  FootholdCheck checkFoothold(Foot foot, double x, double y, double yaw, double reference_z) const;
  /// The swing corridor from `from` to `to` (same foot): the area the sole sweeps (the convex hull
  /// of both soles) grown by foothold.swing_corridor_margin — for a thing within that margin of the
  /// lifting sole, by the clearance it has to that sole (less 2 mm): what lies just behind or beside
  /// the sole it lifts away from is not in the way; the obstacles' parts and the higher surfaces
  /// inside it, their interval along the step and their top decide the step over.
  SwingCheck checkSwing(const Foothold& from, const Foothold& to) const;
  /// Step-reach test of a swing-foot target relative to the stance foot.
  bool withinReach(const Foothold& stance, const Foothold& target) const;
  /// Fills a step's p_wp (T_step, dz_step, dy, H_cog, p_SF, kind) for a swing from `from` to
  /// `target` while `stance` stands.
  StepParameters makeStep(const Foothold& stance, const Foothold& from, const Foothold& target,
                          const SwingCheck& swing) const;

  /// Highest step surface under the swing corridor from `from` to `to` between a_lo and a_hi
  /// metres along the step (foot centre travel; the sole's extent is added); -inf when none.
  double terrainTop(const Foothold& from, const Foothold& to, double a_lo, double a_hi) const;

  const WalkingConfig& config() const { return config_; }
  const std::vector<model::Ssv>& footSsvs() const { return foot_ssvs_; }
  const std::vector<model::StepSurface>& surfaces() const { return surfaces_; }
  const std::vector<model::Obstacle>& obstacles() const { return obstacles_; }

 private:
  friend class FootstepSearch;  ///< one plan() call (footstep_planner.cpp)
  struct SurfaceInfo {
    std::vector<Eigen::Vector2d> poly;
    Eigen::Vector2d lo, hi;
    double tilt = 0.0;
  };
  double surfaceZ(std::size_t s, double x, double y) const;
  /// The height band of surface s: foothold.height_sigmas × its height_sigma [m].
  double heightBand(std::size_t s) const;
  const std::vector<int>& supportOf(std::uint32_t obstacle_id) const;

  WalkingConfig config_;
  std::vector<model::Ssv> foot_ssvs_;
  std::vector<model::StepSurface> surfaces_;
  std::vector<SurfaceInfo> surface_info_;
  std::vector<model::Obstacle> obstacles_;
  model::CollisionWorld world_;
  std::unordered_map<std::uint32_t, std::vector<int>> support_of_;  ///< obstacle id -> surfaces it carries
  std::unordered_map<std::uint64_t, FootholdCheck> foothold_cache_;
  mutable std::vector<model::WorldHit> hits_;
  mutable std::vector<model::WorldPartRef> refs_;
};

}  // namespace overstep::planning
