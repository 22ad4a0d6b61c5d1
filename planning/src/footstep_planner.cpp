#include "overstep/planning/footstep_planner.hpp"

#include "overstep/model/kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <queue>
#include <span>
#include <stdexcept>
#include <unordered_map>

namespace overstep::planning {
namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

Vec2 rot(double yaw, const Vec2& v) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

using model::clipConvex;
using model::polygonArea;

std::uint64_t cellKey(long ix, long iy, long iyaw, long foot, long iz) {
  auto u = [](long v, int bits) { return static_cast<std::uint64_t>(v + (1L << (bits - 1))) & ((1ULL << bits) - 1); };
  return (u(ix, 20) << 44) | (u(iy, 20) << 24) | (u(iyaw, 10) << 14) | (u(foot, 2) << 12) | u(iz, 12);
}

bool finite(double v) { return std::isfinite(v); }

/// Clips `pts` — a point, a segment or a polygon (x, y, and z carried along linearly), degenerate
/// ones included (a vertical triangle seen from above is a segment) — to the convex
/// counter-clockwise polygon `poly` grown by `grow` (each edge moved outwards: the mitred offset,
/// which contains the rounded one). Sutherland-Hodgman, edge by edge. False when nothing is left.
bool clipToGrownPolygon(std::vector<Vec3>& pts, const std::vector<Vec2>& poly, double grow, std::vector<Vec3>& tmp) {
  const std::size_t m = poly.size();
  if (m < 3) return !pts.empty();
  for (std::size_t e = 0; e < m && !pts.empty(); ++e) {
    const Vec2& a = poly[e];
    const Vec2 edge = poly[(e + 1) % m] - a;
    const double len = edge.norm();
    if (len < 1e-12) continue;
    const Vec2 out(edge.y() / len, -edge.x() / len);  // outward normal of a counter-clockwise edge
    auto dist = [&](const Vec3& p) { return out.dot(p.head<2>() - a) - grow; };  // <= 0: inside
    tmp.clear();
    const std::size_t n = pts.size();
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3& P = pts[i];
      const Vec3& Q = pts[(i + 1) % n];
      const double dp = dist(P), dq = dist(Q);
      if (dp <= 0.0) tmp.push_back(P);
      if ((dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0)) tmp.push_back(P + (dp / (dp - dq)) * (Q - P));
    }
    pts.swap(tmp);
  }
  return !pts.empty();
}
bool finiteFoothold(const Foothold& f) { return f.position.allFinite() && finite(f.yaw) && f.normal.allFinite(); }

}  // namespace

const char* toString(PlanStatus s) {
  switch (s) {
    case PlanStatus::Success: return "success";
    case PlanStatus::Partial: return "partial";
    case PlanStatus::Unreachable: return "unreachable";
    case PlanStatus::NoSurfaces: return "no_surfaces";
    case PlanStatus::StartInCollision: return "start_in_collision";
    case PlanStatus::StartUnsupported: return "start_unsupported";
    case PlanStatus::GoalInCollision: return "goal_in_collision";
    case PlanStatus::GoalUnsupported: return "goal_unsupported";
    case PlanStatus::InvalidRequest: return "invalid_request";
  }
  return "?";
}

std::string StepRefusals::str() const {
  std::string out;
  auto add = [&](int n, const char* what, std::string extra = {}) {
    if (n <= 0) return;
    if (!out.empty()) out += ", ";
    out += std::to_string(n) + " " + what + extra;
  };
  auto num = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3f", v);
    return std::string(b);
  };
  add(reach, "out of reach");
  add(unsupported, "unsupported");
  add(too_tilted, "too tilted");
  add(surface_above, "surface above");
  add(collision, "in collision",
      collision_obstacle >= 0 ? " (nearest: obstacle " + std::to_string(collision_obstacle) + " at " +
                                    num(collision_clearance) + " m)"
                              : std::string());
  add(excluded, "excluded");
  // (a SwingCheck's obstacle id: >= 0 an obstacle, -1 - id a step surface)
  const std::string sw = swing_obstacle >= 0 ? " (last: obstacle " + std::to_string(swing_obstacle) + ")"
                                             : " (last: surface " + std::to_string(-swing_obstacle - 1) + ")";
  add(swing_too_high, "swings over too high an obstacle", sw);
  add(swing_too_deep, "swings over too deep an obstacle", sw);
  add(swing_no_room, "swings with an obstacle at the lifting or landing foot", sw);
  return out.empty() ? "none" : out;
}

const char* toString(FootholdVerdict v) {
  switch (v) {
    case FootholdVerdict::Valid: return "valid";
    case FootholdVerdict::Unsupported: return "unsupported";
    case FootholdVerdict::TooTilted: return "too_tilted";
    case FootholdVerdict::SurfaceAbove: return "surface_above";
    case FootholdVerdict::Collision: return "collision";
  }
  return "?";
}

const char* toString(StepKind k) {
  switch (k) {
    case StepKind::Normal: return "normal";
    case StepKind::StepUp: return "step_up";
    case StepKind::StepDown: return "step_down";
    case StepKind::StepOver: return "step_over";
    case StepKind::Closing: return "closing";
  }
  return "?";
}

double wrapAngle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

std::vector<SwingPoint> defaultSwingPoints() {
  // Lift mostly vertically, pass the apex at mid swing, approach the touch-down from above.
  return {{0.25, 0.12, 0.7, 0.85}, {0.5, 0.5, 1.0, 1.0}, {0.75, 0.88, 0.7, 0.75}};
}

std::vector<model::Ssv> defaultFootSsvs(const FootGeometry& g) {
  const double r = std::max(1e-3, 0.5 * std::min(g.height, g.width));
  const double x0 = -g.heel_length + r, x1 = g.toe_length - r;
  const double y0 = -0.5 * g.width + r, y1 = 0.5 * g.width - r;
  const auto rect = model::rectangleSsvs(Vec3(x0, y0, r), Vec3(x1, y0, r), Vec3(x1, y1, r), Vec3(x0, y1, r), r);
  return {rect.begin(), rect.end()};
}

namespace {
/// The SSV parts of `links` at q, in the sole frame `sole`.
std::vector<model::Ssv> partsInSoleFrame(const model::Model& model, const model::CollisionModel& cmodel, int sole,
                                         const std::vector<int>& links, const Eigen::VectorXd& q) {
  if (q.size() != model.nq()) throw std::runtime_error("footSsvsFromCollisionModel: q has the wrong size");
  model::Data data(model);
  model::forwardKinematics(model, data, q);
  const model::Transform T_sole = model::framePose(model, data, sole);
  std::vector<model::Ssv> out;
  for (int l : links) {
    const model::Transform& T = data.link_pose[static_cast<std::size_t>(l)];
    for (int pi : cmodel.partsOfLink(l)) {
      model::Ssv s = cmodel.part(pi).local;
      for (auto& p : s.p) p = T_sole.actInv(T.act(p));
      out.push_back(s);
    }
  }
  return out;
}
}  // namespace

std::vector<model::Ssv> footSsvsFromCollisionModel(const model::Model& model, const model::CollisionModel& cmodel,
                                                   const std::string& sole_frame, const std::vector<std::string>& links,
                                                   const Eigen::VectorXd& q) {
  const int f = model.findFrame(sole_frame);
  if (f < 0) throw std::runtime_error("footSsvsFromCollisionModel: unknown frame '" + sole_frame + "'");
  std::vector<int> ids;
  for (const auto& name : links) {
    const int l = model.findLink(name);
    if (l < 0) throw std::runtime_error("footSsvsFromCollisionModel: unknown link '" + name + "'");
    ids.push_back(l);
  }
  std::vector<model::Ssv> out = partsInSoleFrame(model, cmodel, f, ids, q);
  if (out.empty()) throw std::runtime_error("footSsvsFromCollisionModel: the foot links have no SSVs");
  return out;
}

std::vector<model::Ssv> footSsvsFromCollisionModel(const model::Model& model, const model::CollisionModel& cmodel,
                                                   int sole_frame, const Eigen::VectorXd& q) {
  if (sole_frame < 0 || sole_frame >= model.nframes())
    throw std::runtime_error("footSsvsFromCollisionModel: no such frame");
  // The sole's link and every link below it (ancestor chain reaches the foot link).
  const int foot = model.frame(sole_frame).link;
  std::vector<int> links;
  for (int l = 0; l < model.nlinks(); ++l) {
    int a = l;
    while (a >= 0 && a != foot) a = model.parent(a);
    if (a == foot) links.push_back(l);
  }
  return partsInSoleFrame(model, cmodel, sole_frame, links, q);
}

std::vector<Vec2> solePolygon(const FootGeometry& g, const Foothold& f) {
  const Vec2 o = f.position.head<2>();
  const double hw = 0.5 * g.width;
  return {o + rot(f.yaw, {-g.heel_length, -hw}), o + rot(f.yaw, {g.toe_length, -hw}),
          o + rot(f.yaw, {g.toe_length, hw}), o + rot(f.yaw, {-g.heel_length, hw})};
}

Stance standingStance(const WalkingConfig& c, double x, double y, double yaw, double z, Foot first) {
  Stance s;
  const Vec2 off = rot(yaw, {0.0, 0.5 * c.limits.nominal_width});
  s.left.foot = Foot::Left;
  s.left.position = Vec3(x + off.x(), y + off.y(), z);
  s.left.yaw = yaw;
  s.right.foot = Foot::Right;
  s.right.position = Vec3(x - off.x(), y - off.y(), z);
  s.right.yaw = yaw;
  s.next_swing = first;
  return s;
}

// ---------------------------------------------------------------------------------------------

FootstepPlanner::FootstepPlanner(WalkingConfig config, std::vector<model::Ssv> foot_ssvs)
    : config_(std::move(config)), foot_ssvs_(std::move(foot_ssvs)) {
  if (foot_ssvs_.empty()) foot_ssvs_ = defaultFootSsvs(config_.foot);
  for (const auto& s : foot_ssvs_)
    if (!model::isValid(s)) throw std::invalid_argument("footstep planner: invalid foot SSV");
  const auto& p = config_.planner;
  if (p.forward.empty() || p.lateral.empty() || p.yaw.empty())
    throw std::invalid_argument("footstep planner: empty step primitive lattice");
  if (config_.limits.min_width > config_.limits.max_width)
    throw std::invalid_argument("footstep planner: step_limits.min_width > max_width");
}

void FootstepPlanner::setWorld(const model::CollisionWorld& world) {
  std::vector<model::Obstacle> obs;
  for (std::uint32_t id : world.obstacleIds())
    if (const auto* o = world.findObstacle(id)) obs.push_back(*o);
  setWorld(world.surfaces(), obs);
}

void FootstepPlanner::setWorld(const std::vector<model::StepSurface>& surfaces,
                               const std::vector<model::Obstacle>& obstacles) {
  surfaces_.clear();
  surface_info_.clear();
  for (const auto& s : surfaces) {
    if (s.polygon.size() < 3 || !s.normal.allFinite() || !std::isfinite(s.offset) || s.normal.norm() < 1e-9) continue;
    const Vec3 nn = s.normal.normalized();
    if (nn.z() <= 1e-3) continue;
    SurfaceInfo info;
    info.lo = Vec2(kInf, kInf);
    info.hi = -info.lo;
    bool ok = true;
    for (const auto& v : s.polygon) {
      if (!v.allFinite()) ok = false;
      info.poly.push_back(v.head<2>());
      info.lo = info.lo.cwiseMin(v.head<2>());
      info.hi = info.hi.cwiseMax(v.head<2>());
    }
    if (!ok || std::abs(polygonArea(info.poly)) < 1e-8) continue;
    if (polygonArea(info.poly) < 0.0) std::reverse(info.poly.begin(), info.poly.end());
    info.tilt = std::acos(std::clamp(nn.z(), -1.0, 1.0));
    surfaces_.push_back(s);
    surfaces_.back().offset = s.offset / s.normal.norm();
    surfaces_.back().normal = nn;
    surface_info_.push_back(std::move(info));
  }
  world_.clearObstacles();
  world_.clearSurfaces();
  obstacles_.clear();
  for (const auto& o : obstacles)
    if (world_.setObstacle(o) != model::WorldUpdate::Rejected) obstacles_.push_back(o);
  for (const auto& s : surfaces_) world_.setSurface(s);
  // Obstacles that carry a step surface (a platform under its top, stairs under their treads):
  // a foot standing on such a surface rests on that obstacle; it is judged by the surface.
  // A cover carries a surface when the parts of it whose top lies at the surface's height (within
  // the foothold height tolerance) lie under the surface's polygon for at least a quarter of the
  // polygon's area, or when the whole polygon lies within the cover's box. The first holds on a
  // perceived world, where a platform's top polygon reaches past its cover (vertices kept out of
  // view) or one object's cover is split into tracks each under part of the top; the second on
  // stairs covered as one obstacle (treads below its top). A perceived cover's top encloses the
  // noise of the top's points: its height is compared within the tolerance widened by the
  // surface's height band.
  support_of_.clear();
  const double support_tol = config_.foothold.height_tolerance;
  std::vector<Vec2> rect(4), clipped, tmp;
  for (const auto& o : obstacles_) {
    Vec3 olo(kInf, kInf, kInf), ohi(-kInf, -kInf, -kInf);
    std::vector<std::pair<Vec3, Vec3>> boxes;
    for (const auto& part : o.parts) {
      Vec3 lo, hi;
      model::aabb(part, lo, hi);
      boxes.emplace_back(lo, hi);
      olo = olo.cwiseMin(lo);
      ohi = ohi.cwiseMax(hi);
    }
    for (std::size_t s = 0; s < surfaces_.size(); ++s) {
      const auto& si = surface_info_[s];
      const Vec2 c = 0.5 * (si.lo + si.hi);
      const double z = surfaceZ(s, c.x(), c.y());
      const double tol = 0.08;
      bool carries = si.lo.x() >= olo.x() - tol && si.hi.x() <= ohi.x() + tol && si.lo.y() >= olo.y() - tol &&
                     si.hi.y() <= ohi.y() + tol && z >= olo.z() - tol && z <= ohi.z() + tol;
      if (!carries) {
        double under = 0.0;
        for (const auto& [lo, hi] : boxes) {
          const Vec2 pc = 0.5 * (lo.head<2>() + hi.head<2>());
          if (std::abs(hi.z() - surfaceZ(s, pc.x(), pc.y())) > support_tol + heightBand(s)) continue;
          rect = {Vec2(lo.x(), lo.y()), Vec2(hi.x(), lo.y()), Vec2(hi.x(), hi.y()), Vec2(lo.x(), hi.y())};
          clipConvex(rect, si.poly, clipped, tmp);
          if (clipped.size() >= 3) under += std::abs(polygonArea(clipped));
        }
        carries = under >= 0.25 * std::abs(polygonArea(si.poly));
      }
      if (carries) support_of_[o.id].push_back(static_cast<int>(s));
    }
  }
  hits_.resize(256);
  refs_.resize(1024);
  foothold_cache_.clear();
}

const std::vector<int>& FootstepPlanner::supportOf(std::uint32_t id) const {
  static const std::vector<int> none;
  auto it = support_of_.find(id);
  return it == support_of_.end() ? none : it->second;
}

double FootstepPlanner::heightBand(std::size_t s) const {
  return std::max(0.0, config_.foothold.height_sigmas) * std::max(0.0, surfaces_[s].height_sigma);
}

double FootstepPlanner::surfaceZ(std::size_t s, double x, double y) const {
  const auto& n = surfaces_[s].normal;
  return (surfaces_[s].offset - n.x() * x - n.y() * y) / n.z();
}

FootholdCheck FootstepPlanner::checkFoothold(Foot foot, double x, double y, double yaw, double reference_z) const {
  FootholdCheck r;
  r.foothold.foot = foot;
  r.foothold.position = Vec3(x, y, std::isfinite(reference_z) ? reference_z : 0.0);
  r.foothold.yaw = yaw;
  r.clearance = kInf;
  if (!finite(x) || !finite(y) || !finite(yaw)) return r;
  const auto sole = solePolygon(config_.foot, r.foothold);
  Vec2 slo = sole[0], shi = sole[0];
  for (const auto& v : sole) {
    slo = slo.cwiseMin(v);
    shi = shi.cwiseMax(v);
  }
  const double sole_area = config_.foot.length() * config_.foot.width;
  const auto& fh = config_.foothold;
  const double up = config_.limits.max_step_up + fh.height_tolerance;
  const double down = config_.limits.max_step_down + fh.height_tolerance;
  std::vector<Vec2> clipped, tmp;
  int best = -1;
  double best_z = -kInf;
  bool tilted = false;
  for (std::size_t s = 0; s < surfaces_.size(); ++s) {
    const auto& si = surface_info_[s];
    if (si.hi.x() < slo.x() || si.lo.x() > shi.x() || si.hi.y() < slo.y() || si.lo.y() > shi.y()) continue;
    clipConvex(sole, si.poly, clipped, tmp);
    const double frac = clipped.size() < 3 ? 0.0 : std::abs(polygonArea(clipped)) / sole_area;
    if (frac <= 0.0) continue;
    const double z = surfaceZ(s, x, y);
    if (std::isfinite(reference_z) && (z > reference_z + up || z < reference_z - down)) continue;
    r.support_fraction = std::max(r.support_fraction, frac);
    if (frac + 1e-9 < fh.min_support_fraction) continue;
    if (si.tilt > fh.max_surface_tilt) {
      tilted = true;
      continue;
    }
    if (z > best_z) {
      best_z = z;
      best = static_cast<int>(s);
    }
  }
  if (best < 0) {
    r.verdict = tilted ? FootholdVerdict::TooTilted : FootholdVerdict::Unsupported;
    return r;
  }
  const auto bs = static_cast<std::size_t>(best);
  r.foothold.position.z() = best_z;
  r.foothold.normal = surfaces_[bs].normal;
  r.foothold.surface_id = surfaces_[bs].id;
  r.height_sigma = surfaces_[bs].height_sigma;
  {
    const auto& si = surface_info_[bs];
    clipConvex(sole, si.poly, clipped, tmp);
    r.support_fraction = std::abs(polygonArea(clipped)) / sole_area;
  }
  // A higher surface cutting into the sole means a riser or an edge inside the foot.
  for (std::size_t s = 0; s < surfaces_.size(); ++s) {
    if (s == bs) continue;
    const auto& si = surface_info_[s];
    if (si.hi.x() < slo.x() || si.lo.x() > shi.x() || si.hi.y() < slo.y() || si.lo.y() > shi.y()) continue;
    double zmax = -kInf;
    for (const auto& v : sole) zmax = std::max(zmax, surfaceZ(s, v.x(), v.y()));
    // One level when within the tolerance widened by the higher surface's height band: a noisy
    // patch of the floor far away, a few centimetres off, is not a riser. (Not the band of the
    // surface the foot stands on: the floor's reaches to the farthest range and holds everywhere.)
    if (zmax <= best_z + fh.height_tolerance + heightBand(s)) continue;
    // An overlap of at most a strip of the collision margin across the sole is the noise of a
    // perceived polygon's edge; a riser there is the cover's to judge (foot volume check below).
    clipConvex(sole, si.poly, clipped, tmp);
    if (clipped.size() >= 3 && std::abs(polygonArea(clipped)) > config_.foot.width * fh.collision_margin) {
      r.verdict = FootholdVerdict::SurfaceAbove;
      return r;
    }
  }
  // Foot volume against the obstacles (those carrying the supporting surface excluded), up to the
  // distance the clearance cost looks at (the verdict needs only the collision margin).
  const double reach = config_.planner.clearance_cost > 0.0 ? std::max(fh.collision_margin, config_.planner.clearance_distance)
                                                            : fh.collision_margin;
  const double c = std::cos(yaw), s = std::sin(yaw);
  const Vec3 t(x, y, best_z + fh.collision_lift);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << c, -s, 0, s, c, 0, 0, 0, 1;
  T.translation() = t;
  for (const auto& fs : foot_ssvs_) {
    const model::Ssv w = model::transformed(T, fs);
    std::size_t nh = world_.partsNear(w, reach, std::span<model::WorldHit>(hits_));
    if (nh > hits_.size()) {
      hits_.resize(nh);
      nh = world_.partsNear(w, reach, std::span<model::WorldHit>(hits_));
    }
    for (std::size_t i = 0; i < nh && i < hits_.size(); ++i) {
      const auto& h = hits_[i];
      const auto& sup = supportOf(h.obstacle_id);
      if (std::find(sup.begin(), sup.end(), best) != sup.end()) continue;
      if (h.distance.distance < r.clearance) {
        r.clearance = h.distance.distance;
        r.obstacle_id = h.obstacle_id;
      }
    }
  }
  r.verdict = r.clearance < fh.collision_margin ? FootholdVerdict::Collision : FootholdVerdict::Valid;
  return r;
}

bool FootstepPlanner::withinReach(const Foothold& stance, const Foothold& target) const {
  const auto& l = config_.limits;
  const Vec2 rel = rot(-stance.yaw, target.position.head<2>() - stance.position.head<2>());
  const double sd = side(target.foot);
  const double lateral = sd * rel.y();
  const double tol = 1e-9;
  if (rel.x() > l.max_forward + tol || rel.x() < -l.max_backward - tol) return false;
  if (lateral < l.min_width - tol || lateral > l.max_width + tol) return false;
  const double dz = target.position.z() - stance.position.z();
  if (dz > l.max_step_up + config_.foothold.height_tolerance || dz < -l.max_step_down - config_.foothold.height_tolerance)
    return false;
  if (dz < -config_.foothold.height_tolerance && rel.x() > l.max_forward_down + tol) return false;
  const double dyaw = sd * wrapAngle(target.yaw - stance.yaw);
  if (dyaw > l.max_yaw_out + tol || dyaw < -l.max_yaw_in - tol) return false;
  // The two soles must not overlap.
  const auto a = solePolygon(config_.foot, stance);
  const auto b = solePolygon(config_.foot, target);
  return convexIntersectionArea(a, b) <= 1e-6;
}

SwingCheck FootstepPlanner::checkSwing(const Foothold& from, const Foothold& to) const {
  SwingCheck r;
  const auto& fh = config_.foothold;
  const double zmax = std::max(from.position.z(), to.position.z());
  r.dz_step = fh.swing_clearance;
  r.obstacle_top = zmax;
  Vec2 d = to.position.head<2>() - from.position.head<2>();
  const double L = d.norm();
  const Vec2 u = L > 1e-6 ? Vec2(d / L) : Vec2(std::cos(from.yaw), std::sin(from.yaw));
  const Vec2 o = from.position.head<2>();
  // The corridor is the area the sole sweeps: the convex hull of the lifting and the landing sole
  // (the foot translates and turns between them), grown by the corridor margin. What lies behind
  // the lifting heel or beside the corridor is not in the way, however its cover's bounding box
  // lies; an obstacle's interval along the step is that of its part inside.
  const std::vector<Vec2> lifting = solePolygon(config_.foot, from);
  std::vector<Vec2> hull = lifting;
  for (const Vec2& v : solePolygon(config_.foot, to)) hull.push_back(v);
  hull = model::convexHull2D(std::move(hull));
  Vec2 lo = hull.front(), hi = hull.front();
  for (const Vec2& v : hull) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  lo.array() -= fh.swing_corridor_margin;
  hi.array() += fh.swing_corridor_margin;
  double top = -kInf;
  double s_begin = kInf, s_end = -kInf;
  std::int64_t top_id = -1;
  auto consider = [&](double along_lo, double along_hi, double z_top, std::int64_t id) {
    if (z_top <= zmax + 1e-3) return;
    s_begin = std::min(s_begin, std::max(along_lo, 0.0));
    s_end = std::max(s_end, std::min(along_hi, L));
    if (z_top > top) {
      top = z_top;
      top_id = id;
    }
  };
  const Vec3 qlo(lo.x(), lo.y(), zmax - 0.5), qhi(hi.x(), hi.y(), zmax + fh.body_height);
  std::size_t nr = world_.queryAabb(qlo, qhi, std::span<model::WorldPartRef>(refs_));
  if (nr > refs_.size()) {
    refs_.resize(nr);
    nr = world_.queryAabb(qlo, qhi, std::span<model::WorldPartRef>(refs_));
  }
  std::vector<Vec3> part, tmp3, probe;
  // The margin a thing gets in the corridor (radius r: an SSV's; its skeleton or polygon `pts`): the
  // corridor margin, or — within that margin of the lifting sole, which stands there — the
  // clearance it has to that sole, less 2 mm. So what lies just behind or beside the sole the foot
  // lifts away from is not in the way, and what the sweep comes nearer to than the foot stands now
  // still is (a foot that landed near a cover, or next to one a later world grew, can step away
  // from it; before, every swing of that foot was refused and the plan dead-ended).
  const double m = fh.swing_corridor_margin;
  auto marginFor = [&](const std::vector<Vec3>& pts, double r) {
    probe = pts;
    if (!clipToGrownPolygon(probe, lifting, m + r, tmp3)) return m;
    probe = pts;
    if (clipToGrownPolygon(probe, lifting, 0.0, tmp3)) return 0.0;  // over the sole itself
    double g_lo = 0.0, g_hi = m + r;  // the skeleton's (mitred) distance to the sole lies in between
    for (int it = 0; it < 10; ++it) {
      const double g = 0.5 * (g_lo + g_hi);
      probe = pts;
      (clipToGrownPolygon(probe, lifting, g, tmp3) ? g_hi : g_lo) = g;
    }
    return std::clamp(g_lo - r - 0.002, 0.0, m);
  };
  for (std::size_t i = 0; i < nr && i < refs_.size(); ++i) {
    const auto& ref = refs_[i];
    if (!supportOf(ref.obstacle_id).empty()) continue;  // judged by its surfaces below
    // The skeleton's part within margin + radius of the swept soles: every point of the SSV over
    // the corridor lies within the radius of it.
    const model::Ssv& ssv = *ref.ssv;
    part.assign(ssv.p.begin(), ssv.p.begin() + ssv.pointCount());
    if (!clipToGrownPolygon(part, hull, m + ssv.radius, tmp3)) continue;
    part.assign(ssv.p.begin(), ssv.p.begin() + ssv.pointCount());
    if (!clipToGrownPolygon(part, hull, marginFor(part, ssv.radius) + ssv.radius, tmp3)) continue;
    double al = kInf, ah = -kInf, zt = -kInf;
    for (const Vec3& v : part) {
      const double a = (v.head<2>() - o).dot(u);
      al = std::min(al, a);
      ah = std::max(ah, a);
      zt = std::max(zt, v.z());
    }
    consider(al - ssv.radius, ah + ssv.radius, zt + ssv.radius, ref.obstacle_id);
  }
  // Step surfaces higher than both footholds inside the corridor (risers, platforms, boxes).
  for (std::size_t s = 0; s < surfaces_.size(); ++s) {
    const auto& si = surface_info_[s];
    if (si.hi.x() < lo.x() || si.lo.x() > hi.x() || si.hi.y() < lo.y() || si.lo.y() > hi.y()) continue;
    if (surfaces_[s].id == from.surface_id || surfaces_[s].id == to.surface_id) continue;
    part.clear();
    for (const Vec2& v : si.poly) part.emplace_back(v.x(), v.y(), 0.0);
    const double grow = marginFor(part, 0.0);
    if (!clipToGrownPolygon(part, hull, grow, tmp3) || part.size() < 3) continue;
    double al = kInf, ah = -kInf, zt = -kInf, area2 = 0.0;
    for (std::size_t k = 0; k < part.size(); ++k) {
      const Vec3& v = part[k];
      const Vec3& w = part[(k + 1) % part.size()];
      area2 += v.x() * w.y() - w.x() * v.y();
      const double a = (v.head<2>() - o).dot(u);
      al = std::min(al, a);
      ah = std::max(ah, a);
      zt = std::max(zt, surfaceZ(s, v.x(), v.y()));
    }
    if (std::abs(area2) < 2e-8) continue;  // touching, not overlapping
    consider(al, ah, zt, -static_cast<std::int64_t>(surfaces_[s].id) - 1);
  }
  if (top_id == -1 && top == -kInf) return r;
  r.obstacle_top = top;
  const double need = top - zmax + fh.step_over_margin;
  if (need <= fh.swing_clearance) {
    r.dz_step = fh.swing_clearance;
    return r;
  }
  r.s_begin = s_begin;
  r.s_end = s_end;
  r.depth = std::max(0.0, s_end - s_begin);
  r.obstacle_id = top_id;
  r.dz_step = need;
  r.step_over = true;
  if (top - zmax > fh.step_over_max_height) r.block = SwingCheck::Block::TooHigh;
  else if (r.depth > fh.step_over_max_depth) r.block = SwingCheck::Block::TooDeep;
  // The swing foot needs room to rise on an arc: not straight up at the rear foot's toe, not
  // straight down onto the landing heel.
  else if (s_begin - config_.foot.toe_length < fh.step_over_approach ||
           L - s_end - config_.foot.heel_length < fh.step_over_approach)
    r.block = SwingCheck::Block::NoRoom;
  r.feasible = r.block == SwingCheck::Block::None;
  return r;
}

double FootstepPlanner::terrainTop(const Foothold& from, const Foothold& to, double a_lo, double a_hi) const {
  const Vec2 d = to.position.head<2>() - from.position.head<2>();
  const double L = d.norm();
  const Vec2 u = L > 1e-6 ? Vec2(d / L) : Vec2(std::cos(from.yaw), std::sin(from.yaw));
  const Vec2 n(-u.y(), u.x());
  const auto& g = config_.foot;
  const double hw = 0.5 * g.width + config_.foothold.swing_corridor_margin;
  const double m = config_.foothold.swing_corridor_margin;
  const double b0 = a_lo - g.heel_length - m, b1 = a_hi + g.toe_length + m;
  const Vec2 o = from.position.head<2>();
  const std::vector<Vec2> rect = {o + b0 * u - hw * n, o + b1 * u - hw * n, o + b1 * u + hw * n, o + b0 * u + hw * n};
  double top = -kInf;
  std::vector<Vec2> clipped, tmp;
  for (std::size_t s = 0; s < surfaces_.size(); ++s) {
    clipConvex(surface_info_[s].poly, rect, clipped, tmp);
    if (clipped.size() < 3 || std::abs(polygonArea(clipped)) < 1e-4) continue;  // touching, not under
    for (const auto& v : clipped) top = std::max(top, surfaceZ(s, v.x(), v.y()));
  }
  return top;
}

StepParameters FootstepPlanner::makeStep(const Foothold& stance, const Foothold& from, const Foothold& target,
                                         const SwingCheck& swing) const {
  StepParameters st;
  st.target = target;
  const auto& tm = config_.timing;
  const auto& fh = config_.foothold;
  const Vec2 rel = rot(-stance.yaw, target.position.head<2>() - stance.position.head<2>());
  const double advance = std::abs(rel.x());
  const double dz_change = target.position.z() - from.position.z();
  double t = advance / tm.desired_speed;
  t += tm.difficulty_time * (std::max(0.0, swing.dz_step - fh.swing_clearance) + std::abs(dz_change));
  if (swing.step_over) t += tm.step_over_time;
  st.t_step = std::clamp(t, tm.t_step_min, tm.t_step_max);
  st.dz_step = swing.dz_step;
  st.dy = config_.pattern.lateral_swing;
  st.h_cog = config_.pattern.com_height;
  // Toe rotation when the rear foot is far behind the stance foot (a long previous step: the
  // rear ankle would reach its limit as the body moves on).
  const double behind = -rot(-stance.yaw, from.position.head<2>() - stance.position.head<2>()).x();
  st.toe_angle = behind > tm.toe_off_distance ? tm.toe_off_angle_height : tm.toe_off_angle;
  if (swing.step_over) {
    st.kind = StepKind::StepOver;
    st.toe_angle = tm.toe_off_angle_step_over;  // a high swing starts with the heel up
    st.obstacle_id = swing.obstacle_id;
    const Vec2 d = target.position.head<2>() - from.position.head<2>();
    const double L = std::max(d.norm(), 1e-6);
    const double m = fh.step_over_margin;
    double s1 = std::clamp((swing.s_begin - config_.foot.toe_length - m) / L, 0.08, 0.6);
    double s2 = std::clamp((swing.s_end + config_.foot.heel_length + m) / L, s1 + 0.02, 0.92);
    const double ph1 = 0.25 + 0.5 * s1, ph2 = std::max(ph1 + 0.05, 0.25 + 0.5 * s2);
    st.p_sf = {{0.5 * ph1, 0.3 * s1, 0.6, 0.8},
               {ph1, s1, 1.0, 1.0},
               {ph2, s2, 1.0, 1.0},
               {0.5 * (ph2 + 1.0), s2 + 0.6 * (1.0 - s2), 0.5, 0.6}};
  } else {
    st.p_sf = defaultSwingPoints();
    if (dz_change > fh.height_tolerance) st.kind = StepKind::StepUp;
    else if (dz_change < -fh.height_tolerance) st.kind = StepKind::StepDown;
    if (st.kind != StepKind::Normal) {
      st.toe_angle = tm.toe_off_angle_height;
      // Five supporting points at even progress so that the base heights below can follow each
      // riser instead of the highest one of the whole swing.
      st.p_sf = {{0.20, 0.10, 0.6, 0.8}, {0.35, 0.30, 0.9, 1.0}, {0.50, 0.50, 1.0, 1.0},
                 {0.65, 0.70, 0.9, 1.0}, {0.80, 0.90, 0.6, 0.8}};
      // Follow the terrain: each supporting point's base is the highest surface the sole passes
      // over until the next point, so a step up climbs stair by stair instead of lifting the
      // foot to the final height behind the body (knee and ankle limits), and a step down stays
      // high until the foot is past the edge.
      const double L = (target.position.head<2>() - from.position.head<2>()).norm();
      const double zlo = std::min(from.position.z(), target.position.z());
      const double zhi = std::max(from.position.z(), target.position.z());
      for (std::size_t i = 0; i < st.p_sf.size(); ++i) {
        const double s_next = i + 1 < st.p_sf.size() ? st.p_sf[i + 1].progress : 1.0;
        const double top = terrainTop(from, target, st.p_sf[i].progress * L, s_next * L);
        const double r = std::isfinite(top) ? (top - zlo) / std::max(zhi - zlo, 1e-6) : 1.0;
        st.p_sf[i].rise = std::clamp(r, 0.0, 1.0);
      }
    }
  }
  return st;
}

// ---------------------------------------------------------------------------------------------
// Search.


/// One plan() call: the request resolved (start, goal pose, goal stance) and the anytime search
/// over the step lattice. Each member function does one part of FootstepPlanner::plan.
class FootstepSearch {
 public:
  using Clock = std::chrono::steady_clock;

  FootstepSearch(FootstepPlanner& planner, const FootstepRequest& req)
      : P_(planner), pc_(planner.config_.planner), req_(req), t0_(Clock::now()) {
    budget_ = req.time_budget > 0.0 ? req.time_budget : pc_.time_budget;
    max_exp_ = req.max_expansions > 0 ? req.max_expansions : pc_.max_expansions;
    max_steps_ = pc_.max_steps;
  }

  FootstepPlan run() {
    PlanStatus bad = PlanStatus::Success;
    std::string why;
    if (!resolveStart(bad, why) || !resolveGoalPose(bad, why) || !validateStartFeet(bad, why) ||
        !findGoalStance(bad, why))
      return finish(bad, std::move(why));
    if (nearGoal(start_.left, 0.02, 0.02) && nearGoal(start_.right, 0.02, 0.02))
      return finish(PlanStatus::Success, "already at the goal");
    prepareLattice();
    // The scheduled foot first; a corrective first step of the other one only where that finds no
    // plan (a repeated step reverses the CoM's way: it is the exception), or where it is asked for.
    using First = FootstepRequest::FirstStep;
    repeat_root_ = req_.first_step == First::Other;
    search();
    if (req_.first_step == First::Either && pc_.repeat_step_cost >= 0.0 && best_steps_.empty() && exhausted_all_) {
      repeat_root_ = true;
      exhausted_all_ = false;
      search();
    }
    return result();
  }

 private:
  struct Node {
    Foothold stance;   ///< foot that just landed
    Foothold swing;    ///< the other foot: it moves next
    double g = 0.0;
    int parent = -1;
    SwingCheck swing_check;  ///< of the step that led here
    int depth = 0;
    bool repeat = false;     ///< the second root: the foot that has just landed steps first
  };
  struct OpenEntry {
    double f;
    double g;
    int node;
    bool operator<(const OpenEntry& o) const { return f > o.f || (f == o.f && g < o.g); }
  };

  double elapsed() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }
  bool excluded(const Foothold& f) const {
    for (const auto& r : req_.excluded)
      if (r.contains(f)) return true;
    return false;
  }
  FootstepPlan finish(PlanStatus s, std::string msg) {
    out_.status = s;
    out_.message = std::move(msg);
    out_.stats.time = elapsed();
    return out_;
  }

  /// The feet after the committed steps.
  bool resolveStart(PlanStatus& bad, std::string& why) {
    start_ = req_.start;
    start_.left.foot = Foot::Left;
    start_.right.foot = Foot::Right;
    if (!finiteFoothold(start_.left) || !finiteFoothold(start_.right)) {
      bad = PlanStatus::InvalidRequest;
      why = "non-finite start pose";
      return false;
    }
    for (const auto& c : req_.committed) {
      if (!finiteFoothold(c.target)) {
        bad = PlanStatus::InvalidRequest;
        why = "non-finite committed step";
        return false;
      }
      start_.of(c.target.foot) = c.target;
      start_.next_swing = other(c.target.foot);
    }
    for (const auto& r : req_.excluded) {
      if (!r.centre.allFinite() || !finite(r.radius) || r.radius < 0.0) {
        bad = PlanStatus::InvalidRequest;
        why = "excluded region with a non-finite centre or a negative radius";
        return false;
      }
    }
    out_.start = start_;
    if (P_.surfaces_.empty()) {
      bad = PlanStatus::NoSurfaces;
      why = "the world has no step surface";
      return false;
    }
    return true;
  }

  /// The goal pose: the request's pose, or where its walking velocity leads.
  bool resolveGoalPose(PlanStatus& bad, std::string& why) {
    gx_ = req_.goal.x;
    gy_ = req_.goal.y;
    gyaw_ = req_.goal.yaw;
    yaw0_ = std::atan2(std::sin(start_.left.yaw) + std::sin(start_.right.yaw),
                       std::cos(start_.left.yaw) + std::cos(start_.right.yaw));
    if (req_.goal.type == FootstepGoal::Type::Velocity) {
      const auto& g = req_.goal;
      if (!finite(g.vx) || !finite(g.vy) || !finite(g.wz) || g.velocity_steps <= 0) {
        bad = PlanStatus::InvalidRequest;
        why = "bad velocity goal";
        return false;
      }
      const auto& cfg = P_.config_;
      const double speed = std::hypot(g.vx, g.vy);
      const double tstep = speed > 1e-6 ? std::clamp(0.8 * cfg.limits.max_forward / speed, cfg.timing.t_step_min,
                                                     cfg.timing.t_step_max)
                                        : cfg.timing.t_step_max;
      const double T = g.velocity_steps * tstep;
      const Vec3 mid = 0.5 * (start_.left.position + start_.right.position);
      double x = mid.x(), y = mid.y(), yaw = yaw0_;
      const int n = 200;
      for (int i = 0; i < n; ++i) {
        const double dt = T / n;
        x += (g.vx * std::cos(yaw) - g.vy * std::sin(yaw)) * dt;
        y += (g.vx * std::sin(yaw) + g.vy * std::cos(yaw)) * dt;
        yaw += g.wz * dt;
      }
      gx_ = x;
      gy_ = y;
      gyaw_ = wrapAngle(yaw);
      max_steps_ = std::min(max_steps_, g.velocity_steps + 2);
    }
    if (!finite(gx_) || !finite(gy_) || !finite(gyaw_)) {
      bad = PlanStatus::InvalidRequest;
      why = "non-finite goal";
      return false;
    }
    return true;
  }

  /// Both start feet on a surface and clear of the obstacles (snapped onto their surface).
  bool validateStartFeet(PlanStatus& bad, std::string& why) {
    for (Foot f : {Foot::Left, Foot::Right}) {
      const auto& s = start_.of(f);
      const auto c = P_.checkFoothold(f, s.position.x(), s.position.y(), s.yaw, s.position.z());
      if (c.verdict == FootholdVerdict::Collision && !req_.start_in_contact) {
        bad = PlanStatus::StartInCollision;
        why = std::string(toString(f)) + " start foot intersects obstacle " + std::to_string(c.obstacle_id);
        return false;
      }
      if (!c.valid() && c.verdict != FootholdVerdict::Collision) {
        bad = PlanStatus::StartUnsupported;
        why = std::string(toString(f)) + " start foot: " + toString(c.verdict);
        return false;
      }
      start_.of(f).position.z() = c.foothold.position.z();
      start_.of(f).normal = c.foothold.normal;
      start_.of(f).surface_id = c.foothold.surface_id;
    }
    out_.start = start_;
    return true;
  }

  /// Goal footholds: the nominal stance at the goal pose, or the nearest valid one within the goal
  /// tolerance (a goal pose a few centimetres off a tread edge is still a reachable goal).
  bool findGoalStance(PlanStatus& bad, std::string& why) {
    const auto& cfg = P_.config_;
    goal_ = standingStance(cfg, gx_, gy_, gyaw_);
    PlanStatus first = PlanStatus::Success;
    const double tol = pc_.goal_tolerance;
    const double stepd = std::max(0.01, std::min(0.03, tol / 2.0));
    std::vector<Vec2> offsets = {Vec2::Zero()};
    for (double r = stepd; r <= tol + 1e-9; r += stepd)
      for (int k = 0; k < 8; ++k) offsets.push_back(r * Vec2(std::cos(k * kPi / 4), std::sin(k * kPi / 4)));
    for (const Vec2& off : offsets) {
      const Vec2 w = rot(gyaw_, off);
      Stance cand = standingStance(cfg, gx_ + w.x(), gy_ + w.y(), gyaw_);
      bool ok = true;
      for (Foot f : {Foot::Left, Foot::Right}) {
        auto& gf = cand.of(f);
        const auto c = P_.checkFoothold(f, gf.position.x(), gf.position.y(), gf.yaw, std::numeric_limits<double>::quiet_NaN());
        if (!c.valid()) {
          if (off.isZero() && first == PlanStatus::Success) {
            first = c.verdict == FootholdVerdict::Collision ? PlanStatus::GoalInCollision : PlanStatus::GoalUnsupported;
            why = std::string(toString(f)) + " goal foothold: " + toString(c.verdict) +
                  (c.verdict == FootholdVerdict::Collision ? " (obstacle " + std::to_string(c.obstacle_id) + ")" : "");
          }
          ok = false;
          break;
        }
        gf = c.foothold;
      }
      if (ok && std::abs(cand.left.position.z() - cand.right.position.z()) <= cfg.foothold.height_tolerance) {
        goal_ = cand;
        out_.goal_stance = goal_;
        return true;
      }
    }
    bad = first == PlanStatus::Success ? PlanStatus::GoalUnsupported : first;
    if (why.empty()) why = "no valid goal stance";
    if (req_.best_effort) {
      // Aim at the nominal goal stance (at the start's height) and walk as near as the world allows.
      const double z = 0.5 * (start_.left.position.z() + start_.right.position.z());
      goal_ = standingStance(cfg, gx_, gy_, gyaw_, z);
      out_.goal_stance = goal_;
      goal_refused_ = std::string(toString(bad)) + ": " + why;
      return true;
    }
    return false;
  }

  bool nearGoal(const Foothold& f, double tol, double ytol) const {
    const auto& g = goal_.of(f.foot);
    return (f.position.head<2>() - g.position.head<2>()).norm() <= tol && std::abs(wrapAngle(f.yaw - g.yaw)) <= ytol;
  }

  void prepareLattice() {
    res_ = pc_.grid_resolution;
    ybin_ = 2.0 * kPi / pc_.yaw_bins;
    max_fwd_ = std::max(0.05, *std::max_element(pc_.forward.begin(), pc_.forward.end()));
    half_w_ = 0.5 * P_.config_.limits.nominal_width;
    // What one step can do on the lattice (the heuristic's rates): a yaw primitive p turns the
    // swinging foot by round(p / bin) bins relative to the stance foot, within max_yaw_out away
    // from it and max_yaw_in towards it; the longest step back and widest step sideways, each
    // plus the grid snap.
    const auto& l = P_.config_.limits;
    turn_out_ = turn_in_ = 0.0;
    for (double p : pc_.yaw) {
      const double r = std::abs(std::round(p / ybin_) * ybin_);
      if (r <= l.max_yaw_out + 1e-9) turn_out_ = std::max(turn_out_, r);
      if (r <= l.max_yaw_in + 1e-9) turn_in_ = std::max(turn_in_, r);
    }
    if (turn_out_ + turn_in_ < 1e-6) turn_out_ = std::max(l.max_yaw_out, 1e-3);  // no turning primitive: bound by the limit
    const double snap = res_ * std::sqrt(0.5);
    double back = 0.0, wide = 0.0;
    for (double f : pc_.forward) back = std::max(back, -f);
    for (double w : pc_.lateral) wide = std::max(wide, w);
    step_back_ = std::min(l.max_backward, back) + snap;
    step_side_ = std::min(l.max_width - l.nominal_width, wide) + snap;
    P_.foothold_cache_.clear();
    nodes_.reserve(4096);
  }

  /// Cost-to-go estimate from a node whose stance foot is `st` (after IHMC's distance-and-yaw
  /// heuristic, with the step count of turning): the midpoint distance d to the goal, the yaw cost
  /// of the remaining heading change Δ, and step_cost times a lower bound of the steps still needed,
  /// the larger of
  ///  - the steps to turn by Δ (less the goal's yaw tolerance): on the lattice a step turns the
  ///    stance heading by at most turn_out_ (the swinging foot turning away from the stance foot)
  ///    and the next one by at most turn_in_ (towards it), see prepareLattice;
  ///  - the steps to cover d while the heading turns towards the goal at that rate: a step moves
  ///    the midpoint by at most the lattice's longest step ahead, its longest step back and its
  ///    widest step sideways (plus the grid snap) in the stance frame, so a goal behind the robot
  ///    costs the steps of turning round first.
  /// Each part bounds terms of stepCost from below on the lattice (start feet parallel, as every
  /// plan ends; up to the midpoint's shift when the feet's yaws differ and the forward grid snap,
  /// as the plain distance term), so the anytime passes keep their bound; facing the goal within
  /// ~50° far from it, the estimate is the former distance-and-yaw one. A turn in place used to be
  /// estimated at its yaw cost alone, and the search expanded every foothold near the start before
  /// turning (issue 12 point 8).
  double heuristic(const Foothold& st) const {
    // Distance of the stance foot's "robot midpoint" to the goal pose.
    const Vec2 m = st.position.head<2>() + rot(st.yaw, {0.0, -side(st.foot) * half_w_});
    const Vec2 to_goal = Vec2(gx_, gy_) - m;
    const double d = to_goal.norm();
    const double dyaw = std::abs(wrapAngle(st.yaw - gyaw_));
    const double bearing = d > 1e-9 ? std::abs(wrapAngle(std::atan2(to_goal.y(), to_goal.x()) - st.yaw)) : 0.0;
    const double steps = std::max(walkSteps(d, bearing), turnSteps(dyaw));
    return d + pc_.step_cost * steps + pc_.yaw_cost * dyaw;
  }

  /// Lower bound of the steps that turn the heading by `dyaw`.
  double turnSteps(double dyaw) const {
    const double need = dyaw - pc_.goal_yaw_tolerance;
    if (need <= 0.0) return 0.0;
    // After k steps at most ceil(k/2) turn_out_ + floor(k/2) turn_in_ <= k (out+in)/2 + (out-in)/2.
    return std::max(0.0, (2.0 * need - (turn_out_ - turn_in_)) / (turn_out_ + turn_in_));
  }

  /// Lower bound of the steps that move the midpoint by d towards a goal at `bearing` from the heading.
  double walkSteps(double d, double bearing) const {
    auto progress = [&](double th) {  // support of the per-step displacement box in direction th
      const double c = std::cos(th);
      return std::min(max_fwd_, (c >= 0.0 ? max_fwd_ * c : -step_back_ * c) + step_side_ * std::abs(std::sin(th)));
    };
    double covered = 0.0, turned = 0.0;
    for (int k = 0; k < 128; ++k) {
      const double th = std::max(0.0, bearing - turned);
      const double v = std::max(progress(th), 1e-3);
      if (th <= 0.0 || v >= max_fwd_) return k + (d - covered) / max_fwd_;
      if (covered + v >= d) return k + (d - covered) / v;
      covered += v;
      turned += (k % 2 == 0) ? turn_out_ : turn_in_;
    }
    return 128.0 + (d - covered) / max_fwd_;
  }

  /// The cost of a step: its constant cost, length, turn, height change, sideways and backward
  /// parts, a step over, and the landing foothold's nearness to an obstacle (`clearance`: the
  /// FootholdCheck's; a plan hugging the collision margin dead-ends when a later world grows a
  /// cover by a few centimetres).
  double stepCost(const Foothold& stance, const Foothold& target, const SwingCheck& sw, double clearance) const {
    const auto& cfg = P_.config_;
    const Vec2 rel = rot(-stance.yaw, target.position.head<2>() - stance.position.head<2>());
    const double lat = side(target.foot) * rel.y();
    double c = pc_.step_cost + std::hypot(rel.x(), lat - cfg.limits.nominal_width);
    c += pc_.yaw_cost * std::abs(wrapAngle(target.yaw - stance.yaw));
    c += pc_.height_cost * std::abs(target.position.z() - stance.position.z());
    c += pc_.lateral_cost * std::abs(lat - cfg.limits.nominal_width);
    if (rel.x() < 0.0) c += pc_.backward_cost * -rel.x();
    if (sw.step_over) c += pc_.step_over_cost + pc_.height_cost * (sw.dz_step - cfg.foothold.swing_clearance);
    c += clearanceCost(clearance);
    return c;
  }
  double clearanceCost(double clearance) const {
    const double m = P_.config_.foothold.collision_margin;
    const double span = pc_.clearance_distance - m;
    if (pc_.clearance_cost <= 0.0 || span <= 0.0 || !(clearance < pc_.clearance_distance)) return 0.0;
    const double s = std::clamp((clearance - m) / span, 0.0, 1.0);
    return pc_.clearance_cost * (1.0 - s) * (1.0 - s);
  }

  // The lattice is anchored at each start foot, so straight walking keeps the exact stance width.
  double ox(Foot f) const { return start_.of(f).position.x(); }
  double oy(Foot f) const { return start_.of(f).position.y(); }
  std::uint64_t keyOf(const Foothold& f) const {
    return cellKey(std::lround((f.position.x() - ox(f.foot)) / res_), std::lround((f.position.y() - oy(f.foot)) / res_),
                   std::lround(wrapAngle(f.yaw - yaw0_) / ybin_), static_cast<long>(f.foot),
                   std::lround(f.position.z() / 0.02));
  }
  const FootholdCheck& cachedFoothold(Foot foot, double x, double y, double yaw, double ref_z) {
    const std::uint64_t k = cellKey(std::lround((x - ox(foot)) / res_), std::lround((y - oy(foot)) / res_),
                                    std::lround(wrapAngle(yaw - yaw0_) / ybin_), static_cast<long>(foot),
                                    std::lround(ref_z / 0.01));
    auto it = P_.foothold_cache_.find(k);
    if (it != P_.foothold_cache_.end()) return it->second;
    ++out_.stats.foothold_checks;
    return P_.foothold_cache_.emplace(k, P_.checkFoothold(foot, x, y, yaw, ref_z)).first->second;
  }

  /// The steps from the root to `node`, plus an optional closing step.
  std::vector<StepParameters> buildSteps(int node, const Foothold* closing_from_stance, const Foothold* closing_target,
                                         const SwingCheck* closing_swing) const {
    std::vector<int> chain;
    for (int i = node; nodes_[static_cast<std::size_t>(i)].parent >= 0; i = nodes_[static_cast<std::size_t>(i)].parent)
      chain.push_back(i);
    std::reverse(chain.begin(), chain.end());
    std::vector<StepParameters> steps;
    // A first step of the foot that has just landed starts flat (no toe rotation before lift-off)
    // and takes the longest step time: the CoM, on its way to that foot, turns back to the other.
    const double t_slow = P_.config_.timing.t_step_max;
    auto repeated = [t_slow](StepParameters& st) {
      if (st.kind != StepKind::StepOver) st.toe_angle = 0.0;
      st.t_step = std::max(st.t_step, t_slow);
    };
    for (int i : chain) {
      const Node& n = nodes_[static_cast<std::size_t>(i)];
      const Node& p = nodes_[static_cast<std::size_t>(n.parent)];
      // p.stance stands, p.swing moves to n.stance.
      steps.push_back(P_.makeStep(p.stance, p.swing, n.stance, n.swing_check));
      if (p.repeat) repeated(steps.back());
    }
    if (closing_target) {
      const Node& n = nodes_[static_cast<std::size_t>(node)];
      StepParameters s = P_.makeStep(*closing_from_stance, n.swing, *closing_target, *closing_swing);
      if (s.kind == StepKind::Normal) s.kind = StepKind::Closing;
      if (n.repeat) repeated(s);
      steps.push_back(std::move(s));
    }
    return steps;
  }

  /// Goal test: the stance foot near its goal foothold, then a closing step of the other foot onto
  /// its goal foothold (or beside the stance foot). True when that improved the best solution.
  bool tryClose(const Node& cur, int node) {
    const auto& cfg = P_.config_;
    if (!nearGoal(cur.stance, pc_.goal_tolerance, pc_.goal_yaw_tolerance)) return false;
    const Foothold& gf = goal_.of(cur.swing.foot);
    Foothold beside = cur.stance;
    beside.foot = cur.swing.foot;
    const Vec2 p = cur.stance.position.head<2>() + rot(cur.stance.yaw, {0.0, side(beside.foot) * cfg.limits.nominal_width});
    beside.position.x() = p.x();
    beside.position.y() = p.y();
    const Foothold candidates[2] = {gf, beside};
    for (const Foothold& cand : candidates) {
      const auto fc = P_.checkFoothold(cand.foot, cand.position.x(), cand.position.y(), cand.yaw, cur.stance.position.z());
      if (!fc.valid() || excluded(fc.foothold) || !P_.withinReach(cur.stance, fc.foothold)) continue;
      const SwingCheck sw = P_.checkSwing(cur.swing, fc.foothold);
      if (!sw.feasible) continue;
      const double total = cur.g + stepCost(cur.stance, fc.foothold, sw, fc.clearance);
      if (total < best_cost_) {
        best_cost_ = total;
        best_steps_ = buildSteps(node, &cur.stance, &fc.foothold, &sw);
        out_.stats.cost = total;
        out_.stats.final_weight = w_;
        ++out_.stats.solutions;
        if (out_.stats.first_solution_time < 0.0) out_.stats.first_solution_time = elapsed();
        return true;
      }
      return false;
    }
    return false;
  }

  /// Counts a refused successor (over the search, and from a start node in the first pass: `root`).
  void refuse(StepRefusals* root, int StepRefusals::*reason, const FootholdCheck* fc = nullptr,
              const SwingCheck* sw = nullptr) {
    for (StepRefusals* r : {&out_.stats.refused, root}) {
      if (!r) continue;
      ++(r->*reason);
      if (fc && fc->verdict == FootholdVerdict::Collision && fc->clearance < r->collision_clearance) {
        r->collision_clearance = fc->clearance;
        r->collision_obstacle = fc->obstacle_id;
      }
      if (sw) r->swing_obstacle = sw->obstacle_id;
    }
  }
  void refuseFoothold(StepRefusals* root, const FootholdCheck& fc) {
    switch (fc.verdict) {
      case FootholdVerdict::Unsupported: refuse(root, &StepRefusals::unsupported); break;
      case FootholdVerdict::TooTilted: refuse(root, &StepRefusals::too_tilted); break;
      case FootholdVerdict::SurfaceAbove: refuse(root, &StepRefusals::surface_above); break;
      case FootholdVerdict::Collision: refuse(root, &StepRefusals::collision, &fc); break;
      case FootholdVerdict::Valid: break;
    }
  }
  void refuseSwing(StepRefusals* root, const SwingCheck& sw) {
    switch (sw.block) {
      case SwingCheck::Block::TooHigh: refuse(root, &StepRefusals::swing_too_high, nullptr, &sw); break;
      case SwingCheck::Block::TooDeep: refuse(root, &StepRefusals::swing_too_deep, nullptr, &sw); break;
      case SwingCheck::Block::NoRoom: refuse(root, &StepRefusals::swing_no_room, nullptr, &sw); break;
      case SwingCheck::Block::None: break;
    }
  }

  /// Successors of `cur`: the swing foot steps relative to the stance foot over the lattice.
  void expand(const Node& cur, int node) {
    const auto& l = P_.config_.limits;
    const Foot sf = cur.swing.foot;
    const double sd = side(sf);
    StepRefusals* root = nullptr;
    int* root_count = nullptr;
    if (cur.parent < 0 && !root_counted_[cur.repeat ? 1 : 0]) {  // each start's first expansion
      root_counted_[cur.repeat ? 1 : 0] = true;
      root = cur.repeat ? &out_.stats.repeat_root_refused : &out_.stats.root_refused;
      root_count = cur.repeat ? &out_.stats.repeat_root_successors : &out_.stats.root_successors;
    }
    // What depends only on the stance foot or only on the yaw primitive, once per expansion (the
    // same numbers as computed per successor: rot() of the stance yaw, the snapped yaws).
    const Vec2 sp = cur.stance.position.head<2>();
    const double c = std::cos(cur.stance.yaw), s = std::sin(cur.stance.yaw);
    const double ci = std::cos(-cur.stance.yaw), si = std::sin(-cur.stance.yaw);
    yaws_.clear();
    for (double dyaw : pc_.yaw) {
      const double yaw = wrapAngle(yaw0_ + std::round(wrapAngle(cur.stance.yaw + dyaw - yaw0_) / ybin_) * ybin_);
      const double oyaw = sd * wrapAngle(yaw - cur.stance.yaw);
      yaws_.push_back({yaw, oyaw > l.max_yaw_out + 1e-9 || oyaw < -l.max_yaw_in - 1e-9});
    }
    for (double fwd : pc_.forward) {
      for (double lat : pc_.lateral) {
        const double ly = sd * (l.nominal_width + lat);
        const Vec2 p = sp + Vec2(c * fwd - s * ly, s * fwd + c * ly);
        // Snap onto the lattice.
        const double x = ox(sf) + std::round((p.x() - ox(sf)) / res_) * res_;
        const double y = oy(sf) + std::round((p.y() - oy(sf)) / res_) * res_;
        // Cheap reach test in the plane first.
        const Vec2 d(x - sp.x(), y - sp.y());
        const Vec2 rel(ci * d.x() - si * d.y(), si * d.x() + ci * d.y());
        const double lw = sd * rel.y();
        if (rel.x() > l.max_forward + 1e-9 || rel.x() < -l.max_backward - 1e-9 || lw < l.min_width - 1e-9 ||
            lw > l.max_width + 1e-9)
          continue;
        for (const auto& [yaw, yaw_out_of_reach] : yaws_) {
          if (yaw_out_of_reach) continue;
          Foothold t;
          t.foot = sf;
          t.position = Vec3(x, y, cur.stance.position.z());
          t.yaw = yaw;
          ++out_.stats.generated;
          if (root_count) ++*root_count;
          const FootholdCheck& fc = cachedFoothold(sf, x, y, yaw, cur.stance.position.z());
          if (!fc.valid()) {
            refuseFoothold(root, fc);
            continue;
          }
          const Foothold& tgt = fc.foothold;
          if (excluded(tgt)) {
            refuse(root, &StepRefusals::excluded);
            continue;
          }
          if (!P_.withinReach(cur.stance, tgt)) {
            refuse(root, &StepRefusals::reach);
            continue;
          }
          // One look-up: closed, and the best cost so far (a cell enters the map when reached).
          const std::uint64_t k = keyOf(tgt);
          const auto it = states_.find(k);
          if (it != states_.end() && it->second.closed) continue;
          const SwingCheck sw = P_.checkSwing(cur.swing, tgt);
          if (!sw.feasible) {
            refuseSwing(root, sw);
            continue;
          }
          const double g = cur.g + stepCost(cur.stance, tgt, sw, fc.clearance);
          if (it == states_.end()) {
            states_.emplace(k, NodeState{g, false});
          } else {
            if (it->second.g <= g) continue;
            it->second.g = g;
          }
          Node n;
          n.stance = tgt;
          n.swing = cur.stance;
          n.g = g;
          n.parent = node;
          n.swing_check = sw;
          n.depth = cur.depth + 1;
          nodes_.push_back(n);
          open_.push({g + w_ * heuristic(tgt), g, static_cast<int>(nodes_.size()) - 1});
        }
      }
    }
  }

  /// One weighted-A* pass at weight w_: true when it found an improving solution.
  bool pass() {
    ++out_.stats.passes;
    nodes_.clear();
    open_ = {};
    states_.clear();
    states_.reserve(16384);
    using First = FootstepRequest::FirstStep;
    Node root;
    root.stance = start_.of(other(start_.next_swing));
    root.swing = start_.of(start_.next_swing);
    nodes_.push_back(root);
    root_h_ = heuristic(root.stance);
    if (req_.first_step != First::Other) open_.push({w_ * root_h_, 0.0, 0});
    if (repeat_root_) {
      // The other start: the foot that has just landed steps first (the scheduled one stands once
      // more), at the repeat cost — a corrective step where every swing of the scheduled foot is
      // refused (it stands next to a cover, or its steps lead nowhere); asked for, at no cost.
      Node again;
      again.stance = root.swing;
      again.swing = root.stance;
      again.g = req_.first_step == First::Other ? 0.0 : pc_.repeat_step_cost;
      again.repeat = true;
      nodes_.push_back(again);
      open_.push({again.g + w_ * heuristic(again.stance), again.g, 1});
    }
    while (!open_.empty()) {
      if (out_.stats.expansions >= max_exp_ || elapsed() > budget_) {
        out_of_budget_ = true;
        return false;
      }
      const OpenEntry e = open_.top();
      open_.pop();
      const Node cur = nodes_[static_cast<std::size_t>(e.node)];
      if (cur.parent >= 0) {
        NodeState& state = states_[keyOf(cur.stance)];
        if (state.closed) continue;
        state.closed = true;
      }
      const double h = heuristic(cur.stance);
      if (cur.g + h >= best_cost_) continue;  // cannot improve
      ++out_.stats.expansions;
      if (h < best_partial_h_ && cur.parent >= 0) {
        best_partial_h_ = h;
        // Remember the partial plan only while no solution exists.
        if (best_steps_.empty()) out_.steps = buildSteps(e.node, nullptr, nullptr, nullptr);
      }
      if (tryClose(cur, e.node)) return true;
      if (cur.depth >= max_steps_) continue;
      expand(cur, e.node);
    }
    return false;
  }

  /// Anytime passes from the first weight down to 1 while the budget lasts.
  void search() {
    w_ = pc_.heuristic_weight;
    while (true) {
      const bool found = pass();
      if (!found && !out_of_budget_ && best_steps_.empty()) exhausted_all_ = true;
      if (out_of_budget_ || exhausted_all_) break;
      if (w_ <= 1.0 + 1e-9 || pc_.weight_decrement <= 0.0) break;
      w_ = std::max(1.0, w_ - pc_.weight_decrement);
    }
  }

  FootstepPlan result() {
    if (!best_steps_.empty()) {
      out_.steps = std::move(best_steps_);
      return finish(PlanStatus::Success, out_.stats.passes > 1
                                             ? "goal reached (anytime passes: " + std::to_string(out_.stats.passes) + ")"
                                             : "goal reached");
    }
    if (req_.best_effort) {
      // The stance nearest to the goal, if it is nearer than the start by at least one step's cost
      // (a robot at the edge of what it knows must not shuffle there).
      const std::string refused = goal_refused_.empty() ? std::string() : goal_refused_ + "; ";
      const std::string searched = exhausted_all_ ? "search space exhausted after " + std::to_string(out_.stats.expansions) +
                                                        " expansions"
                                                  : "budget exhausted";
      if (!out_.steps.empty() && best_partial_h_ < root_h_ - pc_.step_cost)
        return finish(PlanStatus::Partial, "no plan to the goal yet (" + refused + searched +
                                               "): partial plan to the stance nearest to it");
      out_.steps.clear();
      return finish(PlanStatus::Unreachable, "no step brings the robot nearer to the goal (" + refused + searched +
                                                 "; " + rootRefusals() + ")");
    }
    if (exhausted_all_) {
      out_.steps.clear();
      // The planner's own diagnostics: why the steps from the start (and all others) were refused.
      const auto& st = out_.stats;
      std::string why = "no step sequence reaches the goal (search space exhausted after " +
                        std::to_string(st.expansions) + " expansions; " + rootRefusals();
      if (st.expansions > 1) why += "; all refused steps: " + st.refused.str();
      return finish(PlanStatus::Unreachable, why + ")");
    }
    return finish(PlanStatus::Partial, "budget exhausted before the goal: partial plan towards it" +
                                           (goal_refused_.empty() ? std::string() : " (" + goal_refused_ + ")"));
  }

  /// "the 69 steps of the left foot from the start: ...; the 70 steps of the right foot first: ...".
  std::string rootRefusals() const {
    const auto& st = out_.stats;
    using First = FootstepRequest::FirstStep;
    std::string s;
    if (req_.first_step != First::Other)
      s = "the " + std::to_string(st.root_successors) + " steps of the " + toString(start_.next_swing) +
          " foot from the start: " + st.root_refused.str();
    if (repeat_root_)
      s += std::string(s.empty() ? "" : "; ") +
           "the " + std::to_string(st.repeat_root_successors) + " steps of the " + toString(other(start_.next_swing)) +
           " foot first: " + st.repeat_root_refused.str();
    return s;
  }

  FootstepPlanner& P_;
  const PlannerConfig& pc_;
  const FootstepRequest& req_;
  Clock::time_point t0_;
  double budget_ = 0.0;
  int max_exp_ = 0, max_steps_ = 0;
  FootstepPlan out_;
  Stance start_, goal_;
  double gx_ = 0.0, gy_ = 0.0, gyaw_ = 0.0, yaw0_ = 0.0;
  double res_ = 0.05, ybin_ = 0.1, max_fwd_ = 0.4, half_w_ = 0.09;
  double turn_out_ = 0.4, turn_in_ = 0.15, step_back_ = 0.2, step_side_ = 0.18;  ///< per-step rates (prepareLattice)
  // Search state.
  std::vector<Node> nodes_;
  std::priority_queue<OpenEntry> open_;
  struct NodeState {
    double g = kInf;      ///< the cheapest cost of reaching it so far
    bool closed = false;  ///< expanded
  };
  std::unordered_map<std::uint64_t, NodeState> states_;  ///< per lattice cell (keyOf)
  struct YawPrimitive {
    double yaw;           ///< the snapped yaw of the landing foot
    bool out_of_reach;    ///< turned beyond max_yaw_out / max_yaw_in from the stance foot
  };
  std::vector<YawPrimitive> yaws_;  ///< of the node being expanded
  std::vector<StepParameters> best_steps_;
  double best_cost_ = kInf;
  double best_partial_h_ = kInf;
  double root_h_ = kInf;      ///< cost-to-go estimate of the start
  std::string goal_refused_;  ///< best_effort: why the goal footholds were refused ("" when valid)
  bool exhausted_all_ = false, out_of_budget_ = false;
  bool repeat_root_ = false;             ///< the search also starts from the other foot
  bool root_counted_[2] = {false, false};  ///< the refusals from each start were counted
  double w_ = 1.5;
};

FootstepPlan FootstepPlanner::plan(const FootstepRequest& req) { return FootstepSearch(*this, req).run(); }

}  // namespace overstep::planning
