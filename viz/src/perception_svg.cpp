#include "overstep/viz/perception_svg.hpp"

#include <algorithm>
#include <fstream>
#include <stdexcept>

#include "overstep/viz/svg.hpp"

namespace overstep::viz {

using model::WorldSnapshot;

namespace {
}

std::string topViewSvg(const WorldSnapshot& snap, const TopViewOptions& o) {
  // Extent: everything drawn, plus a margin.
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  auto grow = [&](const Eigen::Vector3d& p, double r) {
    lo = lo.cwiseMin(Eigen::Vector2d(p.x() - r, p.y() - r));
    hi = hi.cwiseMax(Eigen::Vector2d(p.x() + r, p.y() + r));
  };
  for (const auto& s : snap.surfaces)
    for (const auto& v : s.polygon) grow(v, 0);
  for (const auto& ob : snap.obstacles)
    for (const auto& s : ob.parts)
      for (int k = 0; k < s.pointCount(); ++k) grow(s.p[static_cast<std::size_t>(k)], s.radius);
  for (const auto& c : o.camera_path) grow(c, 0.1);
  std::vector<sim::ObjectTruth> truth;
  if (o.truth) {
    truth = o.truth->objectTruth();
    for (const auto& t : truth)
      for (const auto& q : t.footprint) grow(Eigen::Vector3d(q.x(), q.y(), 0), 0);
  }
  if (lo.x() > hi.x()) { lo.setConstant(-1); hi.setConstant(1); }
  lo.array() -= 0.2;
  hi.array() += 0.2;
  svg::SvgDocument doc(lo.x(), hi.x(), lo.y(), hi.y(), o.px_per_m, 24);
  if (!o.title.empty()) doc.title(o.title);
  static const char* kColors[] = {"#d9ead3", "#cfe2f3", "#fff2cc", "#f4cccc", "#d9d2e9", "#fce5cd"};
  for (const auto& s : snap.surfaces) {
    std::vector<Eigen::Vector2d> poly;
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& v : s.polygon) {
      poly.push_back(svg::project(svg::View::Top, v));
      c += poly.back();
    }
    if (poly.empty()) continue;
    c /= static_cast<double>(poly.size());
    svg::Style st;
    st.fill = kColors[s.id % 6];
    st.stroke = "#6a8f5a";
    st.opacity = 0.8;
    doc.polygon(poly, st);
    const double h = (s.offset - s.normal.x() * c.x() - s.normal.y() * c.y()) / s.normal.z();
    doc.text(c, "S" + std::to_string(s.id) + " z=" + std::to_string(h).substr(0, 5), 10, "#38571a", "middle");
  }
  if (o.truth) {
    svg::Style st;
    st.stroke = "#555";
    st.dash = "4,3";
    for (const auto& t : truth) {
      std::vector<Eigen::Vector2d> poly(t.footprint.begin(), t.footprint.end());
      if (poly.size() >= 3) doc.polygon(poly, st);
    }
  }
  for (const auto& ob : snap.obstacles) {
    svg::Style st;
    st.stroke = "#a61c00";
    st.fill = "#e06666";
    st.opacity = 0.45;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    int n = 0;
    for (const auto& s : ob.parts) {
      doc.ssv(s, svg::View::Top, st);
      for (int k = 0; k < s.pointCount(); ++k, ++n) c += s.p[static_cast<std::size_t>(k)];
    }
    if (n) doc.text(svg::project(svg::View::Top, c / n), "#" + std::to_string(ob.id), 10, "#660000", "middle");
  }
  if (o.camera_path.size() >= 2) {
    std::vector<Eigen::Vector2d> path;
    for (const auto& c : o.camera_path) path.push_back(svg::project(svg::View::Top, c));
    svg::Style st;
    st.stroke = "#1f4e79";
    st.stroke_width_px = 1.5;
    doc.polyline(path, st);
  }
  return doc.str();
}

void saveTopView(const std::string& file, const WorldSnapshot& snap, const TopViewOptions& o) {
  std::ofstream out(file);
  if (!out) throw std::runtime_error(file + ": cannot write");
  out << topViewSvg(snap, o);
  if (!out) throw std::runtime_error(file + ": write failed");
}

}  // namespace overstep::viz
