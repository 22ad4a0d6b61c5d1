// overstep's hand-written organised stages next to the PCL classes that do the same job, on the
// same rendered frames (issue 11 point 7): normals (NormalEstimator against
// pcl::IntegralImageNormalEstimation), step-surface segmentation (SurfaceSegmenter against
// pcl::OrganizedMultiPlaneSegmentation on PCL's own normals) and obstacle clustering
// (ObstacleExtractor against pcl::EuclideanClusterExtraction on the same obstacle points).
//
// Speed: Google Benchmark timings of each stage, then the medians of an interleaved run (each
// frame through overstep's stage and PCL's, one after the other, so that both see the same machine
// state). Accuracy against the renderer's ground truth (Embree ray per grid cell: exact normal
// and object): normal angular error and coverage; step-surface cells (true normal within
// max_tilt of vertical) precision and recall; cluster agreement (purity both ways).
// Run on one core:  taskset -c 0 bench_perception_pcl
#include <benchmark/benchmark.h>

#include <pcl/features/integral_image_normal.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/organized_multi_plane_segmentation.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <time.h>
#include <vector>

#include "overstep/perception/cloud.hpp"
#include "overstep/perception/obstacles.hpp"
#include "overstep/perception/pipeline.hpp"
#include "overstep/perception/surfaces.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace {
using namespace overstep;
using namespace overstep::perception;
// The interleaved run times each stage in the thread's CPU time: on a shared machine wall time
// also counts the time other processes held the core.
struct Clock {
  using time_point = std::chrono::nanoseconds;
  static time_point now() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return std::chrono::nanoseconds(static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec);
  }
};

constexpr std::size_t kFramesPerScene = 12;
const char* const kScenes[] = {"cluttered_course", "stairs", "complex_obstacle"};

struct Frame {
  OrganizedCloud cloud;                     // projected (normals filled per stage)
  std::vector<Eigen::Vector3f> true_normal; // per cell, world frame, zero = no truth
  std::vector<std::int32_t> true_object;    // per cell: object index, -1 floor, -2 none
};

struct Data {
  std::vector<Frame> frames;
  PipelineParams params;
  Data() {
    const DepthProjector projector(params.projection);
    std::mt19937_64 rng(11);
    for (const char* name : kScenes) {
      const sim::Scene scene = sim::loadScene(std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/" + name + ".yaml");
      const sim::SceneRenderer renderer(scene);
      const sim::CameraTrajectory traj =
          sim::resampleTrajectory(sim::trajectoryFromPath(scene.camera, scene.floor.z), kFramesPerScene);
      for (const auto& pose : traj) {
        const RgbdFrame f = sim::renderFrame(renderer, pose.world_T_camera, CameraIntrinsics::xtion(), sim::DepthNoise{}, rng);
        Frame fr;
        if (!projector.compute(f, fr.cloud)) continue;
        const std::size_t n = fr.cloud.size();
        fr.true_normal.assign(n, Eigen::Vector3f::Zero());
        fr.true_object.assign(n, -2);
        const Eigen::Vector3d o = fr.cloud.origin.cast<double>();
        for (std::size_t i = 0; i < n; ++i) {
          if (!fr.cloud.valid(i)) continue;
          const Eigen::Vector3d dir = (fr.cloud.points[i].cast<double>() - o).normalized();
          Eigen::Vector3d nrm;
          std::int32_t obj = -2;
          if (renderer.cast(o, dir, &nrm, &obj) < 0) continue;
          fr.true_normal[i] = nrm.cast<float>();  // faces the ray, as the estimates do
          fr.true_object[i] = obj;
        }
        frames.push_back(std::move(fr));
      }
    }
  }
};

const Data& data() {
  static const Data d;
  return d;
}

// ---- PCL side -----------------------------------------------------------------------------------
using PclCloud = pcl::PointCloud<pcl::PointXYZ>;
using PclNormals = pcl::PointCloud<pcl::Normal>;

// The organised cloud in the camera frame (PCL's integral-image normals take z as the depth).
void toPcl(const OrganizedCloud& c, PclCloud& out) {
  out.width = static_cast<std::uint32_t>(c.width);
  out.height = static_cast<std::uint32_t>(c.height);
  out.is_dense = false;
  out.points.resize(c.size());
  const Eigen::Matrix3f Rt = c.R.transpose();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (!c.valid(i)) {
      out.points[i].x = out.points[i].y = out.points[i].z = nan;
      continue;
    }
    const Eigen::Vector3f p = Rt * (c.points[i] - c.origin);
    out.points[i].x = p.x();
    out.points[i].y = p.y();
    out.points[i].z = p.z();
  }
}

struct PclNormalStage {
  pcl::IntegralImageNormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  PclNormalStage() {
    ne.setNormalEstimationMethod(ne.AVERAGE_3D_GRADIENT);
    ne.setMaxDepthChangeFactor(0.02f);  // overstep's edge threshold: 2 cm at 1 m
    ne.setNormalSmoothingSize(10.0f);
    ne.setDepthDependentSmoothing(true);
  }
  void compute(const PclCloud::ConstPtr& cloud, PclNormals& normals) {
    ne.setInputCloud(cloud);
    ne.compute(normals);
  }
};

// PCL normals (camera frame) into the world frame, facing the camera; zero where PCL has none.
void normalsToWorld(const OrganizedCloud& c, const PclNormals& n, std::vector<Eigen::Vector3f>& out) {
  out.assign(c.size(), Eigen::Vector3f::Zero());
  for (std::size_t i = 0; i < c.size(); ++i) {
    const auto& p = n.points[i];
    if (!std::isfinite(p.normal_x) || !std::isfinite(p.normal_y) || !std::isfinite(p.normal_z)) continue;
    Eigen::Vector3f w = c.R * Eigen::Vector3f(p.normal_x, p.normal_y, p.normal_z);
    if (w.squaredNorm() < 0.5f) continue;
    w.normalize();
    if (w.dot(c.origin - c.points[i]) < 0) w = -w;
    out[i] = w;
  }
}

struct PclPlaneStage {
  pcl::OrganizedMultiPlaneSegmentation<pcl::PointXYZ, pcl::Normal, pcl::Label> mps;
  explicit PclPlaneStage(const SurfaceParams& p) {
    mps.setMinInliers(static_cast<unsigned>(p.min_points));
    mps.setAngularThreshold(static_cast<double>(p.normal_similarity_deg) * std::numbers::pi / 180.0);
    mps.setDistanceThreshold(p.max_plane_distance);
  }
  // Labels per cell: plane index or -1; `up` marks the planes within max_tilt of vertical (world).
  void compute(const PclCloud::ConstPtr& cloud, const PclNormals::ConstPtr& normals, const Eigen::Matrix3f& R,
               double max_tilt_deg, std::vector<std::int32_t>& labels, std::vector<char>& up) {
    std::vector<pcl::ModelCoefficients> coeffs;
    std::vector<pcl::PointIndices> inliers;
    mps.setInputCloud(cloud);
    mps.setInputNormals(normals);
    mps.segment(coeffs, inliers);
    labels.assign(cloud->size(), -1);
    up.assign(coeffs.size(), 0);
    const float cos_tilt = static_cast<float>(std::cos(max_tilt_deg * std::numbers::pi / 180.0));
    for (std::size_t k = 0; k < inliers.size(); ++k) {
      const auto& c = coeffs[k].values;
      if (c.size() >= 3) {
        const Eigen::Vector3f nw = R * Eigen::Vector3f(c[0], c[1], c[2]).normalized();
        up[k] = std::abs(nw.z()) >= cos_tilt;
      }
      for (int idx : inliers[k].indices) labels[static_cast<std::size_t>(idx)] = static_cast<std::int32_t>(k);
    }
  }
};

// ---- overstep's stages on one frame ---------------------------------------------------------------
struct OverstepStages {
  NormalEstimator normals;
  SurfaceSegmenter segmenter;
  ObstacleExtractor extractor;
  std::vector<SurfaceRegion> regions;
  std::vector<std::int32_t> surface_labels, obstacle_labels;
  std::vector<ObstacleCluster> clusters;
  explicit OverstepStages(const PipelineParams& p) : normals(p.normals), segmenter(p.surfaces), extractor(p.obstacles) {}
};

// The obstacle points overstep clustered, as a PCL cloud (world frame) with their cells.
void obstaclePoints(const OrganizedCloud& c, const std::vector<std::int32_t>& labels, PclCloud& out,
                    std::vector<std::uint32_t>& cells) {
  out.clear();
  cells.clear();
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0) continue;
    out.push_back(pcl::PointXYZ(c.points[i].x(), c.points[i].y(), c.points[i].z()));
    cells.push_back(static_cast<std::uint32_t>(i));
  }
}

void pclClusters(const PclCloud::ConstPtr& pts, double distance, int min_points, std::vector<pcl::PointIndices>& out) {
  out.clear();
  if (pts->empty()) return;
  auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
  tree->setInputCloud(pts);
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(distance);
  ec.setMinClusterSize(min_points);
  ec.setMaxClusterSize(std::numeric_limits<int>::max());
  ec.setSearchMethod(tree);
  ec.setInputCloud(pts);
  ec.extract(out);
}

// ---- Google Benchmark timings ------------------------------------------------------------------------
void BM_Normals_Overstep(benchmark::State& state) {
  const Data& d = data();
  OverstepStages s(d.params);
  std::vector<OrganizedCloud> clouds;
  for (const auto& f : d.frames) clouds.push_back(f.cloud);
  std::size_t i = 0;
  for (auto _ : state) {
    s.normals.compute(clouds[i++ % clouds.size()]);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Normals_Overstep)->Unit(benchmark::kMillisecond)->MinTime(1.0);

void BM_Normals_PclIntegralImage(benchmark::State& state) {
  const Data& d = data();
  std::vector<PclCloud::Ptr> clouds;
  for (const auto& f : d.frames) {
    clouds.push_back(std::make_shared<PclCloud>());
    toPcl(f.cloud, *clouds.back());
  }
  PclNormalStage ne;
  PclNormals normals;
  std::size_t i = 0;
  for (auto _ : state) {
    ne.compute(clouds[i++ % clouds.size()], normals);
    benchmark::DoNotOptimize(normals.points.data());
  }
}
BENCHMARK(BM_Normals_PclIntegralImage)->Unit(benchmark::kMillisecond)->MinTime(1.0);

// ---- interleaved run: medians and accuracy -----------------------------------------------------------
double ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }
double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}
double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

struct NormalAcc {
  std::vector<double> err_deg;
  std::size_t valid = 0, with_normal = 0;
  void add(const Frame& f, const std::vector<Eigen::Vector3f>& est) {
    for (std::size_t i = 0; i < est.size(); ++i) {
      if (!f.cloud.valid(i)) continue;
      ++valid;
      if (est[i].squaredNorm() < 0.5f) continue;
      ++with_normal;
      if (f.true_normal[i].squaredNorm() < 0.5f) continue;
      const double c = std::clamp(static_cast<double>(est[i].dot(f.true_normal[i])), -1.0, 1.0);
      err_deg.push_back(std::acos(c) * 180.0 / std::numbers::pi);
    }
  }
};

struct SurfaceAcc {
  std::size_t tp = 0, fp = 0, fn = 0;
  // truth: the cell's true normal is within max_tilt of vertical (floor, tops, treads)
  void add(const Frame& f, const std::vector<char>& est_up, double max_tilt_deg) {
    const float cos_tilt = static_cast<float>(std::cos(max_tilt_deg * std::numbers::pi / 180.0));
    for (std::size_t i = 0; i < est_up.size(); ++i) {
      if (!f.cloud.valid(i) || f.true_normal[i].squaredNorm() < 0.5f) continue;
      const bool truth = std::abs(f.true_normal[i].z()) >= cos_tilt;
      if (est_up[i] && truth) ++tp;
      else if (est_up[i]) ++fp;
      else if (truth) ++fn;
    }
  }
  double precision() const { return tp + fp ? static_cast<double>(tp) / static_cast<double>(tp + fp) : 0; }
  double recall() const { return tp + fn ? static_cast<double>(tp) / static_cast<double>(tp + fn) : 0; }
};

// Purity of partition a with respect to b: the share of points whose a-cluster's majority b-label is
// their own b-label (labels >= 0; points unlabelled in b count as their own label -1).
double purity(const std::vector<std::int32_t>& a, const std::vector<std::int32_t>& b) {
  std::map<std::int32_t, std::map<std::int32_t, std::size_t>> count;
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i] < 0) continue;
    ++count[a[i]][b[i]];
    ++n;
  }
  std::size_t agree = 0;
  for (const auto& [k, m] : count) {
    std::size_t best = 0;
    for (const auto& [l, c] : m) best = std::max(best, c);
    agree += best;
  }
  return n ? static_cast<double>(agree) / static_cast<double>(n) : 1.0;
}

void interleavedReport() {
  const Data& d = data();
  OverstepStages s(d.params);
  PclNormalStage pcl_ne;
  PclPlaneStage pcl_mps(d.params.surfaces);
  std::vector<double> t_n_ours, t_n_pcl, t_s_ours, t_s_pcl, t_c_ours, t_c_pcl;
  NormalAcc acc_ours, acc_pcl;
  SurfaceAcc sacc_ours, sacc_pcl;
  double purity_pcl_in_ours = 0, purity_ours_in_pcl = 0;
  std::size_t clusters_ours = 0, clusters_pcl = 0, cluster_frames = 0;
  const double tilt = d.params.surfaces.max_tilt_deg;
  constexpr int kRepeats = 3;
  for (int rep = 0; rep < kRepeats; ++rep) {
    for (const Frame& f : d.frames) {
      // normals
      OrganizedCloud ours = f.cloud;
      auto t0 = Clock::now();
      s.normals.compute(ours);
      auto t1 = Clock::now();
      auto pc = std::make_shared<PclCloud>();
      toPcl(f.cloud, *pc);  // conversion not timed: a PCL pipeline would build this cloud directly
      auto pn = std::make_shared<PclNormals>();
      auto t2 = Clock::now();
      pcl_ne.compute(pc, *pn);
      auto t3 = Clock::now();
      t_n_ours.push_back(ms(t0, t1));
      t_n_pcl.push_back(ms(t2, t3));
      std::vector<Eigen::Vector3f> pcl_world;
      normalsToWorld(f.cloud, *pn, pcl_world);
      // step surfaces (each on its own normals)
      t0 = Clock::now();
      s.segmenter.compute(ours, s.regions, s.surface_labels);
      t1 = Clock::now();
      std::vector<std::int32_t> pl;
      std::vector<char> pup;
      t2 = Clock::now();
      pcl_mps.compute(pc, pn, f.cloud.R, tilt, pl, pup);
      t3 = Clock::now();
      t_s_ours.push_back(ms(t0, t1));
      t_s_pcl.push_back(ms(t2, t3));
      // obstacle clusters: overstep's extractor, then PCL's Euclidean clustering of the same points
      t0 = Clock::now();
      s.extractor.compute(ours, s.regions, s.surface_labels, s.clusters, s.obstacle_labels);
      t1 = Clock::now();
      auto opts = std::make_shared<PclCloud>();
      std::vector<std::uint32_t> cells;
      obstaclePoints(ours, s.obstacle_labels, *opts, cells);
      std::vector<pcl::PointIndices> pcl_clusters;
      t2 = Clock::now();
      pclClusters(opts, d.params.obstacles.cluster_distance, d.params.obstacles.min_points, pcl_clusters);
      t3 = Clock::now();
      t_c_ours.push_back(ms(t0, t1));
      t_c_pcl.push_back(ms(t2, t3));
      if (rep == 0) {
        acc_ours.add(f, ours.normals);
        acc_pcl.add(f, pcl_world);
        std::vector<char> up_ours(f.cloud.size(), 0), up_pcl(f.cloud.size(), 0);
        const float cos_tilt = static_cast<float>(std::cos(tilt * std::numbers::pi / 180.0));
        for (std::size_t i = 0; i < f.cloud.size(); ++i) {
          const std::int32_t r = s.surface_labels[i];
          up_ours[i] = r >= 0 && std::abs(s.regions[static_cast<std::size_t>(r)].normal.z()) >= cos_tilt;
          up_pcl[i] = pl[i] >= 0 && pup[static_cast<std::size_t>(pl[i])];
        }
        sacc_ours.add(f, up_ours, tilt);
        sacc_pcl.add(f, up_pcl, tilt);
        if (!cells.empty()) {
          std::vector<std::int32_t> a(cells.size(), -1), b(cells.size(), -1);
          for (std::size_t k = 0; k < cells.size(); ++k) a[k] = s.obstacle_labels[cells[k]];
          for (std::size_t c = 0; c < pcl_clusters.size(); ++c)
            for (int idx : pcl_clusters[c].indices) b[static_cast<std::size_t>(idx)] = static_cast<std::int32_t>(c);
          purity_pcl_in_ours += purity(b, a);
          purity_ours_in_pcl += purity(a, b);
          clusters_ours += s.clusters.size();
          clusters_pcl += pcl_clusters.size();
          ++cluster_frames;
        }
      }
    }
  }
  const OrganizedCloud& c0 = d.frames.front().cloud;
  std::printf("\n%zu frames (%d x %d grid, stride %d) of", d.frames.size(), c0.width, c0.height, c0.stride);
  for (const char* n : kScenes) std::printf(" %s", n);
  std::printf(", Xtion noise; %d interleaved passes; thread CPU time in ms per frame (median / p90)\n\n", kRepeats);
  std::printf("| stage | overstep | PCL | PCL / overstep | accuracy overstep | accuracy PCL |\n|---|---|---|---|---|---|\n");
  std::printf("| normals (NormalEstimator / IntegralImageNormalEstimation, AVERAGE_3D_GRADIENT) | %.2f / %.2f | %.2f / %.2f | %.2f | "
              "error median %.2f° p90 %.2f°, coverage %.1f %% | error median %.2f° p90 %.2f°, coverage %.1f %% |\n",
              median(t_n_ours), percentile(t_n_ours, 0.9), median(t_n_pcl), percentile(t_n_pcl, 0.9),
              median(t_n_pcl) / std::max(1e-9, median(t_n_ours)), median(acc_ours.err_deg), percentile(acc_ours.err_deg, 0.9),
              100.0 * static_cast<double>(acc_ours.with_normal) / static_cast<double>(std::max<std::size_t>(1, acc_ours.valid)),
              median(acc_pcl.err_deg), percentile(acc_pcl.err_deg, 0.9),
              100.0 * static_cast<double>(acc_pcl.with_normal) / static_cast<double>(std::max<std::size_t>(1, acc_pcl.valid)));
  std::printf("| step surfaces (SurfaceSegmenter / OrganizedMultiPlaneSegmentation) | %.2f / %.2f | %.2f / %.2f | %.2f | "
              "horizontal cells precision %.3f recall %.3f | precision %.3f recall %.3f |\n",
              median(t_s_ours), percentile(t_s_ours, 0.9), median(t_s_pcl), percentile(t_s_pcl, 0.9),
              median(t_s_pcl) / std::max(1e-9, median(t_s_ours)), sacc_ours.precision(), sacc_ours.recall(),
              sacc_pcl.precision(), sacc_pcl.recall());
  const double cf = static_cast<double>(std::max<std::size_t>(1, cluster_frames));
  std::printf("| obstacle clusters (ObstacleExtractor incl. its point selection / EuclideanClusterExtraction on the same points) "
              "| %.2f / %.2f | %.2f / %.2f | %.2f | %.1f clusters per frame | %.1f clusters per frame; purity PCL-in-overstep %.3f, "
              "overstep-in-PCL %.3f |\n",
              median(t_c_ours), percentile(t_c_ours, 0.9), median(t_c_pcl), percentile(t_c_pcl, 0.9),
              median(t_c_pcl) / std::max(1e-9, median(t_c_ours)), static_cast<double>(clusters_ours) / cf,
              static_cast<double>(clusters_pcl) / cf, purity_pcl_in_ours / cf, purity_ours_in_pcl / cf);
}
}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  interleavedReport();
  return 0;
}
