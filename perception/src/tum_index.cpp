// TUM RGB-D index and trajectory parsers. Free of OpenCV and PCL so the fuzz build stays small.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>

#include "overstep/perception/tum.hpp"

namespace overstep::perception {
namespace {

/// Splits text into lines; calls f(line_number, line) for every line that is not blank or a
/// comment. Handles \r\n.
template <class F>
void forEachLine(std::string_view text, F&& f) {
  std::size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    std::size_t first = line.find_first_not_of(" \t");
    if (first == std::string_view::npos || line[first] == '#') continue;
    f(line_no, line.substr(first));
  }
}

/// Whitespace-separated tokens.
std::vector<std::string_view> tokens(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

/// Parses a double from the whole token; accepts nan/inf (the caller decides).
bool number(std::string_view tok, double& v) {
  if (tok.empty() || tok.size() > 64) return false;
  char buf[80];
  std::copy(tok.begin(), tok.end(), buf);
  buf[tok.size()] = '\0';
  char* end = nullptr;
  errno = 0;
  v = std::strtod(buf, &end);
  return end == buf + tok.size() && errno != ERANGE;
}

}  // namespace


std::vector<TumIndexEntry> parseTumIndex(std::string_view text, std::vector<TumParseIssue>* issues) {
  std::vector<TumIndexEntry> out;
  forEachLine(text, [&](int line_no, std::string_view line) {
    auto tok = tokens(line);
    double t = 0;
    if (tok.size() != 2) {
      if (issues) issues->push_back({line_no, "expected 'timestamp filename', got " + std::to_string(tok.size()) + " fields"});
      return;
    }
    if (!number(tok[0], t) || !std::isfinite(t) || t < 0 || t > 1e11) {
      if (issues) issues->push_back({line_no, "bad timestamp '" + std::string(tok[0]) + "'"});
      return;
    }
    out.push_back({t, std::string(tok[1]), line_no});
  });
  return out;
}

std::vector<TumPoseSample> parseTumTrajectory(std::string_view text, std::vector<TumParseIssue>* issues) {
  std::vector<TumPoseSample> out;
  forEachLine(text, [&](int line_no, std::string_view line) {
    auto tok = tokens(line);
    if (tok.size() != 8) {
      if (issues) issues->push_back({line_no, "expected 't tx ty tz qx qy qz qw', got " + std::to_string(tok.size()) + " fields"});
      return;
    }
    double v[8];
    for (int i = 0; i < 8; ++i)
      if (!number(tok[static_cast<std::size_t>(i)], v[i])) {
        if (issues) issues->push_back({line_no, "bad number '" + std::string(tok[static_cast<std::size_t>(i)]) + "'"});
        return;
      }
    if (!std::isfinite(v[0]) || v[0] < 0 || v[0] > 1e11) {
      if (issues) issues->push_back({line_no, "bad timestamp"});
      return;
    }
    TumPoseSample s;
    s.stamp = v[0];
    s.line = line_no;
    s.t = Eigen::Vector3d(v[1], v[2], v[3]);
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    bool finite = true;
    for (int i = 1; i < 8; ++i) finite = finite && std::isfinite(v[i]);
    const double n = finite ? q.norm() : 0.0;
    s.valid = finite && n > 1e-6 && std::abs(n - 1.0) < 0.1;  // far from unit: not a rotation
    s.q = s.valid ? Eigen::Quaterniond(q.coeffs() / n) : Eigen::Quaterniond::Identity();
    out.push_back(s);
  });
  std::stable_sort(out.begin(), out.end(), [](const TumPoseSample& a, const TumPoseSample& b) { return a.stamp < b.stamp; });
  return out;
}

bool interpolatePose(const std::vector<TumPoseSample>& s, double t, double max_gap, Eigen::Isometry3d& pose,
                     bool* invalid, double max_span, bool* gap) {
  if (invalid) *invalid = false;
  if (gap) *gap = false;
  if (s.empty() || !std::isfinite(t)) return false;
  auto it = std::lower_bound(s.begin(), s.end(), t, [](const TumPoseSample& a, double x) { return a.stamp < x; });
  const TumPoseSample* a = nullptr;
  const TumPoseSample* b = nullptr;
  if (it == s.begin()) {
    if (it->stamp - t > max_gap) return false;
    a = b = &*it;
  } else if (it == s.end()) {
    if (t - s.back().stamp > max_gap) return false;
    a = b = &s.back();
  } else if (it->stamp == t) {
    a = b = &*it;  // exactly on a sample: its neighbours do not matter
  } else {
    b = &*it;
    a = &*(it - 1);
  }
  if (!a->valid || !b->valid) {
    if (invalid) *invalid = true;
    return false;
  }
  const double span = b->stamp - a->stamp;
  if (max_span > 0.0 && span > max_span) {
    if (gap) *gap = true;
    return false;
  }
  const double w = span > 0 ? std::clamp((t - a->stamp) / span, 0.0, 1.0) : 0.0;
  pose = Eigen::Isometry3d::Identity();
  pose.linear() = a->q.slerp(w, b->q).normalized().toRotationMatrix();
  pose.translation() = (1 - w) * a->t + w * b->t;
  return true;
}

}  // namespace overstep::perception
