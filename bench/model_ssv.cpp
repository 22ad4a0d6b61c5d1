// SSV distance benchmarks. The capsule–capsule (line–line) query with witness points runs side by
// side with FCL's capsule distance with nearest points, in this binary, on the same random inputs:
//   BM_LineLine_Overstep            our distance(Ssv, Ssv) (type dispatch included)
//   BM_LineLine_OverstepDirect      distanceLineLine(...) (no dispatch)
//   BM_LineLine_FclDistance         fcl::distance(capsule, tf, capsule, tf, request{nearest points})
//   BM_LineLine_FclKernel           fcl::detail::capsuleCapsuleDistance (FCL's analytic kernel alone)
// The throughput ratio is printed as a counter ("ratio_vs_fcl") by BM_LineLine_Ratio, which times
// both in the same loop on the same inputs. Further: triangle–capsule, triangle–triangle, the lola
// self-collision sweep and a world query with 100 obstacles (collision model/world benchmarks).
#include <benchmark/benchmark.h>

#include <fcl/geometry/shape/capsule.h>
#include <fcl/narrowphase/detail/primitive_shape_algorithm/capsule_capsule.h>
#include <fcl/narrowphase/distance.h>

#include <time.h>

#include <chrono>
#include <random>
#include <vector>

#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/ssv.hpp"

namespace om = overstep::model;
using om::Ssv;
using om::Vec3;

namespace {

constexpr int kN = 1024;

struct Inputs {
  std::vector<Ssv> a, b;
  std::vector<fcl::Capsuled> ca, cb;
  std::vector<fcl::Transform3d> ta, tb;
};

fcl::Transform3d capsuleTransform(const Vec3& p, const Vec3& q) {
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.linear() = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), (q - p).normalized()).toRotationMatrix();
  tf.translation() = 0.5 * (p + q);
  return tf;
}

const Inputs& capsuleInputs() {
  static const Inputs in = [] {
    Inputs r;
    std::mt19937_64 g(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0), rad(0.02, 0.15);
    auto v = [&] { return Vec3(u(g), u(g), u(g)); };
    for (int k = 0; k < kN; ++k) {
      Vec3 a0 = v(), a1 = v(), b0 = v(), b1 = v();
      const double ra = rad(g), rb = rad(g);
      r.a.push_back(Ssv::line(a0, a1, ra));
      r.b.push_back(Ssv::line(b0, b1, rb));
      r.ca.emplace_back(ra, (a1 - a0).norm());
      r.cb.emplace_back(rb, (b1 - b0).norm());
      r.ta.push_back(capsuleTransform(a0, a1));
      r.tb.push_back(capsuleTransform(b0, b1));
    }
    return r;
  }();
  return in;
}

std::vector<Ssv> randomSsvs(om::SsvType t, unsigned seed) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0), rad(0.02, 0.15);
  auto v = [&] { return Vec3(u(g), u(g), u(g)); };
  std::vector<Ssv> out;
  for (int k = 0; k < kN; ++k) {
    if (t == om::SsvType::Triangle)
      out.push_back(Ssv::triangle(v(), v(), v(), rad(g)));
    else if (t == om::SsvType::Line)
      out.push_back(Ssv::line(v(), v(), rad(g)));
    else
      out.push_back(Ssv::point(v(), rad(g)));
  }
  return out;
}

void BM_LineLine_Overstep(benchmark::State& st) {
  const Inputs& in = capsuleInputs();
  std::size_t i = 0;
  for (auto _ : st) {
    om::SsvDistance r = om::distance(in.a[i], in.b[i]);
    benchmark::DoNotOptimize(r);
    i = (i + 1) & (kN - 1);
  }
  st.SetItemsProcessed(st.iterations());
}
BENCHMARK(BM_LineLine_Overstep);

void BM_LineLine_OverstepDirect(benchmark::State& st) {
  const Inputs& in = capsuleInputs();
  std::size_t i = 0;
  for (auto _ : st) {
    const Ssv& a = in.a[i];
    const Ssv& b = in.b[i];
    om::SsvDistance r = om::distanceLineLine(a.p[0], a.p[1], a.radius, b.p[0], b.p[1], b.radius);
    benchmark::DoNotOptimize(r);
    i = (i + 1) & (kN - 1);
  }
  st.SetItemsProcessed(st.iterations());
}
BENCHMARK(BM_LineLine_OverstepDirect);

void BM_LineLine_FclDistance(benchmark::State& st) {
  const Inputs& in = capsuleInputs();
  fcl::DistanceRequestd req;
  req.enable_nearest_points = true;
  fcl::DistanceResultd res;
  std::size_t i = 0;
  for (auto _ : st) {
    res.clear();
    fcl::distance(&in.ca[i], in.ta[i], &in.cb[i], in.tb[i], req, res);
    benchmark::DoNotOptimize(res);
    i = (i + 1) & (kN - 1);
  }
  st.SetItemsProcessed(st.iterations());
}
BENCHMARK(BM_LineLine_FclDistance);

void BM_LineLine_FclKernel(benchmark::State& st) {
  const Inputs& in = capsuleInputs();
  std::size_t i = 0;
  for (auto _ : st) {
    double d;
    Vec3 p1, p2;
    fcl::detail::capsuleCapsuleDistance(in.ca[i], in.ta[i], in.cb[i], in.tb[i], &d, &p1, &p2);
    benchmark::DoNotOptimize(d);
    benchmark::DoNotOptimize(p1);
    benchmark::DoNotOptimize(p2);
    i = (i + 1) & (kN - 1);
  }
  st.SetItemsProcessed(st.iterations());
}
BENCHMARK(BM_LineLine_FclKernel);

/// Both in one loop, timed manually over the whole input set: the ratio FCL time / our time is the
/// throughput ratio (target >= 3).
void BM_LineLine_Ratio(benchmark::State& st) {
  const Inputs& in = capsuleInputs();
  fcl::DistanceRequestd req;
  req.enable_nearest_points = true;
  fcl::DistanceResultd res;
  double t_ours = 0.0, t_fcl = 0.0;
  // Thread CPU time: on a shared machine wall time mostly measures the other processes.
  struct Clock {
    static double now() {
      timespec ts;
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
      return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
    }
  };
  for (auto _ : st) {
    const double t0 = Clock::now();
    for (int i = 0; i < kN; ++i) {
      om::SsvDistance r = om::distance(in.a[i], in.b[i]);
      benchmark::DoNotOptimize(r);
    }
    const double t1 = Clock::now();
    for (int i = 0; i < kN; ++i) {
      res.clear();
      fcl::distance(&in.ca[i], in.ta[i], &in.cb[i], in.tb[i], req, res);
      benchmark::DoNotOptimize(res);
    }
    const double t2 = Clock::now();
    t_ours += t1 - t0;
    t_fcl += t2 - t1;
  }
  const double n = static_cast<double>(st.iterations()) * kN;
  st.counters["ours_ns"] = 1e9 * t_ours / n;
  st.counters["fcl_ns"] = 1e9 * t_fcl / n;
  st.counters["ratio_vs_fcl"] = t_fcl / t_ours;
}
BENCHMARK(BM_LineLine_Ratio);

void pairBench(benchmark::State& st, om::SsvType ta, om::SsvType tb) {
  static std::vector<Ssv> cache[3][2];
  auto& A = cache[static_cast<int>(ta)][0];
  auto& B = cache[static_cast<int>(tb)][1];
  if (A.empty()) A = randomSsvs(ta, 11 + static_cast<unsigned>(ta));
  if (B.empty()) B = randomSsvs(tb, 23 + static_cast<unsigned>(tb));
  std::size_t i = 0;
  for (auto _ : st) {
    om::SsvDistance r = om::distance(A[i], B[i]);
    benchmark::DoNotOptimize(r);
    i = (i + 1) & (kN - 1);
  }
  st.SetItemsProcessed(st.iterations());
}
void BM_PointLine(benchmark::State& st) { pairBench(st, om::SsvType::Point, om::SsvType::Line); }
void BM_PointTriangle(benchmark::State& st) { pairBench(st, om::SsvType::Point, om::SsvType::Triangle); }
void BM_TriangleCapsule(benchmark::State& st) { pairBench(st, om::SsvType::Triangle, om::SsvType::Line); }
void BM_TriangleTriangle(benchmark::State& st) { pairBench(st, om::SsvType::Triangle, om::SsvType::Triangle); }
BENCHMARK(BM_PointLine);
BENCHMARK(BM_PointTriangle);
BENCHMARK(BM_TriangleCapsule);
BENCHMARK(BM_TriangleTriangle);

// ---- robot collision model ---------------------------------------------------------------------

struct LolaFixture {
  om::Model model = om::loadRobot("lola");
  om::CollisionModel cmodel = om::CollisionModel::load(model);
  om::Data data{model};
  om::CollisionData cdata{cmodel};
  LolaFixture() { om::forwardKinematics(model, data, model.qComfort()); }
};

LolaFixture& lola() {
  static LolaFixture f;
  return f;
}

/// All self pairs of lola: world-frame update of every SSV plus every pair distance (no gradients).
void BM_LolaSelfSweep(benchmark::State& st) {
  LolaFixture& f = lola();
  for (auto _ : st) {
    om::updateCollisionGeometry(f.cmodel, f.model, f.data, f.cdata);
    benchmark::DoNotOptimize(om::computeSelfDistances(f.cmodel, f.model, f.data, f.cdata, false));
  }
  st.counters["pairs"] = f.cmodel.npairs();
  st.counters["ssvs"] = f.cmodel.nparts();
}
BENCHMARK(BM_LolaSelfSweep);

/// The same with the joint-space gradient of every pair (two point Jacobians per pair).
void BM_LolaSelfSweepWithGradients(benchmark::State& st) {
  LolaFixture& f = lola();
  for (auto _ : st) {
    om::updateCollisionGeometry(f.cmodel, f.model, f.data, f.cdata);
    benchmark::DoNotOptimize(om::computeSelfDistances(f.cmodel, f.model, f.data, f.cdata, true));
  }
  st.counters["pairs"] = f.cmodel.npairs();
}
BENCHMARK(BM_LolaSelfSweepWithGradients);

om::CollisionWorld worldWith(int n, unsigned seed, const Vec3& centre, double spread) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> u(-spread, spread), rad(0.03, 0.15), small(-0.25, 0.25);
  om::CollisionWorld w;
  for (int i = 0; i < n; ++i) {
    const Vec3 c = centre + Vec3(u(g), u(g), std::abs(u(g)) * 0.5);
    om::Obstacle o;
    o.id = static_cast<std::uint32_t>(i + 1);
    const Vec3 d1(small(g), small(g), small(g)), d2(small(g), small(g), small(g));
    if (i % 3 == 0) o.parts.push_back(Ssv::point(c, rad(g)));
    if (i % 3 == 1) o.parts.push_back(Ssv::line(c, c + d1, rad(g)));
    if (i % 3 == 2) o.parts.push_back(Ssv::triangle(c, c + d1, c + d2, rad(g)));
    w.setObstacle(o);
  }
  return w;
}

/// 100 obstacles spread over a 6 m x 6 m area around the robot; one minimum-distance query of a
/// capsule probe (a shank) and one margin query (0.3 m).
void BM_WorldMinimumDistance100(benchmark::State& st) {
  static const om::CollisionWorld w = worldWith(100, 3, Vec3(0, 0, 0), 3.0);
  const Ssv probe = Ssv::line(Vec3(0.2, 0.1, 0.1), Vec3(0.25, 0.1, 0.5), 0.055);
  for (auto _ : st) {
    om::WorldHit h;
    benchmark::DoNotOptimize(w.minimumDistance(probe, h));
    benchmark::DoNotOptimize(h);
  }
}
BENCHMARK(BM_WorldMinimumDistance100);

void BM_WorldPartsNear100(benchmark::State& st) {
  static const om::CollisionWorld w = worldWith(100, 3, Vec3(0, 0, 0), 3.0);
  std::vector<om::WorldHit> hits(256);
  const Ssv probe = Ssv::line(Vec3(0.2, 0.1, 0.1), Vec3(0.25, 0.1, 0.5), 0.055);
  for (auto _ : st) benchmark::DoNotOptimize(w.partsNear(probe, 0.3, hits));
}
BENCHMARK(BM_WorldPartsNear100);

/// Brute force over the same 100 obstacles, for scale.
void BM_WorldMinimumDistance100BruteForce(benchmark::State& st) {
  static const om::CollisionWorld w = worldWith(100, 3, Vec3(0, 0, 0), 3.0);
  static std::vector<Ssv> parts = [] {
    std::vector<Ssv> v;
    for (std::uint32_t id : w.obstacleIds())
      for (const Ssv& s : w.findObstacle(id)->parts) v.push_back(s);
    return v;
  }();
  const Ssv probe = Ssv::line(Vec3(0.2, 0.1, 0.1), Vec3(0.25, 0.1, 0.5), 0.055);
  for (auto _ : st) {
    double best = INFINITY;
    for (const Ssv& s : parts) best = std::min(best, om::distance(probe, s).distance);
    benchmark::DoNotOptimize(best);
  }
}
BENCHMARK(BM_WorldMinimumDistance100BruteForce);

/// Every lola SSV against a world of 100 obstacles around the robot (activation 0.1 m), with
/// gradients: what the reactive collision avoidance needs per control cycle.
void BM_LolaWorldDistances100(benchmark::State& st) {
  LolaFixture& f = lola();
  static const om::CollisionWorld w = worldWith(100, 9, Vec3(0.3, 0, 0), 1.5);
  om::updateCollisionGeometry(f.cmodel, f.model, f.data, f.cdata);
  int n = 0;
  for (auto _ : st) {
    om::updateCollisionGeometry(f.cmodel, f.model, f.data, f.cdata);
    n = om::computeWorldDistances(f.cmodel, f.model, f.data, w, f.cmodel.activationDistance(), f.cdata, true);
    benchmark::DoNotOptimize(n);
  }
  st.counters["active"] = n;
}
BENCHMARK(BM_LolaWorldDistances100);

}  // namespace

BENCHMARK_MAIN();
