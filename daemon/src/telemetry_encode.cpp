// JSON encoding of the dashboard's channels. See telemetry_encode.hpp.
#include "overstep/daemon/telemetry_encode.hpp"

#include <cmath>
#include <numbers>

#include "overstep/daemon/stage.hpp"
#include "overstep/daemon/telemetry.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/planning/walking_pattern.hpp"

namespace overstep::daemon::telemetry {

namespace {

// JSON Schemas of the channels. Foxglove's own schemas are identified by their name (the
// visualisation is chosen from it); the schema text describes the top-level fields we send.
std::string objectSchema(const std::string& title, const std::string& description,
                         const std::vector<std::pair<std::string, std::string>>& fields) {
  json props = json::object();
  json req = json::array();
  for (const auto& [name, type] : fields) {
    props[name] = json{{"type", type}};
    req.push_back(name);
  }
  return json{{"$schema", "https://json-schema.org/draft/2020-12/schema"},
              {"title", title},
              {"description", description},
              {"type", "object"},
              {"properties", props},
              {"required", req}}
      .dump();
}

std::string sceneUpdateSchema() {
  return objectSchema("foxglove.SceneUpdate", "An update to the entities displayed in a 3D scene",
                      {{"deletions", "array"}, {"entities", "array"}});
}

// Positions to 10 µm, rotations to 1e-6: the JSON stays short (the robot's 70 primitives at 30 Hz
// per client) without a visible difference.
double r5(double v) { return std::round(v * 1e5) / 1e5; }
double r6(double v) { return std::round(v * 1e6) / 1e6; }
json vec3(const Eigen::Vector3d& v) { return json{{"x", r5(v.x())}, {"y", r5(v.y())}, {"z", r5(v.z())}}; }
json quat(const Eigen::Quaterniond& q) {
  return json{{"x", r6(q.x())}, {"y", r6(q.y())}, {"z", r6(q.z())}, {"w", r6(q.w())}};
}
json pose(const Eigen::Vector3d& p, const Eigen::Quaterniond& q = Eigen::Quaterniond::Identity()) {
  return json{{"position", vec3(p)}, {"orientation", quat(q)}};
}
double r3(double v) { return std::round(v * 1e3) / 1e3; }
json rgba(double r, double g, double b, double a) { return json{{"r", r3(r)}, {"g", r3(g)}, {"b", r3(b)}, {"a", r3(a)}}; }
json finiteOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// Rotation taking +z to the unit vector d.
Eigen::Quaterniond zTo(const Eigen::Vector3d& d) {
  return Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), d);
}

void sphere(json& e, const Eigen::Vector3d& c, double r, const json& color) {
  e["spheres"].push_back({{"pose", pose(c)}, {"size", vec3(Eigen::Vector3d::Constant(2 * r))}, {"color", color}});
}

void capsuleBody(json& e, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, const json& color) {
  const Eigen::Vector3d d = b - a;
  const double len = d.norm();
  if (len < 1e-9) return;
  e["cylinders"].push_back({{"pose", pose(0.5 * (a + b), zTo(d / len))},
                            {"size", vec3(Eigen::Vector3d(2 * r, 2 * r, len))},
                            {"bottom_scale", 1.0},
                            {"top_scale", 1.0},
                            {"color", color}});
}

void triangleFace(json& tri, const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  for (const auto* p : {&a, &b, &c}) tri["points"].push_back(vec3(*p));
}

}  // namespace

const std::vector<ChannelInfo>& channelList() {
  static const std::vector<ChannelInfo> list = [] {
    const std::string scene = sceneUpdateSchema();
    std::vector<ChannelInfo> l;
    l.push_back({"/robot/collision_model", "foxglove.SceneUpdate", scene});
    l.push_back({"/tf", "foxglove.FrameTransform",
                 objectSchema("foxglove.FrameTransform", "A transform between two reference frames in 3D space",
                              {{"timestamp", "object"}, {"parent_frame_id", "string"}, {"child_frame_id", "string"},
                               {"translation", "object"}, {"rotation", "object"}})});
    l.push_back({"/robot/balance", "foxglove.SceneUpdate", scene});
    l.push_back({"/scene/obstacles", "foxglove.SceneUpdate", scene});
    l.push_back({"/scene/step_surfaces", "foxglove.SceneUpdate", scene});
    l.push_back({"/plan/footsteps", "foxglove.SceneUpdate", scene});
    l.push_back({"/overstep/costs", "overstep.Costs",
                 objectSchema("overstep.Costs",
                              "Feedback controller cost L_y = sum c_i L_i, each weighted term, distances (m) and "
                              "the joint-limit margin (rad); null: none within the activation distance",
                              {{"timestamp", "object"}, {"L_y", "number"}, {"terms", "object"},
                               {"min_self_distance", "number"}, {"min_obstacle_distance", "number"},
                               {"joint_limit_margin", "number"}, {"task_error", "number"}})});
    l.push_back({"/overstep/timing", "overstep.Timing",
                 objectSchema("overstep.Timing",
                              "Control loop timing over the window since the previous message (seconds) and the "
                              "last leg's footstep planning time against its budget",
                              {{"timestamp", "object"}, {"window", "number"}, {"cycle_time", "object"},
                               {"period_jitter", "object"}, {"wake_latency", "object"}, {"cycles", "integer"},
                               {"missed_cycles", "integer"}, {"missed_cycles_total", "integer"},
                               {"overruns", "integer"}, {"planning_time", "number"}, {"planning_budget", "number"}})});
    l.push_back({"/overstep/status", "overstep.Status",
                 objectSchema("overstep.Status",
                              "Lifecycle and stage states, e-stop, walking, current leg and step, latest warnings",
                              {{"timestamp", "object"}, {"daemon", "string"}, {"stages", "array"},
                               {"estop", "boolean"}, {"walking", "object"}, {"warnings", "array"}})});
    l.push_back({"/overstep/steps", "overstep.StepCost",
                 objectSchema("overstep.StepCost",
                              "One executed step: its integrated cost (the 1 kHz loop, from the previous "
                              "touch-down to its own) with each term, the kinematic evaluation's predicted cost "
                              "with the planner's parameters and with those run (after re-initialisation), the "
                              "evaluation time against the step's budget and the leg's planning time",
                              {{"timestamp", "object"}, {"leg", "integer"}, {"step", "integer"},
                               {"kind", "string"}, {"foot", "string"}, {"duration", "number"},
                               {"cost", "number"}, {"cost_peak", "number"}, {"terms", "object"},
                               {"predicted_planned", "number"}, {"predicted_run", "number"},
                               {"evaluation_time", "number"}, {"evaluation_budget", "number"},
                               {"planning_time", "number"}, {"planning_budget", "number"}})});
    l.push_back({"/perception/obstacles", "foxglove.SceneUpdate", scene});
    l.push_back({"/perception/step_surfaces", "foxglove.SceneUpdate", scene});
    l.push_back({"/perception/camera", "foxglove.SceneUpdate", scene});
    l.push_back({"/perception/depth", "foxglove.PointCloud",
                 objectSchema("foxglove.PointCloud", "A collection of N-dimensional points",
                              {{"timestamp", "object"}, {"frame_id", "string"}, {"pose", "object"},
                               {"point_stride", "integer"}, {"fields", "array"}, {"data", "string"}})});
    return l;
  }();
  return list;
}

json timestamp(std::uint64_t ns) {
  return json{{"sec", static_cast<std::uint32_t>(ns / 1000000000ull)},
              {"nsec", static_cast<std::uint32_t>(ns % 1000000000ull)}};
}

json colorOf(std::uint64_t id, double alpha) {
  // Golden-ratio hues, fixed saturation and value.
  const double h = std::fmod(0.13 + 0.618033988749895 * static_cast<double>(id), 1.0) * 6.0;
  const double s = 0.65, v = 0.9, c = v * s, x = c * (1 - std::abs(std::fmod(h, 2.0) - 1)), m = v - c;
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(h)) {
    case 0: r = c, g = x; break;
    case 1: r = x, g = c; break;
    case 2: g = c, b = x; break;
    case 3: g = x, b = c; break;
    case 4: r = x, b = c; break;
    default: r = c, b = x; break;
  }
  return rgba(r + m, g + m, b + m, alpha);
}

json entity(const std::string& id, std::uint64_t ns, const std::string& frame) {
  return json{{"timestamp", timestamp(ns)}, {"frame_id", frame},   {"id", id},
              {"lifetime", {{"sec", 0}, {"nsec", 0}}},          {"frame_locked", false},
              {"metadata", json::array()}, {"arrows", json::array()}, {"cubes", json::array()},
              {"spheres", json::array()},  {"cylinders", json::array()}, {"lines", json::array()},
              {"triangles", json::array()}, {"texts", json::array()},   {"models", json::array()}};
}

void appendSsv(json& e, const model::Ssv& s, const json& color) {
  const double r = s.radius;
  switch (s.type) {
    case model::SsvType::Point:
      sphere(e, s.p[0], r, color);
      break;
    case model::SsvType::Line:
      sphere(e, s.p[0], r, color);
      sphere(e, s.p[1], r, color);
      capsuleBody(e, s.p[0], s.p[1], r, color);
      break;
    case model::SsvType::Triangle: {
      for (int i = 0; i < 3; ++i) {
        sphere(e, s.p[static_cast<std::size_t>(i)], r, color);
        capsuleBody(e, s.p[static_cast<std::size_t>(i)], s.p[static_cast<std::size_t>((i + 1) % 3)], r, color);
      }
      Eigen::Vector3d n = (s.p[1] - s.p[0]).cross(s.p[2] - s.p[0]);
      if (n.norm() < 1e-12) break;
      n = n.normalized() * r;
      json tri{{"pose", pose(Eigen::Vector3d::Zero())}, {"points", json::array()}, {"color", color},
               {"colors", json::array()}, {"indices", json::array()}};
      // Both faces, each in both windings (back faces may be culled).
      for (double sgn : {1.0, -1.0}) {
        const Eigen::Vector3d o = sgn * n;
        triangleFace(tri, s.p[0] + o, s.p[1] + o, s.p[2] + o);
        triangleFace(tri, s.p[0] + o, s.p[2] + o, s.p[1] + o);
      }
      e["triangles"].push_back(std::move(tri));
      break;
    }
  }
}

// ---- robot ---------------------------------------------------------------------------------------

RobotView::RobotView() = default;
RobotView::~RobotView() = default;

void RobotView::pose(const model::Model& model, const Eigen::VectorXd& q) {
  if (model_ != &model) {
    model_ = &model;
    data_ = std::make_unique<model::Data>(model);
    cmodel_ = std::make_unique<model::CollisionModel>(model::CollisionModel::load(model));
    cdata_ = std::make_unique<model::CollisionData>(*cmodel_, 1);
  }
  model::forwardKinematics(model, *data_, q);
  model::updateCollisionGeometry(*cmodel_, model, *data_, *cdata_);
}

json RobotView::sceneUpdate(std::uint64_t ns) const {
  json e = entity("robot", ns);
  const json color = rgba(0.85, 0.55, 0.2, 0.8);
  for (int i = 0; i < cmodel_->nparts(); ++i) appendSsv(e, cdata_->world[static_cast<std::size_t>(i)], color);
  e["metadata"].push_back({{"key", "parts"}, {"value", std::to_string(cmodel_->nparts())}});
  return json{{"deletions", json::array()}, {"entities", json::array({std::move(e)})}};
}

json RobotView::baseTransform(std::uint64_t ns) const {
  // The robot's root link: after the six virtual links of a floating base, else link 0.
  const auto& base = data_->link_pose[static_cast<std::size_t>(model_->nBaseJoints())];
  const Eigen::Quaterniond q(base.R);
  return json{{"timestamp", timestamp(ns)}, {"parent_frame_id", "world"}, {"child_frame_id", "base"},
              {"translation", vec3(base.p)}, {"rotation", quat(q.normalized())}};
}

// ---- costs and timing ----------------------------------------------------------------------------

json costs(std::uint64_t ns, double L_y, const std::vector<std::string>& names, const std::vector<double>& values,
           double min_self, double min_obstacle, double joint_margin, double task_error) {
  json terms = json::object();
  for (std::size_t i = 0; i < values.size() && i < names.size(); ++i) terms[names[i]] = finiteOrNull(values[i]);
  return json{{"timestamp", timestamp(ns)},
              {"L_y", finiteOrNull(L_y)},
              {"terms", std::move(terms)},
              {"min_self_distance", finiteOrNull(min_self)},
              {"min_obstacle_distance", finiteOrNull(min_obstacle)},
              {"joint_limit_margin", finiteOrNull(joint_margin)},
              {"task_error", finiteOrNull(task_error)}};
}

json costs(std::uint64_t ns, const control::ControlStageStats& s, const std::vector<std::string>& names) {
  std::vector<double> v(s.terms.begin(), s.terms.begin() + std::clamp(s.term_count, 0, control::kMaxReportedTerms));
  return costs(ns, s.L_y, names, v, s.min_self_distance, s.min_obstacle_distance, s.joint_margin, s.task_error);
}

json TimingView::window(Window& w, const control::LatencyHistogram& h) {
  constexpr int n = control::LatencyHistogram::kBuckets;
  if (w.last.empty()) w.last.assign(n, 0);
  const std::uint64_t count = h.count();
  const std::int64_t sum = h.sum();
  std::vector<std::uint64_t> now(n);
  for (int i = 0; i < n; ++i) now[static_cast<std::size_t>(i)] = h.bucketCount(i);
  std::uint64_t total = 0;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    total += now[k] >= w.last[k] ? now[k] - w.last[k] : 0;
  }
  auto quant = [&](double q) -> double {
    if (total == 0) return 0.0;
    const auto target = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total)));
    std::uint64_t acc = 0;
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      acc += now[k] >= w.last[k] ? now[k] - w.last[k] : 0;
      if (acc >= std::max<std::uint64_t>(target, 1)) {
        return static_cast<double>(control::LatencyHistogram::lowerBound(i + 1 < n ? i + 1 : i)) * 1e-9;
      }
    }
    return 0.0;
  };
  const std::uint64_t dc = count >= w.last_count ? count - w.last_count : 0;
  json out{{"count", total},
           {"mean", dc ? static_cast<double>(sum - w.last_sum) * 1e-9 / static_cast<double>(dc) : 0.0},
           {"p50", quant(0.5)},
           {"p99", quant(0.99)},
           {"max", quant(1.0)}};
  w.last = std::move(now);
  w.last_count = count;
  w.last_sum = sum;
  return out;
}

json TimingView::sample(std::uint64_t ns, const control::ControlStageStats& s, const control::LoopStats& ls,
                        double planning_time, double planning_budget) {
  json j{{"timestamp", timestamp(ns)},
         {"cycle_time", window(cycle_, ls.cycle_time_ns)},
         {"period_jitter", window(jitter_, ls.period_jitter_ns)},
         {"wake_latency", window(latency_, ls.wake_latency_ns)},
         {"cycles", first_ ? 0 : s.cycles - cycles_},
         {"missed_cycles", first_ ? 0 : s.missed_cycles - missed_},
         {"missed_cycles_total", s.missed_cycles},
         {"overruns", first_ ? 0 : s.overruns - overruns_},
         {"planning_time", planning_time},
         {"planning_budget", planning_budget}};
  cycles_ = s.cycles;
  missed_ = s.missed_cycles;
  overruns_ = s.overruns;
  first_ = false;
  return j;
}

// ---- walking pattern -----------------------------------------------------------------------------

namespace {
double clampTime(const planning::WalkingPattern& p, double t) { return std::clamp(t, 0.0, p.duration()); }

json solePolygon(const Eigen::Vector3d& c, double yaw, const planning::WalkingConfig& wc) {
  const auto& f = wc.foot;
  const Eigen::Matrix2d R = Eigen::Rotation2Dd(yaw).toRotationMatrix();
  json pts = json::array();
  const double xs[4] = {f.toe_length, -f.heel_length, -f.heel_length, f.toe_length};
  const double ys[4] = {f.width / 2, f.width / 2, -f.width / 2, -f.width / 2};
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d xy = c.head<2>() + R * Eigen::Vector2d(xs[i], ys[i]);
    pts.push_back(vec3(Eigen::Vector3d(xy.x(), xy.y(), c.z() + 0.003)));
  }
  return pts;
}

json lineLoop(json points, const json& color, double thickness) {
  return json{{"type", 1}, {"pose", pose(Eigen::Vector3d::Zero())}, {"thickness", thickness},
              {"scale_invariant", false}, {"points", std::move(points)}, {"color", color},
              {"colors", json::array()}, {"indices", json::array()}};
}
}  // namespace

json balance(std::uint64_t ns, const planning::WalkingPattern& p, double t) {
  planning::PatternSample s;
  p.evaluate(clampTime(p, t), s);
  json e = entity("balance", ns);
  sphere(e, s.com, 0.03, rgba(0.95, 0.2, 0.2, 1.0));
  sphere(e, Eigen::Vector3d(s.com.x(), s.com.y(), s.ground_z + 0.005), 0.015, rgba(0.95, 0.2, 0.2, 0.6));
  sphere(e, Eigen::Vector3d(s.zmp_model.x(), s.zmp_model.y(), s.ground_z + 0.005), 0.018, rgba(0.1, 0.5, 1.0, 1.0));
  sphere(e, Eigen::Vector3d(s.cop_ref.x(), s.cop_ref.y(), s.ground_z + 0.005), 0.012, rgba(0.2, 0.9, 0.3, 1.0));
  json poly = json::array();
  for (const auto& v : p.supportPolygon(s)) poly.push_back(vec3(Eigen::Vector3d(v.x(), v.y(), s.ground_z + 0.004)));
  if (!poly.empty()) e["lines"].push_back(lineLoop(std::move(poly), rgba(1.0, 0.85, 0.1, 1.0), 0.008));
  e["metadata"] = json::array({{{"key", "phase"}, {"value", planning::toString(s.phase)}},
                               {{"key", "step"}, {"value", std::to_string(s.step)}}});
  return json{{"deletions", json::array()}, {"entities", json::array({std::move(e)})}};
}

json footsteps(std::uint64_t ns, const planning::WalkingPattern& p, double t, const planning::WalkingConfig& wc,
               long leg) {
  planning::PatternSample s;
  p.evaluate(clampTime(p, t), s);
  const int current = s.step;
  json e = entity("footsteps", ns);
  auto add = [&](const planning::Foothold& f, const json& color, const std::string& label) {
    e["lines"].push_back(lineLoop(solePolygon(f.position, f.yaw, wc), color, 0.012));
    e["texts"].push_back({{"pose", pose(f.position + Eigen::Vector3d(0, 0, 0.02))}, {"billboard", true},
                          {"font_size", 12.0}, {"scale_invariant", true}, {"color", color}, {"text", label}});
  };
  add(p.start().left, rgba(0.6, 0.6, 0.6, 1.0), "start L");
  add(p.start().right, rgba(0.6, 0.6, 0.6, 1.0), "start R");
  const auto& steps = p.steps();
  json kinds = json::array();
  for (std::size_t k = 0; k < steps.size(); ++k) {
    const int i = static_cast<int>(k);
    const json color = i < current ? rgba(0.55, 0.55, 0.55, 1.0)                // done
                       : i == current ? rgba(1.0, 0.6, 0.0, 1.0)               // current
                       : (steps[k].target.foot == planning::Foot::Left ? rgba(0.2, 0.6, 1.0, 1.0)
                                                                        : rgba(0.2, 0.85, 0.4, 1.0));
    add(steps[k].target, color, std::to_string(k) + " " + planning::toString(steps[k].kind));
    kinds.push_back(planning::toString(steps[k].kind));
  }
  e["metadata"] = json::array({{{"key", "leg"}, {"value", std::to_string(leg)}},
                               {{"key", "current_step"}, {"value", std::to_string(current)}},
                               {{"key", "steps"}, {"value", std::to_string(steps.size())}}});
  return json{{"deletions", json::array()}, {"entities", json::array({std::move(e)})}};
}

// ---- scene ---------------------------------------------------------------------------------------

namespace {
json replaceAll(std::uint64_t ns, json ents) {
  return json{{"deletions", json::array({{{"timestamp", timestamp(ns)}, {"type", 1}, {"id", ""}}})},
              {"entities", std::move(ents)}};
}

std::string base64(const unsigned char* p, std::size_t n) {
  static constexpr char k[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (std::size_t i = 0; i < n; i += 3) {
    const std::uint32_t v = (std::uint32_t{p[i]} << 16) | (i + 1 < n ? std::uint32_t{p[i + 1]} << 8 : 0u) |
                            (i + 2 < n ? std::uint32_t{p[i + 2]} : 0u);
    out.push_back(k[(v >> 18) & 63]);
    out.push_back(k[(v >> 12) & 63]);
    out.push_back(i + 1 < n ? k[(v >> 6) & 63] : '=');
    out.push_back(i + 2 < n ? k[v & 63] : '=');
  }
  return out;
}
}  // namespace

json obstacles(std::uint64_t ns, const std::vector<model::Obstacle>& list, const std::vector<model::ObstacleInfo>* info) {
  json ents = json::array();
  for (std::size_t k = 0; k < list.size(); ++k) {
    const auto& o = list[k];
    json e = entity("obstacle/" + std::to_string(o.id), ns);
    const json color = colorOf(o.id);
    for (const auto& part : o.parts) appendSsv(e, part, color);
    e["metadata"].push_back({{"key", "id"}, {"value", std::to_string(o.id)}});
    if (info && k < info->size()) {
      const auto& i = (*info)[k];
      e["metadata"].push_back({{"key", "hits"}, {"value", std::to_string(i.hits)}});
      e["metadata"].push_back({{"key", "seen_now"}, {"value", i.seen_now ? "true" : "false"}});
    }
    ents.push_back(std::move(e));
  }
  return replaceAll(ns, std::move(ents));
}

json obstacles(std::uint64_t ns, const sim::Scene& scene) { return obstacles(ns, scene.obstacles(), nullptr); }

json surfaces(std::uint64_t ns, const std::vector<model::StepSurface>& list) {
  json ents = json::array();
  for (const auto& s : list) {
    if (s.polygon.size() < 3) continue;
    json e = entity("surface/" + std::to_string(s.id), ns);
    json tri{{"pose", pose(Eigen::Vector3d::Zero())}, {"points", json::array()}, {"color", rgba(0.3, 0.75, 0.45, 0.35)},
             {"colors", json::array()}, {"indices", json::array()}};
    const Eigen::Vector3d lift = s.normal * 0.002;
    for (std::size_t i = 1; i + 1 < s.polygon.size(); ++i) {
      triangleFace(tri, s.polygon[0] + lift, s.polygon[i] + lift, s.polygon[i + 1] + lift);
    }
    e["triangles"].push_back(std::move(tri));
    json outline = json::array();
    for (const auto& v : s.polygon) outline.push_back(vec3(v + lift));
    e["lines"].push_back(lineLoop(std::move(outline), rgba(0.2, 0.6, 0.35, 1.0), 0.006));
    e["metadata"].push_back({{"key", "id"}, {"value", std::to_string(s.id)}});
    ents.push_back(std::move(e));
  }
  return replaceAll(ns, std::move(ents));
}

json surfaces(std::uint64_t ns, const sim::Scene& scene) { return surfaces(ns, scene.stepSurfaces()); }

// ---- perception ----------------------------------------------------------------------------------

json cameraFrustum(std::uint64_t ns, const model::CameraIntrinsics& in, const Eigen::Isometry3d& world_T_camera,
                   double range) {
  json e = entity("camera", ns);
  const Eigen::Vector3d apex = world_T_camera.translation();
  Eigen::Vector3d c[4];
  const double us[4] = {0.0, static_cast<double>(in.width), static_cast<double>(in.width), 0.0};
  const double vs[4] = {0.0, 0.0, static_cast<double>(in.height), static_cast<double>(in.height)};
  for (int i = 0; i < 4; ++i) {
    // Optical frame: z forward, x right, y down.
    const Eigen::Vector3d ray((us[i] - in.cx) / in.fx, (vs[i] - in.cy) / in.fy, 1.0);
    c[i] = world_T_camera * (ray * range);
  }
  json pts = json::array();
  for (int i = 0; i < 4; ++i) {
    pts.push_back(vec3(apex));
    pts.push_back(vec3(c[i]));
    pts.push_back(vec3(c[i]));
    pts.push_back(vec3(c[(i + 1) % 4]));
  }
  json lines = lineLoop(std::move(pts), rgba(0.95, 0.95, 0.3, 1.0), 0.005);
  lines["type"] = 2;  // LINE_LIST
  e["lines"].push_back(std::move(lines));
  sphere(e, apex, 0.025, rgba(0.95, 0.95, 0.3, 1.0));
  e["metadata"].push_back({{"key", "range"}, {"value", std::to_string(range)}});
  return json{{"deletions", json::array()}, {"entities", json::array({std::move(e)})}};
}

json cameraTransform(std::uint64_t ns, const Eigen::Isometry3d& world_T_camera) {
  const Eigen::Quaterniond q(world_T_camera.linear());
  return json{{"timestamp", timestamp(ns)}, {"parent_frame_id", "world"}, {"child_frame_id", "camera"},
              {"translation", vec3(world_T_camera.translation())}, {"rotation", quat(q.normalized())}};
}

json pointCloud(std::uint64_t ns, const std::vector<float>& xyz) {
  static_assert(sizeof(float) == 4);
  const auto* bytes = reinterpret_cast<const unsigned char*>(xyz.data());  // little-endian float32 (x86, ARM)
  return json{{"timestamp", timestamp(ns)},
              {"frame_id", "world"},
              {"pose", pose(Eigen::Vector3d::Zero())},
              {"point_stride", 12},
              {"fields", json::array({{{"name", "x"}, {"offset", 0}, {"type", 7}},
                                      {{"name", "y"}, {"offset", 4}, {"type", 7}},
                                      {{"name", "z"}, {"offset", 8}, {"type", 7}}})},
              {"data", base64(bytes, xyz.size() * sizeof(float))}};
}

// ---- per step ------------------------------------------------------------------------------------

json stepCost(std::uint64_t ns, const StepCostReport& r, const std::vector<std::string>& names) {
  json terms = json::object();
  for (std::size_t i = 0; i < r.terms.size() && i < names.size(); ++i) terms[names[i]] = finiteOrNull(r.terms[i]);
  return json{{"timestamp", timestamp(ns)},
              {"leg", r.leg},
              {"step", r.step},
              {"kind", r.kind},
              {"foot", r.foot},
              {"duration", finiteOrNull(r.duration)},
              {"cost", finiteOrNull(r.cost)},
              {"cost_peak", finiteOrNull(r.peak)},
              {"terms", std::move(terms)},
              {"predicted_planned", finiteOrNull(r.predicted_planned)},
              {"predicted_run", finiteOrNull(r.predicted_run)},
              {"evaluation_attempts", r.evaluation_attempts},
              {"evaluation_time", finiteOrNull(r.evaluation_time)},
              {"evaluation_budget", finiteOrNull(r.evaluation_budget)},
              {"planning_time", finiteOrNull(r.planning_time)},
              {"planning_budget", finiteOrNull(r.planning_budget)}};
}

// ---- status --------------------------------------------------------------------------------------

json status(std::uint64_t ns, const Lifecycle& lifecycle, const WalkTelemetry* walk) {
  json stages = json::array();
  for (const auto& s : lifecycle.snapshot()) {
    json e{{"name", s.name}, {"state", stateName(s.state)}, {"ready", s.ready}, {"status", s.status}};
    if (!s.error.empty()) e["error"] = s.error;
    stages.push_back(std::move(e));
  }
  json j{{"timestamp", timestamp(ns)}, {"daemon", stateName(lifecycle.state())}, {"stages", std::move(stages)},
         {"estop", false}, {"walking", nullptr}, {"warnings", json::array()}};
  if (walk && walk->control) {
    const auto st = walk->control->stats();
    j["estop"] = st.estop_latched;
    j["walking"] = {{"enabled", walk->walking ? walk->walking() : false},
                    {"leg", walk->leg ? walk->leg() : -1},
                    {"phase", walk->phase ? walk->phase() : ""},
                    {"steps_completed", walk->handover ? walk->handover->stepsCompleted() : 0},
                    {"running", st.running},
                    {"cycles", st.cycles}};
  }
  return j;
}

}  // namespace overstep::daemon::telemetry
