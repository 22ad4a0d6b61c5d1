#include "overstep/viz/gait_svg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace overstep::viz {

using namespace planning;

using Vec2 = Eigen::Vector2d;

svg::SvgDocument drawPlanTopView(const std::vector<model::StepSurface>& surfaces,
                                 const std::vector<model::Obstacle>& obstacles, const FootstepPlan& plan,
                                 const WalkingConfig& config, const WalkingPattern* pattern, const ZmpReport* zmp,
                                 const std::string& title) {
  // Extent: the footholds and obstacles, with a margin (big floor polygons would dwarf the plan).
  Vec2 lo(std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()), hi = -lo;
  auto grow = [&](const Vec2& p) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  grow(plan.start.left.position.head<2>());
  grow(plan.start.right.position.head<2>());
  grow(plan.goal_stance.left.position.head<2>());
  grow(plan.goal_stance.right.position.head<2>());
  for (const auto& s : plan.steps) grow(s.target.position.head<2>());
  for (const auto& o : obstacles)
    for (const auto& p : o.parts) {
      model::Vec3 a, b;
      model::aabb(p, a, b);
      grow(a.head<2>());
      grow(b.head<2>());
    }
  lo -= Vec2(0.5, 0.5);
  hi += Vec2(0.5, 0.5);
  svg::SvgDocument doc(lo.x(), hi.x(), lo.y(), hi.y(), 150.0);
  doc.title(title);
  for (const auto& s : surfaces) {
    std::vector<Vec2> poly;
    for (const auto& v : s.polygon) poly.push_back(v.head<2>().cwiseMax(lo).cwiseMin(hi));
    const double z = s.polygon.empty() ? 0.0 : s.polygon.front().z();
    const int shade = std::clamp(static_cast<int>(235 - 200 * z), 120, 235);
    char fill[16];
    std::snprintf(fill, sizeof fill, "#%02x%02x%02x", shade, shade, std::min(255, shade + 15));
    doc.polygon(poly, {"#999999", fill, 0.5, 1.0, ""});
  }
  for (const auto& o : obstacles)
    for (const auto& p : o.parts) doc.ssv(p, svg::View::Top, {"#b34700", "#f2a65a", 0.5, 0.6, ""});
  auto sole = [&](const Foothold& f, const std::string& color, double opacity, const std::string& dash) {
    const auto poly = solePolygon(config.foot, f);
    doc.polygon(poly, {color, "none", 1.5, opacity, dash});
  };
  sole(plan.start.left, "#555555", 1.0, "");
  sole(plan.start.right, "#555555", 1.0, "");
  sole(plan.goal_stance.left, "#2ca02c", 0.8, "4,3");
  sole(plan.goal_stance.right, "#2ca02c", 0.8, "4,3");
  for (std::size_t i = 0; i < plan.steps.size(); ++i) {
    const auto& s = plan.steps[i];
    const std::string color = s.target.foot == Foot::Left ? "#1f77b4" : "#d62728";
    sole(s.target, color, 1.0, s.kind == StepKind::StepOver ? "3,2" : "");
    doc.text(s.target.position.head<2>(), std::to_string(i + 1), 9.0, color, "middle");
  }
  if (pattern) {
    std::vector<Vec2> lf, rf, com, cop;
    for (std::size_t i = 0; i < pattern->samples().size(); i += 10) {
      const auto& s = pattern->samples()[i];
      if (!s.left.in_contact) lf.push_back(s.left.position.head<2>());
      if (!s.right.in_contact) rf.push_back(s.right.position.head<2>());
      com.push_back(s.com.head<2>());
      cop.push_back(s.cop_ref);
    }
    doc.polyline(com, {"#000000", "none", 1.5, 1.0, ""});
    doc.polyline(cop, {"#9467bd", "none", 1.0, 1.0, "4,2"});
  }
  if (zmp && !zmp->trace.empty()) {
    std::vector<Vec2> z;
    for (const auto& s : zmp->trace) z.push_back(s.zmp);
    doc.polyline(z, {"#2ca02c", "none", 1.0, 0.9, ""});
  }
  doc.text(Vec2(lo.x() + 0.05, lo.y() + 0.05),
           "soles: left blue, right red (dashed: step over); CoM black, CoP ref purple, multi-body ZMP green", 10.0);
  return doc;
}

svg::LinePlot plotCopZmp(const WalkingPattern& pattern, const ZmpReport* zmp, int axis) {
  const char* ax = axis == 0 ? "x" : "y";
  svg::LinePlot plot(std::string("CoM / CoP / ZMP ") + ax, "t [s]", std::string(ax) + " [m]");
  svg::Series com{"CoM", {}, {}, "#000000", false}, cop{"CoP reference", {}, {}, "#9467bd", true},
      m3{"three-mass ZMP", {}, {}, "#ff7f0e", false};
  for (std::size_t i = 0; i < pattern.samples().size(); i += 10) {
    const auto& s = pattern.samples()[i];
    com.x.push_back(s.t);
    com.y.push_back(s.com[axis]);
    cop.x.push_back(s.t);
    cop.y.push_back(s.cop_ref[axis]);
    m3.x.push_back(s.t);
    m3.y.push_back(s.zmp_model[axis]);
  }
  plot.add(com);
  plot.add(cop);
  plot.add(m3);
  if (zmp && !zmp->trace.empty()) {
    svg::Series z{"multi-body ZMP", {}, {}, "#2ca02c", false};
    for (const auto& s : zmp->trace) {
      z.x.push_back(s.t);
      z.y.push_back(s.zmp[axis]);
    }
    plot.add(z);
  }
  return plot;
}

}  // namespace overstep::viz
