#include "perception/cluster_split.hpp"

#include <pcl/common/centroid.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <unordered_set>

#include <opencv2/imgproc.hpp>

namespace picker::perception {
using Clock = std::chrono::steady_clock;

SurfaceLabels smoothSurfaces(const Cloud& organized, const Eigen::Vector4d& floor, double above_mm, double jump_mm) {
  const auto t0 = Clock::now();
  SurfaceLabels r;
  if (!organized.isOrganized()) return r;
  r.width = static_cast<int>(organized.width);
  r.height = static_cast<int>(organized.height);
  const double norm = floor.head<3>().norm();
  const auto z = [&](int u, int v) { return organized.points[static_cast<size_t>(v) * organized.width + u].z; };
  cv::Mat smooth(r.height, r.width, CV_8U, cv::Scalar(0));
  for (int v = 1; v + 1 < r.height; ++v)
    for (int u = 1; u + 1 < r.width; ++u) {
      const auto& p = organized.points[static_cast<size_t>(v) * organized.width + u];
      if (!std::isfinite(p.z) || (floor.head<3>().dot(p.getVector3fMap().cast<double>()) + floor[3]) / norm <= above_mm) continue;
      bool ok = true;
      for (const auto& [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const float n = z(u + du, v + dv);
        ok = ok && std::isfinite(n) && std::abs(n - p.z) <= jump_mm;
      }
      smooth.at<uint8_t>(v, u) = ok ? 255 : 0;
    }
  cv::Mat labels;
  r.count = cv::connectedComponents(smooth, labels, 4, CV_32S) - 1;
  r.label.assign(labels.ptr<int32_t>(0), labels.ptr<int32_t>(0) + static_cast<size_t>(r.width) * r.height);
  r.elapsed_ms = msSince(t0);
  return r;
}

// A cluster in k pieces: k-means seeded at points far apart (the first the farthest from the
// centroid, each next the farthest from those chosen). With `up`, distances are measured across
// it only: parts side by side on a floor are told apart by where they lie, not by their heights.
std::vector<Cloud::Ptr> splitInto(const Cloud& c, int k, const std::optional<Eigen::Vector3f>& up) {
  const auto flat = [&](const Eigen::Vector3f& p) -> Eigen::Vector3f { return up ? Eigen::Vector3f(p - up->dot(p) * *up) : p; };
  std::vector<Eigen::Vector3f> pts(c.size());
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
  for (size_t i = 0; i < c.size(); ++i) centroid += pts[i] = flat(c.points[i].getVector3fMap());
  centroid /= static_cast<float>(std::max<size_t>(1, c.size()));
  std::vector<Eigen::Vector3f> centres;
  std::vector<float> nearest(pts.size(), std::numeric_limits<float>::max());
  Eigen::Vector3f from = centroid;
  for (int j = 0; j < k && !pts.empty(); ++j) {
    size_t far = 0;
    float d = -1;
    for (size_t i = 0; i < pts.size(); ++i) {
      if (j > 0) nearest[i] = std::min(nearest[i], (pts[i] - from).squaredNorm());
      const float e = j == 0 ? (pts[i] - centroid).squaredNorm() : nearest[i];
      if (e > d) d = e, far = i;
    }
    from = pts[far];
    centres.push_back(from);
    if (j == 0) std::fill(nearest.begin(), nearest.end(), std::numeric_limits<float>::max());
  }
  std::vector<size_t> label(pts.size(), 0);
  for (int it = 0; it < 8; ++it) {
    std::vector<Eigen::Vector3f> sum(centres.size(), Eigen::Vector3f::Zero());
    std::vector<size_t> n(centres.size(), 0);
    for (size_t i = 0; i < pts.size(); ++i) {
      float best = std::numeric_limits<float>::max();
      for (size_t j = 0; j < centres.size(); ++j) {
        const float e = (pts[i] - centres[j]).squaredNorm();
        if (e < best) best = e, label[i] = j;
      }
      sum[label[i]] += pts[i];
      ++n[label[i]];
    }
    if (std::count(n.begin(), n.end(), 0u) > 0) break;
    for (size_t j = 0; j < centres.size(); ++j) centres[j] = sum[j] / static_cast<float>(n[j]);
  }
  std::vector<Cloud::Ptr> pieces(centres.size());
  for (auto& piece : pieces) piece.reset(new Cloud);
  for (size_t i = 0; i < pts.size(); ++i) pieces[label[i]]->push_back(c.points[i]);
  return pieces;
}

// How many parts lie side by side in a cluster: the area it covers seen along `up` (on a grid of
// cell_mm) over a part's area seen so, rounded.
int partsSideBySide(const Cloud& c, const Eigen::Vector3f& up, double face_area_mm2, double cell_mm) {
  const Eigen::Vector3f u = up.unitOrthogonal(), v = up.cross(u);
  std::unordered_set<int64_t> cells;
  for (const auto& p : c.points) {
    const auto q = p.getVector3fMap();
    const int64_t i = static_cast<int64_t>(std::floor(q.dot(u) / cell_mm)), j = static_cast<int64_t>(std::floor(q.dot(v) / cell_mm));
    cells.insert(i * 1000003 + j);
  }
  return static_cast<int>(std::lround(static_cast<double>(cells.size()) * cell_mm * cell_mm / face_area_mm2));
}

// A cluster's points grouped by the smooth surface their pixel lies on, the surfaces of at least
// min_points; points on none (edges, steep sides) are left out.
std::vector<Cloud::Ptr> bySurface(const Cloud& c, const SurfaceLabels& surfaces, const CameraIntrinsics& k, size_t min_points) {
  std::map<int, Cloud::Ptr> groups;  // by label: the image's order
  for (const auto& p : c.points) {
    int u = 0, v = 0;
    if (!projectToPixel(k, p.getVector3fMap(), u, v)) continue;
    const int l = surfaces.at(u, v);
    if (l == 0) continue;
    auto& g = groups[l];
    if (!g) g.reset(new Cloud);
    g->push_back(p);
  }
  std::vector<Cloud::Ptr> pieces;
  for (const auto& [l, g] : groups)
    if (g->size() >= min_points) pieces.push_back(g);
  return pieces;
}

// Pieces whose centroids lie within radius_mm of the first of a group, each group as one cloud;
// only groups of two or more.
std::vector<Cloud::Ptr> piecesTogether(const std::vector<Cloud::Ptr>& pieces, double radius_mm) {
  std::vector<Eigen::Vector3f> centre(pieces.size());
  for (size_t k = 0; k < pieces.size(); ++k) {
    Eigen::Vector4f cc;
    pcl::compute3DCentroid(*pieces[k], cc);
    centre[k] = cc.head<3>();
  }
  std::vector<bool> used(pieces.size(), false);
  std::vector<Cloud::Ptr> groups;
  for (size_t k = 0; k < pieces.size(); ++k) {
    if (used[k]) continue;
    Cloud::Ptr group(new Cloud(*pieces[k]));
    bool joined = false;
    for (size_t j = k + 1; j < pieces.size(); ++j) {
      if (used[j] || (centre[j] - centre[k]).norm() > radius_mm) continue;
      *group += *pieces[j];
      used[j] = joined = true;
    }
    if (joined) groups.push_back(group);
  }
  return groups;
}
}  // namespace picker::perception
