// How well one depth frame can tell a block's turn about its top's normal at all, against what
// the face fit gets from the same frames. The oracle knows what no station knows: where the block
// lies and the simulated sensor's exact model (the renderer's noise, perception/face_fit.hpp's is
// an approximation). It scans the turn alone and takes the likeliest, the likelihood being each
// pixel's depth under the sensor's lateral spread (a mixture over the pixels around it) and its
// spread along the ray, a dropout, and a mixed depth at a jump. The face fit also has to find the
// block's place. A 50 mm block on a floor 1 m below the camera, its centre 20 to 370 mm out from
// under it.
// usage: bench_face_fit_limit [blocks] [frames per block]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "bench_util.hpp"
#include "core/config.hpp"
#include "perception/face_fit.hpp"
#include "sim/depth_renderer.hpp"

namespace {
using namespace picker;

constexpr double kHalfMm = 25.0;  // the block's half size (firmware_cfg/models/cube_block.ply)

double normalCdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// The noiseless z-depth and incidence a pixel window sees: the block (a box about its centre) or
// the floor (base z = 0). The renderer casts the same rays.
struct Cast {
  int u0, v0, width;
  std::vector<double> z, theta;
  double zAt(int u, int v) const { return z[static_cast<size_t>((v - v0) * width + (u - u0))]; }
  double thetaAt(int u, int v) const { return theta[static_cast<size_t>((v - v0) * width + (u - u0))]; }
};
Cast cast(const perception::PixelRays& rays, const Pose& base_T_camera, const Pose& base_T_part, int u0, int u1, int v0,
          int v1) {
  const Pose part_T_camera = base_T_part.inverse() * base_T_camera;
  Cast c{u0, v0, u1 - u0 + 1, {}, {}};
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      const Eigen::Vector2f& xy = rays.xy[static_cast<size_t>(v) * static_cast<size_t>(rays.intrinsics.width) + static_cast<size_t>(u)];
      const Eigen::Vector3d ray = Eigen::Vector3d(xy.x(), xy.y(), 1).normalized();
      const Eigen::Vector3d o = part_T_camera.translation(), d = part_T_camera.linear() * ray;
      double t_in = -1e18, t_out = 1e18;
      int axis = 0;
      for (int a = 0; a < 3; ++a) {
        double t1 = (-kHalfMm - o[a]) / d[a], t2 = (kHalfMm - o[a]) / d[a];
        if (t1 > t2) std::swap(t1, t2);
        if (t1 > t_in) t_in = t1, axis = a;
        t_out = std::min(t_out, t2);
      }
      double t;
      Eigen::Vector3d normal;  // in the camera frame
      if (t_in <= t_out && t_in > 0) {
        t = t_in;
        normal = part_T_camera.linear().transpose() * Eigen::Vector3d::Unit(axis);
      } else {
        t = -base_T_camera.translation().z() / (base_T_camera.linear() * ray).z();
        normal = base_T_camera.linear().transpose() * Eigen::Vector3d::UnitZ();
      }
      c.z.push_back(t * ray.z());
      c.theta.push_back(std::acos(std::min(1.0, std::abs(normal.dot(ray)))));
    }
  return c;
}

struct Band {
  std::vector<double> oracle, fit;
};
}  // namespace

int main(int argc, char** argv) {
  const int blocks = argc > 1 ? std::atoi(argv[1]) : 48;
  const int frames = argc > 2 ? std::atoi(argv[2]) : 2;
  auto config = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/station.yaml");
  if (!config) return std::fprintf(stderr, "%s\n", config.error().message.c_str()), 1;
  auto mesh = loadMesh(PICKER_SOURCE_DIR "/firmware_cfg/models/cube_block.ply");
  if (!mesh) return std::fprintf(stderr, "%s\n", mesh.error().message.c_str()), 1;
  const auto& cam = config->camera;
  const auto& k = cam.intrinsics;
  const auto& noise = cam.noise;
  const auto rays = perception::pixelRays(k);
  const auto faces = perception::flatConvexFaces(mesh.value(), 400);
  TriangleMesh floor;
  for (const auto& v : {Eigen::Vector3f(0, -500, 0), Eigen::Vector3f(1000, -500, 0), Eigen::Vector3f(1000, 500, 0),
                        Eigen::Vector3f(0, 500, 0)})
    floor.vertices.push_back(v);
  floor.triangles = {{0, 1, 2}, {0, 2, 3}};
  const double under_x = cam.base_T_camera.translation().x(), under_y = cam.base_T_camera.translation().y();
  std::printf("%d blocks, %d frames each: mean | median turn error (deg) about the top's normal\n", blocks, frames);
  Band bands[4], all;
  for (int b = 0; b < blocks; ++b) {
    const double out = 20 + 350.0 * b / std::max(1, blocks - 1), along = 40.0 * (b % 3) - 40, yaw = 7 + 11 * b;
    const Eigen::Vector3d at(under_x + out, under_y + along, kHalfMm);
    const Pose base_T_part = poseFromXyzRpyDeg(at, {0, 0, yaw});
    sim::DepthRenderer renderer;
    sim::RenderInstance f, p;
    f.mesh = &floor;
    p.mesh = &mesh.value();
    p.base_T_mesh = base_T_part;
    p.label = 0;
    renderer.setScene({f, p}, cam.base_T_camera);
    const Pose camera_T_part = cam.base_T_camera.inverse() * base_T_part;
    const Eigen::Vector3d c = camera_T_part.translation();
    const int uc = static_cast<int>(k.fx * c.x() / c.z() + k.cx), vc = static_cast<int>(k.fy * c.y() / c.z() + k.cy);
    constexpr int kWindow = 26, kSpread = 4;  // pixels read about the centre; neighbours mixed
    for (int frame = 1; frame <= frames; ++frame) {
      const uint64_t seed = static_cast<uint64_t>(frame * 1000 + b);
      const auto seen = renderer.render(k, cam.min_range_mm, cam.max_range_mm, noise, true, seed);
      const auto logLikelihood = [&](double turn_deg) {
        const Cast cs = cast(*rays, cam.base_T_camera, poseFromXyzRpyDeg(at, {0, 0, yaw + turn_deg}), uc - kWindow - kSpread,
                             uc + kWindow + kSpread, vc - kWindow - kSpread, vc + kWindow + kSpread);
        double l = 0;
        for (int v = vc - kWindow; v <= vc + kWindow; ++v)
          for (int u = uc - kWindow; u <= uc + kWindow; ++u) {
            const double z = seen.depth[static_cast<size_t>(v) * static_cast<size_t>(k.width) + static_cast<size_t>(u)];
            const double s = sim::kinectLateralSigmaPx(cs.thetaAt(u, v));
            double w1[2 * kSpread + 1];
            for (int d = -kSpread; d <= kSpread; ++d) w1[d + kSpread] = normalCdf((d + 0.5) / s) - normalCdf((d - 0.5) / s);
            double like = 0, weights = 0, z_min = 1e9, z_max = 0;
            for (int dv = -kSpread; dv <= kSpread; ++dv)
              for (int du = -kSpread; du <= kSpread; ++du) {
                const double w = w1[du + kSpread] * w1[dv + kSpread];
                if (w < 1e-7) continue;
                weights += w;
                const double zc = cs.zAt(u + du, v + dv), th = cs.thetaAt(u + du, v + dv);
                z_min = std::min(z_min, zc), z_max = std::max(z_max, zc);
                if (th > noise.grazing_angle_deg * M_PI / 180) {
                  like += w * (z == 0);
                  continue;
                }
                const double sa = std::hypot(sim::kinectAxialSigmaMm(zc / 1000, th), std::sqrt(1.0 / 12));  // and the 1 mm count
                like += w * ((1 - noise.dropout_fraction) * std::exp(-0.5 * std::pow((z - zc) / sa, 2)) / (sa * std::sqrt(2 * M_PI)) +
                             noise.dropout_fraction * (z == 0));
              }
            like /= weights;
            // A share of the pixels at a jump of more than 20 mm report a depth anywhere between.
            const double mixed = z_max - z_min > 20 ? noise.flying_pixel_fraction : 0.002;
            const double between = z >= z_min - 3 && z <= z_max + 3 ? 1.0 / (z_max - z_min + 6) : 0.0;
            l += std::log((1 - mixed) * like + mixed * between + 1e-6);
          }
        return l;
      };
      // The likelihood is flat between the turns at which an edge crosses a pixel's centre: the
      // middle of the likeliest plateau.
      double best = -1e300, lo = 0, hi = 0;
      constexpr double kStepDeg = 0.02;
      for (double d = -2.5; d <= 2.5 + 1e-9; d += kStepDeg) {
        const double l = logLikelihood(d);
        if (l > best + 1e-9)
          best = l, lo = hi = d;
        else if (l > best - 1e-9 && hi >= d - 1.01 * kStepDeg)
          hi = d;
      }
      const double oracle = std::abs(0.5 * (lo + hi));

      DepthFrame depth;
      depth.intrinsics = k;
      depth.depth = seen.depth;
      perception::CloudFromDepthOptions co;
      co.normals = false;
      co.rays = rays;
      auto cloud = perception::cloudFromDepth(depth, co);
      if (!cloud) return std::fprintf(stderr, "%s\n", cloud.error().message.c_str()), 1;
      const auto r = perception::fitFace(*cloud->cloud, *rays, faces, camera_T_part, perception::FaceFitOptions{});
      if (!r.fitted) return std::fprintf(stderr, "block %d: the face fit failed: %s\n", b, r.why_not.c_str()), 1;
      // Its turn about the top's normal; its tilt stays as started.
      const double fit = Eigen::AngleAxisd(r.camera_T_part.linear() * camera_T_part.linear().transpose()).angle() * 180 / M_PI;
      Band& band = bands[std::min(3, static_cast<int>(4 * b / std::max(1, blocks)))];
      for (Band* into : {&band, &all}) into->oracle.push_back(oracle), into->fit.push_back(fit);
    }
  }
  const auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / static_cast<double>(v.size());
  };
  for (int i = 0; i < 4; ++i)
    if (!bands[i].oracle.empty())
      std::printf("  %3.0f-%3.0f mm out: oracle %.2f | %.2f, face fit %.2f | %.2f (%zu frames)\n", 20 + 87.5 * i, 20 + 87.5 * (i + 1),
                  mean(bands[i].oracle), bench::percentile(bands[i].oracle, 50), mean(bands[i].fit),
                  bench::percentile(bands[i].fit, 50), bands[i].oracle.size());
  std::printf("all: oracle %.2f | %.2f deg, face fit %.2f | %.2f deg\n", mean(all.oracle), bench::percentile(all.oracle, 50),
              mean(all.fit), bench::percentile(all.fit, 50));
  return 0;
}
