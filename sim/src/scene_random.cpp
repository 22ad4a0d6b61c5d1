#include "overstep/sim/scene_random.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>

namespace overstep::sim {

const char* toString(SceneDifficulty d) {
  switch (d) {
    case SceneDifficulty::Easy: return "easy";
    case SceneDifficulty::Medium: return "medium";
    case SceneDifficulty::Hard: return "hard";
  }
  return "?";
}

SceneDifficulty parseSceneDifficulty(std::string_view s) {
  if (s == "easy") return SceneDifficulty::Easy;
  if (s == "medium") return SceneDifficulty::Medium;
  if (s == "hard") return SceneDifficulty::Hard;
  throw std::invalid_argument("unknown difficulty '" + std::string(s) + "' (easy, medium, hard)");
}

namespace {

// Uniform sampling written out, so a seed gives the same scene with every standard library
// (std::uniform_real_distribution's algorithm is implementation-defined).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : g_(seed) {}
  double uniform(double lo, double hi) {
    const double u = static_cast<double>(g_() >> 11) * 0x1.0p-53;
    return lo + (hi - lo) * u;
  }
  int integer(int lo, int hi) {  // inclusive
    return lo + static_cast<int>(g_() % static_cast<std::uint64_t>(hi - lo + 1));
  }
  bool coin() { return (g_() >> 63) != 0; }

 private:
  std::mt19937_64 g_;
};

struct Ranges {
  int boxes, bars, cylinders, balls, platforms, stairs, gaps, turns;
  double platform_h_lo, platform_h_hi;
  double bar_r_lo, bar_r_hi;
  double gap_lo, gap_hi;
  int stair_count_hi;
  double rise_lo, rise_hi;
  double turn_lo, turn_hi;
};

Ranges ranges(SceneDifficulty d) {
  switch (d) {
    case SceneDifficulty::Easy:
      return {3, 1, 2, 1, 1, 0, 0, 0, 0.04, 0.08, 0.02, 0.03, 0.10, 0.15, 2, 0.06, 0.08, 0.3, 0.6};
    case SceneDifficulty::Medium:
      return {5, 1, 3, 2, 1, 1, 1, 1, 0.05, 0.12, 0.02, 0.04, 0.10, 0.20, 3, 0.08, 0.12, 0.4, 0.9};
    case SceneDifficulty::Hard:
      return {8, 2, 4, 3, 2, 1, 1, 2, 0.08, 0.15, 0.03, 0.05, 0.15, 0.25, 4, 0.10, 0.12, 0.5, 1.1};
  }
  return ranges(SceneDifficulty::Medium);
}

enum class FeatureKind { Bar, Platform, Gap, Stairs };

struct Feature {
  FeatureKind kind;
  double length = 0;  // along the route
  // Parameters (meaning per kind).
  double a = 0, b = 0, c = 0, d = 0;
  int n = 0;
};

std::string num(double v) {
  if (std::fabs(v) < 5e-4) v = 0.0;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", v);
  return buf;
}

std::string color(Rng& rng) {
  return "[" + num(rng.uniform(0.25, 0.9)) + ", " + num(rng.uniform(0.25, 0.9)) + ", " + num(rng.uniform(0.25, 0.9)) + "]";
}

double segmentDistance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double l2 = ab.squaredNorm();
  const double t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

struct Clutter {
  Vec2 centre;
  double radius;  // of the footprint's circumscribed circle
};

}  // namespace

std::string generateRandomScene(const RandomSceneOptions& o, RandomSceneLayout* layout) {
  if (o.lane_width <= 0.3 || o.clearance < 0 || o.spacing < 0.3)
    throw std::invalid_argument("random scene: lane_width must be > 0.3 m, clearance >= 0, spacing >= 0.3 m");
  const Ranges R = ranges(o.difficulty);
  auto pick = [](int v, int def) { return v >= 0 ? v : def; };
  const int n_boxes = pick(o.boxes, R.boxes), n_bars = pick(o.bars, R.bars), n_cyl = pick(o.cylinders, R.cylinders),
            n_balls = pick(o.balls, R.balls), n_plat = pick(o.platforms, R.platforms), n_stairs = pick(o.stairs, R.stairs),
            n_gaps = pick(o.gaps, R.gaps), n_turns = pick(o.turns, R.turns);
  for (int v : {n_boxes, n_bars, n_cyl, n_balls, n_plat, n_stairs, n_gaps, n_turns})
    if (v > 50) throw std::invalid_argument("random scene: at most 50 objects of one kind");
  Rng rng(o.seed);

  // 1. Route features, in random order.
  std::vector<Feature> features;
  for (int k = 0; k < n_bars; ++k) {
    Feature f{FeatureKind::Bar};
    f.a = rng.uniform(R.bar_r_lo, R.bar_r_hi);  // radius
    f.length = 2 * f.a;
    features.push_back(f);
  }
  for (int k = 0; k < n_plat; ++k) {
    Feature f{FeatureKind::Platform};
    f.length = rng.uniform(0.6, 1.2);
    f.a = rng.uniform(R.platform_h_lo, R.platform_h_hi);  // height
    features.push_back(f);
  }
  for (int k = 0; k < n_gaps; ++k) {
    Feature f{FeatureKind::Gap};
    f.a = rng.uniform(0.5, 0.8);                  // first platform length
    f.b = rng.uniform(R.gap_lo, R.gap_hi);        // gap
    f.c = rng.uniform(0.5, 0.8);                  // second platform length
    f.d = rng.uniform(0.05, 0.10);                // height of both
    f.length = f.a + f.b + f.c;
    features.push_back(f);
  }
  for (int k = 0; k < n_stairs; ++k) {
    Feature f{FeatureKind::Stairs};
    f.n = rng.integer(2, R.stair_count_hi);
    f.a = rng.uniform(R.rise_lo, R.rise_hi);  // rise
    f.b = rng.uniform(0.28, 0.34);            // run
    f.c = rng.uniform(0.6, 0.9);              // landing length
    f.length = 2 * f.n * f.b + f.c;
    features.push_back(f);
  }
  for (std::size_t k = features.size(); k > 1; --k)
    std::swap(features[k - 1], features[static_cast<std::size_t>(rng.integer(0, static_cast<int>(k) - 1))]);

  // 2. Segments: features dealt round-robin; each segment long enough for its features.
  const int n_seg = n_turns + 1;
  std::vector<std::vector<std::size_t>> per_seg(static_cast<std::size_t>(n_seg));
  for (std::size_t k = 0; k < features.size(); ++k) per_seg[k % static_cast<std::size_t>(n_seg)].push_back(k);
  constexpr double kCornerRoom = 0.8;  // m between a corner and the nearest feature
  std::vector<Pose2D> route;
  route.push_back({0.0, 0.0, 0.0});
  double heading = 0.0;
  struct Placed { std::size_t feature; Vec2 at; double yaw; };  // at: start of the feature on the route
  std::vector<Placed> placed;
  for (int s = 0; s < n_seg; ++s) {
    const auto& fs = per_seg[static_cast<std::size_t>(s)];
    const double lead = s == 0 ? o.clearance + 0.4 : kCornerRoom;
    const double tail = s == n_seg - 1 ? o.clearance + 0.4 : kCornerRoom;
    double len = lead + tail;
    for (std::size_t k = 0; k < fs.size(); ++k) len += features[fs[k]].length + (k > 0 ? o.spacing : 0.0);
    len = std::max(len, 2.0) + rng.uniform(0.0, 0.8);
    const Vec2 a(route.back().x, route.back().y), dir(std::cos(heading), std::sin(heading));
    route.back().yaw = heading;
    // Spread the spare length over the gaps between features.
    double used = lead + tail;
    for (std::size_t k = 0; k < fs.size(); ++k) used += features[fs[k]].length;
    const double slack = (len - used) / static_cast<double>(fs.size() + 1);
    double at = lead + (fs.empty() ? 0.0 : 0.5 * slack);
    for (std::size_t k = 0; k < fs.size(); ++k) {
      placed.push_back({fs[k], a + at * dir, heading});
      at += features[fs[k]].length + slack;
    }
    const Vec2 b = a + len * dir;
    if (s + 1 < n_seg) {
      const double turn = rng.uniform(R.turn_lo, R.turn_hi) * (rng.coin() ? 1.0 : -1.0);
      heading += turn;
      route.push_back({b.x(), b.y(), heading});
    } else {
      route.push_back({b.x(), b.y(), heading});
    }
  }

  // 3. Floor around the route.
  constexpr double kMargin = 2.2;
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
  for (const auto& p : route) {
    x0 = std::min(x0, p.x); x1 = std::max(x1, p.x);
    y0 = std::min(y0, p.y); y1 = std::max(y1, p.y);
  }
  x0 -= kMargin; x1 += kMargin; y0 -= kMargin; y1 += kMargin;

  auto laneDistance = [&](const Vec2& p) {
    double d = 1e9;
    for (std::size_t k = 0; k + 1 < route.size(); ++k)
      d = std::min(d, segmentDistance(p, Vec2(route[k].x, route[k].y), Vec2(route[k + 1].x, route[k + 1].y)));
    return d;
  };
  double total = 0;
  std::vector<double> cum{0.0};
  for (std::size_t k = 0; k + 1 < route.size(); ++k) {
    total += std::hypot(route[k + 1].x - route[k].x, route[k + 1].y - route[k].y);
    cum.push_back(total);
  }
  auto along = [&](double s, Vec2& p, Vec2& dir) {
    std::size_t k = 0;
    while (k + 2 < cum.size() && cum[k + 1] < s) ++k;
    const Vec2 a(route[k].x, route[k].y), b(route[k + 1].x, route[k + 1].y);
    dir = (b - a).normalized();
    p = a + (s - cum[k]) * dir;
  };

  // 4. Text.
  std::string y;
  const std::string name = std::string("random_") + toString(o.difficulty) + "_" + std::to_string(o.seed);
  y += "# Generated by `overstep scene --random --seed " + std::to_string(o.seed) + " --difficulty " +
       toString(o.difficulty) + "`.\n";
  y += "name: " + name + "\n";
  y += "description: Random " + std::string(toString(o.difficulty)) + " scene, seed " + std::to_string(o.seed) + ", " +
       std::to_string(n_turns) + " turns, route " + num(total) + " m.\n";
  y += "floor: {x: [" + num(x0) + ", " + num(x1) + "], y: [" + num(y0) + ", " + num(y1) + "]}\n";
  y += "start: {x: " + num(route.front().x) + ", y: " + num(route.front().y) + ", yaw: " + num(route.front().yaw) + "}\n";
  y += "goal: {x: " + num(route.back().x) + ", y: " + num(route.back().y) + ", yaw: " + num(route.back().yaw) + "}\n";
  y += "camera: {height: 1.6, pitch: 0.65, speed: 0.3, rate: 30, path: [";
  for (std::size_t k = 0; k < route.size(); ++k)
    y += std::string(k ? ", " : "") + "[" + num(route[k].x) + ", " + num(route[k].y) + ", " + num(route[k].yaw) + "]";
  y += "]}\n";
  y += "objects:\n";
  const std::size_t objects_at = y.size() - 1;
  int counter = 0;
  auto obj = [&](const std::string& kind, const std::string& body) {
    y += "  - {type: " + kind + ", name: " + kind + "_" + std::to_string(++counter) + ", " + body + "}\n";
  };
  auto xy = [](const Vec2& p) { return "[" + num(p.x()) + ", " + num(p.y()) + "]"; };
  const double feature_width_lo = o.lane_width, feature_width_hi = o.lane_width + 0.3;
  for (const auto& pl : placed) {
    const Feature& f = features[pl.feature];
    const Vec2 dir(std::cos(pl.yaw), std::sin(pl.yaw)), side(-dir.y(), dir.x());
    const double width = rng.uniform(feature_width_lo, feature_width_hi);
    switch (f.kind) {
      case FeatureKind::Bar:
        obj("cylinder", "centre: " + xy(pl.at + f.a * dir) + ", axis: [" + num(side.x()) + ", " + num(side.y()) +
                            ", 0.0], radius: " + num(f.a) + ", length: " + num(width + 0.2) + ", color: " + color(rng));
        break;
      case FeatureKind::Platform:
        obj("platform", "centre: " + xy(pl.at + 0.5 * f.length * dir) + ", size: [" + num(f.length) + ", " + num(width) +
                            ", " + num(f.a) + "], yaw: " + num(pl.yaw) + ", color: " + color(rng));
        break;
      case FeatureKind::Gap:
        obj("platform", "centre: " + xy(pl.at + 0.5 * f.a * dir) + ", size: [" + num(f.a) + ", " + num(width) + ", " +
                            num(f.d) + "], yaw: " + num(pl.yaw) + ", color: " + color(rng));
        obj("platform", "centre: " + xy(pl.at + (f.a + f.b + 0.5 * f.c) * dir) + ", size: [" + num(f.c) + ", " +
                            num(width) + ", " + num(f.d) + "], yaw: " + num(pl.yaw) + ", color: " + color(rng));
        break;
      case FeatureKind::Stairs: {
        const double flight = f.n * f.b, top = f.n * f.a;
        const std::string col = color(rng);
        const std::string steps = ", count: " + std::to_string(f.n) + ", rise: " + num(f.a) + ", run: " + num(f.b) +
                                  ", width: " + num(width) + ", color: " + col;
        obj("stairs", "origin: " + xy(pl.at) + ", yaw: " + num(pl.yaw) + steps);
        obj("platform", "centre: " + xy(pl.at + (flight + 0.5 * f.c) * dir) + ", size: [" + num(f.c) + ", " + num(width) +
                            ", " + num(top) + "], yaw: " + num(pl.yaw) + ", color: " + col);
        obj("stairs", "origin: " + xy(pl.at + (2 * flight + f.c) * dir) + ", yaw: " + num(pl.yaw + M_PI) + steps);
        break;
      }
    }
  }
  // 5. Clutter beside the lane.
  const double free_half = 0.5 * feature_width_hi + 0.1;
  std::vector<Clutter> clutter;
  const Vec2 start(route.front().x, route.front().y), goal(route.back().x, route.back().y);
  enum { kBox, kCyl, kBall };
  std::vector<int> kinds;
  for (int k = 0; k < n_boxes; ++k) kinds.push_back(kBox);
  for (int k = 0; k < n_cyl; ++k) kinds.push_back(kCyl);
  for (int k = 0; k < n_balls; ++k) kinds.push_back(kBall);
  int placed_clutter = 0;
  for (int kind : kinds) {
    // Dimensions first (a failed placement keeps them: the stream stays aligned per object).
    double sx = 0, sy = 0, sz = 0, r = 0, len = 0, yaw = 0;
    double footprint = 0;
    if (kind == kBox) {
      sx = rng.uniform(0.15, 0.6); sy = rng.uniform(0.15, 0.6); sz = rng.uniform(0.08, 0.6); yaw = rng.uniform(-M_PI, M_PI);
      footprint = 0.5 * std::hypot(sx, sy);
    } else if (kind == kCyl) {
      r = rng.uniform(0.05, 0.2); len = rng.uniform(0.3, 0.9);
      footprint = r;
    } else {
      r = rng.uniform(0.08, 0.2);
      footprint = r;
    }
    bool ok = false;
    Vec2 c;
    for (int attempt = 0; attempt < 200 && !ok; ++attempt) {
      Vec2 p, dir;
      along(rng.uniform(0.0, total), p, dir);
      const double off = free_half + footprint + rng.uniform(0.05, 1.2);
      c = p + (rng.coin() ? off : -off) * Vec2(-dir.y(), dir.x());
      if (c.x() - footprint < x0 + 0.2 || c.x() + footprint > x1 - 0.2 || c.y() - footprint < y0 + 0.2 ||
          c.y() + footprint > y1 - 0.2)
        continue;
      if (laneDistance(c) < free_half + footprint) continue;
      if ((c - start).norm() < o.clearance + footprint || (c - goal).norm() < o.clearance + footprint) continue;
      ok = std::all_of(clutter.begin(), clutter.end(),
                       [&](const Clutter& q) { return (q.centre - c).norm() >= q.radius + footprint + 0.15; });
    }
    if (!ok) continue;
    clutter.push_back({c, footprint});
    ++placed_clutter;
    if (kind == kBox)
      obj("box", "centre: " + xy(c) + ", size: [" + num(sx) + ", " + num(sy) + ", " + num(sz) + "], yaw: " + num(yaw) +
                     ", color: " + color(rng));
    else if (kind == kCyl)
      obj("cylinder", "centre: " + xy(c) + ", radius: " + num(r) + ", length: " + num(len) + ", color: " + color(rng));
    else
      obj("sphere", "centre: " + xy(c) + ", radius: " + num(r) + ", color: " + color(rng));
  }
  if (counter == 0) y.insert(objects_at, " []");
  if (layout) {
    layout->route = route;
    layout->lane_width = 2 * free_half;
    layout->clearance = o.clearance;
    layout->placed_clutter = placed_clutter;
    layout->requested_clutter = static_cast<int>(kinds.size());
  }
  return y;
}

}  // namespace overstep::sim
