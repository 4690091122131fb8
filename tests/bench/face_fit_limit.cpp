// How well one depth frame can tell a block's turn about its top's normal at all, against what
// the face fit gets from the same frames. The oracle knows what no station knows: the simulated
// sensor's exact model (the renderer's noise; perception/face_fit.hpp's is an approximation), the
// block's height and tilt, and in its first two figures its place across the floor too. The
// likelihood is each pixel's depth under the sensor's lateral spread (a mixture over the pixels
// around it) and its spread along the ray, a dropout, and a mixed depth at a jump. Three figures:
// - place known, the turn alone scanned: the likeliest turn;
// - place known: the median of the turn's posterior (a flat prior; no estimate from this
//   likelihood has a smaller mean absolute error over turns drawn so);
// - place unknown: the median of the turn's posterior with the place across the floor integrated
//   out (a grid about where the face fit left the block, which knows nothing of the truth).
// A 50 mm block on a floor 1 m below the camera, its centre 20 to 370 mm out from under it.
// usage: bench_face_fit_limit [blocks] [frames per block]
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "bench_util.hpp"
#include "core/config.hpp"
#include "perception/face_fit.hpp"
#include "sim/depth_renderer.hpp"

namespace {
using namespace picker;

constexpr double kHalfMm = 25.0;  // the block's half size (firmware_cfg/models/cube_block.ply)

double normalCdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

constexpr int kWindow = 26, kSpread = 4;  // pixels read about the block's centre; neighbours mixed
constexpr int kSide = 2 * kSpread + 1;

// What a pixel's ray meets first: the floor (base z = 0) or one of the block's sides (a box about
// its centre), and the z-depth there; the incidence when asked, on the block only (the floor's and
// the top's, both horizontal, are the same whatever the block's pose). The renderer casts the same
// rays.
enum : int8_t { kFloor = 0, kTop = 6 };  // a side: 1 + 2 axis + (entered from its + end)
struct Hit {
  int8_t label;
  double z, theta;
};
struct Scene {
  const perception::PixelRays& rays;
  Pose base_T_camera;
  Hit cast(int u, int v, const Pose& part_T_camera, bool with_theta) const {
    const Eigen::Vector2f& xy = rays.xy[static_cast<size_t>(v) * static_cast<size_t>(rays.intrinsics.width) + static_cast<size_t>(u)];
    const Eigen::Vector3d ray(xy.x(), xy.y(), 1);  // z-depth = distance along it
    const Eigen::Vector3d o = part_T_camera.translation(), d = part_T_camera.linear() * ray;
    double t_in = -1e18, t_out = 1e18;
    int axis = 0;
    for (int a = 0; a < 3; ++a) {
      double t1 = (-kHalfMm - o[a]) / d[a], t2 = (kHalfMm - o[a]) / d[a];
      if (t1 > t2) std::swap(t1, t2);
      if (t1 > t_in) t_in = t1, axis = a;
      t_out = std::min(t_out, t2);
    }
    if (t_in <= t_out && t_in > 0) {
      const Eigen::Vector3d n = part_T_camera.linear().transpose() * Eigen::Vector3d::Unit(axis);
      return {static_cast<int8_t>(1 + 2 * axis + (d[axis] < 0)), t_in,
              with_theta ? std::acos(std::min(1.0, std::abs(n.dot(ray.normalized())))) : 0.0};
    }
    return {kFloor, horizontal(ray, 0), 0.0};
  }
  // The z-depth of the horizontal plane at height h along a ray (x, y, 1), and its incidence.
  double horizontal(const Eigen::Vector3d& ray, double h) const {
    return (h - base_T_camera.translation().z()) / (base_T_camera.linear() * ray).z();
  }
  double horizontalTheta(const Eigen::Vector3d& ray) const {
    const Eigen::Vector3d up = base_T_camera.linear().transpose() * Eigen::Vector3d::UnitZ();
    return std::acos(std::min(1.0, std::abs(up.dot(ray.normalized()))));
  }
};

// The log-likelihood of a frame's depths about a block, at a turn about the top's normal and a
// shift across it, under the sensor's exact model: each pixel samples the noiseless depth of a
// pixel about it (the lateral spread by its own incidence), then the spread along the ray by the
// incidence there, grazing and random dropouts, the 1 mm count, and at a jump of more than 20 mm a
// share of mixed depths anywhere between. Only pixels near the block's outline are read: elsewhere
// every pixel about them sees the same surface whatever the turn and shift (within a pixel), so
// their share is the same for all.
class Likelihood {
 public:
  Likelihood(const Scene& scene, const DepthNoiseConfig& noise, const std::vector<uint16_t>& depth, double unit_mm, int width, const Eigen::Vector3d& at,
             double yaw_deg, int uc, int vc)
      : scene_(scene), noise_(noise), at_(at), yaw_deg_(yaw_deg), u0_(uc - kWindow - kSpread), v0_(vc - kWindow - kSpread) {
    const Pose truth_T_camera = poseFromXyzRpyDeg(at, {0, 0, yaw_deg}).inverse() * scene.base_T_camera;
    std::vector<int8_t> labels(static_cast<size_t>(kCast * kCast));
    for (int v = 0; v < kCast; ++v)
      for (int u = 0; u < kCast; ++u) labels[static_cast<size_t>(v * kCast + u)] = scene.cast(u0_ + u, v0_ + v, truth_T_camera, false).label;
    const int reach = kSpread + 2;
    needed_.assign(labels.size(), 0);
    for (int v = kSpread; v < kCast - kSpread; ++v)
      for (int u = kSpread; u < kCast - kSpread; ++u) {
        bool mixed = false;
        for (int dv = -reach; dv <= reach && !mixed; ++dv)
          for (int du = -reach; du <= reach && !mixed; ++du) {
            const int a = std::clamp(u + du, 0, kCast - 1), b = std::clamp(v + dv, 0, kCast - 1);
            mixed = labels[static_cast<size_t>(b * kCast + a)] != labels[static_cast<size_t>(v * kCast + u)];
          }
        if (!mixed) continue;
        Pixel p{u, v, unit_mm * depth[static_cast<size_t>(v0_ + v) * static_cast<size_t>(width) + static_cast<size_t>(u0_ + u)], {}, {}, {}, {}, {}};
        for (int dv = -kSpread; dv <= kSpread; ++dv)
          for (int du = -kSpread; du <= kSpread; ++du) {
            const size_t n = static_cast<size_t>((dv + kSpread) * kSide + du + kSpread);
            const Eigen::Vector3d ray = rayAt(u + du, v + dv);
            const double theta = scene.horizontalTheta(ray);
            p.z_floor[n] = scene.horizontal(ray, 0), p.z_top[n] = scene.horizontal(ray, 2 * kHalfMm);
            p.floor[n] = term(p.z, p.z_floor[n], theta), p.top[n] = term(p.z, p.z_top[n], theta);
            needed_[static_cast<size_t>((v + dv) * kCast + u + du)] = 1;
          }
        weights(scene.horizontalTheta(rayAt(u, v)), p.w_plane);
        pixels_.push_back(p);
      }
  }
  double operator()(double turn_deg, double da, double db) const {
    const Pose part_T_camera = poseFromXyzRpyDeg(at_ + Eigen::Vector3d(da, db, 0), {0, 0, yaw_deg_ + turn_deg}).inverse() * scene_.base_T_camera;
    std::vector<Hit> hits(static_cast<size_t>(kCast * kCast));
    for (size_t i = 0; i < hits.size(); ++i)
      if (needed_[i]) hits[i] = scene_.cast(u0_ + static_cast<int>(i) % kCast, v0_ + static_cast<int>(i) / kCast, part_T_camera, true);
    double l = 0;
    std::array<double, kSide> w_side;
    for (const Pixel& p : pixels_) {
      const Hit& self = hits[static_cast<size_t>(p.v * kCast + p.u)];
      const bool plane = self.label == kFloor || self.label == kTop;
      if (!plane) weights(self.theta, w_side);
      const std::array<double, kSide>& w1 = plane ? p.w_plane : w_side;
      double like = 0, total = 0, z_min = 1e9, z_max = 0;
      for (int dv = 0; dv < kSide; ++dv)
        for (int du = 0; du < kSide; ++du) {
          const double w = w1[static_cast<size_t>(du)] * w1[static_cast<size_t>(dv)];
          if (w < 1e-7) continue;
          const size_t n = static_cast<size_t>(dv * kSide + du);
          const Hit& h = hits[static_cast<size_t>((p.v + dv - kSpread) * kCast + p.u + du - kSpread)];
          const double z = h.label == kFloor ? p.z_floor[n] : h.label == kTop ? p.z_top[n] : h.z;
          total += w;
          z_min = std::min(z_min, z), z_max = std::max(z_max, z);
          like += w * (h.label == kFloor ? p.floor[n] : h.label == kTop ? p.top[n] : term(p.z, h.z, h.theta));
        }
      like /= total;
      const double mixed = z_max - z_min > 20 ? noise_.flying_pixel_fraction : 0.002;
      const double between = p.z >= z_min - 3 && p.z <= z_max + 3 ? 1.0 / (z_max - z_min + 6) : 0.0;
      l += std::log((1 - mixed) * like + mixed * between + 1e-6);
    }
    return l;
  }

 private:
  static constexpr int kCast = 2 * (kWindow + kSpread) + 1;
  struct Pixel {
    int u, v;  // in the cast window
    double z;  // measured
    std::array<double, kSide * kSide> z_floor, z_top, floor, top;  // about it: depths, and their terms
    std::array<double, kSide> w_plane;                             // its spread's weights on floor or top
  };
  Eigen::Vector3d rayAt(int u, int v) const {
    const auto& k = scene_.rays.intrinsics;
    const Eigen::Vector2f& xy = scene_.rays.xy[static_cast<size_t>(v0_ + v) * static_cast<size_t>(k.width) + static_cast<size_t>(u0_ + u)];
    return {xy.x(), xy.y(), 1};
  }
  // A pixel sampling a noiseless depth zc seen at incidence theta reports z.
  double term(double z, double zc, double theta) const {
    if (theta > noise_.grazing_angle_deg * M_PI / 180) return z == 0;
    const double sa = std::hypot(sim::kinectAxialSigmaMm(zc / 1000, theta), std::sqrt(1.0 / 12));  // and the 1 mm count
    return (1 - noise_.dropout_fraction) * std::exp(-0.5 * std::pow((z - zc) / sa, 2)) / (sa * std::sqrt(2 * M_PI)) +
           noise_.dropout_fraction * (z == 0);
  }
  static void weights(double theta, std::array<double, kSide>& w) {
    const double s = sim::kinectLateralSigmaPx(theta);
    for (int d = -kSpread; d <= kSpread; ++d) w[static_cast<size_t>(d + kSpread)] = normalCdf((d + 0.5) / s) - normalCdf((d - 0.5) / s);
  }
  const Scene& scene_;
  const DepthNoiseConfig& noise_;
  Eigen::Vector3d at_;
  double yaw_deg_;
  int u0_, v0_;
  std::vector<char> needed_;
  std::vector<Pixel> pixels_;
};

struct Band {
  std::vector<double> oracle, bayes, free, fit;
};

// log(sum(exp(logs))), without overflow.
double logSumExp(const std::vector<double>& logs) {
  const double top = *std::max_element(logs.begin(), logs.end());
  double sum = 0;
  for (double l : logs) sum += std::exp(l - top);
  return top + std::log(sum);
}

// The median of a posterior given on an even grid by its logs.
double posteriorMedian(const std::vector<double>& at, const std::vector<double>& logs, double step) {
  const double total = logSumExp(logs);
  double below = 0;
  for (size_t i = 0; i < logs.size(); ++i) {
    const double w = std::exp(logs[i] - total);
    if (below + w >= 0.5) return at[i] - step / 2 + step * (0.5 - below) / w;
    below += w;
  }
  return at.back();
}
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
  struct Frame {
    int block;
    double oracle, bayes, free, fit, edge_mass, turn_edge_mass;
  };
  std::vector<Frame> results(static_cast<size_t>(blocks * frames));
  std::vector<std::string> failures;
  std::mutex failing;
  const Scene scene{*rays, cam.base_T_camera};
  const auto run = [&](int first, int stride) {
    for (int b = first; b < blocks; b += stride) {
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
      for (int frame = 1; frame <= frames; ++frame) {
        Frame& result = results[static_cast<size_t>(b * frames + frame - 1)];
        result.block = b;
        const uint64_t seed = static_cast<uint64_t>(frame * 1000 + b);
        const auto seen = renderer.render(k, cam.min_range_mm, cam.max_range_mm, noise, true, seed);
        const Likelihood likelihood(scene, noise, seen.depth, k.depth_unit_mm, k.width, at, yaw, uc, vc);
        // The place known: the likelihood is flat between the turns at which an edge crosses a
        // pixel's centre; the middle of the likeliest plateau, and the posterior's median (a flat
        // prior over the turn: no estimate has a smaller mean absolute error over turns drawn so).
        {
          double best = -1e300, lo = 0, hi = 0;
          constexpr double kStepDeg = 0.02;
          std::vector<double> turns, logs;
          for (double d = -2.5; d <= 2.5 + 1e-9; d += kStepDeg) {
            const double l = likelihood(d, 0, 0);
            turns.push_back(d), logs.push_back(l);
            if (l > best + 1e-9)
              best = l, lo = hi = d;
            else if (l > best - 1e-9 && hi >= d - 1.01 * kStepDeg)
              hi = d;
          }
          result.oracle = std::abs(0.5 * (lo + hi));
          result.bayes = std::abs(posteriorMedian(turns, logs, kStepDeg));
        }
        DepthFrame depth;
        depth.intrinsics = k;
        depth.depth = seen.depth;
        perception::CloudFromDepthOptions co;
        co.normals = false;
        co.rays = rays;
        auto cloud = perception::cloudFromDepth(depth, co);
        if (!cloud) {
          const std::lock_guard<std::mutex> hold(failing);
          failures.push_back(cloud.error().message);
          return;
        }
        const auto r = perception::fitFace(*cloud->cloud, *rays, faces, camera_T_part, perception::FaceFitOptions{});
        if (!r.fitted) {
          const std::lock_guard<std::mutex> hold(failing);
          failures.push_back("block " + std::to_string(b) + ": the face fit failed: " + r.why_not);
          return;
        }
        // Its turn about the top's normal; its tilt stays as started.
        result.fit = Eigen::AngleAxisd(r.camera_T_part.linear() * camera_T_part.linear().transpose()).angle() * 180 / M_PI;
        // The place unknown too (a flat prior across the top): the turn's marginal posterior, its
        // median, on a grid about where the face fit left the block (no knowledge of the truth);
        // and the share of the posterior on the grid's border, across the top and in the turn.
        {
          const Pose fitted = cam.base_T_camera * r.camera_T_part;
          const Eigen::Matrix3d turned = fitted.linear() * base_T_part.linear().transpose();
          const double turn0 = std::atan2(turned(1, 0), turned(0, 0)) * 180 / M_PI;
          const Eigen::Vector3d shift0 = fitted.translation() - base_T_part.translation();
          constexpr double kTurnStep = 0.05, kTurnReach = 3.0, kPlaceStep = 0.15, kPlaceReach = 1.5;
          const int places = static_cast<int>(std::lround(kPlaceReach / kPlaceStep));
          const int turns_each_way = static_cast<int>(std::lround(kTurnReach / kTurnStep));
          std::vector<double> turns, logs, across;  // across: the log mass on the border across the top
          for (int t = -turns_each_way; t <= turns_each_way; ++t) {
            const double d = turn0 + t * kTurnStep;
            std::vector<double> ls, border;
            for (int i = -places; i <= places; ++i)
              for (int j = -places; j <= places; ++j) {
                ls.push_back(likelihood(d, shift0.x() + i * kPlaceStep, shift0.y() + j * kPlaceStep));
                if (std::abs(i) == places || std::abs(j) == places) border.push_back(ls.back());
              }
            turns.push_back(d), logs.push_back(logSumExp(ls)), across.push_back(logSumExp(border));
          }
          result.free = std::abs(posteriorMedian(turns, logs, kTurnStep));
          const double total = logSumExp(logs);
          result.edge_mass = std::exp(logSumExp(across) - total);
          result.turn_edge_mass = std::exp(logSumExp({logs.front(), logs.back()}) - total);
        }
      }
    }
  };
  {
    std::thread second(run, 1, 2);
    run(0, 2);
    second.join();
  }
  if (!failures.empty()) return std::fprintf(stderr, "%s\n", failures.front().c_str()), 1;
  Band bands[4], all;
  double edge_mass = 0, turn_edge_mass = 0;
  int wide = 0;
  for (const Frame& f : results) {
    wide += f.edge_mass + f.turn_edge_mass > 1e-2;
    turn_edge_mass = std::max(turn_edge_mass, f.turn_edge_mass);
    Band& band = bands[std::min(3, static_cast<int>(4 * f.block / std::max(1, blocks)))];
    for (Band* into : {&band, &all})
      into->oracle.push_back(f.oracle), into->bayes.push_back(f.bayes), into->free.push_back(f.free), into->fit.push_back(f.fit);
    edge_mass = std::max(edge_mass, f.edge_mass);
  }
  const auto line = [&](const Band& band) {
    std::printf("oracle %.2f | %.2f, posterior median %.2f | %.2f, place unknown %.2f | %.2f, face fit %.2f | %.2f (%zu frames)\n",
                bench::mean(band.oracle), bench::percentile(band.oracle, 50), bench::mean(band.bayes), bench::percentile(band.bayes, 50),
                bench::mean(band.free), bench::percentile(band.free, 50), bench::mean(band.fit), bench::percentile(band.fit, 50), band.oracle.size());
  };
  for (int i = 0; i < 4; ++i)
    if (!bands[i].oracle.empty()) std::printf("  %3.0f-%3.0f mm out: ", 20 + 87.5 * i, 20 + 87.5 * (i + 1)), line(bands[i]);
  std::printf("all: "), line(all);
  std::printf("place unknown, the most posterior on the grid's border in a frame: %.1e across the top, %.1e in the turn; over 1 %% in %d "
              "frames\n", edge_mass, turn_edge_mass, wide);
  return 0;
}
