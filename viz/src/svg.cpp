#include "overstep/viz/svg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace overstep::viz::svg {

using model::SsvType;

namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

std::string styleAttrs(const Style& s) {
  std::string a = "stroke=\"" + s.stroke + "\" fill=\"" + s.fill + "\" stroke-width=\"" +
                  num(s.stroke_width_px) + "\"";
  if (s.opacity < 1.0) a += " opacity=\"" + num(s.opacity) + "\"";
  if (!s.dash.empty()) a += " stroke-dasharray=\"" + s.dash + "\"";
  return a;
}

const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                          "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};

/// "Nice" tick step for a range, 1/2/5 × 10^k.
double niceStep(double range, int target_ticks) {
  if (!(range > 0.0) || !std::isfinite(range)) return 1.0;
  const double raw = range / std::max(1, target_ticks);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  const double nice = f < 1.5 ? 1.0 : f < 3.5 ? 2.0 : f < 7.5 ? 5.0 : 10.0;
  return nice * mag;
}

std::string tickLabel(double v) {
  if (v == 0.0) v = 0.0;  // prints "0", not "-0"
  char buf[32];
  if (v != 0.0 && (std::fabs(v) >= 1e4 || std::fabs(v) < 1e-3)) {
    std::snprintf(buf, sizeof buf, "%.1e", v);
  } else {
    std::snprintf(buf, sizeof buf, "%g", v);
  }
  return buf;
}

}  // namespace

std::string escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

Eigen::Vector2d project(View view, const Vec3& p) {
  switch (view) {
    case View::Top: return {p.x(), p.y()};
    case View::Front: return {-p.y(), p.z()};
    case View::Side: return {p.x(), p.z()};
  }
  return {p.x(), p.y()};
}

SvgDocument::SvgDocument(double xmin, double xmax, double ymin, double ymax, double px_per_unit,
                         double margin_px)
    : xmin_(xmin), xmax_(xmax), ymin_(ymin), ymax_(ymax), scale_(px_per_unit), margin_(margin_px) {
  if (!(xmax > xmin) || !(ymax > ymin) || !(px_per_unit > 0.0)) {
    throw std::invalid_argument("svg: empty or inverted canvas");
  }
}

double SvgDocument::sx(double x) const { return margin_ + (x - xmin_) * scale_; }
double SvgDocument::sy(double y) const { return margin_ + (ymax_ - y) * scale_; }

void SvgDocument::line(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Style& s) {
  elements_.push_back("<line x1=\"" + num(sx(a.x())) + "\" y1=\"" + num(sy(a.y())) + "\" x2=\"" +
                      num(sx(b.x())) + "\" y2=\"" + num(sy(b.y())) + "\" " + styleAttrs(s) + "/>");
}

void SvgDocument::polyline(const std::vector<Eigen::Vector2d>& pts, const Style& s) {
  std::string p;
  for (const auto& v : pts) p += num(sx(v.x())) + "," + num(sy(v.y())) + " ";
  elements_.push_back("<polyline points=\"" + p + "\" " + styleAttrs(s) + "/>");
}

void SvgDocument::polygon(const std::vector<Eigen::Vector2d>& pts, const Style& s) {
  std::string p;
  for (const auto& v : pts) p += num(sx(v.x())) + "," + num(sy(v.y())) + " ";
  elements_.push_back("<polygon points=\"" + p + "\" " + styleAttrs(s) + "/>");
}

void SvgDocument::circle(const Eigen::Vector2d& c, double r, const Style& s) {
  elements_.push_back("<circle cx=\"" + num(sx(c.x())) + "\" cy=\"" + num(sy(c.y())) + "\" r=\"" +
                      num(std::max(r * scale_, 0.5)) + "\" " + styleAttrs(s) + "/>");
}

void SvgDocument::capsule(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double r,
                          const Style& s) {
  // Filled body: a thick round-capped stroke; outline: the same path in the outline colour
  // underneath, slightly thicker.
  const std::string d = "M" + num(sx(a.x())) + "," + num(sy(a.y())) + " L" + num(sx(b.x())) + "," +
                        num(sy(b.y()));
  const double w = std::max(2.0 * r * scale_, 1.0);
  const std::string op = s.opacity < 1.0 ? " opacity=\"" + num(s.opacity) + "\"" : "";
  elements_.push_back("<path d=\"" + d + "\" stroke=\"" + s.stroke + "\" stroke-width=\"" +
                      num(w + 2.0 * s.stroke_width_px) + "\" stroke-linecap=\"round\" fill=\"none\"" +
                      op + "/>");
  const std::string fill = s.fill == "none" ? "white" : s.fill;
  elements_.push_back("<path d=\"" + d + "\" stroke=\"" + fill + "\" stroke-width=\"" + num(w) +
                      "\" stroke-linecap=\"round\" fill=\"none\"" + op + "/>");
}

void SvgDocument::text(const Eigen::Vector2d& at, const std::string& str, double size_px,
                       const std::string& color, const std::string& anchor) {
  elements_.push_back("<text x=\"" + num(sx(at.x())) + "\" y=\"" + num(sy(at.y())) +
                      "\" font-family=\"sans-serif\" font-size=\"" + num(size_px) + "\" fill=\"" +
                      color + "\" text-anchor=\"" + anchor + "\">" + escape(str) + "</text>");
}

void SvgDocument::ssv(const Ssv& s, View view, const Style& style) {
  const Eigen::Vector2d a = project(view, s.p[0]);
  switch (s.type) {
    case SsvType::Point:
      circle(a, s.radius, style);
      break;
    case SsvType::Line:
      capsule(a, project(view, s.p[1]), s.radius, style);
      break;
    case SsvType::Triangle: {
      // Silhouette of a triangle grown by r: the three edge capsules plus the filled triangle.
      const Eigen::Vector2d b = project(view, s.p[1]);
      const Eigen::Vector2d c = project(view, s.p[2]);
      Style edge = style;
      capsule(a, b, s.radius, edge);
      capsule(b, c, s.radius, edge);
      capsule(c, a, s.radius, edge);
      Style body = style;
      body.stroke = style.fill == "none" ? "white" : style.fill;
      body.fill = body.stroke;
      polygon({a, b, c}, body);
      break;
    }
  }
}

void SvgDocument::title(const std::string& str) {
  elements_.push_back("<text x=\"" + num(margin_) + "\" y=\"" + num(margin_ * 0.75) +
                      "\" font-family=\"sans-serif\" font-size=\"14\" font-weight=\"bold\">" +
                      escape(str) + "</text>");
}

std::string SvgDocument::str() const {
  const double w = 2 * margin_ + (xmax_ - xmin_) * scale_;
  const double h = 2 * margin_ + (ymax_ - ymin_) * scale_;
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << num(w) << "\" height=\"" << num(h)
    << "\" viewBox=\"0 0 " << num(w) << " " << num(h) << "\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  for (const auto& e : elements_) o << e << "\n";
  o << "</svg>\n";
  return o.str();
}

static void writeFile(const std::string& path, const std::string& content) {
  // Output folders named on a command line (`--svg DIR`) are created as needed.
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  std::ofstream f(path);
  if (!f) throw std::runtime_error("svg: cannot open '" + path + "' for writing");
  f << content;
  if (!f) throw std::runtime_error("svg: failed writing '" + path + "'");
}

void SvgDocument::save(const std::string& path) const { writeFile(path, str()); }

LinePlot::LinePlot(std::string title, std::string xlabel, std::string ylabel)
    : title_(std::move(title)), xlabel_(std::move(xlabel)), ylabel_(std::move(ylabel)) {}

void LinePlot::add(Series s) {
  if (s.x.size() != s.y.size()) throw std::invalid_argument("svg: series '" + s.name + "' x/y size mismatch");
  if (s.color.empty()) s.color = kPalette[series_.size() % (sizeof kPalette / sizeof *kPalette)];
  series_.push_back(std::move(s));
}

void LinePlot::hline(double y, const std::string& label, const std::string& color) {
  hlines_.emplace_back(y, label);
  hline_colors_.push_back(color);
}

std::string LinePlot::str(int width_px, int height_px) const {
  const double left = 70, right = 150, top = 30, bottom = 45;
  const double pw = width_px - left - right, ph = height_px - top - bottom;
  auto ty = [&](double y) { return log_y_ ? std::log10(std::max(y, 1e-300)) : y; };
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : series_) {
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || (log_y_ && s.y[i] <= 0)) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, ty(s.y[i]));
      y1 = std::max(y1, ty(s.y[i]));
    }
  }
  for (const auto& [y, l] : hlines_) {
    y0 = std::min(y0, ty(y));
    y1 = std::max(y1, ty(y));
  }
  if (!std::isfinite(x0)) { x0 = 0; x1 = 1; }
  if (!std::isfinite(y0)) { y0 = 0; y1 = 1; }
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) { y1 = y0 + (y0 == 0 ? 1 : std::fabs(y0) * 0.1); }
  const double ypad = 0.05 * (y1 - y0);
  y0 -= log_y_ ? 0 : ypad;
  y1 += ypad;
  auto px = [&](double x) { return left + (x - x0) / (x1 - x0) * pw; };
  auto py = [&](double y) { return top + (y1 - ty(y)) / (y1 - y0) * ph; };
  auto pyt = [&](double t) { return top + (y1 - t) / (y1 - y0) * ph; };

  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width_px << "\" height=\"" << height_px
    << "\" viewBox=\"0 0 " << width_px << " " << height_px << "\" font-family=\"sans-serif\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << left << "\" y=\"18\" font-size=\"14\" font-weight=\"bold\">" << escape(title_) << "</text>\n";
  o << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << pw << "\" height=\"" << ph
    << "\" fill=\"none\" stroke=\"#444\"/>\n";
  // Ticks.
  const double xs = niceStep(x1 - x0, 8);
  for (double t = std::ceil(x0 / xs) * xs; t <= x1 + 1e-12 * xs; t += xs) {
    o << "<line x1=\"" << num(px(t)) << "\" y1=\"" << num(top + ph) << "\" x2=\"" << num(px(t))
      << "\" y2=\"" << num(top) << "\" stroke=\"#eee\"/>\n";
    o << "<text x=\"" << num(px(t)) << "\" y=\"" << num(top + ph + 15) << "\" font-size=\"11\" text-anchor=\"middle\">"
      << tickLabel(t) << "</text>\n";
  }
  const double ys = niceStep(y1 - y0, 6);
  for (double t = std::ceil(y0 / ys) * ys; t <= y1 + 1e-12 * ys; t += ys) {
    o << "<line x1=\"" << left << "\" y1=\"" << num(pyt(t)) << "\" x2=\"" << num(left + pw) << "\" y2=\""
      << num(pyt(t)) << "\" stroke=\"#eee\"/>\n";
    o << "<text x=\"" << num(left - 6) << "\" y=\"" << num(pyt(t) + 4) << "\" font-size=\"11\" text-anchor=\"end\">"
      << tickLabel(log_y_ ? std::pow(10.0, t) : t) << "</text>\n";
  }
  o << "<text x=\"" << num(left + pw / 2) << "\" y=\"" << height_px - 8 << "\" font-size=\"12\" text-anchor=\"middle\">"
    << escape(xlabel_) << "</text>\n";
  o << "<text transform=\"translate(16," << num(top + ph / 2) << ") rotate(-90)\" font-size=\"12\" text-anchor=\"middle\">"
    << escape(ylabel_) << (log_y_ ? " (log)" : "") << "</text>\n";
  for (size_t i = 0; i < hlines_.size(); ++i) {
    const double y = py(hlines_[i].first);
    o << "<line x1=\"" << left << "\" y1=\"" << num(y) << "\" x2=\"" << num(left + pw) << "\" y2=\"" << num(y)
      << "\" stroke=\"" << hline_colors_[i] << "\" stroke-dasharray=\"6,4\"/>\n";
    o << "<text x=\"" << num(left + pw - 4) << "\" y=\"" << num(y - 4) << "\" font-size=\"11\" text-anchor=\"end\" fill=\""
      << hline_colors_[i] << "\">" << escape(hlines_[i].second) << "</text>\n";
  }
  int li = 0;
  for (const auto& s : series_) {
    std::string pts;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || (log_y_ && s.y[i] <= 0)) continue;
      pts += num(px(s.x[i])) + "," + num(py(s.y[i])) + " ";
    }
    o << "<polyline points=\"" << pts << "\" fill=\"none\" stroke=\"" << s.color << "\" stroke-width=\"1.5\""
      << (s.dashed ? " stroke-dasharray=\"5,3\"" : "") << "/>\n";
    const double ly = top + 12 + 18 * li++;
    o << "<line x1=\"" << num(left + pw + 10) << "\" y1=\"" << num(ly) << "\" x2=\"" << num(left + pw + 30)
      << "\" y2=\"" << num(ly) << "\" stroke=\"" << s.color << "\" stroke-width=\"2\""
      << (s.dashed ? " stroke-dasharray=\"5,3\"" : "") << "/>\n";
    o << "<text x=\"" << num(left + pw + 35) << "\" y=\"" << num(ly + 4) << "\" font-size=\"11\">" << escape(s.name)
      << "</text>\n";
  }
  o << "</svg>\n";
  return o.str();
}

void LinePlot::save(const std::string& path, int width_px, int height_px) const {
  writeFile(path, str(width_px, height_px));
}

}  // namespace overstep::viz::svg
