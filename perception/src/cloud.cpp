#include "overstep/perception/cloud.hpp"

#include <algorithm>
#include <cmath>

namespace overstep::perception {

bool OrganizedCloud::project(const Eigen::Vector3f& x, float& u, float& v, float& z) const {
  const Eigen::Vector3f c = R.transpose() * (x - origin);
  if (c.z() <= 1e-6f) return false;
  z = c.z();
  u = fx * c.x() / c.z() + cx;
  v = fy * c.y() / c.z() + cy;
  return true;
}

bool OrganizedCloud::sees(const Eigen::Vector3f& x, float tol) const {
  float u, v, z;
  if (!project(x, u, v, z)) return false;
  const int iu = static_cast<int>(std::lround(u)), iv = static_cast<int>(std::lround(v));
  if (iu < 1 || iv < 1 || iu >= width - 1 || iv >= height - 1) return false;
  int looked = 0, votes = 0;
  for (int dv = -1; dv <= 1; ++dv)
    for (int du = -1; du <= 1; ++du) {
      const float d = depth[index(iu + du, iv + dv)];
      if (d <= 0) continue;
      ++votes;
      if (d >= z - tol) ++looked;
    }
  return votes > 0 && 2 * looked > votes;
}

bool OrganizedCloud::inView(const Eigen::Vector3f& x, int border) const {
  float u, v, z;
  if (!project(x, u, v, z)) return false;
  const float b = static_cast<float>(border);
  return u >= b && v >= b && u <= static_cast<float>(width - 1) - b && v <= static_cast<float>(height - 1) - b;
}

DepthProjector::DepthProjector(ProjectionParams p) : p_(p) {
  if (p_.stride < 1) p_.stride = 1;
}

bool DepthProjector::compute(const RgbdFrame& f, OrganizedCloud& out) const {
  const CameraIntrinsics& k = f.intrinsics;
  const int s = p_.stride;
  if (!f.has_pose || k.width <= 0 || k.height <= 0 || k.fx <= 0 || k.fy <= 0 ||
      f.depth.size() != static_cast<std::size_t>(k.width) * k.height) {
    out.width = out.height = 0;
    out.depth.clear();
    out.points.clear();
    out.normals.clear();
    return false;
  }
  out.width = k.width / s;
  out.height = k.height / s;
  out.stride = s;
  out.fx = static_cast<float>(k.fx / s);
  out.fy = static_cast<float>(k.fy / s);
  out.cx = static_cast<float>(k.cx / s);
  out.cy = static_cast<float>(k.cy / s);
  out.R = f.world_T_camera.linear().cast<float>();
  out.origin = f.world_T_camera.translation().cast<float>();
  const std::size_t n = static_cast<std::size_t>(out.width) * out.height;
  out.depth.resize(n);
  out.points.resize(n);
  out.normals.assign(n, Eigen::Vector3f::Zero());

  const float scale = static_cast<float>(1.0 / RgbdFrame::kDepthScale);
  const float zmin = static_cast<float>(p_.min_range), zmax = static_cast<float>(p_.max_range);
  const float ifx = 1.0f / out.fx, ify = 1.0f / out.fy;
  const Eigen::Matrix3f& R = out.R;
  const Eigen::Vector3f& t = out.origin;
  for (int v = 0; v < out.height; ++v) {
    const std::uint16_t* row = f.depth.data() + static_cast<std::size_t>(v * s) * k.width;
    const float yf = (static_cast<float>(v) - out.cy) * ify;
    for (int u = 0; u < out.width; ++u) {
      const std::size_t i = out.index(u, v);
      const float z = row[u * s] * scale;
      if (z < zmin || z > zmax) {
        out.depth[i] = 0.0f;
        out.points[i].setZero();
        continue;
      }
      out.depth[i] = z;
      const Eigen::Vector3f c((static_cast<float>(u) - out.cx) * ifx * z, yf * z, z);
      out.points[i] = R * c + t;
    }
  }
  return true;
}

NormalEstimator::NormalEstimator(NormalParams p) : p_(p) {
  p_.smoothing_radius = std::max(0, p_.smoothing_radius);
  p_.step = std::max(1, p_.step);
}

namespace {
inline float edgeThreshold(float base, float z) { return base * std::max(1.0f, z * z); }
}  // namespace

void NormalEstimator::compute(OrganizedCloud& c) {
  const int W = c.width, H = c.height, r = p_.smoothing_radius;
  const std::size_t n = c.size();
  const float base = static_cast<float>(p_.edge_threshold);
  tmp_.resize(n);
  smooth_.resize(n);
  // Edge-aware separable box filter: neighbours across a depth edge are left out.
  for (int v = 0; v < H; ++v) {
    const float* d = c.depth.data() + static_cast<std::size_t>(v) * W;
    float* o = tmp_.data() + static_cast<std::size_t>(v) * W;
    for (int u = 0; u < W; ++u) {
      const float z = d[u];
      if (z <= 0) { o[u] = 0; continue; }
      const float thr = edgeThreshold(base, z);
      float sum = 0; int cnt = 0;
      for (int k = std::max(0, u - r), e = std::min(W - 1, u + r); k <= e; ++k) {
        const float zk = d[k];
        if (zk > 0 && std::fabs(zk - z) < thr) { sum += zk; ++cnt; }
      }
      o[u] = sum / static_cast<float>(cnt);
    }
  }
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const std::size_t i = c.index(u, v);
      const float z = tmp_[i];
      if (z <= 0) { smooth_[i] = 0; continue; }
      const float thr = edgeThreshold(base, z);
      float sum = 0; int cnt = 0;
      for (int k = std::max(0, v - r), e = std::min(H - 1, v + r); k <= e; ++k) {
        const float zk = tmp_[c.index(u, k)];
        if (zk > 0 && std::fabs(zk - z) < thr) { sum += zk; ++cnt; }
      }
      smooth_[i] = sum / static_cast<float>(cnt);
    }
  }
  const int s = p_.step;
  const float ifx = 1.0f / c.fx, ify = 1.0f / c.fy;
  auto cam = [&](int u, int v, float z) {
    return Eigen::Vector3f((static_cast<float>(u) - c.cx) * ifx * z, (static_cast<float>(v) - c.cy) * ify * z, z);
  };
  auto ok = [&](int u, int v, float z0, float thr, float& z) {
    if (u < 0 || v < 0 || u >= W || v >= H) return false;
    z = smooth_[c.index(u, v)];
    return z > 0 && std::fabs(z - z0) < thr;
  };
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const std::size_t i = c.index(u, v);
      const float z0 = smooth_[i];
      if (z0 <= 0 || c.depth[i] <= 0) { c.normals[i].setZero(); continue; }
      const float thr = edgeThreshold(base, z0) * static_cast<float>(s);
      const Eigen::Vector3f p0 = cam(u, v, z0);
      float zl, zr, zu, zd;
      const bool l = ok(u - s, v, z0, thr, zl), rr = ok(u + s, v, z0, thr, zr);
      const bool up = ok(u, v - s, z0, thr, zu), dn = ok(u, v + s, z0, thr, zd);
      if (!(l || rr) || !(up || dn)) { c.normals[i].setZero(); continue; }
      const Eigen::Vector3f a = (rr ? cam(u + s, v, zr) : p0) - (l ? cam(u - s, v, zl) : p0);
      const Eigen::Vector3f b = (dn ? cam(u, v + s, zd) : p0) - (up ? cam(u, v - s, zu) : p0);
      Eigen::Vector3f nrm = a.cross(b);
      const float len = nrm.norm();
      if (len < 1e-12f) { c.normals[i].setZero(); continue; }
      nrm /= len;
      if (nrm.dot(p0) > 0) nrm = -nrm;  // towards the camera
      c.normals[i] = c.R * nrm;
    }
  }
}

}  // namespace overstep::perception
