#include "perception/verification.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace picker::perception {
namespace {

constexpr double kMinFacingCos = 0.3;  // samples facing the camera within about 72 deg
constexpr int kNeighbourhood = 2;       // pixels each way around a sample's

// A camera-frame point's pixel, with the camera's lens distortion (the Brown-Conrady model).
bool project(const CameraIntrinsics& k, const Eigen::Vector3f& p, int& u, int& v) {
  if (!(p.z() > 0)) return false;
  double x = p.x() / p.z(), y = p.y() / p.z();
  if (k.hasDistortion()) {
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (k.k1 + r2 * (k.k2 + r2 * k.k3));
    const double xd = x * radial + 2 * k.p1 * x * y + k.p2 * (r2 + 2 * x * x);
    const double yd = y * radial + k.p1 * (r2 + 2 * y * y) + 2 * k.p2 * x * y;
    x = xd, y = yd;
  }
  u = static_cast<int>(std::lround(k.fx * x + k.cx));
  v = static_cast<int>(std::lround(k.fy * y + k.cy));
  return u >= 0 && v >= 0 && u < k.width && v < k.height;
}

}  // namespace

FreeSpaceResult freeSpaceCheck(const PartModel& model, const Pose& camera_T_part, const Cloud& image,
                               const CameraIntrinsics& k, const FreeSpaceOptions& o) {
  FreeSpaceResult r;
  if (!model.points || image.width != static_cast<uint32_t>(k.width) || image.height != static_cast<uint32_t>(k.height))
    return r;
  const Eigen::Isometry3f T = camera_T_part.cast<float>();
  const Eigen::Matrix3f R = T.linear();
  for (const auto& s : model.points->points) {
    const Eigen::Vector3f p = T * s.getVector3fMap();
    const Eigen::Vector3f n = R * s.getNormalVector3fMap();
    // Only samples the camera sees well: at grazing angles the part's own flank is where the
    // sensor's noise and dropouts are.
    if (n.dot(p) > -kMinFacingCos * p.norm()) continue;
    int u = 0, v = 0;
    if (!project(k, p, u, v)) continue;
    // The nearest range measured around the pixel: a sample near the part's outline whose pixel,
    // a little off, shows the surface behind is not evidence against the pose.
    float measured = std::numeric_limits<float>::infinity();
    bool any = false;
    for (int dv = -kNeighbourhood; dv <= kNeighbourhood; ++dv)
      for (int du = -kNeighbourhood; du <= kNeighbourhood; ++du) {
        const int uu = u + du, vv = v + dv;
        if (uu < 0 || vv < 0 || uu >= k.width || vv >= k.height) continue;
        const auto& m = image.at(uu, vv);
        if (!std::isfinite(m.z)) continue;
        any = true;
        measured = std::min(measured, m.getVector3fMap().norm());
      }
    if (!any) continue;
    ++r.facing;
    const float expected = p.norm();
    if (measured > expected + o.tolerance_mm) ++r.contradicted;
    else if (measured >= expected - o.tolerance_mm) ++r.supported;
  }
  return r;
}

}  // namespace picker::perception
