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
         0.1 * z_m * std::sqrt(z_m) * t * t / ((M_PI / 2 - t) * (M_PI / 2 - t));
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
  std::vector<int> prim_instance;
  struct Pattern {
    Eigen::Isometry3f mesh_T_camera;
    float square_mm;
    int cols, rows;
  };
  std::vector<Pattern> patterns;  // per instance
  // Unit ray per pixel for the last intrinsics seen (undistortion is iterative: done once).
  std::vector<Eigen::Vector3d> rays;
  CameraIntrinsics rays_for{};
  bool rays_valid = false;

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
  impl_->prim_instance.assign(nt, 0);
  impl_->patterns.clear();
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
    const int instance = static_cast<int>(impl_->patterns.size());
    impl_->patterns.push_back({camera_T_mesh.inverse(), static_cast<float>(in.checker_mm), in.checker_cols, in.checker_rows});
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
      impl_->prim_instance[t0] = instance;
      ++t0;
    }
  }
  rtcCommitGeometry(g);
  rtcAttachGeometry(impl_->scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(impl_->scene);
}

namespace {
// Seeded, fast and good enough for sensor noise: xoshiro128+ with Box-Muller pairs.
class FastRandom {
 public:
  explicit FastRandom(uint64_t seed) {
    for (auto& w : s_) {  // splitmix64 to fill the state
      seed += 0x9E3779B97F4A7C15ULL;
      uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
      w = static_cast<uint32_t>(z ^ (z >> 31));
    }
  }
  float uniform() {  // [0, 1)
    const uint32_t r = s_[0] + s_[3], t = s_[1] << 9;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = (s_[3] << 11) | (s_[3] >> 21);
    return static_cast<float>(r >> 8) * (1.0f / 16777216.0f);
  }
  float gaussian() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const float u1 = std::max(uniform(), 1e-7f), u2 = uniform();
    const float r = std::sqrt(-2.0f * std::log(u1)), a = 2.0f * static_cast<float>(M_PI) * u2;
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }

 private:
  uint32_t s_[4];
  float spare_ = 0;
  bool has_spare_ = false;
};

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

  {
    const auto& c = impl_->rays_for;
    const bool same = impl_->rays_valid && c.width == k.width && c.height == k.height && c.fx == k.fx &&
                      c.fy == k.fy && c.cx == k.cx && c.cy == k.cy && c.k1 == k.k1 && c.k2 == k.k2 &&
                      c.p1 == k.p1 && c.p2 == k.p2 && c.k3 == k.k3;
    if (!same) {
      impl_->rays.resize(n);
      for (int v = 0; v < k.height; ++v)
        for (int u = 0; u < k.width; ++u) {
          const Eigen::Vector2d xy = pixelToNormalized(k, u, v);
          impl_->rays[static_cast<size_t>(v) * k.width + u] = Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
        }
      impl_->rays_for = k;
      impl_->rays_valid = true;
    }
  }
  const std::vector<Eigen::Vector3d>& rays = impl_->rays;
  // Pass 1: one noiseless ray per pixel (packets of 8 along a row).
  std::vector<float> clean(n, 0.f);
  auto castRows = [&](int row_begin, int row_end) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    alignas(32) int valid[8];
    RTCRayHit8 rh;
    for (int v = row_begin; v < row_end; ++v) {
      for (int u0 = 0; u0 < k.width; u0 += 8) {
        Eigen::Vector3d dirs[8];
        for (int j = 0; j < 8; ++j) {
          const int u = u0 + j;
          valid[j] = u < k.width ? -1 : 0;
          dirs[j] = rays[static_cast<size_t>(v) * k.width + std::min(u, k.width - 1)];
          rh.ray.org_x[j] = rh.ray.org_y[j] = rh.ray.org_z[j] = 0.f;
          rh.ray.dir_x[j] = static_cast<float>(dirs[j].x());
          rh.ray.dir_y[j] = static_cast<float>(dirs[j].y());
          rh.ray.dir_z[j] = static_cast<float>(dirs[j].z());
          rh.ray.tnear[j] = 0.f;
          rh.ray.tfar[j] = std::numeric_limits<float>::infinity();
          rh.ray.mask[j] = 0xFFFFFFFF;
          rh.ray.flags[j] = 0;
          rh.ray.time[j] = 0.f;
          rh.hit.geomID[j] = RTC_INVALID_GEOMETRY_ID;
          rh.hit.instID[0][j] = RTC_INVALID_GEOMETRY_ID;
        }
        if (scene) rtcIntersect8(valid, scene, &ctx, &rh);
        for (int j = 0; j < 8 && u0 + j < k.width; ++j) {
          const size_t idx = static_cast<size_t>(v) * k.width + u0 + j;
          if (rh.hit.geomID[j] == RTC_INVALID_GEOMETRY_ID) continue;
          const Eigen::Vector3d ng = Eigen::Vector3d(rh.hit.Ng_x[j], rh.hit.Ng_y[j], rh.hit.Ng_z[j]).normalized();
          const double cos_t = std::min(1.0, std::abs(ng.dot(dirs[j])));
          const double z = rh.ray.tfar[j] * dirs[j].z();
          clean[idx] = static_cast<float>(z);
          theta_img[idx] = std::acos(static_cast<float>(cos_t));
          out.label[idx] = static_cast<int16_t>(impl_->prim_label[rh.hit.primID[j]]);
          double albedo = impl_->prim_albedo[rh.hit.primID[j]];
          const auto& pat = impl_->patterns[static_cast<size_t>(impl_->prim_instance[rh.hit.primID[j]])];
          if (pat.square_mm > 0) {
            const Eigen::Vector3f m = pat.mesh_T_camera * (dirs[j] * rh.ray.tfar[j]).cast<float>();
            const float fx = m.x() / pat.square_mm + pat.cols / 2.0f, fy = m.y() / pat.square_mm + pat.rows / 2.0f;
            if (fx >= 0 && fy >= 0 && fx < pat.cols && fy < pat.rows)
              albedo = ((static_cast<int>(fx) + static_cast<int>(fy)) % 2) ? 0.95 : 0.05;
            else
              albedo = 0.95;
          }
          out.intensity[idx] = static_cast<uint16_t>(
              std::min(65535.0, 30000.0 * albedo * cos_t * (1.0e6 / std::max(1.0, z * z))));
        }
      }
    }
  };
  // Pass 2: the sensor. Lateral noise samples the clean image at a jittered pixel; then axial
  // noise, grazing and range limits, dropouts.
  std::vector<int16_t> clean_label;
  auto noiseRows = [&](int row_begin, int row_end) {
    for (int v = row_begin; v < row_end; ++v) {
      FastRandom rng(frame_seed * 1000003ULL + static_cast<uint64_t>(v) * 7919ULL + noise.seed);
      const auto gauss = [](FastRandom& r) { return r.gaussian(); };
      const auto uni = [](FastRandom& r) { return r.uniform(); };
      for (int u = 0; u < k.width; ++u) {
        const size_t idx = static_cast<size_t>(v) * k.width + u;
        size_t src = idx;
        if (noisy && noise.lateral && clean[idx] > 0) {
          const float s = static_cast<float>(kinectLateralSigmaPx(theta_img[idx]));
          const int su = std::clamp(static_cast<int>(std::lround(u + s * gauss(rng))), 0, k.width - 1);
          const int sv = std::clamp(static_cast<int>(std::lround(v + s * gauss(rng))), 0, k.height - 1);
          src = static_cast<size_t>(sv) * k.width + su;
        }
        double z = clean[src];
        out.label[idx] = clean_label[src];
        if (z > 0 && noisy) {
          const double theta = theta_img[src];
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
  {
    std::thread second(castRows, half, k.height);
    castRows(0, half);
    second.join();
  }
  clean_label = out.label;
  {
    std::thread second(noiseRows, half, k.height);
    noiseRows(0, half);
    second.join();
  }

  // Pass 3: mixed-pixel depths where the surface jumps, as a time-of-flight sensor reports them;
  // then quantisation to depth counts.
  out.depth.resize(n);
  const std::vector<float> src = noisy && noise.flying_pixels ? out.depth_mm : std::vector<float>{};
  auto finishRows = [&](int row_begin, int row_end) {
    for (int v = row_begin; v < row_end; ++v) {
      if (!src.empty() && v > 0 && v + 1 < k.height) {
        FastRandom rng(frame_seed * 31 + noise.seed + 17 + static_cast<uint64_t>(v) * 104729ULL);
        for (int u = 1; u + 1 < k.width; ++u) {
          const size_t idx = static_cast<size_t>(v) * k.width + u;
          const float z = src[idx];
          if (z <= 0) continue;
          const size_t nb[4] = {idx - 1, idx + 1, idx - k.width, idx + k.width};
          for (size_t j : nb) {
            if (src[j] > z + 20.f && rng.uniform() < noise.flying_pixel_fraction) {
              out.depth_mm[idx] = z + rng.uniform() * (src[j] - z);
              out.label[idx] = -1;
              break;
            }
          }
        }
      }
      for (int u = 0; u < k.width; ++u) {
        const size_t idx = static_cast<size_t>(v) * k.width + u;
        out.depth[idx] = static_cast<uint16_t>(std::clamp(std::lround(out.depth_mm[idx] / k.depth_unit_mm), 0L, 65535L));
      }
    }
  };
  {
    std::thread second(finishRows, half, k.height);
    finishRows(0, half);
    second.join();
  }
  return out;
}

}  // namespace picker::sim
