// Scene files: every shipped scene parses; the ground-truth SSVs enclose every object (dense
// sampling, never under-approximate) and are tight; step surfaces, truth, inside tests.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace om = overstep::model;
namespace os = overstep::sim;
namespace fs = std::filesystem;

namespace {

fs::path scenesDir() { return fs::path(OVERSTEP_SOURCE_DIR) / "config" / "scenes"; }

std::vector<fs::path> shippedScenes() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(scenesDir()))
    if (e.path().extension() == ".yaml") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

bool insideAny(const std::vector<om::Ssv>& ssvs, const om::Vec3& x, double tol = 1e-9) {
  for (const auto& s : ssvs)
    if (om::ssvSignedDistance(s, x) <= tol) return true;
  return false;
}

/// Points on the object's surface (its triangles) and in its volume (a jittered grid).
std::vector<om::Vec3> samplesOf(const os::Scene& s, std::size_t i, std::mt19937& rng) {
  std::vector<om::Vec3> pts;
  os::TriangleMesh m = s.objectMesh(i);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  om::Vec3 lo = om::Vec3::Constant(1e300), hi = -lo;
  for (const auto& v : m.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
    pts.push_back(v);  // every vertex (box corners are the critical points)
  }
  for (const auto& t : m.triangles) {
    for (int k = 0; k < 40; ++k) {
      double a = u(rng), b = u(rng);
      if (a + b > 1) { a = 1 - a; b = 1 - b; }
      pts.push_back(m.vertices[t[0]] + a * (m.vertices[t[1]] - m.vertices[t[0]]) + b * (m.vertices[t[2]] - m.vertices[t[0]]));
    }
  }
  // Analytic surfaces, not only the tessellation (cylinders and spheres are round).
  const os::SceneObject& o = s.objects[i];
  if (o.kind == os::ObjectKind::Cylinder || o.kind == os::ObjectKind::Sphere) {
    for (int k = 0; k < 4000; ++k) {
      const double ph = 2 * M_PI * u(rng);
      if (o.kind == os::ObjectKind::Cylinder) {
        const double z = (u(rng) - 0.5) * o.length;
        const double r = k % 3 == 0 ? o.radius * std::sqrt(u(rng)) : o.radius;
        const double zz = k % 3 == 0 ? (u(rng) < 0.5 ? -0.5 : 0.5) * o.length : z;
        pts.push_back(o.pose * om::Vec3(r * std::cos(ph), r * std::sin(ph), zz));
      } else {
        const double cz = 2 * u(rng) - 1, sz = std::sqrt(1 - cz * cz);
        pts.push_back(o.pose * om::Vec3(o.radius * sz * std::cos(ph), o.radius * sz * std::sin(ph), o.radius * cz));
      }
    }
  }
  const int n = 24;
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b)
      for (int c = 0; c < n; ++c) {
        om::Vec3 x = lo + (hi - lo).cwiseProduct(om::Vec3((a + u(rng)) / n, (b + u(rng)) / n, (c + u(rng)) / n));
        if (s.insideObject(i, x)) pts.push_back(x);
      }
  return pts;
}

}  // namespace

TEST(Scene, EveryShippedSceneParses) {
  const auto files = shippedScenes();
  ASSERT_GE(files.size(), 6u);
  for (const char* name : {"flat_floor", "step_sequence", "complex_obstacle", "cluttered_course", "platform", "stairs"})
    EXPECT_TRUE(fs::exists(scenesDir() / (std::string(name) + ".yaml"))) << name;
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    os::Scene s;
    ASSERT_NO_THROW(s = os::loadScene(f));
    EXPECT_EQ(s.name, f.stem().string());
    EXPECT_EQ(s.obstacles().size(), s.objects.size());
    const auto surfaces = s.stepSurfaces();
    ASSERT_FALSE(surfaces.empty());
    EXPECT_EQ(surfaces.front().id, os::kFloorSurfaceId);
    EXPECT_FALSE(s.camera.waypoints.empty());
    const auto mesh = s.triangleMesh();
    EXPECT_EQ(mesh.object.size(), mesh.triangles.size());
    for (const auto& t : mesh.triangles)
      for (auto i : t) ASSERT_LT(i, mesh.vertices.size());
    // Obstacles stay realistic for a 0.26 m foot: nothing in the walking corridor is taller
    // than a step-over height unless it is steppable.
    for (const auto& t : s.objectTruth()) {
      EXPECT_GT(t.height, 0.0) << t.name;
      EXPECT_LT(t.height, 1.0) << t.name;
    }
  }
}

TEST(Scene, GroundTruthSsvsEncloseEveryObjectAndAreTight) {
  std::mt19937 rng(7);
  std::printf("  %-18s %-12s %-9s %5s %10s %10s %7s\n", "scene", "object", "kind", "ssvs", "volume", "ssv vol", "ratio");
  for (const auto& f : shippedScenes()) {
    const os::Scene s = os::loadScene(f);
    const auto truth = s.objectTruth();
    for (std::size_t i = 0; i < s.objects.size(); ++i) {
      SCOPED_TRACE(s.name + "/" + s.objects[i].name);
      const auto ssvs = s.objectSsvs(i);
      ASSERT_FALSE(ssvs.empty());
      const auto pts = samplesOf(s, i, rng);
      ASSERT_GT(pts.size(), 200u);
      std::size_t outside = 0;
      for (const auto& p : pts) outside += insideAny(ssvs, p) ? 0 : 1;
      EXPECT_EQ(outside, 0u) << "of " << pts.size() << " samples";
      const double ratio = truth[i].ssv_volume / truth[i].volume;
      std::printf("  %-18s %-12s %-9s %5zu %10.5f %10.5f %7.2f\n", s.name.c_str(), s.objects[i].name.c_str(),
                  os::toString(s.objects[i].kind), ssvs.size(), truth[i].volume, truth[i].ssv_volume, ratio);
      EXPECT_GE(ratio, 0.97);  // the grid estimate of the union volume is within a few %
      // Tight: thin or flat objects must not become huge spheres. Bounds by kind (measured
      // ratios are printed above).
      const double bound = s.objects[i].kind == os::ObjectKind::Sphere ? 1.1 : 3.2;
      EXPECT_LE(ratio, bound);
    }
  }
}

TEST(Scene, BoxCoverIsTriangleSweptAndInflatesAtMostMaxInflation) {
  const os::Scene s = os::parseScene(R"(
name: t
objects:
  - {type: box, name: b, centre: [1.0, 0.5], size: [0.6, 0.4, 0.3], yaw: 0.4}
)", "t.yaml");
  const auto ssvs = s.objectSsvs(0);
  for (const auto& v : ssvs) {
    EXPECT_EQ(v.type, om::SsvType::Triangle);
    EXPECT_LE(v.radius, s.options.max_inflation + 1e-5);
  }
  // A point 6 cm outside a face is outside the cover (at most max_inflation = 5 cm overshoot).
  const om::Vec3 out = s.objects[0].pose * om::Vec3(0.0, 0.0, 0.15 + 0.06);
  EXPECT_FALSE(insideAny(ssvs, out));
  const om::Vec3 out2 = s.objects[0].pose * om::Vec3(0.3 + 0.06, 0.0, 0.0);
  EXPECT_FALSE(insideAny(ssvs, out2));
}

TEST(Scene, StepSurfacesHaveStableIdsAndHeights) {
  const os::Scene st = os::loadScene(scenesDir() / "stairs.yaml");
  const auto surf = st.stepSurfaces();
  ASSERT_EQ(surf.size(), 5u);  // floor + 4 treads
  for (std::size_t i = 1; i < surf.size(); ++i) {
    EXPECT_EQ(surf[i].id, i + 1);
    EXPECT_NEAR(surf[i].offset, 0.12 * static_cast<double>(i), 1e-12);
    EXPECT_EQ(surf[i].polygon.size(), 4u);
    for (const auto& p : surf[i].polygon) EXPECT_NEAR(p.z(), surf[i].offset, 1e-12);
  }
  EXPECT_NEAR(st.heightAt(1.5 + 0.45, 0.0), 0.24, 1e-9);  // on the second tread
  EXPECT_NEAR(st.heightAt(0.5, 0.0), 0.0, 1e-12);
  // Same file, same ids.
  const auto again = os::loadScene(scenesDir() / "stairs.yaml").stepSurfaces();
  for (std::size_t i = 0; i < surf.size(); ++i) EXPECT_EQ(again[i].id, surf[i].id);

  const os::Scene pl = os::loadScene(scenesDir() / "platform.yaml");
  const auto ps = pl.stepSurfaces();
  ASSERT_EQ(ps.size(), 2u);
  EXPECT_NEAR(ps[1].offset, 0.12, 1e-12);
  // Polygons are counter-clockwise seen from above.
  double area = 0;
  for (std::size_t i = 0; i < ps[1].polygon.size(); ++i) {
    const auto& a = ps[1].polygon[i];
    const auto& b = ps[1].polygon[(i + 1) % ps[1].polygon.size()];
    area += a.x() * b.y() - b.x() * a.y();
  }
  EXPECT_NEAR(area / 2, 0.8 * 1.2, 1e-9);
}

TEST(Scene, InsideTestsPerKind) {
  const os::Scene s = os::parseScene(R"(
name: kinds
objects:
  - {type: box, name: box, centre: [0, 0], size: [0.4, 0.2, 0.1]}
  - {type: cylinder, name: cyl, centre: [2, 0], radius: 0.1, length: 0.5}
  - {type: cylinder, name: bar, centre: [4, 0], radius: 0.05, length: 1.0, axis: [0, 1, 0]}
  - {type: sphere, name: ball, centre: [6, 0], radius: 0.2}
  - {type: stairs, name: st, origin: [8, 0], count: 3, rise: 0.1, run: 0.3, width: 1}
  - {type: mesh, name: rock, file: meshes/complex_obstacle.obj, position: [10, 0]}
)", "kinds.yaml", scenesDir());
  EXPECT_TRUE(s.insideObject(0, {0.19, 0.09, 0.09}));
  EXPECT_FALSE(s.insideObject(0, {0.21, 0.0, 0.05}));
  EXPECT_NEAR(s.objects[0].pose.translation().z(), 0.05, 1e-12);  // rests on the floor
  EXPECT_TRUE(s.insideObject(1, {2.09, 0.0, 0.49}));
  EXPECT_FALSE(s.insideObject(1, {2.0, 0.0, 0.51}));
  EXPECT_NEAR(s.objects[2].pose.translation().z(), 0.05, 1e-12);  // lying bar rests on the floor
  EXPECT_TRUE(s.insideObject(2, {4.0, 0.49, 0.05}));
  EXPECT_FALSE(s.insideObject(2, {4.0, 0.0, 0.11}));
  EXPECT_TRUE(s.insideObject(3, {6.0, 0.0, 0.39}));
  EXPECT_FALSE(s.insideObject(3, {6.15, 0.15, 0.35}));
  EXPECT_TRUE(s.insideObject(4, {8.65, 0.0, 0.29}));
  EXPECT_FALSE(s.insideObject(4, {8.25, 0.0, 0.15}));
  EXPECT_TRUE(s.insideObject(5, {10.0, 0.0, 0.05}));
  EXPECT_FALSE(s.insideObject(5, {10.0, 0.0, 0.12}));
  EXPECT_EQ(s.objectAt({6.0, 0.0, 0.2}).value(), 3u);
  EXPECT_FALSE(s.objectAt({1.0, 1.0, 0.2}).has_value());
  const auto t = s.objectTruth();
  EXPECT_NEAR(t[0].height, 0.1, 1e-12);
  EXPECT_NEAR(t[2].height, 0.1, 1e-12);
  EXPECT_NEAR(t[3].height, 0.4, 1e-12);
  EXPECT_NEAR(t[4].height, 0.3, 1e-12);
  EXPECT_NEAR(t[5].height, 0.105, 1e-9);
  EXPECT_NEAR(t[4].volume, 0.3 * 1.0 * 0.1 * 6, 1e-12);
  // Mesh volume by the divergence theorem equals what the closed mesh encloses: cross-check
  // against a Monte-Carlo estimate with the inside test.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  int in = 0;
  const int n = 40000;
  for (int k = 0; k < n; ++k)
    in += s.insideObject(5, {10.0 - 0.12 + 0.24 * u(rng), -0.3 + 0.6 * u(rng), 0.11 * u(rng)}) ? 1 : 0;
  EXPECT_NEAR(0.24 * 0.6 * 0.11 * in / n, t[5].volume, 0.08 * t[5].volume);
  // Footprint of the box is its rotated rectangle.
  EXPECT_EQ(t[0].footprint.size(), 4u);
}

TEST(Scene, TriangleMeshIsClosedAndMatchesVolumes) {
  const os::Scene s = os::loadScene(scenesDir() / "cluttered_course.yaml");
  const auto truth = s.objectTruth();
  for (std::size_t i = 0; i < s.objects.size(); ++i) {
    const double v = s.objectMesh(i).volume();
    const double tol = (s.objects[i].kind == os::ObjectKind::Box) ? 1e-9 : 0.03 * truth[i].volume;  // tessellation
    EXPECT_NEAR(v, truth[i].volume, tol) << s.objects[i].name;
  }
}

// --- validation errors -------------------------------------------------------------------------
namespace {
std::string errorOf(const std::string& yaml) {
  try {
    os::parseScene(yaml, "bad.yaml", scenesDir());
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST(SceneErrors, UnknownKeySuggestsNearestWithPosition) {
  const std::string e = errorOf("name: x\nobjects:\n  - {type: box, name: a, centre: [0, 0], size: [1, 1, 1], stepable: true}\n");
  EXPECT_NE(e.find("bad.yaml:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("objects[0].stepable"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'steppable'"), std::string::npos) << e;
  const std::string top = errorOf("name: x\nflor: {x: [0, 1], y: [0, 1]}\n");
  EXPECT_NE(top.find("bad.yaml:2:1"), std::string::npos) << top;
  EXPECT_NE(top.find("did you mean 'floor'"), std::string::npos) << top;
}

TEST(SceneErrors, WrongTypesAndBadValues) {
  auto has = [](const std::string& e, const char* what) { return e.find(what) != std::string::npos; };
  std::string e = errorOf("name: x\nobjects:\n  - type: box\n    centre: [0, 0]\n    size: big\n");
  EXPECT_TRUE(has(e, "bad.yaml:5:11")) << e;
  EXPECT_TRUE(has(e, "objects[0].size")) << e;
  EXPECT_TRUE(has(e, "expected a list")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: sphere, centre: [0, 0], radius: -0.1}\n");
  EXPECT_TRUE(has(e, "objects[0].radius: must be > 0")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: boxx, centre: [0, 0]}\n");
  EXPECT_TRUE(has(e, "did you mean 'box'")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: box, centre: [0, 0, 0, 0], size: [1, 1, 1]}\n");
  EXPECT_TRUE(has(e, "expected 2 or 3 numbers")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: box, centre: [0, zero], size: [1, 1, 1]}\n");
  EXPECT_TRUE(has(e, "objects[0].centre[1]: expected a number, got 'zero'")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: stairs, origin: [0, 0], count: 2.5, rise: 0.1, run: 0.3, width: 1}\n");
  EXPECT_TRUE(has(e, "objects[0].count: expected an integer")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: box, name: a, centre: [0, 0], size: [1, 1, 1]}\n  - {type: box, name: a, centre: [2, 0], size: [1, 1, 1]}\n");
  EXPECT_TRUE(has(e, "duplicate object name 'a'")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: box, centre: [0, 0], size: [1, 1, 1], steppable: maybe}\n");
  EXPECT_TRUE(has(e, "expected true or false")) << e;
  e = errorOf("name: x\nfloor: {x: [1, 0], y: [0, 1]}\n");
  EXPECT_TRUE(has(e, "floor.x: must be [min, max]")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: platform, centre: [0, 0], size: [1, 1, 0.1], steppable: false}\n");
  EXPECT_TRUE(has(e, "always steppable")) << e;
  e = errorOf("name: x\ncamera: {pitch: 2.0}\n");
  EXPECT_TRUE(has(e, "camera.pitch")) << e;
  e = errorOf("name: x\nobjects:\n  - {type: box, centre: [0, 0], size: [1, .nan, 1]}\n");
  EXPECT_TRUE(has(e, "finite")) << e;
  e = errorOf("objects: []\n");
  EXPECT_TRUE(has(e, "name: missing required key")) << e;
  e = errorOf("name: x\nobjects: {a: 1}\n");
  EXPECT_TRUE(has(e, "objects: expected a list")) << e;
  e = errorOf("name: [x\n");  // YAML syntax error keeps its position
  EXPECT_TRUE(has(e, "bad.yaml:")) << e;
  e = errorOf("");
  EXPECT_TRUE(has(e, "empty scene file")) << e;
}

TEST(SceneErrors, MeshErrorsNameTheObjFileAndLine) {
  auto has = [](const std::string& e, const char* what) { return e.find(what) != std::string::npos; };
  std::string e = errorOf("name: x\nobjects:\n  - {type: mesh, file: meshes/nope.obj, position: [0, 0]}\n");
  EXPECT_TRUE(has(e, "bad.yaml:3:")) << e;
  EXPECT_TRUE(has(e, "nope.obj")) << e;
  const fs::path dir = fs::temp_directory_path() / "overstep_scene_test";
  fs::create_directories(dir);
  {
    std::FILE* f = std::fopen((dir / "bad.obj").c_str(), "w");
    std::fputs("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", f);
    std::fclose(f);
  }
  try {
    os::parseScene("name: x\nobjects:\n  - {type: mesh, file: bad.obj, position: [0, 0]}\n", "m.yaml", dir);
    FAIL() << "no error";
  } catch (const std::runtime_error& ex) {
    EXPECT_TRUE(has(ex.what(), "bad.obj:4: face index 7 out of range")) << ex.what();
  }
  EXPECT_THROW(os::parseObj("v 0 0\n", "x.obj"), std::runtime_error);
  EXPECT_THROW(os::parseObj("v 0 0 0\nf 1 1\n", "x.obj"), std::runtime_error);
  const auto quad = os::parseObj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 4/1\nf -4 -3 -2\n", "q.obj");
  EXPECT_EQ(quad.triangles.size(), 3u);
  fs::remove_all(dir);
}
