#pragma once
// A small SVG writer shared by every CLI drawing (robot views, scene top views, footstep plans,
// cost plots). Two parts:
//  - SvgDocument: a canvas in *world units* (metres) mapped to pixels, with y pointing up, and
//    primitives including SSVs projected onto a view plane;
//  - LinePlot: a 2D chart with axes, ticks, several named series and a legend (cost over time...).
// Writing is not on any hot path; it allocates freely.
#include <string>
#include <utility>
#include <vector>

#include "overstep/model/ssv.hpp"

namespace overstep::viz::svg {

using model::Ssv;
using model::Vec3;

/// Which world plane a view shows: top (x right, y up), front (y left→right as -y, z up),
/// side (x right, z up).
enum class View { Top, Front, Side };

/// Projects a world point into the 2D coordinates of a view.
Eigen::Vector2d project(View view, const Vec3& p);

struct Style {
  std::string stroke = "#1f4e79";
  std::string fill = "none";
  double stroke_width_px = 1.0;
  double opacity = 1.0;
  std::string dash;  ///< SVG stroke-dasharray, empty for solid
};

class SvgDocument {
 public:
  /// A canvas showing the world rectangle [xmin, xmax] × [ymin, ymax] (view coordinates) at
  /// `px_per_unit` pixels per metre, with `margin_px` around it.
  SvgDocument(double xmin, double xmax, double ymin, double ymax, double px_per_unit = 200.0,
              double margin_px = 20.0);

  void line(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Style& s);
  void polyline(const std::vector<Eigen::Vector2d>& pts, const Style& s);
  void polygon(const std::vector<Eigen::Vector2d>& pts, const Style& s);
  void circle(const Eigen::Vector2d& c, double r, const Style& s);
  /// A 2D capsule (segment swept by a disc of radius r), filled with s.fill, outlined with s.stroke.
  void capsule(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double r, const Style& s);
  /// Text at a world position, font size in pixels.
  void text(const Eigen::Vector2d& at, const std::string& str, double size_px = 12.0,
            const std::string& color = "#222", const std::string& anchor = "start");
  /// An SSV projected onto `view` (its silhouette: circle, capsule, or triangle grown by r).
  void ssv(const Ssv& s, View view, const Style& style);
  /// A title in the top-left corner.
  void title(const std::string& str);

  std::string str() const;
  /// Writes the document; throws std::runtime_error naming the path on failure.
  void save(const std::string& path) const;

 private:
  double sx(double x) const;
  double sy(double y) const;
  double xmin_, xmax_, ymin_, ymax_, scale_, margin_;
  std::vector<std::string> elements_;
};

struct Series {
  std::string name;
  std::vector<double> x;
  std::vector<double> y;
  std::string color;  ///< empty: picked from a palette
  bool dashed = false;
};

/// A line chart: `overstep minimal --svg` (cost over time), `overstep walk --svg`, ZMP curves...
class LinePlot {
 public:
  LinePlot(std::string title, std::string xlabel, std::string ylabel);
  void add(Series s);
  /// Horizontal reference line (e.g. a budget), drawn dashed.
  void hline(double y, const std::string& label, const std::string& color = "#c00");
  void setLogY(bool on) { log_y_ = on; }
  std::string str(int width_px = 720, int height_px = 360) const;
  void save(const std::string& path, int width_px = 720, int height_px = 360) const;

 private:
  std::string title_, xlabel_, ylabel_;
  std::vector<Series> series_;
  std::vector<std::pair<double, std::string>> hlines_;
  std::vector<std::string> hline_colors_;
  bool log_y_ = false;
};

/// Escapes &, <, >, " for use in SVG text and attributes.
std::string escape(const std::string& s);

}  // namespace overstep::viz::svg
