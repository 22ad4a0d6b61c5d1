// Synthetic RGB-D renderer: Embree 3 ray casting of a scene's triangles with a Kinect/Xtion-class
// depth-noise model; trajectories; the RenderSource; the sources and ground-truth files of recordings.
#include "overstep/sim/render.hpp"

#include <embree3/rtcore.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace overstep::sim {

using model::SkipReason;

DepthNoise DepthNoise::none() {
  DepthNoise n;
  n.enabled = false;
  return n;
}

Eigen::Isometry3d cameraPose(double x, double y, double height, double yaw, double pitch) {
  const Eigen::Vector3d fwd(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), -std::sin(pitch));
  const Eigen::Vector3d right(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d down = fwd.cross(right);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = right;
  T.linear().col(1) = down;
  T.linear().col(2) = fwd;
  T.translation() = Eigen::Vector3d(x, y, height);
  return T;
}

namespace {

double roundUs(double t) { return std::round(t * 1e6) / 1e6; }

double wrapAngle(double a) {
  constexpr double kPi = 3.14159265358979323846;
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

Eigen::Isometry3d interpolate(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double w) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Eigen::Quaterniond qa(a.rotation()), qb(b.rotation());
  T.linear() = qa.slerp(w, qb).normalized().toRotationMatrix();
  T.translation() = (1 - w) * a.translation() + w * b.translation();
  return T;
}

std::vector<double> numbers(const std::string& list, const std::string& spec) {
  std::vector<double> v;
  std::stringstream ss(list);
  std::string tok;
  while (std::getline(ss, tok, ',')) {
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(tok, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != tok.size() || !std::isfinite(x))
      throw std::runtime_error("trajectory '" + spec + "': '" + tok + "' is not a number");
    v.push_back(x);
  }
  return v;
}

}  // namespace

CameraTrajectory trajectoryFromPath(const CameraPath& path, double floor_z) {
  CameraTrajectory out;
  if (path.waypoints.empty()) return out;
  const double h = floor_z + path.height;
  if (path.waypoints.size() == 1) {
    const auto& w = path.waypoints[0];
    out.push_back({0.0, cameraPose(w.x, w.y, h, w.yaw, path.pitch)});
    return out;
  }
  const double duration = path.duration();
  const auto n = static_cast<std::size_t>(std::floor(duration * path.rate + 1e-9)) + 1;
  std::vector<double> cum{0.0};
  for (std::size_t i = 1; i < path.waypoints.size(); ++i)
    cum.push_back(cum.back() + std::hypot(path.waypoints[i].x - path.waypoints[i - 1].x, path.waypoints[i].y - path.waypoints[i - 1].y));
  for (std::size_t k = 0; k < n; ++k) {
    const double t = roundUs(static_cast<double>(k) / path.rate);
    const double s = std::min(t * path.speed, cum.back());
    std::size_t i = 1;
    while (i + 1 < cum.size() && cum[i] < s) ++i;
    const double seg = cum[i] - cum[i - 1];
    const double w = seg > 0 ? std::clamp((s - cum[i - 1]) / seg, 0.0, 1.0) : 1.0;
    const auto& a = path.waypoints[i - 1];
    const auto& b = path.waypoints[i];
    const double yaw = a.yaw + w * wrapAngle(b.yaw - a.yaw);
    out.push_back({t, cameraPose(a.x + w * (b.x - a.x), a.y + w * (b.y - a.y), h, yaw, path.pitch)});
  }
  return out;
}

CameraTrajectory makeTrajectory(const std::string& spec, const Scene& scene) {
  if (spec == "scene" || spec.empty()) return trajectoryFromPath(scene.camera, scene.floor.z);
  auto starts = [&](const char* p) { return spec.rfind(p, 0) == 0; };
  if (starts("static:")) {
    auto v = numbers(spec.substr(7), spec);
    if (v.size() != 5) throw std::runtime_error("trajectory '" + spec + "': expected static:x,y,height,yaw,pitch");
    return {{0.0, cameraPose(v[0], v[1], v[2], v[3], v[4])}};
  }
  if (starts("line:")) {
    auto v = numbers(spec.substr(5), spec);
    if (v.size() != 6 && v.size() != 7)
      throw std::runtime_error("trajectory '" + spec + "': expected line:x0,y0,x1,y1,height,pitch[,speed]");
    CameraPath p;
    const double yaw = std::atan2(v[3] - v[1], v[2] - v[0]);
    p.waypoints = {{v[0], v[1], yaw}, {v[2], v[3], yaw}};
    p.height = v[4];
    p.pitch = v[5];
    p.speed = v.size() == 7 ? v[6] : scene.camera.speed;
    p.rate = scene.camera.rate;
    if (!(p.speed > 0)) throw std::runtime_error("trajectory '" + spec + "': speed must be > 0");
    return trajectoryFromPath(p, 0.0);
  }
  throw std::runtime_error("trajectory '" + spec + "': not a spec (scene, static:…, line:…)");
}

bool isTrajectorySpec(const std::string& spec) {
  return spec.empty() || spec == "scene" || spec.rfind("static:", 0) == 0 || spec.rfind("line:", 0) == 0;
}

CameraTrajectory resampleTrajectory(const CameraTrajectory& tr, std::size_t n) {
  CameraTrajectory out;
  if (tr.empty() || n == 0) return out;
  if (tr.size() == 1) {
    for (std::size_t k = 0; k < n; ++k) out.push_back({roundUs(tr[0].stamp + k / 30.0), tr[0].world_T_camera});
    return out;
  }
  const double t0 = tr.front().stamp, t1 = tr.back().stamp;
  std::size_t j = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = n == 1 ? t0 : roundUs(t0 + (t1 - t0) * static_cast<double>(k) / static_cast<double>(n - 1));
    while (j + 2 < tr.size() && tr[j + 1].stamp < t) ++j;
    const double span = tr[j + 1].stamp - tr[j].stamp;
    const double w = span > 0 ? std::clamp((t - tr[j].stamp) / span, 0.0, 1.0) : 0.0;
    out.push_back({t, interpolate(tr[j].world_T_camera, tr[j + 1].world_T_camera, w)});
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
struct SceneRenderer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<std::int32_t> object_of_triangle;  // geometry 0: the floor and the untimed objects
  std::vector<std::array<float, 3>> colors;  // per object
  // Objects with a time window: one geometry each (enabled only inside the window).
  std::vector<unsigned> timed_geometry;       // geometry id per timed object
  std::vector<std::int32_t> timed_object;     // scene object index per timed object
  std::vector<char> timed_enabled;
  std::vector<std::int32_t> object_of_geometry;  // geometry id -> object index (-1: geometry 0)
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {
unsigned attachMesh(RTCDevice device, RTCScene scene, const TriangleMesh& mesh) {
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                         3 * sizeof(float), mesh.vertices.size()));
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                            3 * sizeof(unsigned), mesh.triangles.size()));
  if (!vb || !ib) {
    rtcReleaseGeometry(g);
    throw std::runtime_error("Embree: cannot allocate geometry buffers");
  }
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
    for (int k = 0; k < 3; ++k) vb[3 * i + static_cast<std::size_t>(k)] = static_cast<float>(mesh.vertices[i][k]);
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i)
    for (int k = 0; k < 3; ++k) ib[3 * i + static_cast<std::size_t>(k)] = mesh.triangles[i][static_cast<std::size_t>(k)];
  rtcCommitGeometry(g);
  const unsigned id = rtcAttachGeometry(scene, g);
  rtcReleaseGeometry(g);
  return id;
}
}  // namespace

SceneRenderer::SceneRenderer(const Scene& scene) : scene_(scene), impl_(std::make_unique<Impl>()) {
  impl_->device = rtcNewDevice("threads=1");
  if (!impl_->device) throw std::runtime_error("Embree: cannot create device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  for (const auto& o : scene_.objects) impl_->colors.push_back(o.color);
  // Geometry 0: the floor and every object without a time window (the whole scene when none has).
  Scene untimed = scene_;
  untimed.objects.clear();
  std::vector<std::int32_t> index_of;  // untimed object k -> scene index
  for (std::size_t i = 0; i < scene_.objects.size(); ++i)
    if (!scene_.objects[i].timed()) {
      untimed.objects.push_back(scene_.objects[i]);
      index_of.push_back(static_cast<std::int32_t>(i));
    }
  TriangleMesh mesh = untimed.triangleMesh();
  for (auto& ob : mesh.object)
    if (ob >= 0) ob = index_of[static_cast<std::size_t>(ob)];
  impl_->object_of_triangle = mesh.object;
  if (!mesh.triangles.empty()) {
    const unsigned id = attachMesh(impl_->device, impl_->scene, mesh);
    if (impl_->object_of_geometry.size() <= id) impl_->object_of_geometry.resize(id + 1, -1);
  }
  for (std::size_t i = 0; i < scene_.objects.size(); ++i) {
    if (!scene_.objects[i].timed()) continue;
    const TriangleMesh m = scene_.objectMesh(i);
    if (m.triangles.empty()) continue;
    const unsigned id = attachMesh(impl_->device, impl_->scene, m);
    if (impl_->object_of_geometry.size() <= id) impl_->object_of_geometry.resize(id + 1, -1);
    impl_->object_of_geometry[id] = static_cast<std::int32_t>(i);
    impl_->timed_geometry.push_back(id);
    impl_->timed_object.push_back(static_cast<std::int32_t>(i));
    impl_->timed_enabled.push_back(1);
  }
  setTime(0.0);
  rtcCommitScene(impl_->scene);
  if (rtcGetDeviceError(impl_->device) != RTC_ERROR_NONE) throw std::runtime_error("Embree: scene build failed");
}

bool SceneRenderer::setTime(double t) {
  bool changed = false;
  for (std::size_t k = 0; k < impl_->timed_geometry.size(); ++k) {
    const bool on = scene_.objects[static_cast<std::size_t>(impl_->timed_object[k])].existsAt(t);
    if (on == static_cast<bool>(impl_->timed_enabled[k])) continue;
    RTCGeometry g = rtcGetGeometry(impl_->scene, impl_->timed_geometry[k]);
    if (on) rtcEnableGeometry(g);
    else rtcDisableGeometry(g);
    impl_->timed_enabled[k] = on ? 1 : 0;
    changed = true;
  }
  if (changed) rtcCommitScene(impl_->scene);
  return changed;
}

SceneRenderer::~SceneRenderer() = default;

namespace {
struct Hit {
  double t;
  Eigen::Vector3d normal;
  std::int32_t object;
};

inline Hit castRay(const SceneRenderer::Impl& impl, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  RTCScene scene = impl.scene;
  const std::vector<std::int32_t>& obj = impl.object_of_triangle;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray.org_x = static_cast<float>(o.x());
  rh.ray.org_y = static_cast<float>(o.y());
  rh.ray.org_z = static_cast<float>(o.z());
  rh.ray.dir_x = static_cast<float>(d.x());
  rh.ray.dir_y = static_cast<float>(d.y());
  rh.ray.dir_z = static_cast<float>(d.z());
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = 1e30f;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.flags = 0;
  rh.ray.time = 0.0f;
  rh.ray.id = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return {-1.0, Eigen::Vector3d::Zero(), -2};
  Eigen::Vector3d n(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  const double nn = n.norm();
  n = nn > 0 ? Eigen::Vector3d(n / nn) : Eigen::Vector3d(-d.normalized());
  if (n.dot(d) > 0) n = -n;
  std::int32_t ob = -1;
  if (rh.hit.geomID < impl.object_of_geometry.size() && impl.object_of_geometry[rh.hit.geomID] >= 0)
    ob = impl.object_of_geometry[rh.hit.geomID];
  else if (rh.hit.primID < obj.size())
    ob = obj[rh.hit.primID];
  return {static_cast<double>(rh.ray.tfar), n, ob};
}
}  // namespace

double SceneRenderer::cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, Eigen::Vector3d* normal,
                           std::int32_t* object) const {
  Hit h = castRay(*impl_, origin, dir);
  if (normal) *normal = h.normal;
  if (object) *object = h.object;
  return h.t;
}

void renderFrame(const SceneRenderer& r, const Eigen::Isometry3d& T, const CameraIntrinsics& k, const DepthNoise& noise,
                 std::mt19937_64& rng, RgbdFrame& out, RenderTruth* truth) {
  const int W = k.width, H = k.height;
  const std::size_t N = static_cast<std::size_t>(W) * static_cast<std::size_t>(H);
  out.intrinsics = k;
  out.world_T_camera = T;
  out.has_pose = true;
  out.depth.assign(N, 0);
  out.rgb.assign(3 * N, 0);
  // Pass 1: exact depth, incidence, object per pixel.
  std::vector<float> z(N, 0.0f), cosi(N, 0.0f);
  std::vector<std::int32_t> obj(N, -2);
  const Eigen::Matrix3d R = T.rotation();
  const Eigen::Vector3d o = T.translation();
  const Eigen::Vector3d light = Eigen::Vector3d(0.35, 0.25, 1.0).normalized();
  const SceneFloor& fl = r.scene().floor;
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector3d dc((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
      const Eigen::Vector3d dw = R * dc;  // z component 1 in the camera: t is the z depth
      const Hit h = castRay(*r.impl_, o, dw);
      const std::size_t i = static_cast<std::size_t>(v) * W + u;
      std::uint8_t* px = &out.rgb[3 * i];
      if (h.t <= 0) {
        px[0] = 178; px[1] = 199; px[2] = 224;  // sky / far wall
        continue;
      }
      z[i] = static_cast<float>(h.t);
      obj[i] = h.object;
      cosi[i] = static_cast<float>(std::abs(h.normal.dot(dw.normalized())));
      std::array<float, 3> c{0.55f, 0.55f, 0.52f};
      if (h.object >= 0 && static_cast<std::size_t>(h.object) < r.impl_->colors.size()) {
        c = r.impl_->colors[static_cast<std::size_t>(h.object)];
      } else {
        // Floor: 0.5 m checkerboard so the colour image has texture.
        const Eigen::Vector3d p = o + h.t * dw;
        const bool dark = (static_cast<long>(std::floor((p.x() - fl.x_min) * 2)) + static_cast<long>(std::floor((p.y() - fl.y_min) * 2))) & 1;
        if (dark) c = {0.42f, 0.42f, 0.40f};
      }
      const double shade = 0.35 + 0.65 * std::max(0.0, h.normal.dot(light));
      for (int ch = 0; ch < 3; ++ch)
        px[ch] = static_cast<std::uint8_t>(std::clamp(std::lround(255.0 * c[static_cast<std::size_t>(ch)] * shade), 0L, 255L));
    }
  }
  if (truth) {
    truth->depth = z;
    truth->object = obj;
  }
  // Pass 2: sensor model.
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double fb = k.fx * noise.baseline;
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * W + u;
      double zi = z[i];
      if (zi <= 0 || zi < noise.min_range || zi > noise.max_range) continue;
      if (noise.enabled) {
        const double theta = std::acos(std::clamp(static_cast<double>(cosi[i]), 0.0, 1.0));
        const double span = std::max(1e-9, noise.grazing_full - noise.grazing_start);
        const double p_graze = std::clamp((theta - noise.grazing_start) / span, 0.0, 1.0);
        if (p_graze > 0 && uni(rng) < p_graze) continue;
        bool edge = false;
        const int du[4] = {-1, 1, 0, 0}, dv[4] = {0, 0, -1, 1};
        for (int q = 0; q < 4 && !edge; ++q) {
          const int uu = u + du[q], vv = v + dv[q];
          if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
          const double zn = z[static_cast<std::size_t>(vv) * W + uu];
          edge = zn <= 0 || std::abs(zn - zi) > noise.edge_jump * zi;
        }
        if (edge && uni(rng) < noise.edge_dropout) continue;
        if (noise.random_dropout > 0 && uni(rng) < noise.random_dropout) continue;
        zi += noise.sigma(zi) * gauss(rng);
        if (noise.disparity_step > 0 && fb > 0 && zi > 0) {
          const double d = std::round(fb / zi / noise.disparity_step) * noise.disparity_step;
          if (d <= 0) continue;
          zi = fb / d;
        }
        if (zi < noise.min_range || zi > noise.max_range) continue;
      }
      const long q = std::lround(zi * RgbdFrame::kDepthScale);
      out.depth[i] = static_cast<std::uint16_t>(std::clamp(q, 0L, 65535L));
    }
  }
}

RgbdFrame renderFrame(const SceneRenderer& r, const Eigen::Isometry3d& T, const CameraIntrinsics& k,
                      const DepthNoise& noise, std::mt19937_64& rng) {
  RgbdFrame f;
  renderFrame(r, T, k, noise, rng, f);
  return f;
}

// ---------------------------------------------------------------------------------------------
RenderSource::RenderSource(const Scene& scene, CameraTrajectory trajectory, CameraIntrinsics intrinsics,
                           DepthNoise noise, std::uint64_t seed)
    : scene_(scene), trajectory_(std::move(trajectory)), intrinsics_(intrinsics), noise_(noise), seed_(seed) {}

RenderSource::~RenderSource() = default;

void RenderSource::open() {
  if (renderer_) return;
  if (trajectory_.empty()) throw std::runtime_error("render source: empty camera trajectory");
  if (intrinsics_.width <= 0 || intrinsics_.height <= 0 || !(intrinsics_.fx > 0) || !(intrinsics_.fy > 0))
    throw std::runtime_error("render source: invalid intrinsics");
  renderer_ = std::make_unique<SceneRenderer>(scene_);
}

std::string RenderSource::describe() const { return "render:" + (scene_.name.empty() ? std::string("scene") : scene_.name); }

SourceStatus RenderSource::next(RgbdFrame& frame) {
  if (!renderer_) {
    stats_.last_error = "not opened";
    return SourceStatus::Error;
  }
  while (cursor_ < trajectory_.size()) {
    const std::size_t i = cursor_++;
    const StampedPose& p = trajectory_[i];
    if (!p.world_T_camera.matrix().allFinite()) {
      skip(SkipReason::InvalidPose, "trajectory pose " + std::to_string(i) + " is not finite");
      continue;
    }
    std::mt19937_64 rng(seed_ + i);
    renderFrame(*renderer_, p.world_T_camera, intrinsics_, noise_, rng, frame);
    frame.stamp_ns = std::llround(p.stamp * 1e6) * 1000;
    frame.sequence = i;
    ++stats_.delivered;
    return SourceStatus::Ok;
  }
  return SourceStatus::EndOfStream;
}

std::unique_ptr<RenderSource> recordingSource(const Scene& scene, const CameraTrajectory& trajectory,
                                              const RecordingOptions& opt) {
  CameraTrajectory tr = opt.frames > 0 ? resampleTrajectory(trajectory, opt.frames) : trajectory;
  if (tr.empty()) throw std::runtime_error("render: empty camera trajectory");
  return std::make_unique<RenderSource>(scene, std::move(tr), opt.intrinsics, opt.noise, opt.seed);
}

void copySceneFiles(const Scene& scene, const std::filesystem::path& out) {
  // Ground truth: the scene file and the meshes it references, at the same relative paths.
  if (!scene.file.empty()) {
    std::filesystem::create_directories(out);
    std::filesystem::copy_file(scene.file, out / "scene.yaml", std::filesystem::copy_options::overwrite_existing);
    const auto base = scene.file.parent_path();
    for (const auto& o : scene.objects) {
      if (o.kind != ObjectKind::Mesh) continue;
      const auto rel = o.mesh_file.lexically_relative(base);
      if (rel.empty() || *rel.begin() == "..") {
        spdlog::warn("render: mesh {} is outside the scene's folder; scene.yaml in {} will not find it", o.mesh_file.string(), out.string());
        continue;
      }
      std::filesystem::create_directories((out / rel).parent_path());
      std::filesystem::copy_file(o.mesh_file, out / rel, std::filesystem::copy_options::overwrite_existing);
    }
  } else {
    spdlog::warn("render: scene has no file; {} gets no scene.yaml", out.string());
  }
}

}  // namespace overstep::sim
