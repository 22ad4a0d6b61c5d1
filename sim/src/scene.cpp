// Scene geometry: triangle meshes, the SSV ground truth, step surfaces, per-object truth.
#include <algorithm>
#include <cmath>
#include <limits>

#include "overstep/sim/scene.hpp"

namespace overstep::sim {

using model::closestOnTriangle;
using model::convexHull2D;

const char* toString(ObjectKind k) {
  switch (k) {
    case ObjectKind::Box: return "box";
    case ObjectKind::Cylinder: return "cylinder";
    case ObjectKind::Sphere: return "sphere";
    case ObjectKind::Platform: return "platform";
    case ObjectKind::Stairs: return "stairs";
    case ObjectKind::Mesh: return "mesh";
  }
  return "?";
}

double CameraPath::duration() const {
  double len = 0.0;
  for (std::size_t i = 1; i < waypoints.size(); ++i)
    len += std::hypot(waypoints[i].x - waypoints[i - 1].x, waypoints[i].y - waypoints[i - 1].y);
  return speed > 0.0 ? len / speed : 0.0;
}

namespace {

constexpr double kPi = 3.14159265358979323846;
/// Every SSV of the ground truth is grown by this much so rounding never makes it smaller.
constexpr double kSafety = 1e-6;

TriangleMesh boxMesh(const Vec3& lo, const Vec3& hi) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
  // Outward, counter-clockwise seen from outside.
  const std::uint32_t f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                  {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : f) {
    m.triangles.push_back({t[0], t[1], t[2]});
    m.object.push_back(-1);
  }
  return m;
}

TriangleMesh cylinderMesh(double r, double len, int n) {
  TriangleMesh m;
  const double h = len / 2;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * kPi * i / n;
    m.vertices.emplace_back(r * std::cos(a), r * std::sin(a), -h);
    m.vertices.emplace_back(r * std::cos(a), r * std::sin(a), h);
  }
  const auto bc = static_cast<std::uint32_t>(m.vertices.size());
  m.vertices.emplace_back(0, 0, -h);
  m.vertices.emplace_back(0, 0, h);
  for (int i = 0; i < n; ++i) {
    const auto b0 = static_cast<std::uint32_t>(2 * i), t0 = b0 + 1;
    const auto b1 = static_cast<std::uint32_t>(2 * ((i + 1) % n)), t1 = b1 + 1;
    m.triangles.push_back({b0, b1, t1});
    m.triangles.push_back({b0, t1, t0});
    m.triangles.push_back({bc, b1, b0});
    m.triangles.push_back({bc + 1, t0, t1});
  }
  m.object.assign(m.triangles.size(), -1);
  return m;
}

TriangleMesh sphereMesh(double r, int n) {
  TriangleMesh m;
  const int rings = std::max(3, n / 2), segs = std::max(4, n);
  m.vertices.emplace_back(0, 0, -r);
  for (int i = 1; i < rings; ++i) {
    const double th = -kPi / 2 + kPi * i / rings;
    for (int j = 0; j < segs; ++j) {
      const double ph = 2 * kPi * j / segs;
      m.vertices.emplace_back(r * std::cos(th) * std::cos(ph), r * std::cos(th) * std::sin(ph), r * std::sin(th));
    }
  }
  m.vertices.emplace_back(0, 0, r);
  auto idx = [&](int ring, int seg) { return static_cast<std::uint32_t>(1 + (ring - 1) * segs + (seg % segs)); };
  const auto top = static_cast<std::uint32_t>(m.vertices.size() - 1);
  for (int j = 0; j < segs; ++j) m.triangles.push_back({0, idx(1, j + 1), idx(1, j)});
  for (int i = 1; i + 1 < rings; ++i)
    for (int j = 0; j < segs; ++j) {
      m.triangles.push_back({idx(i, j), idx(i, j + 1), idx(i + 1, j + 1)});
      m.triangles.push_back({idx(i, j), idx(i + 1, j + 1), idx(i + 1, j)});
    }
  for (int j = 0; j < segs; ++j) m.triangles.push_back({top, idx(rings - 1, j), idx(rings - 1, j + 1)});
  m.object.assign(m.triangles.size(), -1);
  return m;
}

/// Local (object-frame) mesh of an object.
TriangleMesh localMesh(const SceneObject& o, const GroundTruthOptions& opt) {
  switch (o.kind) {
    case ObjectKind::Box:
    case ObjectKind::Platform: return boxMesh(-o.size / 2, o.size / 2);
    case ObjectKind::Cylinder: return cylinderMesh(o.radius, o.length, opt.cylinder_segments);
    case ObjectKind::Sphere: return sphereMesh(o.radius, opt.sphere_segments);
    case ObjectKind::Stairs: {
      TriangleMesh m;
      for (int i = 0; i < o.count; ++i)
        m.append(boxMesh(Vec3(i * o.run, -o.width / 2, 0), Vec3((i + 1) * o.run, o.width / 2, (i + 1) * o.rise)), -1);
      return m;
    }
    case ObjectKind::Mesh: return o.local_mesh;
  }
  return {};
}

/// Box [lo, hi] in the frame T, covered by slabs of triangle-swept spheres.
void slabCover(const Eigen::Isometry3d& T, const Vec3& lo, const Vec3& hi, const GroundTruthOptions& opt,
               std::vector<Ssv>& out) {
  const Vec3 size = hi - lo;
  int k = 0;
  size.minCoeff(&k);
  const int a = (k + 1) % 3, b = (k + 2) % 3;
  const double inflation = std::max(opt.max_inflation, 1e-4);
  const double want = std::ceil(size[k] / (2 * inflation) - 1e-9);
  const int max_slabs = std::max(1, opt.max_slabs);
  const int n = want >= max_slabs ? max_slabs : want >= 1.0 ? static_cast<int>(want) : 1;
  const double t = size[k] / n;
  const double r = t / 2 + kSafety;
  for (int j = 0; j < n; ++j) {
    Vec3 c[4] = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
    for (int q = 0; q < 4; ++q) {
      c[q][k] = lo[k] + (j + 0.5) * t;
      c[q][a] = (q == 1 || q == 2) ? hi[a] : lo[a];
      c[q][b] = (q >= 2) ? hi[b] : lo[b];
      c[q] = T * c[q];
    }
    for (const Ssv& s : model::rectangleSsvs(c[0], c[1], c[2], c[3], r)) out.push_back(s);
  }
}

/// Clips polygon (x, y, z) to the axis-aligned rectangle [x0,x1]×[y0,y1] (Sutherland–Hodgman).
void clipToRect(std::vector<Vec3>& poly, double x0, double x1, double y0, double y1) {
  std::vector<Vec3> tmp;
  auto clip = [&](int axis, double bound, bool keep_less) {
    tmp.clear();
    const std::size_t n = poly.size();
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3& p = poly[i];
      const Vec3& q = poly[(i + 1) % n];
      const bool pin = keep_less ? p[axis] <= bound : p[axis] >= bound;
      const bool qin = keep_less ? q[axis] <= bound : q[axis] >= bound;
      if (pin) tmp.push_back(p);
      if (pin != qin) {
        const double s = (bound - p[axis]) / (q[axis] - p[axis]);
        tmp.push_back(p + s * (q - p));
      }
    }
    poly.swap(tmp);
  };
  clip(0, x0, false);
  if (!poly.empty()) clip(0, x1, true);
  if (!poly.empty()) clip(1, y0, false);
  if (!poly.empty()) clip(1, y1, true);
}

/// Mesh point-inside test by ray parity along +z, in the mesh's own frame.
bool insideClosedMesh(const TriangleMesh& m, const Vec3& p) {
  // A slightly tilted ray avoids hitting shared edges exactly.
  const Vec3 dir = Vec3(1e-4, 1.7e-4, 1.0).normalized();
  int crossings = 0;
  for (const auto& t : m.triangles) {
    const Vec3& a = m.vertices[t[0]];
    const Vec3& b = m.vertices[t[1]];
    const Vec3& c = m.vertices[t[2]];
    // Möller–Trumbore.
    const Vec3 e1 = b - a, e2 = c - a;
    const Vec3 h = dir.cross(e2);
    const double det = e1.dot(h);
    if (std::abs(det) < 1e-15) continue;
    const double inv = 1.0 / det;
    const Vec3 s = p - a;
    const double u = inv * s.dot(h);
    if (u < 0 || u > 1) continue;
    const Vec3 q = s.cross(e1);
    const double v = inv * dir.dot(q);
    if (v < 0 || u + v > 1) continue;
    if (inv * e2.dot(q) > 0) ++crossings;
  }
  return crossings % 2 == 1;
}

double distanceToMesh(const TriangleMesh& m, const Vec3& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& t : m.triangles)
    best = std::min(best, (closestOnTriangle(p, m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]) - p).norm());
  return best;
}

TriangleMesh transformed(const TriangleMesh& m, const Eigen::Isometry3d& T) {
  TriangleMesh out = m;
  for (auto& v : out.vertices) v = T * v;
  return out;
}

std::vector<Vec2> rectXY(const Eigen::Isometry3d& T, double x0, double x1, double y0, double y1) {
  std::vector<Vec2> r;
  for (const Vec3& c : {Vec3(x0, y0, 0), Vec3(x1, y0, 0), Vec3(x1, y1, 0), Vec3(x0, y1, 0)}) {
    const Vec3 w = T * c;
    r.emplace_back(w.x(), w.y());
  }
  return convexHull2D(r);
}

StepSurface horizontalSurface(std::uint32_t id, double z, const std::vector<Vec2>& poly) {
  StepSurface s;
  s.id = id;
  s.normal = Vec3::UnitZ();
  s.offset = z;
  for (const Vec2& p : poly) s.polygon.emplace_back(p.x(), p.y(), z);
  return s;
}

}  // namespace

TriangleMesh Scene::objectMesh(std::size_t index) const {
  const SceneObject& o = objects.at(index);
  TriangleMesh m = transformed(localMesh(o, options), o.pose);
  m.object.assign(m.triangles.size(), static_cast<std::int32_t>(index));
  return m;
}

TriangleMesh Scene::triangleMesh() const {
  TriangleMesh m;
  if (floor.present) {
    m.vertices = {Vec3(floor.x_min, floor.y_min, floor.z), Vec3(floor.x_max, floor.y_min, floor.z),
                  Vec3(floor.x_max, floor.y_max, floor.z), Vec3(floor.x_min, floor.y_max, floor.z)};
    m.triangles = {{0, 1, 2}, {0, 2, 3}};
    m.object = {-1, -1};
  }
  for (std::size_t i = 0; i < objects.size(); ++i) m.append(objectMesh(i), static_cast<std::int32_t>(i));
  return m;
}

std::vector<Ssv> Scene::objectSsvs(std::size_t index) const {
  const SceneObject& o = objects.at(index);
  std::vector<Ssv> out;
  switch (o.kind) {
    case ObjectKind::Box:
    case ObjectKind::Platform: slabCover(o.pose, -o.size / 2, o.size / 2, options, out); break;
    case ObjectKind::Sphere: out.push_back(Ssv::point(o.pose.translation(), o.radius + kSafety)); break;
    case ObjectKind::Cylinder: {
      const Vec3 c = o.pose.translation();
      const Vec3 h = o.axis * (o.length / 2);
      // A capsule over the full length encloses the rim; when the cylinder is much wider than
      // long (a disc), slabs are tighter.
      if (o.length >= o.radius) {
        out.push_back(Ssv::line(c - h, c + h, o.radius + kSafety));
      } else {
        // Disc: slabs of the square circumscribing the disc, in the cylinder's frame.
        slabCover(o.pose, Vec3(-o.radius, -o.radius, -o.length / 2), Vec3(o.radius, o.radius, o.length / 2),
                  options, out);
      }
      break;
    }
    case ObjectKind::Stairs:
      for (int i = 0; i < o.count; ++i)
        slabCover(o.pose, Vec3(i * o.run, -o.width / 2, 0), Vec3((i + 1) * o.run, o.width / 2, (i + 1) * o.rise),
                  options, out);
      break;
    case ObjectKind::Mesh: {
      // Columns on a grid over the mesh's bounding box; each column's z range is the exact range
      // of the mesh surface clipped to it, so (for a closed mesh) the solid in the column lies in
      // that box; each box is covered like a box.
      const TriangleMesh& m = o.local_mesh;
      Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
      for (const Vec3& v : m.vertices) { lo = lo.cwiseMin(v); hi = hi.cwiseMax(v); }
      const double cell = std::max(options.mesh_cell, 1e-3);
      // Counts are clamped as doubles before the cast (huge or degenerate extents stay defined).
      auto cells = [&](double extent) {
        const double c = std::ceil(extent / cell);
        return c >= 1.0 ? static_cast<int>(std::min(c, 16.0)) : 1;
      };
      const int nx = cells(hi.x() - lo.x()), ny = cells(hi.y() - lo.y());
      const double dx = std::max((hi.x() - lo.x()) / nx, 1e-9), dy = std::max((hi.y() - lo.y()) / ny, 1e-9);
      auto cellOf = [](double offset, double d, int n) {
        const double c = std::floor(offset / d);
        return !(c > 0.0) ? 0 : c >= n - 1 ? n - 1 : static_cast<int>(c);
      };
      std::vector<double> zmin(static_cast<std::size_t>(nx * ny), std::numeric_limits<double>::infinity());
      std::vector<double> zmax(zmin.size(), -std::numeric_limits<double>::infinity());
      std::vector<Vec3> poly;
      for (const auto& t : m.triangles) {
        Vec3 tlo = m.vertices[t[0]].cwiseMin(m.vertices[t[1]]).cwiseMin(m.vertices[t[2]]);
        Vec3 thi = m.vertices[t[0]].cwiseMax(m.vertices[t[1]]).cwiseMax(m.vertices[t[2]]);
        const int i0 = cellOf(tlo.x() - lo.x(), dx, nx), i1 = cellOf(thi.x() - lo.x(), dx, nx);
        const int j0 = cellOf(tlo.y() - lo.y(), dy, ny), j1 = cellOf(thi.y() - lo.y(), dy, ny);
        for (int i = i0; i <= i1; ++i)
          for (int j = j0; j <= j1; ++j) {
            poly = {m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]};
            clipToRect(poly, lo.x() + i * dx, lo.x() + (i + 1) * dx, lo.y() + j * dy, lo.y() + (j + 1) * dy);
            auto& a = zmin[static_cast<std::size_t>(i * ny + j)];
            auto& b = zmax[static_cast<std::size_t>(i * ny + j)];
            for (const Vec3& p : poly) { a = std::min(a, p.z()); b = std::max(b, p.z()); }
          }
      }
      for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j) {
          const auto c = static_cast<std::size_t>(i * ny + j);
          if (!(zmax[c] >= zmin[c])) continue;
          const double eps = 1e-7;
          slabCover(o.pose,
                    Vec3(lo.x() + i * dx - eps, lo.y() + j * dy - eps, zmin[c] - eps),
                    Vec3(lo.x() + (i + 1) * dx + eps, lo.y() + (j + 1) * dy + eps, zmax[c] + eps), options, out);
        }
      break;
    }
  }
  return out;
}

std::vector<Obstacle> Scene::obstacles() const {
  std::vector<Obstacle> out;
  out.reserve(objects.size());
  for (std::size_t i = 0; i < objects.size(); ++i) {
    Obstacle ob;
    ob.id = static_cast<std::uint32_t>(i + 1);
    ob.parts = objectSsvs(i);
    out.push_back(std::move(ob));
  }
  return out;
}

std::vector<StepSurface> Scene::stepSurfaces() const {
  std::vector<StepSurface> out;
  std::uint32_t id = kFloorSurfaceId;
  if (floor.present) {
    out.push_back(horizontalSurface(id, floor.z, {Vec2(floor.x_min, floor.y_min), Vec2(floor.x_max, floor.y_min),
                                                  Vec2(floor.x_max, floor.y_max), Vec2(floor.x_min, floor.y_max)}));
  }
  ++id;  // the floor's id is reserved even without a floor, so object ids do not shift
  for (const SceneObject& o : objects) {
    if (!o.steppable) continue;
    switch (o.kind) {
      case ObjectKind::Box:
      case ObjectKind::Platform: {
        const Vec3 h = o.size / 2;
        out.push_back(horizontalSurface(id++, (o.pose * Vec3(0, 0, h.z())).z(), rectXY(o.pose, -h.x(), h.x(), -h.y(), h.y())));
        break;
      }
      case ObjectKind::Stairs:
        for (int i = 0; i < o.count; ++i)
          out.push_back(horizontalSurface(id++, o.pose.translation().z() + (i + 1) * o.rise,
                                          rectXY(o.pose, i * o.run, (i + 1) * o.run, -o.width / 2, o.width / 2)));
        break;
      case ObjectKind::Mesh: {
        // The flat top of a steppable mesh: hull of the vertices within 5 mm of its highest point.
        double zt = -std::numeric_limits<double>::infinity();
        std::vector<Vec3> w;
        for (const Vec3& v : o.local_mesh.vertices) { w.push_back(o.pose * v); zt = std::max(zt, w.back().z()); }
        std::vector<Vec2> top;
        for (const Vec3& v : w)
          if (v.z() >= zt - 0.005) top.emplace_back(v.x(), v.y());
        auto hull = convexHull2D(top);
        if (hull.size() >= 3) out.push_back(horizontalSurface(id, zt, hull));
        ++id;
        break;
      }
      default: ++id; break;
    }
  }
  return out;
}

std::vector<ObjectTruth> Scene::objectTruth() const {
  std::vector<ObjectTruth> out;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const SceneObject& o = objects[i];
    ObjectTruth t;
    t.obstacle_id = static_cast<std::uint32_t>(i + 1);
    t.name = o.name;
    t.kind = o.kind;
    TriangleMesh m = objectMesh(i);
    t.bottom = std::numeric_limits<double>::infinity();
    t.top = -t.bottom;
    std::vector<Vec2> xy;
    for (const Vec3& v : m.vertices) {
      t.bottom = std::min(t.bottom, v.z());
      t.top = std::max(t.top, v.z());
      xy.emplace_back(v.x(), v.y());
    }
    if (o.kind == ObjectKind::Sphere) {  // exact extremes (the tessellation has poles, so equal)
      t.bottom = o.pose.translation().z() - o.radius;
      t.top = o.pose.translation().z() + o.radius;
    }
    t.height = t.top - floor.z;
    t.footprint = convexHull2D(std::move(xy));
    switch (o.kind) {
      case ObjectKind::Box:
      case ObjectKind::Platform: t.volume = o.size.prod(); break;
      case ObjectKind::Cylinder: t.volume = kPi * o.radius * o.radius * o.length; break;
      case ObjectKind::Sphere: t.volume = 4.0 / 3.0 * kPi * o.radius * o.radius * o.radius; break;
      case ObjectKind::Stairs: t.volume = o.run * o.width * o.rise * o.count * (o.count + 1) / 2.0; break;
      case ObjectKind::Mesh: t.volume = std::abs(m.volume()); break;
    }
    t.ssv_volume = ssvUnionVolume(objectSsvs(i), 40);
    out.push_back(std::move(t));
  }
  return out;
}

bool Scene::insideObject(std::size_t index, const Vec3& x, double tol) const {
  const SceneObject& o = objects.at(index);
  const Vec3 p = o.pose.inverse() * x;
  switch (o.kind) {
    case ObjectKind::Box:
    case ObjectKind::Platform: return (p.cwiseAbs() - o.size / 2).maxCoeff() <= tol;
    case ObjectKind::Sphere: return p.norm() <= o.radius + tol;
    case ObjectKind::Cylinder: return std::abs(p.z()) <= o.length / 2 + tol && std::hypot(p.x(), p.y()) <= o.radius + tol;
    case ObjectKind::Stairs: {
      if (p.x() < -tol || p.x() > o.count * o.run + tol || std::abs(p.y()) > o.width / 2 + tol || p.z() < -tol) return false;
      const double fs = std::floor((p.x() + tol) / o.run);
      const int step = !(fs > 0.0) ? 0 : fs >= o.count - 1 ? o.count - 1 : static_cast<int>(fs);
      return p.z() <= (step + 1) * o.rise + tol;
    }
    case ObjectKind::Mesh:
      if (insideClosedMesh(o.local_mesh, p)) return true;
      return tol > 0 && distanceToMesh(o.local_mesh, p) <= tol;
  }
  return false;
}

std::optional<std::size_t> Scene::objectAt(const Vec3& x) const {
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (insideObject(i, x)) return i;
  return std::nullopt;
}

double Scene::heightAt(double x, double y) const {
  double best = -std::numeric_limits<double>::infinity();
  if (floor.present && x >= floor.x_min && x <= floor.x_max && y >= floor.y_min && y <= floor.y_max) best = floor.z;
  const Vec2 q(x, y);
  for (std::size_t i = 0; i < objects.size(); ++i) {
    TriangleMesh m = objectMesh(i);
    for (const auto& t : m.triangles) {
      const Vec3 &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]];
      const double d = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
      if (std::abs(d) < 1e-14) continue;
      const double l1 = ((b.x() - q.x()) * (c.y() - q.y()) - (c.x() - q.x()) * (b.y() - q.y())) / d;
      const double l2 = ((c.x() - q.x()) * (a.y() - q.y()) - (a.x() - q.x()) * (c.y() - q.y())) / d;
      const double l3 = 1.0 - l1 - l2;
      if (l1 < -1e-12 || l2 < -1e-12 || l3 < -1e-12) continue;
      best = std::max(best, l1 * a.z() + l2 * b.z() + l3 * c.z());
    }
  }
  return best;
}

Scene Scene::at(double t) const {
  Scene s = *this;
  std::erase_if(s.objects, [t](const SceneObject& o) { return !o.existsAt(t); });
  return s;
}

bool Scene::timed() const {
  return std::any_of(objects.begin(), objects.end(), [](const SceneObject& o) { return o.timed(); });
}

std::optional<std::size_t> Scene::find(std::string_view object_name) const {
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (objects[i].name == object_name) return i;
  return std::nullopt;
}

}  // namespace overstep::sim
