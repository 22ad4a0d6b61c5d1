#include "overstep/planning/footstep_planner.hpp"

#include "overstep/model/kinematics.hpp"

#include <algorithm>
#include <cmath>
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

std::vector<model::Ssv> footSsvsFromCollisionModel(const model::Model& model, const model::CollisionModel& cmodel,
                                                   const std::string& sole_frame, const std::vector<std::string>& links,
                                                   const Eigen::VectorXd& q) {
  if (q.size() != model.nq()) throw std::runtime_error("footSsvsFromCollisionModel: q has the wrong size");
  model::Data data(model);
  model::forwardKinematics(model, data, q);
  const int f = model.findFrame(sole_frame);
  if (f < 0) throw std::runtime_error("footSsvsFromCollisionModel: unknown frame '" + sole_frame + "'");
  const model::Transform sole = model::framePose(model, data, f);
  std::vector<model::Ssv> out;
  for (const auto& name : links) {
    const int l = model.findLink(name);
    if (l < 0) throw std::runtime_error("footSsvsFromCollisionModel: unknown link '" + name + "'");
    const model::Transform& T = data.link_pose[static_cast<std::size_t>(l)];
    for (int pi : cmodel.partsOfLink(l)) {
      model::Ssv s = cmodel.part(pi).local;
      for (auto& p : s.p) p = sole.actInv(T.act(p));
      out.push_back(s);
    }
  }
  if (out.empty()) throw std::runtime_error("footSsvsFromCollisionModel: the foot links have no SSVs");
  return out;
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
  support_of_.clear();
  for (const auto& o : obstacles_) {
    Vec3 olo(kInf, kInf, kInf), ohi(-kInf, -kInf, -kInf);
    for (const auto& part : o.parts) {
      Vec3 lo, hi;
      model::aabb(part, lo, hi);
      olo = olo.cwiseMin(lo);
      ohi = ohi.cwiseMax(hi);
    }
    for (std::size_t s = 0; s < surfaces_.size(); ++s) {
      const auto& si = surface_info_[s];
      const Vec2 c = 0.5 * (si.lo + si.hi);
      const double z = surfaceZ(s, c.x(), c.y());
      const double tol = 0.08;
      if (si.lo.x() >= olo.x() - tol && si.hi.x() <= ohi.x() + tol && si.lo.y() >= olo.y() - tol &&
          si.hi.y() <= ohi.y() + tol && z >= olo.z() - tol && z <= ohi.z() + tol)
        support_of_[o.id].push_back(static_cast<int>(s));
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
    if (zmax <= best_z + fh.height_tolerance) continue;
    clipConvex(sole, si.poly, clipped, tmp);
    if (clipped.size() >= 3 && std::abs(polygonArea(clipped)) > 1e-4) {
      r.verdict = FootholdVerdict::SurfaceAbove;
      return r;
    }
  }
  // Foot volume against the obstacles (those carrying the supporting surface excluded).
  const double c = std::cos(yaw), s = std::sin(yaw);
  const Vec3 t(x, y, best_z + fh.collision_lift);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << c, -s, 0, s, c, 0, 0, 0, 1;
  T.translation() = t;
  for (const auto& fs : foot_ssvs_) {
    const model::Ssv w = model::transformed(T, fs);
    std::size_t nh = world_.partsNear(w, fh.collision_margin, std::span<model::WorldHit>(hits_));
    if (nh > hits_.size()) {
      hits_.resize(nh);
      nh = world_.partsNear(w, fh.collision_margin, std::span<model::WorldHit>(hits_));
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
  const Vec2 n(-u.y(), u.x());
  const auto& g = config_.foot;
  const double ext = std::max(g.toe_length, g.heel_length);
  const double dyaw = std::max(std::abs(wrapAngle(from.yaw - std::atan2(u.y(), u.x()))),
                               std::abs(wrapAngle(to.yaw - std::atan2(u.y(), u.x()))));
  const double yaw_dev = std::min(dyaw, kPi - dyaw);
  const double hw = 0.5 * g.width * std::cos(yaw_dev) + ext * std::sin(yaw_dev) + fh.swing_corridor_margin;
  const double a0 = -g.heel_length, a1 = L + g.toe_length;
  const Vec2 o = from.position.head<2>();
  // Corridor box in xy.
  Vec2 lo = o, hi = o;
  for (double a : {a0, a1})
    for (double b : {-hw, hw}) {
      const Vec2 p = o + a * u + b * n;
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  double top = -kInf;
  double s_begin = kInf, s_end = -kInf;
  std::int64_t top_id = -1;
  auto consider = [&](double along_lo, double along_hi, double lat_lo, double lat_hi, double z_top, std::int64_t id) {
    if (along_hi < a0 || along_lo > a1 || lat_hi < -hw || lat_lo > hw) return;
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
  for (std::size_t i = 0; i < nr && i < refs_.size(); ++i) {
    const auto& ref = refs_[i];
    if (!supportOf(ref.obstacle_id).empty()) continue;  // judged by its surfaces below
    const model::Ssv& ssv = *ref.ssv;
    Vec3 plo, phi;
    model::aabb(ssv, plo, phi);
    double al = kInf, ah = -kInf, ll = kInf, lh = -kInf;
    for (int k = 0; k < ssv.pointCount(); ++k) {
      const Vec2 q = ssv.p[static_cast<std::size_t>(k)].head<2>() - o;
      const double a = q.dot(u), b = q.dot(n);
      al = std::min(al, a);
      ah = std::max(ah, a);
      ll = std::min(ll, b);
      lh = std::max(lh, b);
    }
    const double rr = ssv.radius;
    consider(al - rr, ah + rr, ll - rr, lh + rr, phi.z(), ref.obstacle_id);
  }
  // Step surfaces higher than both footholds inside the corridor (risers, platforms, boxes).
  for (std::size_t s = 0; s < surfaces_.size(); ++s) {
    const auto& si = surface_info_[s];
    if (si.hi.x() < lo.x() || si.lo.x() > hi.x() || si.hi.y() < lo.y() || si.lo.y() > hi.y()) continue;
    if (surfaces_[s].id == from.surface_id || surfaces_[s].id == to.surface_id) continue;
    // Clip the polygon to the corridor rectangle to get its extent along the step.
    const std::vector<Vec2> rect = {o + a0 * u - hw * n, o + a1 * u - hw * n, o + a1 * u + hw * n, o + a0 * u + hw * n};
    std::vector<Vec2> clipped, tmp;
    clipConvex(si.poly, rect, clipped, tmp);
    if (clipped.size() < 3) continue;
    double al = kInf, ah = -kInf, zt = -kInf;
    for (const auto& v : clipped) {
      const double a = (v - o).dot(u);
      al = std::min(al, a);
      ah = std::max(ah, a);
      zt = std::max(zt, surfaceZ(s, v.x(), v.y()));
    }
    consider(al, ah, -hw, hw, zt, -static_cast<std::int64_t>(surfaces_[s].id) - 1);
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
  if (top - zmax > fh.step_over_max_height || r.depth > fh.step_over_max_depth) r.feasible = false;
  // The swing foot needs room to rise on an arc: not straight up at the rear foot's toe, not
  // straight down onto the landing heel.
  if (s_begin - config_.foot.toe_length < fh.step_over_approach ||
      L - s_end - config_.foot.heel_length < fh.step_over_approach)
    r.feasible = false;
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

namespace {

struct Node {
  Foothold stance;   ///< foot that just landed
  Foothold swing;    ///< the other foot: it moves next
  double g = 0.0;
  int parent = -1;
  SwingCheck swing_check;  ///< of the step that led here
  int depth = 0;
};

struct OpenEntry {
  double f;
  double g;
  int node;
  bool operator<(const OpenEntry& o) const { return f > o.f || (f == o.f && g < o.g); }
};

}  // namespace

FootstepPlan FootstepPlanner::plan(const FootstepRequest& req) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  FootstepPlan out;
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  auto finish = [&](PlanStatus s, std::string msg) {
    out.status = s;
    out.message = std::move(msg);
    out.stats.time = elapsed();
    return out;
  };
  const auto& pc = config_.planner;
  const double budget = req.time_budget > 0.0 ? req.time_budget : pc.time_budget;
  const int max_exp = req.max_expansions > 0 ? req.max_expansions : pc.max_expansions;

  // Start: the feet after the committed steps.
  Stance start = req.start;
  start.left.foot = Foot::Left;
  start.right.foot = Foot::Right;
  if (!finiteFoothold(start.left) || !finiteFoothold(start.right)) return finish(PlanStatus::InvalidRequest, "non-finite start pose");
  for (const auto& c : req.committed) {
    if (!finiteFoothold(c.target)) return finish(PlanStatus::InvalidRequest, "non-finite committed step");
    start.of(c.target.foot) = c.target;
    start.next_swing = other(c.target.foot);
  }
  out.start = start;
  if (surfaces_.empty()) return finish(PlanStatus::NoSurfaces, "the world has no step surface");

  // Goal pose.
  double gx = req.goal.x, gy = req.goal.y, gyaw = req.goal.yaw;
  const Vec3 mid = 0.5 * (start.left.position + start.right.position);
  const double yaw0 = std::atan2(std::sin(start.left.yaw) + std::sin(start.right.yaw), std::cos(start.left.yaw) + std::cos(start.right.yaw));
  int max_steps = pc.max_steps;
  if (req.goal.type == FootstepGoal::Type::Velocity) {
    const auto& g = req.goal;
    if (!finite(g.vx) || !finite(g.vy) || !finite(g.wz) || g.velocity_steps <= 0)
      return finish(PlanStatus::InvalidRequest, "bad velocity goal");
    const double speed = std::hypot(g.vx, g.vy);
    const double tstep = speed > 1e-6 ? std::clamp(0.8 * config_.limits.max_forward / speed, config_.timing.t_step_min,
                                                   config_.timing.t_step_max)
                                      : config_.timing.t_step_max;
    const double T = g.velocity_steps * tstep;
    double x = mid.x(), y = mid.y(), yaw = yaw0;
    const int n = 200;
    for (int i = 0; i < n; ++i) {
      const double dt = T / n;
      x += (g.vx * std::cos(yaw) - g.vy * std::sin(yaw)) * dt;
      y += (g.vx * std::sin(yaw) + g.vy * std::cos(yaw)) * dt;
      yaw += g.wz * dt;
    }
    gx = x; gy = y; gyaw = wrapAngle(yaw);
    max_steps = std::min(max_steps, g.velocity_steps + 2);
  }
  if (!finite(gx) || !finite(gy) || !finite(gyaw)) return finish(PlanStatus::InvalidRequest, "non-finite goal");

  // Start feet valid?
  for (Foot f : {Foot::Left, Foot::Right}) {
    const auto& s = start.of(f);
    const auto c = checkFoothold(f, s.position.x(), s.position.y(), s.yaw, s.position.z());
    if (c.verdict == FootholdVerdict::Collision)
      return finish(PlanStatus::StartInCollision, std::string(toString(f)) + " start foot intersects obstacle " + std::to_string(c.obstacle_id));
    if (!c.valid()) return finish(PlanStatus::StartUnsupported, std::string(toString(f)) + " start foot: " + toString(c.verdict));
    start.of(f).position.z() = c.foothold.position.z();
    start.of(f).normal = c.foothold.normal;
    start.of(f).surface_id = c.foothold.surface_id;
  }
  out.start = start;

  // Goal footholds: the nominal stance at the goal pose, or the nearest valid one within the
  // goal tolerance (a goal pose a few centimetres off a tread edge is still a reachable goal).
  Stance goal = standingStance(config_, gx, gy, gyaw);
  {
    PlanStatus bad = PlanStatus::Success;
    std::string why;
    bool found_goal = false;
    const double tol = pc.goal_tolerance;
    const double stepd = std::max(0.01, std::min(0.03, tol / 2.0));
    std::vector<Vec2> offsets = {Vec2::Zero()};
    for (double r = stepd; r <= tol + 1e-9; r += stepd)
      for (int k = 0; k < 8; ++k) offsets.push_back(r * Vec2(std::cos(k * kPi / 4), std::sin(k * kPi / 4)));
    for (const Vec2& off : offsets) {
      const Vec2 w = rot(gyaw, off);
      Stance cand = standingStance(config_, gx + w.x(), gy + w.y(), gyaw);
      bool ok = true;
      for (Foot f : {Foot::Left, Foot::Right}) {
        auto& gf = cand.of(f);
        const auto c = checkFoothold(f, gf.position.x(), gf.position.y(), gf.yaw, std::numeric_limits<double>::quiet_NaN());
        if (!c.valid()) {
          if (off.isZero() && bad == PlanStatus::Success) {
            bad = c.verdict == FootholdVerdict::Collision ? PlanStatus::GoalInCollision : PlanStatus::GoalUnsupported;
            why = std::string(toString(f)) + " goal foothold: " + toString(c.verdict) +
                  (c.verdict == FootholdVerdict::Collision ? " (obstacle " + std::to_string(c.obstacle_id) + ")" : "");
          }
          ok = false;
          break;
        }
        gf = c.foothold;
      }
      if (ok && std::abs(cand.left.position.z() - cand.right.position.z()) <= config_.foothold.height_tolerance) {
        goal = cand;
        found_goal = true;
        break;
      }
    }
    if (!found_goal) return finish(bad == PlanStatus::Success ? PlanStatus::GoalUnsupported : bad, why.empty() ? "no valid goal stance" : why);
  }
  out.goal_stance = goal;

  // Already there?
  auto nearGoal = [&](const Foothold& f, double tol, double ytol) {
    const auto& g = goal.of(f.foot);
    return (f.position.head<2>() - g.position.head<2>()).norm() <= tol && std::abs(wrapAngle(f.yaw - g.yaw)) <= ytol;
  };
  if (nearGoal(start.left, 0.02, 0.02) && nearGoal(start.right, 0.02, 0.02)) return finish(PlanStatus::Success, "already at the goal");

  const double res = pc.grid_resolution;
  const double ybin = 2.0 * kPi / pc.yaw_bins;
  const double max_fwd = std::max(0.05, *std::max_element(pc.forward.begin(), pc.forward.end()));
  const double half_w = 0.5 * config_.limits.nominal_width;
  auto heuristic = [&](const Foothold& st) {
    // Distance of the stance foot's "robot midpoint" to the goal pose.
    const Vec2 m = st.position.head<2>() + rot(st.yaw, {0.0, -side(st.foot) * half_w});
    const double d = (m - Vec2(gx, gy)).norm();
    return d * (1.0 + pc.step_cost / max_fwd) + pc.yaw_cost * std::abs(wrapAngle(st.yaw - gyaw));
  };
  auto stepCost = [&](const Foothold& stance, const Foothold& target, const SwingCheck& sw) {
    const Vec2 rel = rot(-stance.yaw, target.position.head<2>() - stance.position.head<2>());
    const double lat = side(target.foot) * rel.y();
    double c = pc.step_cost + std::hypot(rel.x(), lat - config_.limits.nominal_width);
    c += pc.yaw_cost * std::abs(wrapAngle(target.yaw - stance.yaw));
    c += pc.height_cost * std::abs(target.position.z() - stance.position.z());
    c += pc.lateral_cost * std::abs(lat - config_.limits.nominal_width);
    if (rel.x() < 0.0) c += pc.backward_cost * -rel.x();
    if (sw.step_over) c += pc.step_over_cost + pc.height_cost * (sw.dz_step - config_.foothold.swing_clearance);
    return c;
  };
  // The lattice is anchored at each start foot, so straight walking keeps the exact stance width.
  auto ox = [&](Foot f) { return start.of(f).position.x(); };
  auto oy = [&](Foot f) { return start.of(f).position.y(); };
  const double oyaw = yaw0;
  auto keyOf = [&](const Foothold& f) {
    return cellKey(std::lround((f.position.x() - ox(f.foot)) / res), std::lround((f.position.y() - oy(f.foot)) / res),
                   std::lround(wrapAngle(f.yaw - oyaw) / ybin), static_cast<long>(f.foot), std::lround(f.position.z() / 0.02));
  };
  auto cachedFoothold = [&](Foot foot, double x, double y, double yaw, double ref_z) -> const FootholdCheck& {
    const std::uint64_t k = cellKey(std::lround((x - ox(foot)) / res), std::lround((y - oy(foot)) / res),
                                    std::lround(wrapAngle(yaw - oyaw) / ybin), static_cast<long>(foot), std::lround(ref_z / 0.01));
    auto it = foothold_cache_.find(k);
    if (it != foothold_cache_.end()) return it->second;
    ++out.stats.foothold_checks;
    return foothold_cache_.emplace(k, checkFoothold(foot, x, y, yaw, ref_z)).first->second;
  };
  foothold_cache_.clear();

  std::vector<Node> nodes;
  nodes.reserve(4096);
  std::vector<StepParameters> best_steps;
  double best_cost = kInf;
  int best_partial = -1;
  double best_partial_h = kInf;
  bool exhausted_all = false;
  bool out_of_budget = false;
  double w = pc.heuristic_weight;

  auto buildSteps = [&](int node, const Foothold* closing_from_stance, const Foothold* closing_target,
                        const SwingCheck* closing_swing) {
    std::vector<int> chain;
    for (int i = node; i > 0; i = nodes[static_cast<std::size_t>(i)].parent) chain.push_back(i);
    std::reverse(chain.begin(), chain.end());
    std::vector<StepParameters> steps;
    for (int i : chain) {
      const Node& n = nodes[static_cast<std::size_t>(i)];
      const Node& p = nodes[static_cast<std::size_t>(n.parent)];
      // p.stance stands, p.swing moves to n.stance.
      steps.push_back(makeStep(p.stance, p.swing, n.stance, n.swing_check));
    }
    if (closing_target) {
      const Node& n = nodes[static_cast<std::size_t>(node)];
      StepParameters s = makeStep(*closing_from_stance, n.swing, *closing_target, *closing_swing);
      if (s.kind == StepKind::Normal) s.kind = StepKind::Closing;
      steps.push_back(std::move(s));
    }
    return steps;
  };

  while (true) {
    ++out.stats.passes;
    nodes.clear();
    std::priority_queue<OpenEntry> open;
    std::unordered_map<std::uint64_t, double> best_g;
    std::unordered_map<std::uint64_t, bool> closed;
    best_g.reserve(8192);
    closed.reserve(8192);
    Node root;
    root.stance = start.of(other(start.next_swing));
    root.swing = start.of(start.next_swing);
    nodes.push_back(root);
    open.push({w * heuristic(root.stance), 0.0, 0});
    bool found = false;
    while (!open.empty()) {
      if (out.stats.expansions >= max_exp || elapsed() > budget) {
        out_of_budget = true;
        break;
      }
      const OpenEntry e = open.top();
      open.pop();
      const Node cur = nodes[static_cast<std::size_t>(e.node)];
      const std::uint64_t ck = keyOf(cur.stance);
      if (e.node != 0) {
        if (closed.count(ck)) continue;
        closed[ck] = true;
      }
      if (cur.g + heuristic(cur.stance) >= best_cost) continue;  // cannot improve
      ++out.stats.expansions;
      const double h = heuristic(cur.stance);
      if (h < best_partial_h && e.node != 0) {
        best_partial_h = h;
        best_partial = -1;
        if (best_steps.empty()) {
          // Remember the partial plan only while no solution exists.
          out.steps = buildSteps(e.node, nullptr, nullptr, nullptr);
          best_partial = e.node;
        }
      }
      // Goal test: stance foot near its goal foothold, then close with the other foot.
      if (nearGoal(cur.stance, pc.goal_tolerance, pc.goal_yaw_tolerance)) {
        const Foothold& gf = goal.of(cur.swing.foot);
        const Foothold candidates[2] = {
            gf,
            [&] {
              Foothold f = cur.stance;
              f.foot = cur.swing.foot;
              const Vec2 p = cur.stance.position.head<2>() + rot(cur.stance.yaw, {0.0, side(f.foot) * config_.limits.nominal_width});
              f.position.x() = p.x();
              f.position.y() = p.y();
              return f;
            }()};
        for (const Foothold& cand : candidates) {
          const auto fc = checkFoothold(cand.foot, cand.position.x(), cand.position.y(), cand.yaw, cur.stance.position.z());
          if (!fc.valid() || !withinReach(cur.stance, fc.foothold)) continue;
          const SwingCheck sw = checkSwing(cur.swing, fc.foothold);
          if (!sw.feasible) continue;
          const double total = cur.g + stepCost(cur.stance, fc.foothold, sw);
          if (total < best_cost) {
            best_cost = total;
            best_steps = buildSteps(e.node, &cur.stance, &fc.foothold, &sw);
            out.stats.cost = total;
            out.stats.final_weight = w;
            ++out.stats.solutions;
            if (out.stats.first_solution_time < 0.0) out.stats.first_solution_time = elapsed();
            found = true;
          }
          break;
        }
        if (found) break;
      }
      if (cur.depth >= max_steps) continue;
      // Successors: the swing foot steps relative to the stance foot.
      const Foot sf = cur.swing.foot;
      const double sd = side(sf);
      for (double fwd : pc.forward) {
        for (double lat : pc.lateral) {
          const double ly = sd * (config_.limits.nominal_width + lat);
          const Vec2 p = cur.stance.position.head<2>() + rot(cur.stance.yaw, {fwd, ly});
          // Snap onto the lattice.
          const double x = ox(sf) + std::round((p.x() - ox(sf)) / res) * res;
          const double y = oy(sf) + std::round((p.y() - oy(sf)) / res) * res;
          for (double dyaw : pc.yaw) {
            const double yaw = wrapAngle(oyaw + std::round(wrapAngle(cur.stance.yaw + dyaw - oyaw) / ybin) * ybin);
            Foothold t;
            t.foot = sf;
            t.position = Vec3(x, y, cur.stance.position.z());
            t.yaw = yaw;
            // Cheap reach test in the plane first.
            {
              const Vec2 rel = rot(-cur.stance.yaw, t.position.head<2>() - cur.stance.position.head<2>());
              const double lw = sd * rel.y();
              const double oy = sd * wrapAngle(yaw - cur.stance.yaw);
              const auto& l = config_.limits;
              if (rel.x() > l.max_forward + 1e-9 || rel.x() < -l.max_backward - 1e-9 || lw < l.min_width - 1e-9 ||
                  lw > l.max_width + 1e-9 || oy > l.max_yaw_out + 1e-9 || oy < -l.max_yaw_in - 1e-9)
                continue;
            }
            ++out.stats.generated;
            const FootholdCheck& fc = cachedFoothold(sf, x, y, yaw, cur.stance.position.z());
            if (!fc.valid()) continue;
            const Foothold& tgt = fc.foothold;
            if (!withinReach(cur.stance, tgt)) continue;
            const std::uint64_t k = keyOf(tgt);
            if (closed.count(k)) continue;
            const SwingCheck sw = checkSwing(cur.swing, tgt);
            if (!sw.feasible) continue;
            const double g = cur.g + stepCost(cur.stance, tgt, sw);
            auto it = best_g.find(k);
            if (it != best_g.end() && it->second <= g) continue;
            best_g[k] = g;
            Node n;
            n.stance = tgt;
            n.swing = cur.stance;
            n.g = g;
            n.parent = e.node;
            n.swing_check = sw;
            n.depth = cur.depth + 1;
            nodes.push_back(n);
            open.push({g + w * heuristic(tgt), g, static_cast<int>(nodes.size()) - 1});
          }
        }
      }
    }
    if (!found && !out_of_budget && best_steps.empty()) exhausted_all = true;
    if (out_of_budget || exhausted_all) break;
    if (w <= 1.0 + 1e-9 || pc.weight_decrement <= 0.0) break;
    w = std::max(1.0, w - pc.weight_decrement);
  }
  (void)best_partial;
  if (!best_steps.empty()) {
    out.steps = std::move(best_steps);
    return finish(PlanStatus::Success, out.stats.passes > 1 ? "goal reached (anytime passes: " + std::to_string(out.stats.passes) + ")" : "goal reached");
  }
  if (exhausted_all) {
    out.steps.clear();
    return finish(PlanStatus::Unreachable, "no step sequence reaches the goal (search space exhausted after " +
                                               std::to_string(out.stats.expansions) + " expansions)");
  }
  return finish(PlanStatus::Partial, "budget exhausted before the goal: partial plan towards it");
}

}  // namespace overstep::planning
