#include "perception/verification.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace picker::perception {
namespace {

constexpr double kMinFacingCos = 0.3;  // samples facing the camera within about 72 deg
constexpr int kNeighbourhood = 2;       // pixels each way around a sample's
constexpr int kOwnReach = 3;            // pixels each way in which the part may hide itself

}  // namespace

FreeSpaceResult freeSpaceCheck(const PartModel& model, const Pose& camera_T_part, const Cloud& image,
                               const CameraIntrinsics& k, const FreeSpaceOptions& o) {
  FreeSpaceResult r;
  if (!model.points || image.width != static_cast<uint32_t>(k.width) || image.height != static_cast<uint32_t>(k.height))
    return r;
  const Eigen::Isometry3f T = camera_T_part.cast<float>();
  const Eigen::Matrix3f R = T.linear();
  // The samples the camera sees well, with their pixels: at grazing angles the part's own flank is
  // where the sensor's noise and dropouts are.
  struct Seen {
    int u, v;
    float range;
  };
  std::vector<Seen> seen;
  int u0 = k.width, v0 = k.height, u1 = -1, v1 = -1;
  for (const auto& s : model.points->points) {
    const Eigen::Vector3f p = T * s.getVector3fMap();
    const Eigen::Vector3f n = R * s.getNormalVector3fMap();
    if (n.dot(p) > -kMinFacingCos * p.norm()) continue;
    int u = 0, v = 0;
    if (!projectToPixel(k, p, u, v)) continue;
    seen.push_back({u, v, p.norm()});
    u0 = std::min(u0, u), v0 = std::min(v0, v), u1 = std::max(u1, u), v1 = std::max(v1, v);
  }
  if (seen.empty()) return r;
  // The part's own depth image: a sample behind the part's nearest one around its pixel (a bore, an
  // end face behind the body) is hidden by the part itself and says nothing.
  const int w = u1 - u0 + 1, h = v1 - v0 + 1;
  std::vector<float> own(static_cast<size_t>(w) * static_cast<size_t>(h), std::numeric_limits<float>::infinity());
  for (const Seen& s : seen) {
    float& z = own[static_cast<size_t>(s.v - v0) * static_cast<size_t>(w) + static_cast<size_t>(s.u - u0)];
    z = std::min(z, s.range);
  }
  const auto around = [&](int u, int v, const auto& at) {  // the nearest range in the neighbourhood
    float nearest = std::numeric_limits<float>::infinity();
    for (int dv = -kNeighbourhood; dv <= kNeighbourhood; ++dv)
      for (int du = -kNeighbourhood; du <= kNeighbourhood; ++du) nearest = std::min(nearest, at(u + du, v + dv));
    return nearest;
  };
  const auto part_at = [&](int u, int v) {
    if (u < u0 || v < v0 || u > u1 || v > v1) return std::numeric_limits<float>::infinity();
    return own[static_cast<size_t>(v - v0) * static_cast<size_t>(w) + static_cast<size_t>(u - u0)];
  };
  const auto image_at = [&](int u, int v) {
    if (u < 0 || v < 0 || u >= k.width || v >= k.height) return std::numeric_limits<float>::infinity();
    const auto& m = image.at(u, v);
    return std::isfinite(m.z) ? m.getVector3fMap().norm() : std::numeric_limits<float>::infinity();
  };
  constexpr int kSelf = 1;  // pixels each way for the part's own surface (samples about a pixel apart)
  for (const Seen& s : seen) {
    float self = std::numeric_limits<float>::infinity();
    for (int dv = -kSelf; dv <= kSelf; ++dv)
      for (int du = -kSelf; du <= kSelf; ++du) self = std::min(self, part_at(s.u + du, s.v + dv));
    if (s.range > self + o.tolerance_mm) continue;
    // The nearest range measured around the pixel: a sample near the part's outline whose pixel,
    // a little off, shows the surface behind is not evidence against the pose.
    const float measured = around(s.u, s.v, image_at);
    if (!std::isfinite(measured)) continue;
    ++r.facing;
    // Hidden: the sample's own pixel sees something nearer, and nearer than the part itself comes
    // anywhere a few pixels around. Where the part's own face lies next to the sample (the top rim
    // above a flank seen obliquely), a pose a pixel or two off puts that face over the sample: the
    // part hiding itself is no part lying on it.
    const float seen_there = image_at(s.u, s.v);
    if (seen_there < s.range - o.tolerance_mm) {
      float own_near = std::numeric_limits<float>::infinity();
      for (int dv = -kOwnReach; dv <= kOwnReach; ++dv)
        for (int du = -kOwnReach; du <= kOwnReach; ++du) own_near = std::min(own_near, part_at(s.u + du, s.v + dv));
      if (seen_there < own_near - o.tolerance_mm) ++r.occluded;
    }
    if (measured > s.range + o.tolerance_mm) ++r.contradicted;
    else if (measured >= s.range - o.tolerance_mm) ++r.supported;
  }
  return r;
}

}  // namespace picker::perception
