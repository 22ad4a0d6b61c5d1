// SVG drawing of a robot's SSV collision model (front and side views), for `overstep model --svg`.
#include "overstep/viz/collision_svg.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "overstep/model/kinematics.hpp"
#include "overstep/viz/svg.hpp"

namespace overstep::viz {

using namespace model;

namespace {
/// Stable colour per link, so a link keeps its colour in both views.
std::string linkColour(int link) {
  static const char* palette[] = {"#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f",
                                  "#edc948", "#b07aa1", "#ff9da7", "#9c755f", "#bab0ac"};
  return palette[static_cast<std::size_t>(link) % (sizeof(palette) / sizeof(palette[0]))];
}
}  // namespace

std::string collisionModelSvg(const CollisionModel& cmodel, const Model& model, const VecX& q,
                              const std::string& title) {
  Data data(model);
  forwardKinematics(model, data, q);
  CollisionData cd(cmodel, 0);
  updateCollisionGeometry(cmodel, model, data, cd);

  // Extents of both projections.
  Eigen::Vector2d flo(INFINITY, INFINITY), fhi(-INFINITY, -INFINITY);
  Eigen::Vector2d slo = flo, shi = fhi;
  for (int i = 0; i < cmodel.nparts(); ++i) {
    Vec3 lo, hi;
    aabb(cd.world[static_cast<std::size_t>(i)], lo, hi);
    flo = flo.cwiseMin(Eigen::Vector2d(-hi.y(), lo.z()));
    fhi = fhi.cwiseMax(Eigen::Vector2d(-lo.y(), hi.z()));
    slo = slo.cwiseMin(Eigen::Vector2d(lo.x(), lo.z()));
    shi = shi.cwiseMax(Eigen::Vector2d(hi.x(), hi.z()));
  }
  if (cmodel.nparts() == 0) {
    flo = slo = Eigen::Vector2d(-0.5, 0.0);
    fhi = shi = Eigen::Vector2d(0.5, 1.0);
  }
  const double pad = 0.1;
  const double zlo = std::min({flo.y(), slo.y(), 0.0}) - pad;
  const double zhi = std::max(fhi.y(), shi.y()) + 2.0 * pad;
  const double front_w = fhi.x() - flo.x();
  const double gap = 0.3;
  // The side view is drawn shifted right by `shift` (view x) so both fit on one canvas.
  const double shift = (fhi.x() + gap) - slo.x();
  const double xmin = flo.x() - pad, xmax = shi.x() + shift + pad;
  const double height = zhi - zlo;
  const double px_per_m = std::clamp(700.0 / std::max(height, 0.2), 100.0, 800.0);
  svg::SvgDocument doc(xmin, xmax, zlo, zhi, px_per_m, 20.0);
  doc.title(title);

  svg::Style ground;
  ground.stroke = "#888";
  ground.dash = "4,3";
  doc.line({xmin, 0.0}, {xmax, 0.0}, ground);
  doc.text({flo.x(), zhi - 0.5 * pad}, "front (view along -x)", 12.0, "#333");
  doc.text({slo.x() + shift, zhi - 0.5 * pad}, "side (view along +y)", 12.0, "#333");
  (void)front_w;

  for (int i = 0; i < cmodel.nparts(); ++i) {
    const CollisionPart& part = cmodel.part(i);
    svg::Style st;
    st.stroke = linkColour(part.link);
    st.fill = linkColour(part.link);
    st.opacity = 0.55;
    st.stroke_width_px = 1.0;
    const Ssv& w = cd.world[static_cast<std::size_t>(i)];
    doc.ssv(w, svg::View::Front, st);
    Ssv shifted = w;
    for (auto& p : shifted.p) p.x() += shift;
    doc.ssv(shifted, svg::View::Side, st);
  }
  return doc.str();
}

}  // namespace overstep::viz
