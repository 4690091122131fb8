#include "sim/depth_renderer.hpp"

#include <embree3/rtcore.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <thread>

namespace picker::sim {

double kinectAxialSigmaMm(double z_m, double theta) {
  const double t = std::min(theta, M_PI / 2 - 1e-3);
  return 1.5 - 0.5 * z_m + 0.3 * z_m * z_m +
         0.1 * std::pow(z_m, 1.5) * t * t / ((M_PI / 2 - t) * (M_PI / 2 - t));
}

double kinectLateralSigmaPx(double theta) {
  const double t = std::min(theta, M_PI / 2 - 1e-3);
  return 0.8 + 0.035 * t / (M_PI / 2 - t);
}

struct DepthRenderer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<int> prim_label;  // per triangle
  std::vector<float> prim_albedo;

  Impl() {
    device = rtcNewDevice("threads=1");
    if (!device) throw std::runtime_error("embree: cannot create a device");
  }
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    rtcReleaseDevice(device);
  }
};

DepthRenderer::DepthRenderer() : impl_(std::make_unique<Impl>()) {}
DepthRenderer::~DepthRenderer() = default;

void DepthRenderer::setScene(const std::vector<RenderInstance>& instances, const Pose& base_T_camera) {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_LOW);  // rebuilt every frame
  size_t nv = 0, nt = 0;
  for (const auto& in : instances) {
    nv += in.mesh->vertices.size();
    nt += in.mesh->triangles.size();
  }
  impl_->prim_label.assign(nt, -1);
  impl_->prim_albedo.assign(nt, 0.8f);
  if (nt == 0) {
    rtcCommitScene(impl_->scene);
    return;
  }
  RTCGeometry g = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
  auto* ib = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), nt));
  const Pose camera_T_base = base_T_camera.inverse();
  size_t v0 = 0, t0 = 0;
  for (const auto& in : instances) {
    const Eigen::Isometry3f camera_T_mesh = (camera_T_base * in.base_T_mesh).cast<float>();
    for (const auto& v : in.mesh->vertices) {
      const Eigen::Vector3f p = camera_T_mesh * v;
      vb[3 * v0 + 0] = p.x();
      vb[3 * v0 + 1] = p.y();
      vb[3 * v0 + 2] = p.z();
      ++v0;
    }
    const auto base = static_cast<unsigned>(v0 - in.mesh->vertices.size());
    for (const auto& t : in.mesh->triangles) {
      ib[3 * t0 + 0] = base + t[0];
      ib[3 * t0 + 1] = base + t[1];
      ib[3 * t0 + 2] = base + t[2];
      impl_->prim_label[t0] = in.label;
      impl_->prim_albedo[t0] = in.albedo;
      ++t0;
    }
  }
  rtcCommitGeometry(g);
  rtcAttachGeometry(impl_->scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(impl_->scene);
}

namespace {
// Normalised camera ray for pixel (u, v): inverts the Brown-Conrady model by fixed-point iteration.
Eigen::Vector2d pixelToNormalized(const CameraIntrinsics& k, double u, double v) {
  const double xd = (u - k.cx) / k.fx, yd = (v - k.cy) / k.fy;
  if (!k.hasDistortion()) return {xd, yd};
  double x = xd, y = yd;
  for (int i = 0; i < 8; ++i) {
    const double r2 = x * x + y * y;
    const double radial = 1 + k.k1 * r2 + k.k2 * r2 * r2 + k.k3 * r2 * r2 * r2;
    const double dx = 2 * k.p1 * x * y + k.p2 * (r2 + 2 * x * x);
    const double dy = k.p1 * (r2 + 2 * y * y) + 2 * k.p2 * x * y;
    x = (xd - dx) / radial;
    y = (yd - dy) / radial;
  }
  return {x, y};
}
}  // namespace

RenderOutput DepthRenderer::render(const CameraIntrinsics& k, double min_range_mm, double max_range_mm,
                                   const DepthNoiseConfig& noise, bool noisy, uint64_t frame_seed) const {
  RenderOutput out;
  out.width = k.width;
  out.height = k.height;
  const size_t n = static_cast<size_t>(k.width) * k.height;
  out.depth_mm.assign(n, 0.f);
  out.intensity.assign(n, 0);
  out.label.assign(n, -1);
  std::vector<float> theta_img(n, 0.f);
  RTCScene scene = impl_->scene;
  const double grazing = noise.grazing_angle_deg * M_PI / 180.0;

  auto renderRows = [&](int row_begin, int row_end) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (int v = row_begin; v < row_end; ++v) {
      std::mt19937_64 rng(frame_seed * 1000003ULL + static_cast<uint64_t>(v) * 7919ULL + noise.seed);
      std::normal_distribution<double> gauss(0.0, 1.0);
      std::uniform_real_distribution<double> uni(0.0, 1.0);
      for (int u = 0; u < k.width; ++u) {
        const size_t idx = static_cast<size_t>(v) * k.width + u;
        double pu = u, pv = v;
        // Two passes when lateral noise is on: the first finds the incidence angle.
        for (int pass = 0; pass < 2; ++pass) {
          const Eigen::Vector2d xy = pixelToNormalized(k, pu, pv);
          const Eigen::Vector3d dir = Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
          RTCRayHit rh;
          rh.ray.org_x = rh.ray.org_y = rh.ray.org_z = 0.f;
          rh.ray.dir_x = static_cast<float>(dir.x());
          rh.ray.dir_y = static_cast<float>(dir.y());
          rh.ray.dir_z = static_cast<float>(dir.z());
          rh.ray.tnear = 0.f;
          rh.ray.tfar = std::numeric_limits<float>::infinity();
          rh.ray.mask = 0xFFFFFFFF;
          rh.ray.flags = 0;
          rh.ray.time = 0.f;
          rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
          rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
          if (scene) rtcIntersect1(scene, &ctx, &rh);
          if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
            out.depth_mm[idx] = 0.f;
            break;
          }
          const Eigen::Vector3d ng = Eigen::Vector3d(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z).normalized();
          const double cos_t = std::min(1.0, std::abs(ng.dot(dir)));
          const double theta = std::acos(cos_t);
          if (pass == 0 && noisy && noise.lateral) {
            const double s = kinectLateralSigmaPx(theta);
            pu = u + s * gauss(rng);
            pv = v + s * gauss(rng);
            continue;
          }
          const double z = rh.ray.tfar * dir.z();
          out.depth_mm[idx] = static_cast<float>(z);
          out.label[idx] = static_cast<int16_t>(impl_->prim_label[rh.hit.primID]);
          theta_img[idx] = static_cast<float>(theta);
          const double albedo = impl_->prim_albedo[rh.hit.primID];
          out.intensity[idx] = static_cast<uint16_t>(
              std::min(65535.0, 30000.0 * albedo * cos_t * (1.0e6 / std::max(1.0, z * z))));
          break;
        }
        double z = out.depth_mm[idx];
        if (z <= 0) continue;
        if (noisy) {
          const double theta = theta_img[idx];
          if (noise.grazing_dropout && theta > grazing) z = 0;
          if (z > 0 && noise.axial) z += kinectAxialSigmaMm(z / 1000.0, theta) * gauss(rng);
          if (z > 0 && noise.random_dropouts && uni(rng) < noise.dropout_fraction) z = 0;
        }
        if (z < min_range_mm || z > max_range_mm) z = 0;
        out.depth_mm[idx] = static_cast<float>(z);
        if (z == 0) out.label[idx] = -1;
      }
    }
  };
  const int half = k.height / 2;
  std::thread second(renderRows, half, k.height);
  renderRows(0, half);
  second.join();

  if (noisy && noise.flying_pixels) {
    // Mixed-pixel depths where the surface jumps, as a time-of-flight sensor reports them.
    std::mt19937_64 rng(frame_seed * 31 + noise.seed + 17);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    const std::vector<float> src = out.depth_mm;
    for (int v = 1; v + 1 < k.height; ++v) {
      for (int u = 1; u + 1 < k.width; ++u) {
        const size_t idx = static_cast<size_t>(v) * k.width + u;
        const float z = src[idx];
        if (z <= 0) continue;
        const size_t nb[4] = {idx - 1, idx + 1, idx - k.width, idx + k.width};
        for (size_t j : nb) {
          if (src[j] > z + 20.f && uni(rng) < noise.flying_pixel_fraction) {
            const double a = uni(rng);
            out.depth_mm[idx] = static_cast<float>(z + a * (src[j] - z));
            out.label[idx] = -1;
            break;
          }
        }
      }
    }
  }
  out.depth.resize(n);
  for (size_t i = 0; i < n; ++i)
    out.depth[i] = static_cast<uint16_t>(std::clamp(std::lround(out.depth_mm[i] / k.depth_unit_mm), 0L, 65535L));
  return out;
}

}  // namespace picker::sim
