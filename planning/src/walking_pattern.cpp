#include "overstep/planning/walking_pattern.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "overstep/planning/footstep_planner.hpp"

namespace overstep::planning {
namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

Mat3 rotZ(double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  Mat3 R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

/// Minimal rotation taking +z onto the unit vector n.
Mat3 tilt(const Vec3& n) {
  const Vec3 z = Vec3::UnitZ();
  const Vec3 a = z.cross(n);
  const double s = a.norm(), c = z.dot(n);
  if (s < 1e-12) return Mat3::Identity();
  return Eigen::AngleAxisd(std::atan2(s, c), a / s).toRotationMatrix();
}

/// Natural cubic spline: second derivatives m at knots s for values v (m0 = mn = 0).
void naturalSpline(const std::vector<double>& s, const std::vector<double>& v, std::vector<double>& m) {
  const std::size_t n = s.size();
  m.assign(n, 0.0);
  if (n < 3) return;
  std::vector<double> a(n, 0.0), b(n, 1.0), c(n, 0.0), d(n, 0.0);
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double h0 = s[i] - s[i - 1], h1 = s[i + 1] - s[i];
    a[i] = h0 / 6.0;
    b[i] = (h0 + h1) / 3.0;
    c[i] = h1 / 6.0;
    d[i] = (v[i + 1] - v[i]) / h1 - (v[i] - v[i - 1]) / h0;
  }
  // Thomas algorithm on rows 1..n-2 (m0 = m_{n-1} = 0).
  for (std::size_t i = 2; i + 1 < n; ++i) {
    const double w = a[i] / b[i - 1];
    b[i] -= w * c[i - 1];
    d[i] -= w * d[i - 1];
  }
  for (std::size_t i = n - 2; i >= 1; --i) {
    m[i] = (d[i] - (i + 2 < n ? c[i] * m[i + 1] : 0.0)) / b[i];
    if (i == 1) break;
  }
}

/// Value, first and second derivative of the spline at x.
void splineEval(const std::vector<double>& s, const std::vector<double>& v, const std::vector<double>& m, double x,
                double& y, double& dy, double& ddy) {
  const std::size_t n = s.size();
  std::size_t i = 0;
  while (i + 2 < n && x > s[i + 1]) ++i;
  const double h = s[i + 1] - s[i];
  const double A = (s[i + 1] - x) / h, B = (x - s[i]) / h;
  y = A * v[i] + B * v[i + 1] + ((A * A * A - A) * m[i] + (B * B * B - B) * m[i + 1]) * h * h / 6.0;
  dy = (v[i + 1] - v[i]) / h - (3.0 * A * A - 1.0) / 6.0 * h * m[i] + (3.0 * B * B - 1.0) / 6.0 * h * m[i + 1];
  ddy = A * m[i] + B * m[i + 1];
}

/// Quintic time scaling 0 -> 1 over tau in [0, 1] with zero velocity and acceleration at the ends.
void quinticScaling(double tau, double T, double& s, double& sd, double& sdd) {
  tau = std::clamp(tau, 0.0, 1.0);
  const double t2 = tau * tau, t3 = t2 * tau;
  s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
  sd = 30.0 * t2 * (1.0 - tau) * (1.0 - tau) / T;
  sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T);
}

bool finiteStep(const StepParameters& s) {
  if (!s.target.position.allFinite() || !std::isfinite(s.target.yaw) || !s.target.normal.allFinite()) return false;
  if (!std::isfinite(s.t_step) || !std::isfinite(s.dz_step) || !std::isfinite(s.dy) || !std::isfinite(s.h_cog) ||
      !std::isfinite(s.toe_angle))
    return false;
  for (const auto& p : s.p_sf)
    if (!std::isfinite(p.phase) || !std::isfinite(p.progress) || !std::isfinite(p.lateral) || !std::isfinite(p.height) ||
        !std::isfinite(p.rise))
      return false;
  return true;
}

}  // namespace

const char* toString(ContactPhase p) {
  switch (p) {
    case ContactPhase::DoubleSupport: return "double";
    case ContactPhase::LeftSupport: return "left";
    case ContactPhase::RightSupport: return "right";
  }
  return "?";
}

PatternTaskMap PatternTaskMap::resolve(const model::TaskSpace& tasks, const PatternTaskNames& names) {
  PatternTaskMap m;
  m.left_foot = tasks.findTask(names.left_foot);
  m.right_foot = tasks.findTask(names.right_foot);
  m.left_toe = tasks.findTask(names.left_toe);
  m.right_toe = tasks.findTask(names.right_toe);
  m.com = tasks.findTask(names.com);
  m.torso = tasks.findTask(names.torso);
  if (m.left_foot < 0 || m.right_foot < 0 || m.com < 0)
    throw std::runtime_error("walking pattern: the task space needs tasks '" + names.left_foot + "', '" +
                             names.right_foot + "' and '" + names.com + "'");
  return m;
}

// ---------------------------------------------------------------------------------------------

WalkingPatternGenerator::WalkingPatternGenerator(const WalkingConfig& config) : config_(config) {
  const auto& pc = config_.pattern;
  const double dtc = 1.0 / pc.control_rate;
  const int ratio = std::max(1, static_cast<int>(std::lround(pc.model_dt / dtc)));
  dt_ = ratio * dtc;
  const double zc = pc.com_height, g = pc.gravity;
  if (!(zc > 0.0) || !(g > 0.0)) throw std::invalid_argument("walking pattern: com_height and gravity must be > 0");
  A_ << 1, dt_, dt_ * dt_ / 2, 0, 1, dt_, 0, 0, 1;
  B_ << dt_ * dt_ * dt_ / 6, dt_ * dt_ / 2, dt_;
  C_ << 1, 0, -zc / g;
  const double Q = pc.preview_q, R = pc.preview_r;
  // Discrete algebraic Riccati equation by fixed-point iteration.
  Mat3 P = C_.transpose() * Q * C_;
  for (int it = 0; it < 200000; ++it) {
    const double s = R + B_.dot(P * B_);
    const Eigen::RowVector3d BtPA = B_.transpose() * P * A_;
    const Mat3 Pn = A_.transpose() * P * A_ - BtPA.transpose() * BtPA / s + C_.transpose() * Q * C_;
    const double diff = (Pn - P).norm();
    P = Pn;
    if (diff <= 1e-11 * std::max(1.0, P.norm())) break;
  }
  const double s = R + B_.dot(P * B_);
  K_ = (B_.transpose() * P * A_) / s;
  const Mat3 Ac = A_ - B_ * K_;
  const double horizon = pc.preview_steps * 0.5 * (config_.timing.t_step_min + config_.timing.t_step_max);
  const int N = std::max(1, static_cast<int>(std::ceil(horizon / dt_)));
  f_.resize(static_cast<std::size_t>(N));
  Vec3 x = C_.transpose() * Q;  // (Ac^T)^(j-1) C^T Q
  for (int j = 0; j < N; ++j) {
    f_[static_cast<std::size_t>(j)] = B_.dot(x) / s;
    x = Ac.transpose() * x;
  }
  if (!K_.allFinite()) throw std::invalid_argument("walking pattern: preview gains are not finite");
}

void WalkingPatternGenerator::runPreview(const std::vector<double>& ref, const Vec3& x0, std::vector<Vec3>& state,
                                         std::vector<double>& jerk) const {
  const std::size_t n = ref.size();
  state.assign(n, Vec3::Zero());
  jerk.assign(n, 0.0);
  Vec3 x = x0;
  const std::size_t N = f_.size();
  for (std::size_t k = 0; k < n; ++k) {
    state[k] = x;
    double u = -K_.dot(x);
    for (std::size_t j = 1; j <= N; ++j) u += f_[j - 1] * ref[std::min(k + j, n - 1)];
    jerk[k] = u;
    x = A_ * x + B_ * u;
  }
}

WalkingPattern WalkingPatternGenerator::generate(const PatternRequest& req) const {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  WalkingPattern P;
  initialise(P, req);
  placeFootholds(P);
  buildSwingSplines(P);
  const Vec3 c0 = buildVerticalCom(P, req);
  buildHorizontalCom(P, req, c0);
  sampleAtControlRate(P);
  P.stats_.generation_time = std::chrono::duration<double>(Clock::now() - t0).count();
  return P;
}

void WalkingPatternGenerator::initialise(WalkingPattern& P, const PatternRequest& req) const {
  const auto& pc = config_.pattern;
  P.config_ = config_;
  P.start_ = req.start;
  P.start_.left.foot = Foot::Left;
  P.start_.right.foot = Foot::Right;
  P.steps_ = req.steps;
  P.continuation_ = req.continuation;
  if (req.continuation && (!req.initial_com.allFinite() || !req.initial_com_velocity.allFinite() ||
                           !req.initial_com_acceleration.allFinite()))
    throw std::invalid_argument("walking pattern: a continuation needs a finite initial CoM state");
  P.model_dt_ = dt_;
  P.control_dt_ = 1.0 / pc.control_rate;
  P.leg_mass_ = pc.leg_mass;
  P.total_mass_ = pc.total_mass;
  if (!P.start_.left.position.allFinite() || !P.start_.right.position.allFinite() || !std::isfinite(P.start_.left.yaw) ||
      !std::isfinite(P.start_.right.yaw))
    throw std::invalid_argument("walking pattern: non-finite start stance");
  for (std::size_t k = 0; k < P.steps_.size(); ++k) {
    auto& s = P.steps_[k];
    if (!finiteStep(s)) throw std::invalid_argument("walking pattern: step " + std::to_string(k) + " has non-finite parameters");
    if (s.t_step <= 0.05) throw std::invalid_argument("walking pattern: step " + std::to_string(k) + " has T_step <= 0.05 s");
    if (s.h_cog <= 0.1) throw std::invalid_argument("walking pattern: step " + std::to_string(k) + " has H_cog <= 0.1 m");
    if (s.p_sf.empty()) s.p_sf = defaultSwingPoints();
    std::sort(s.p_sf.begin(), s.p_sf.end(), [](const SwingPoint& a, const SwingPoint& b) { return a.phase < b.phase; });
    double last = 0.0;
    for (const auto& p : s.p_sf) {
      if (p.phase <= last + 1e-3 || p.phase >= 1.0 - 1e-3)
        throw std::invalid_argument("walking pattern: step " + std::to_string(k) +
                                    ": supporting point phases must be strictly increasing inside (0, 1)");
      last = p.phase;
    }
  }
}

void WalkingPatternGenerator::placeFootholds(WalkingPattern& P) const {
  const auto& tc = config_.timing;
  // Footholds before each step, yaw unwrapped.
  P.stance_before_.clear();
  Stance st = P.start_;
  P.stance_before_.push_back(st);
  for (const auto& s : P.steps_) {
    Foothold f = s.target;
    const Foothold& prev = st.of(f.foot);
    f.yaw = prev.yaw + wrapAngle(f.yaw - prev.yaw);
    st.of(f.foot) = f;
    st.next_swing = other(f.foot);
    P.stance_before_.push_back(st);
  }

  // Timing.
  double t = P.continuation_ ? 0.0 : tc.initial_shift;
  P.t_first_ = t;
  P.timing_.clear();
  for (const auto& s : P.steps_) {
    StepTiming tm;
    tm.t_begin = t;
    tm.t_liftoff = t + tc.double_support * s.t_step;
    tm.t_end = t + s.t_step;
    tm.swing = s.target.foot;
    P.timing_.push_back(tm);
    t = tm.t_end;
  }
  // A stop (a continuation without steps) brings a walking CoM to rest: it settles for longer.
  P.duration_ = t + (P.continuation_ && P.steps_.empty() ? std::max(tc.final_settle, config_.receding.stop_time)
                                                        : tc.final_settle);
  const Stance& fin = P.stance_before_.back();
  P.cop_final_ = 0.5 * (fin.left.position.head<2>() + fin.right.position.head<2>());
  P.z_ground_final_ = 0.5 * (fin.left.position.z() + fin.right.position.z());
}

void WalkingPatternGenerator::buildSwingSplines(WalkingPattern& P) {
  P.swing_.clear();
  P.stats_.max_swing_height = 0.0;
  for (std::size_t k = 0; k < P.steps_.size(); ++k) {
    const auto& s = P.steps_[k];
    const Foothold& from = P.stance_before_[k].of(s.target.foot);
    const Foothold& to = P.stance_before_[k + 1].of(s.target.foot);
    WalkingPattern::SwingSpline sp;
    sp.from = from.position.head<2>();
    sp.to = to.position.head<2>();
    const Vec2 d = sp.to - sp.from;
    const Vec2 u = d.norm() > 1e-6 ? Vec2(d.normalized()) : Vec2(std::cos(to.yaw), std::sin(to.yaw));
    sp.lateral_dir = side(s.target.foot) * Vec2(-u.y(), u.x());
    sp.yaw_from = from.yaw;
    sp.yaw_to = to.yaw;
    sp.n_from = from.normal.normalized();
    sp.n_to = to.normal.normalized();
    const double zmax = std::max(from.position.z(), to.position.z());
    const double zmin = std::min(from.position.z(), to.position.z());
    sp.s.push_back(0.0);
    sp.v[0].push_back(0.0);
    sp.v[1].push_back(0.0);
    sp.v[2].push_back(from.position.z());
    for (const auto& p : s.p_sf) {
      sp.s.push_back(p.phase);
      sp.v[0].push_back(p.progress);
      sp.v[1].push_back(p.lateral * s.dy);
      sp.v[2].push_back(zmin + std::clamp(p.rise, 0.0, 1.0) * (zmax - zmin) + p.height * s.dz_step);
      P.stats_.max_swing_height = std::max(P.stats_.max_swing_height, p.height * s.dz_step);
    }
    sp.s.push_back(1.0);
    sp.v[0].push_back(1.0);
    sp.v[1].push_back(0.0);
    sp.v[2].push_back(to.position.z());
    for (int c = 0; c < 3; ++c) naturalSpline(sp.s, sp.v[c], sp.m[c]);
    P.swing_.push_back(std::move(sp));
  }
}

Vec3 WalkingPatternGenerator::buildVerticalCom(WalkingPattern& P, const PatternRequest& req) const {
  const auto& pc = config_.pattern;
  const auto& tc = config_.timing;
  // CoM height above the lower foothold: stepping down, the leg on the lower surface must reach.
  // (Tried: raising it by half the drop after a step down, so that the rear leg left on the higher
  // surface does not fold its ankle to the dorsiflexion limit — the platform walk then reaches its
  // goal, but the step sequence's pattern ZMP left its polygon by 27 mm: not kept, issue 12.)
  auto comBase = [](const Stance& s, Foot) { return std::min(s.left.position.z(), s.right.position.z()); };
  const double h0 = P.steps_.empty() ? pc.com_height : P.steps_.front().h_cog;
  const double z_nominal0 = comBase(P.start_, other(P.start_.next_swing)) + h0;
  Vec3 c0;
  if (req.initial_com.allFinite()) {
    c0 = req.initial_com;
  } else {
    c0 << 0.5 * (P.start_.left.position.head<2>() + P.start_.right.position.head<2>()), z_nominal0;
  }
  P.z_segments_.clear();
  auto addQuintic = [&](double ta, double T, double za, double zb) {
    WalkingPattern::Quintic q;
    q.t0 = ta;
    q.T = std::max(T, 1e-6);
    const double dz = zb - za;
    q.c[0] = za;
    q.c[3] = 10.0 * dz;
    q.c[4] = -15.0 * dz;
    q.c[5] = 6.0 * dz;
    P.z_segments_.push_back(q);
  };
  // A continuation starts at the running pattern's height (at rest vertically: every segment ends
  // with zero vertical velocity and acceleration).
  double zprev = c0.z();
  if (!P.continuation_) {
    addQuintic(0.0, tc.initial_shift, c0.z(), z_nominal0);
    zprev = z_nominal0;
  }
  for (std::size_t k = 0; k < P.steps_.size(); ++k) {
    const double zn = comBase(P.stance_before_[k + 1], P.steps_[k].target.foot) + P.steps_[k].h_cog;
    addQuintic(P.timing_[k].t_begin, P.steps_[k].t_step, zprev, zn);
    zprev = zn;
  }
  addQuintic(P.duration_ - tc.final_settle, tc.final_settle, zprev, zprev);

  return c0;
}

void WalkingPatternGenerator::buildHorizontalCom(WalkingPattern& P, const PatternRequest& req, const Vec3& c0) const {
  const auto& pc = config_.pattern;
  // Horizontal CoM: preview control with the three-mass dynamics filter.
  const std::size_t n = static_cast<std::size_t>(std::ceil(P.duration_ / dt_)) + 1;
  std::vector<double> rx(n), ry(n), ex(n), ey(n), gz(n);
  for (std::size_t i = 0; i < n; ++i) {
    int step = 0;
    ContactPhase ph;
    const Vec2 r = P.copRef(std::min(i * dt_, P.duration_), gz[i], step, ph);
    rx[i] = r.x();
    ry[i] = r.y();
  }
  // Multi-body correction: the model's ZMP follows the CoP reference minus the full robot's offset.
  for (std::size_t i = 0; i < std::min(n, req.zmp_offset.size()); ++i) {
    if (!req.zmp_offset[i].allFinite()) throw std::invalid_argument("walking pattern: non-finite zmp_offset");
    rx[i] -= req.zmp_offset[i].x();
    ry[i] -= req.zmp_offset[i].y();
  }
  std::vector<double> cmdx = rx, cmdy = ry;
  int iterations = 0;
  for (int pass = 0;; ++pass) {
    const Vec3 v0 = req.continuation ? req.initial_com_velocity : Vec3::Zero();
    const Vec3 a0 = req.continuation ? req.initial_com_acceleration : Vec3::Zero();
    runPreview(cmdx, Vec3(c0.x(), v0.x(), a0.x()), P.cx_, P.jx_);
    runPreview(cmdy, Vec3(c0.y(), v0.y(), a0.y()), P.cy_, P.jy_);
    // Three-mass ZMP along the result.
    threeMassZmpError(P, rx, ry, gz, ex, ey);
    if (pass >= pc.three_mass_iterations) break;
    for (std::size_t i = 0; i < n; ++i) {
      cmdx[i] -= ex[i];
      cmdy[i] -= ey[i];
    }
    ++iterations;
  }
  P.stats_.filter_iterations = iterations;
}

void WalkingPatternGenerator::threeMassZmpError(WalkingPattern& P, const std::vector<double>& rx,
                                                const std::vector<double>& ry, const std::vector<double>& gz,
                                                std::vector<double>& ex, std::vector<double>& ey) const {
  const auto& pc = config_.pattern;
  const std::size_t n = rx.size();
  const double M = pc.total_mass, ml = pc.leg_mass, mt = M - 2.0 * ml, g = pc.gravity;
  double emax = 0.0, esum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double ti = std::min(i * dt_, P.duration_);
    FootState L, Rf;
    P.footAt(ti, Foot::Left, L);
    P.footAt(ti, Foot::Right, Rf);
    Vec3 zc, zv, za;
    P.comAt(ti, zc, zv, za);  // z from the quintics; xy from the nodes just computed
    const Vec3 c(P.cx_[i].x(), P.cy_[i].x(), zc.z());
    const Vec3 ca(P.cx_[i].z(), P.cy_[i].z(), za.z());
    const Vec3 lh(0, 0, pc.leg_mass_height);
    const Vec3 pl = L.position + lh, pr = Rf.position + lh;
    const Vec3 pt = (M * c - ml * (pl + pr)) / mt;
    const Vec3 at = (M * ca - ml * (L.acceleration + Rf.acceleration)) / mt;
    const double z0 = gz[i];
    double num_x = 0, num_y = 0, den = 0;
    auto add = [&](double m, const Vec3& p, const Vec3& a) {
      const double fz = m * (a.z() + g);
      num_x += fz * p.x() - m * a.x() * (p.z() - z0);
      num_y += fz * p.y() - m * a.y() * (p.z() - z0);
      den += fz;
    };
    add(mt, pt, at);
    add(ml, pl, L.acceleration);
    add(ml, pr, Rf.acceleration);
    ex[i] = num_x / den - rx[i];
    ey[i] = num_y / den - ry[i];
    const double e = std::hypot(ex[i], ey[i]);
    emax = std::max(emax, e);
    esum += e * e;
  }
  P.stats_.model_zmp_error_max = emax;
  P.stats_.model_zmp_error_rms = std::sqrt(esum / static_cast<double>(n));
}

void WalkingPatternGenerator::sampleAtControlRate(WalkingPattern& P) {
  const std::size_t ns = static_cast<std::size_t>(std::floor(P.duration_ / P.control_dt_ + 1e-9)) + 1;
  P.samples_.resize(ns);
  for (std::size_t i = 0; i < ns; ++i) P.evaluate(static_cast<double>(i) * P.control_dt_, P.samples_[i]);
  P.stats_.duration = P.duration_;
}

// ---------------------------------------------------------------------------------------------

Vec2 WalkingPattern::copRef(double t, double& ground_z, int& step, ContactPhase& phase) const {
  const double c = 0.5 * config_.pattern.cop_forward;
  // Along the sole's centre line, about the middle of the sole (the ankle sits behind it).
  const double mid = 0.5 * (config_.foot.toe_length - config_.foot.heel_length);
  auto onSole = [&](const Foothold& f, double along) {
    return Vec2(f.position.head<2>() + Vec2(std::cos(f.yaw), std::sin(f.yaw)) * (along + mid));
  };
  // Where the CoP ends its heel-to-toe travel on step j's stance sole: +c, or, when the next step
  // lifts that foot's heel (toe rotation), onto the toe segment (cop_toe_off ahead of the toe
  // joint), so that the reference stays inside the support polygon once only the toe carries load.
  // The heel lifts at toe_off_start of the next double support, while the CoP travels on to the
  // front foot: it must have passed the toe joint by then, which fixes where it may start.
  auto toeOffEnd = [&](const Foothold& rear, const Foothold& front) {
    const double L = (front.position - rear.position).head<2>().dot(Vec2(std::cos(rear.yaw), std::sin(rear.yaw)));
    const double st = config_.timing.toe_off_start;
    const double T = config_.foot.toe_joint + config_.pattern.cop_toe_off - mid;
    return std::max(c, (T - st * (L - c)) / std::max(1.0 - st, 1e-6));
  };
  auto copEnd = [&](std::size_t j) {
    const bool toe_off = j + 1 < steps_.size() && steps_[j + 1].toe_angle != 0.0 &&
                         steps_[j + 1].target.foot != steps_[j].target.foot;
    if (!toe_off) return c;
    return toeOffEnd(stance_before_[j].of(other(steps_[j].target.foot)), steps_[j].target);
  };
  const Stance& s0 = stance_before_.front();
  const Vec2 mid0 = 0.5 * (s0.left.position.head<2>() + s0.right.position.head<2>());
  const double zmid0 = 0.5 * (s0.left.position.z() + s0.right.position.z());
  phase = ContactPhase::DoubleSupport;
  // A continuation's CoP starts where the previous step's ended: on the sole of that step's stance
  // foot (start.next_swing), at its heel-to-toe end (onto the toe segment when the first step here
  // lifts that heel, as copEnd places it).
  auto continuationStart = [&](double& z) {
    const Foothold& rear = s0.of(s0.next_swing);
    const Foothold& front = s0.of(other(s0.next_swing));
    z = rear.position.z();
    const bool toe_off = !steps_.empty() && steps_.front().toe_angle != 0.0 && steps_.front().target.foot == s0.next_swing;
    return onSole(rear, toe_off ? toeOffEnd(rear, front) : c);
  };
  if (continuation_ && timing_.empty()) {
    // A stop: from the previous step's CoP to the feet midpoint, then stand.
    step = 0;
    double z0 = zmid0;
    const Vec2 a = continuationStart(z0);
    const double s = std::clamp(t / (0.5 * config_.timing.final_settle), 0.0, 1.0);
    ground_z = (1 - s) * z0 + s * zmid0;
    return (1 - s) * a + s * mid0;
  }
  if (timing_.empty() || t < timing_.front().t_begin) {
    step = -1;
    ground_z = zmid0;
    return mid0;
  }
  // Step k containing t.
  std::size_t k = 0;
  {
    std::size_t lo = 0, hi = timing_.size();
    while (hi - lo > 1) {
      const std::size_t m = (lo + hi) / 2;
      if (timing_[m].t_begin <= t) lo = m;
      else hi = m;
    }
    k = lo;
  }
  const StepTiming& tm = timing_[k];
  if (t >= tm.t_end) {
    // Final settling: from the last stance sole's front to the feet midpoint.
    step = static_cast<int>(timing_.size());
    const Foothold& last_stance = stance_before_[k].of(other(tm.swing));
    const Vec2 a = onSole(last_stance, c);
    const double T = 0.5 * config_.timing.final_settle;
    const double s = std::clamp((t - tm.t_end) / T, 0.0, 1.0);
    ground_z = (1 - s) * last_stance.position.z() + s * z_ground_final_;
    return (1 - s) * a + s * cop_final_;
  }
  step = static_cast<int>(k);
  const Foothold& stance = stance_before_[k].of(other(tm.swing));
  Vec2 prev;
  double zprev;
  if (k == 0 && continuation_) {
    prev = continuationStart(zprev);
  } else if (k == 0) {
    prev = mid0;
    zprev = zmid0;
  } else {
    const Foothold& ps = stance_before_[k - 1].of(other(timing_[k - 1].swing));
    prev = onSole(ps, copEnd(k - 1));
    zprev = ps.position.z();
  }
  if (t < tm.t_liftoff) {
    const double s = (t - tm.t_begin) / std::max(tm.t_liftoff - tm.t_begin, 1e-9);
    ground_z = (1 - s) * zprev + s * stance.position.z();
    return (1 - s) * prev + s * onSole(stance, -c);
  }
  phase = tm.swing == Foot::Left ? ContactPhase::RightSupport : ContactPhase::LeftSupport;
  const double s = (t - tm.t_liftoff) / std::max(tm.t_end - tm.t_liftoff, 1e-9);
  ground_z = stance.position.z();
  return onSole(stance, -c + (c + copEnd(k)) * s);
}

namespace {
/// h(x) = 10x³ − 15x⁴ + 6x⁵ on [0, 1] with its first two derivatives (clamped outside).
void quinticBlend(double x, double& h, double& hd, double& hdd) {
  if (x <= 0.0 || x >= 1.0) {
    h = x <= 0.0 ? 0.0 : 1.0;
    hd = hdd = 0.0;
    return;
  }
  h = x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
  hd = x * x * (30.0 + x * (-60.0 + 30.0 * x));
  hdd = x * (60.0 + x * (-180.0 + 120.0 * x));
}

/// The sole rolled by θ (heel up) about the toe joint axis c (sole frame) of a flat sole with
/// rotation R: position offset R (I − R_y(θ)) c, its θ-derivatives, and R_y(θ).
struct Roll {
  Vec3 offset, d1, d2;
  Mat3 Ry;
};
Roll rollOverToe(const Mat3& R, const Vec3& c, double th) {
  const double s = std::sin(th), co = std::cos(th);
  Roll r;
  r.Ry << co, 0, s, 0, 1, 0, -s, 0, co;
  Mat3 dR, ddR;
  dR << -s, 0, co, 0, 0, 0, -co, 0, -s;
  ddR << -co, 0, -s, 0, 0, 0, s, 0, -co;
  r.offset = R * (c - r.Ry * c);
  r.d1 = -(R * (dR * c));
  r.d2 = -(R * (ddR * c));
  return r;
}
}  // namespace

void WalkingPattern::footAt(double t, Foot f, FootState& out) const {
  t = std::clamp(t, 0.0, duration_);
  out.velocity.setZero();
  out.angular_velocity.setZero();
  out.acceleration.setZero();
  out.toe = 0.0;
  out.toe_rate = 0.0;
  out.in_contact = true;
  // Which step interval?
  std::size_t k = timing_.size();
  for (std::size_t lo = 0, hi = timing_.size(); lo < hi;) {
    const std::size_t m = (lo + hi) / 2;
    if (timing_[m].t_end <= t) lo = m + 1;
    else {
      hi = m;
      k = m;
    }
  }
  const Vec3 toe_axis(config_.foot.toe_joint, 0.0, config_.foot.toe_joint_height);
  if (k >= timing_.size() || t < timing_[k].t_liftoff || timing_[k].swing != f) {
    const Stance& s = stance_before_[std::min(k, stance_before_.size() - 1)];
    const Foothold& fh = s.of(f);
    out.position = fh.position;
    out.yaw = fh.yaw;
    out.rotation = tilt(fh.normal.normalized()) * rotZ(fh.yaw);
    if (k < timing_.size() && timing_[k].swing == f && steps_[k].toe_angle != 0.0) {
      // Toe rotation at the end of double support: the heel lifts, the toe segment stays flat.
      const StepTiming& tm = timing_[k];
      const double th0 = tm.t_begin + config_.timing.toe_off_start * (tm.t_liftoff - tm.t_begin);
      const double T = std::max(tm.t_liftoff - th0, 1e-6);
      double h, hd, hdd;
      quinticBlend((t - th0) / T, h, hd, hdd);
      const double a = steps_[k].toe_angle;
      const double th = a * h, thd = a * hd / T, thdd = a * hdd / (T * T);
      if (th != 0.0 || thd != 0.0) {
        const Roll r = rollOverToe(out.rotation, toe_axis, th);
        out.position += r.offset;
        out.velocity = r.d1 * thd;
        out.acceleration = r.d2 * thd * thd + r.d1 * thdd;
        out.angular_velocity = out.rotation.col(1) * thd;
        out.rotation = out.rotation * r.Ry;
        out.toe = -th;
        out.toe_rate = -thd;
        out.in_contact = true;  // on the toe segment
      }
    }
    return;
  }
  const StepTiming& tm = timing_[k];
  const SwingSpline& sp = swing_[k];
  const double T = tm.t_end - tm.t_liftoff;
  double sg, sgd, sgdd;
  quinticScaling((t - tm.t_liftoff) / T, T, sg, sgd, sgdd);
  double y[3], dy[3], ddy[3];
  for (int c = 0; c < 3; ++c) splineEval(sp.s, sp.v[c], sp.m[c], sg, y[c], dy[c], ddy[c]);
  const Vec2 d = sp.to - sp.from;
  const Vec2 xy = sp.from + y[0] * d + y[1] * sp.lateral_dir;
  const Vec2 dxy = dy[0] * d + dy[1] * sp.lateral_dir;
  const Vec2 ddxy = ddy[0] * d + ddy[1] * sp.lateral_dir;
  out.position << xy, y[2];
  out.velocity << dxy * sgd, dy[2] * sgd;
  out.acceleration << ddxy * sgd * sgd + dxy * sgdd, ddy[2] * sgd * sgd + dy[2] * sgdd;
  const double dyaw = sp.yaw_to - sp.yaw_from;
  out.yaw = sp.yaw_from + sg * dyaw;
  const Vec3 nrm = ((1 - sg) * sp.n_from + sg * sp.n_to).normalized();
  out.rotation = tilt(nrm) * rotZ(out.yaw);
  out.angular_velocity = Vec3(0, 0, dyaw * sgd);
  out.in_contact = false;
  const double a = steps_[k].toe_angle;
  if (a != 0.0) {
    // Pitch back from the toe rotation of lift-off to flat over the first toe_off_return of σ.
    const double sb = config_.timing.toe_off_return;
    double h, hd, hdd;
    quinticBlend(sg / sb, h, hd, hdd);
    const double th = a * (1.0 - h);
    const double thd = -a * hd * sgd / sb;
    const double thdd = -a * (hdd * sgd * sgd / (sb * sb) + hd * sgdd / sb);
    if (th != 0.0 || thd != 0.0) {
      const Roll r = rollOverToe(out.rotation, toe_axis, th);
      const Vec3 wz = out.angular_velocity;
      const Vec3 vo = r.d1 * thd;
      out.position += r.offset;
      out.velocity += vo + wz.cross(r.offset);
      out.acceleration += r.d2 * thd * thd + r.d1 * thdd + 2.0 * wz.cross(vo) + wz.cross(wz.cross(r.offset));
      out.angular_velocity += out.rotation.col(1) * thd;
      out.rotation = out.rotation * r.Ry;
      out.toe = -th;
      out.toe_rate = -thd;
    }
  }
}

void WalkingPattern::comAt(double t, Vec3& c, Vec3& v, Vec3& a) const {
  t = std::clamp(t, 0.0, duration_);
  // Vertical: the quintic segment containing t (segments are sorted by start).
  std::size_t s = 0;
  while (s + 1 < z_segments_.size() && z_segments_[s + 1].t0 <= t) ++s;
  const Quintic& q = z_segments_[s];
  const double tau = std::clamp((t - q.t0) / q.T, 0.0, 1.0);
  const double* k = q.c;
  const double z = k[0] + tau * tau * tau * (k[3] + tau * (k[4] + tau * k[5]));
  const double zd = (tau * tau * (3 * k[3] + tau * (4 * k[4] + tau * 5 * k[5]))) / q.T;
  const double zdd = (tau * (6 * k[3] + tau * (12 * k[4] + tau * 20 * k[5]))) / (q.T * q.T);
  c.z() = z;
  v.z() = (tau > 0.0 && tau < 1.0) ? zd : 0.0;
  a.z() = (tau > 0.0 && tau < 1.0) ? zdd : 0.0;
  // Horizontal: exact constant-jerk integration from the model node.
  if (cx_.empty()) {
    c.head<2>().setZero();
    v.head<2>().setZero();
    a.head<2>().setZero();
    return;
  }
  const std::size_t i = std::min(static_cast<std::size_t>(std::floor(t / model_dt_)), cx_.size() - 1);
  const double h = std::max(0.0, t - static_cast<double>(i) * model_dt_);
  auto integ = [h](const Vec3& x, double j, double& p, double& pv, double& pa) {
    p = x[0] + x[1] * h + x[2] * h * h / 2 + j * h * h * h / 6;
    pv = x[1] + x[2] * h + j * h * h / 2;
    pa = x[2] + j * h;
  };
  integ(cx_[i], jx_[i], c.x(), v.x(), a.x());
  integ(cy_[i], jy_[i], c.y(), v.y(), a.y());
}

double WalkingPattern::supportHeight(double t, Foot f) const noexcept {
  if (stance_before_.empty()) return start_.of(f).position.z();
  std::size_t k = 0;  // the step interval containing t (as footAt)
  while (k < timing_.size() && timing_[k].t_end <= t) ++k;
  if (k < timing_.size() && timing_[k].swing == f && t >= timing_[k].t_liftoff)
    return stance_before_[std::min(k + 1, stance_before_.size() - 1)].of(f).position.z();
  return stance_before_[std::min(k, stance_before_.size() - 1)].of(f).position.z();
}

void WalkingPattern::evaluate(double t, PatternSample& out) const {
  t = std::clamp(t, 0.0, duration_);
  out.t = t;
  footAt(t, Foot::Left, out.left);
  footAt(t, Foot::Right, out.right);
  comAt(t, out.com, out.com_velocity, out.com_acceleration);
  out.torso_yaw = 0.5 * (out.left.yaw + out.right.yaw);
  out.torso_yaw_rate = 0.5 * (out.left.angular_velocity.z() + out.right.angular_velocity.z());
  out.cop_ref = copRef(t, out.ground_z, out.step, out.phase);
  // Three-mass model ZMP.
  const auto& pc = config_.pattern;
  const double M = total_mass_, ml = leg_mass_, mt = M - 2 * ml, g = pc.gravity;
  const Vec3 lh(0, 0, pc.leg_mass_height);
  const Vec3 pl = out.left.position + lh, pr = out.right.position + lh;
  const Vec3 pt = (M * out.com - ml * (pl + pr)) / mt;
  const Vec3 at = (M * out.com_acceleration - ml * (out.left.acceleration + out.right.acceleration)) / mt;
  double nx = 0, ny = 0, den = 0;
  auto add = [&](double m, const Vec3& p, const Vec3& a) {
    const double fz = m * (a.z() + g);
    nx += fz * p.x() - m * a.x() * (p.z() - out.ground_z);
    ny += fz * p.y() - m * a.y() * (p.z() - out.ground_z);
    den += fz;
  };
  add(mt, pt, at);
  add(ml, pl, out.left.acceleration);
  add(ml, pr, out.right.acceleration);
  out.zmp_model = Vec2(nx / den, ny / den);
}

const PatternSample& WalkingPattern::sampleAt(double t) const {
  static const PatternSample empty;
  if (samples_.empty()) return empty;
  const double i = std::floor(std::clamp(t, 0.0, duration_) / control_dt_ + 1e-9);
  return samples_[std::min(static_cast<std::size_t>(i), samples_.size() - 1)];
}

void WalkingPattern::taskReference(const PatternSample& s, const model::TaskSpace& tasks, const PatternTaskMap& map,
                                   model::TaskValue& w, Eigen::Ref<Eigen::VectorXd> wdot) {
  auto foot = [&](int ti, const FootState& f) {
    if (ti < 0) return;
    auto& p = w[static_cast<std::size_t>(ti)];
    p.position = f.position;
    p.rotation = f.rotation;
    const auto r = tasks.range(ti);
    const auto kind = tasks.spec(ti).kind;
    if (kind == model::TaskSpec::Kind::FramePose) {
      wdot.segment<3>(r.start) = f.velocity;
      wdot.segment<3>(r.start + 3) = f.angular_velocity;
    } else if (kind == model::TaskSpec::Kind::FramePosition) {
      const auto& ax = tasks.axes(ti);
      for (std::size_t j = 0; j < ax.size(); ++j) wdot[r.start + static_cast<int>(j)] = f.velocity[ax[j]];
    } else if (kind == model::TaskSpec::Kind::FrameOrientation) {
      wdot.segment<3>(r.start) = f.angular_velocity;
    }
  };
  foot(map.left_foot, s.left);
  foot(map.right_foot, s.right);
  auto toe = [&](int ti, const FootState& f) {
    if (ti < 0) return;
    w[static_cast<std::size_t>(ti)].coordinate = f.toe;
    wdot[tasks.range(ti).start] = f.toe_rate;
  };
  toe(map.left_toe, s.left);
  toe(map.right_toe, s.right);
  if (map.com >= 0) {
    w[static_cast<std::size_t>(map.com)].position = s.com;
    const auto r = tasks.range(map.com);
    const auto& ax = tasks.axes(map.com);
    for (std::size_t j = 0; j < ax.size(); ++j) wdot[r.start + static_cast<int>(j)] = s.com_velocity[ax[j]];
  }
  if (map.torso >= 0) {
    auto& p = w[static_cast<std::size_t>(map.torso)];
    p.rotation = rotZ(s.torso_yaw);
    const auto r = tasks.range(map.torso);
    const auto kind = tasks.spec(map.torso).kind;
    const Vec3 om(0, 0, s.torso_yaw_rate);
    if (kind == model::TaskSpec::Kind::FrameOrientation) wdot.segment<3>(r.start) = om;
    else if (kind == model::TaskSpec::Kind::FramePose) {
      wdot.segment<3>(r.start).setZero();
      wdot.segment<3>(r.start + 3) = om;
    }
  }
}

void WalkingPattern::taskReference(double t, const model::TaskSpace& tasks, const PatternTaskMap& map,
                                   model::TaskValue& w, Eigen::Ref<Eigen::VectorXd> wdot) const {
  PatternSample s;
  evaluate(t, s);
  taskReference(s, tasks, map, w, wdot);
}

void WalkingPattern::setFeedForward(control::InputTrajectory u, double t_end) {
  if (u.empty()) {
    clearFeedForward();
    return;
  }
  if (!(t_end >= u.startTime())) throw std::invalid_argument("walking pattern: feed-forward window ends before it starts");
  feed_forward_ = std::move(u);
  feed_forward_end_ = t_end;
}

bool WalkingPattern::feedForwardAt(double t, Eigen::Ref<Eigen::VectorXd> out) const noexcept {
  if (feed_forward_.empty() || out.size() != feed_forward_.nq()) return false;
  if (t < feed_forward_.startTime() - 1e-9 || t > feed_forward_end_ + 1e-9) return false;
  return feed_forward_.evaluate(t, out);
}

std::vector<Vec2> WalkingPattern::supportPolygon(const PatternSample& s) const {
  auto sole = [&](const FootState& f, Foot which) {
    Foothold fh;
    fh.foot = which;
    fh.position = f.position;
    fh.yaw = f.yaw;
    if (f.toe >= -1e-6) return solePolygon(config_.foot, fh);
    // Heel lifted: only the toe segment (in front of the toe joint) carries load.
    FootGeometry toe = config_.foot;
    const Vec3 axis = f.position + f.rotation * Vec3(config_.foot.toe_joint, 0.0, config_.foot.toe_joint_height);
    fh.position = axis;
    toe.heel_length = 0.0;
    toe.toe_length = config_.foot.toe_length - config_.foot.toe_joint;
    return solePolygon(toe, fh);
  };
  if (s.phase == ContactPhase::LeftSupport) return sole(s.left, Foot::Left);
  if (s.phase == ContactPhase::RightSupport) return sole(s.right, Foot::Right);
  std::vector<Vec2> pts = sole(s.left, Foot::Left);
  const auto r = sole(s.right, Foot::Right);
  pts.insert(pts.end(), r.begin(), r.end());
  return model::convexHull2D(std::move(pts));
}

PatternRequest continuationFrom(const WalkingPattern& pattern, double t, const Stance& stance,
                                std::vector<StepParameters> steps) {
  PatternSample s;
  pattern.evaluate(t, s);
  PatternRequest r;
  r.start = stance;
  r.steps = std::move(steps);
  r.continuation = true;
  r.initial_com = s.com;
  r.initial_com_velocity = s.com_velocity;
  r.initial_com_acceleration = s.com_acceleration;
  return r;
}

}  // namespace overstep::planning
