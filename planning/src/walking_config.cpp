#include "overstep/model/text.hpp"
#include "overstep/planning/walking_config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace overstep::planning {
namespace {

using overstep::model::editDistance;

class Reader {
 public:
  explicit Reader(std::string name) : name_(std::move(name)) {}

  [[noreturn]] void fail(const YAML::Node& n, const std::string& key, const std::string& what) const {
    std::ostringstream os;
    os << name_;
    if (n.IsDefined() && n.Mark().line >= 0) os << ":" << n.Mark().line + 1 << ":" << n.Mark().column + 1;
    os << ": " << key << ": " << what;
    throw std::runtime_error(os.str());
  }

  /// A mapping section: `fields` maps key -> handler(node, keypath). Unknown keys are errors.
  void section(const YAML::Node& node, const std::string& path,
               const std::vector<std::pair<std::string, std::function<void(const YAML::Node&, const std::string&)>>>& fields) const {
    if (!node.IsDefined() || node.IsNull()) return;
    if (!node.IsMap()) fail(node, path.empty() ? "<root>" : path, "expected a mapping");
    for (auto it = node.begin(); it != node.end(); ++it) {
      const std::string key = it->first.as<std::string>();
      const std::string kp = path.empty() ? key : path + "." + key;
      auto f = std::find_if(fields.begin(), fields.end(), [&](const auto& p) { return p.first == key; });
      if (f == fields.end()) {
        std::string best;
        std::size_t bd = std::numeric_limits<std::size_t>::max();
        for (const auto& p : fields) {
          const std::size_t d = editDistance(key, p.first);
          if (d < bd) { bd = d; best = p.first; }
        }
        fail(it->first, kp, "unknown key" + (best.empty() ? std::string() : " (did you mean '" + best + "'?)"));
      }
      f->second(it->second, kp);
    }
  }

  double number(const YAML::Node& n, const std::string& kp, double lo, double hi) const {
    if (!n.IsScalar()) fail(n, kp, "expected a number");
    double v = 0.0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(n, kp, "expected a number, got '" + n.Scalar() + "'");
    }
    if (!std::isfinite(v) || v < lo || v > hi) {
      std::ostringstream os;
      os << "value " << v << " out of range [" << lo << ", " << hi << "]";
      fail(n, kp, os.str());
    }
    return v;
  }

  int integer(const YAML::Node& n, const std::string& kp, int lo, int hi) const {
    if (!n.IsScalar()) fail(n, kp, "expected an integer");
    long long v = 0;
    try {
      v = n.as<long long>();
    } catch (const YAML::Exception&) {
      fail(n, kp, "expected an integer, got '" + n.Scalar() + "'");
    }
    if (v < lo || v > hi) {
      std::ostringstream os;
      os << "value " << v << " out of range [" << lo << ", " << hi << "]";
      fail(n, kp, os.str());
    }
    return static_cast<int>(v);
  }

  std::vector<double> list(const YAML::Node& n, const std::string& kp, double lo, double hi) const {
    if (!n.IsSequence() || n.size() == 0) fail(n, kp, "expected a non-empty list of numbers");
    std::vector<double> out;
    for (std::size_t i = 0; i < n.size(); ++i) out.push_back(number(n[i], kp + "[" + std::to_string(i) + "]", lo, hi));
    return out;
  }

 private:
  std::string name_;
};

using Handler = std::function<void(const YAML::Node&, const std::string&)>;
using Fields = std::vector<std::pair<std::string, Handler>>;

}  // namespace

WalkingConfig parseWalkingConfig(const std::string& text, const std::string& name) {
  Reader r(name);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    std::ostringstream os;
    os << name << ":" << e.mark.line + 1 << ":" << e.mark.column + 1 << ": " << e.msg;
    throw std::runtime_error(os.str());
  }
  WalkingConfig c;
  c.source = name;
  auto num = [&](double& dst, double lo, double hi) -> Handler {
    return [&r, &dst, lo, hi](const YAML::Node& n, const std::string& kp) { dst = r.number(n, kp, lo, hi); };
  };
  auto integer = [&](int& dst, int lo, int hi) -> Handler {
    return [&r, &dst, lo, hi](const YAML::Node& n, const std::string& kp) { dst = r.integer(n, kp, lo, hi); };
  };
  auto lst = [&](std::vector<double>& dst, double lo, double hi) -> Handler {
    return [&r, &dst, lo, hi](const YAML::Node& n, const std::string& kp) { dst = r.list(n, kp, lo, hi); };
  };
  auto sec = [&](Fields f) -> Handler {
    return [&r, f = std::move(f)](const YAML::Node& n, const std::string& kp) { r.section(n, kp, f); };
  };
  const double inf = 1e9;
  FootGeometry& ft = c.foot;
  StepLimits& l = c.limits;
  FootholdConfig& fh = c.foothold;
  PlannerConfig& p = c.planner;
  TimingConfig& t = c.timing;
  RecedingConfig& rc = c.receding;
  PatternConfig& pt = c.pattern;
  Fields top = {
      {"foot", sec({{"toe_length", num(ft.toe_length, 0.01, 1.0)},
                    {"heel_length", num(ft.heel_length, 0.01, 1.0)},
                    {"width", num(ft.width, 0.01, 1.0)},
                    {"height", num(ft.height, 0.0, 1.0)},
                    {"toe_joint", num(ft.toe_joint, 0.0, 1.0)},
                    {"toe_joint_height", num(ft.toe_joint_height, 0.0, 0.2)}})},
      {"step_limits", sec({{"max_forward", num(l.max_forward, 0.0, 2.0)},
                           {"max_backward", num(l.max_backward, 0.0, 2.0)},
                           {"nominal_width", num(l.nominal_width, 0.0, 2.0)},
                           {"min_width", num(l.min_width, 0.0, 2.0)},
                           {"max_width", num(l.max_width, 0.0, 2.0)},
                           {"max_step_up", num(l.max_step_up, 0.0, 1.0)},
                           {"max_step_down", num(l.max_step_down, 0.0, 1.0)},
                           {"max_forward_down", num(l.max_forward_down, 0.0, 2.0)},
                           {"max_yaw_in", num(l.max_yaw_in, 0.0, 1.6)},
                           {"max_yaw_out", num(l.max_yaw_out, 0.0, 1.6)}})},
      {"foothold", sec({{"min_support_fraction", num(fh.min_support_fraction, 0.05, 1.0)},
                        {"max_surface_tilt", num(fh.max_surface_tilt, 0.0, 1.0)},
                        {"height_tolerance", num(fh.height_tolerance, 0.0, 0.5)},
                        {"collision_lift", num(fh.collision_lift, 0.0, 0.2)},
                        {"collision_margin", num(fh.collision_margin, 0.0, 0.5)},
                        {"swing_clearance", num(fh.swing_clearance, 0.0, 0.5)},
                        {"step_over_margin", num(fh.step_over_margin, 0.0, 0.5)},
                        {"step_over_max_height", num(fh.step_over_max_height, 0.0, 1.0)},
                        {"step_over_max_depth", num(fh.step_over_max_depth, 0.0, 1.0)},
                        {"step_over_approach", num(fh.step_over_approach, 0.0, 1.0)},
                        {"swing_corridor_margin", num(fh.swing_corridor_margin, 0.0, 0.5)},
                        {"body_height", num(fh.body_height, 0.1, 10.0)}})},
      {"planner", sec({{"forward", lst(p.forward, -2.0, 2.0)},
                       {"lateral", lst(p.lateral, -1.0, 1.0)},
                       {"yaw", lst(p.yaw, -1.6, 1.6)},
                       {"grid_resolution", num(p.grid_resolution, 0.005, 1.0)},
                       {"yaw_bins", integer(p.yaw_bins, 4, 1024)},
                       {"heuristic_weight", num(p.heuristic_weight, 1.0, 100.0)},
                       {"weight_decrement", num(p.weight_decrement, 0.0, 100.0)},
                       {"step_cost", num(p.step_cost, 0.0, inf)},
                       {"yaw_cost", num(p.yaw_cost, 0.0, inf)},
                       {"height_cost", num(p.height_cost, 0.0, inf)},
                       {"step_over_cost", num(p.step_over_cost, 0.0, inf)},
                       {"backward_cost", num(p.backward_cost, 0.0, inf)},
                       {"lateral_cost", num(p.lateral_cost, 0.0, inf)},
                       {"time_budget", num(p.time_budget, 1e-4, 600.0)},
                       {"max_expansions", integer(p.max_expansions, 1, 100000000)},
                       {"goal_tolerance", num(p.goal_tolerance, 0.0, 5.0)},
                       {"goal_yaw_tolerance", num(p.goal_yaw_tolerance, 0.0, 3.2)},
                       {"max_steps", integer(p.max_steps, 1, 100000)}})},
      {"timing", sec({{"t_step_min", num(t.t_step_min, 0.1, 10.0)},
                      {"t_step_max", num(t.t_step_max, 0.1, 10.0)},
                      {"desired_speed", num(t.desired_speed, 0.01, 5.0)},
                      {"double_support", num(t.double_support, 0.01, 0.9)},
                      {"difficulty_time", num(t.difficulty_time, 0.0, 100.0)},
                      {"step_over_time", num(t.step_over_time, 0.0, 10.0)},
                      {"toe_off_angle", num(t.toe_off_angle, 0.0, 1.0)},
                      {"toe_off_angle_height", num(t.toe_off_angle_height, 0.0, 1.0)},
                      {"toe_off_angle_step_over", num(t.toe_off_angle_step_over, 0.0, 1.0)},
                      {"toe_off_distance", num(t.toe_off_distance, 0.0, 5.0)},
                      {"toe_off_start", num(t.toe_off_start, 0.0, 0.95)},
                      {"toe_off_return", num(t.toe_off_return, 0.05, 1.0)},
                      {"initial_shift", num(t.initial_shift, 0.1, 10.0)},
                      {"final_settle", num(t.final_settle, 0.1, 10.0)}})},
      {"pattern", sec({{"control_rate", num(pt.control_rate, 10.0, 100000.0)},
                       {"com_height", num(pt.com_height, 0.1, 5.0)},
                       {"gravity", num(pt.gravity, 0.1, 100.0)},
                       {"model_dt", num(pt.model_dt, 1e-4, 0.1)},
                       {"preview_steps", integer(pt.preview_steps, 1, 10)},
                       {"preview_q", num(pt.preview_q, 1e-12, 1e12)},
                       {"preview_r", num(pt.preview_r, 1e-15, 1e12)},
                       {"total_mass", num(pt.total_mass, 0.1, 10000.0)},
                       {"leg_mass", num(pt.leg_mass, 0.0, 5000.0)},
                       {"leg_mass_height", num(pt.leg_mass_height, 0.0, 5.0)},
                       {"three_mass_iterations", integer(pt.three_mass_iterations, 0, 20)},
                       {"cop_forward", num(pt.cop_forward, -0.5, 0.5)},
                       {"cop_toe_off", num(pt.cop_toe_off, -0.5, 0.5)},
                       {"lateral_swing", num(pt.lateral_swing, -0.5, 0.5)},
                       {"zmp_margin", num(pt.zmp_margin, -1.0, 1.0)},
                       {"ik_drift_gain", num(pt.ik_drift_gain, 0.0, 1e5)},
                       {"zmp_feedback_iterations", integer(pt.zmp_feedback_iterations, 0, 20)},
                       {"zmp_feedback_gain", num(pt.zmp_feedback_gain, 0.0, 2.0)},
                       {"zmp_feedback_dt", num(pt.zmp_feedback_dt, 0.0, 0.1)}})},
      {"receding", sec({{"horizon", integer(rc.horizon, 1, 20)},
                        {"margin", num(rc.margin, 0.0, 10.0)},
                        {"replan_time_budget", num(rc.replan_time_budget, 1e-4, 600.0)},
                        {"max_exclusions", integer(rc.max_exclusions, 0, 100)},
                        {"exclusion_radius", num(rc.exclusion_radius, 0.0, 1.0)},
                        {"stop_time", num(rc.stop_time, 0.1, 30.0)}})},
  };
  r.section(root, "", top);
  // Cross-field checks.
  if (l.min_width > l.nominal_width || l.nominal_width > l.max_width)
    r.fail(root["step_limits"], "step_limits", "need min_width <= nominal_width <= max_width");
  if (t.t_step_min > t.t_step_max) r.fail(root["timing"], "timing", "need t_step_min <= t_step_max");
  if (2.0 * pt.leg_mass >= pt.total_mass) r.fail(root["pattern"], "pattern.leg_mass", "two legs must weigh less than the robot");
  if (pt.model_dt * pt.control_rate < 1.0 - 1e-9)
    r.fail(root["pattern"], "pattern.model_dt", "must be at least one control period");
  return c;
}

WalkingConfig loadWalkingConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open walking configuration");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseWalkingConfig(ss.str(), path);
}

std::string walkingConfigPath(const std::string& config_dir, const std::string& robot) {
  return config_dir + "/robots/" + robot + "/walking.yaml";
}

}  // namespace overstep::planning
