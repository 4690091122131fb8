// A part's model: its surface samples from the mesh, the nearest-point grid that registration
// pairs against, and what is known of its shape (principal axes, end-for-end symmetry, faces).
#include <pcl/common/io.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cmath>

#include "perception/cloud_stages.hpp"
#include "perception/part_frames.hpp"
#include "perception/recognition.hpp"

namespace picker::perception {
namespace {
// The nearest-point grid: 2 mm cells, out to the coarse stage's correspondence distance.
constexpr double kGridCellMm = 2.0, kGridMarginMm = 32.0;
// The sparse copy's sample spacing.
constexpr double kSparseSpacingMm = 6.0;
}  // namespace

NearestPointGrid buildNearestPointGrid(const Cloud& cloud, double cell_mm, double margin_mm) {
  NearestPointGrid g;
  g.cell_mm = static_cast<float>(cell_mm);
  g.margin_mm = static_cast<float>(margin_mm);
  if (cloud.empty()) return g;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = -lo;
  for (const auto& p : cloud.points) {
    g.points.push_back(p.getVector3fMap());
    lo = lo.cwiseMin(g.points.back());
    hi = hi.cwiseMax(g.points.back());
  }
  const float m = std::max(g.margin_mm, 3.0f * g.cell_mm) + g.cell_mm;
  g.origin = lo - Eigen::Vector3f::Constant(m);
  g.size = (((hi - lo).array() + 2 * m) / g.cell_mm).ceil().cast<int>() + 1;
  const size_t sx = static_cast<size_t>(g.size.x()), sy = static_cast<size_t>(g.size.y()),
               sz = static_cast<size_t>(g.size.z());
  g.nearest.assign(sx * sy * sz, -1);
  std::vector<float> d2(g.nearest.size(), INFINITY);
  const auto centre = [&](size_t x, size_t y, size_t z) {
    return Eigen::Vector3f(g.origin + g.cell_mm * Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y),
                                                                  static_cast<float>(z)));
  };
  // Seeds: each point into the cells within three of its own, exactly (correspondences near the
  // surface are the ones that set the final pose).
  constexpr int kSeed = 3;
  for (size_t i = 0; i < g.points.size(); ++i) {
    const Eigen::Vector3i c = ((g.points[i] - g.origin) / g.cell_mm).array().round().cast<int>();
    for (int dz = -kSeed; dz <= kSeed; ++dz)
      for (int dy = -kSeed; dy <= kSeed; ++dy)
        for (int dx = -kSeed; dx <= kSeed; ++dx) {
          const size_t x = static_cast<size_t>(c.x() + dx), y = static_cast<size_t>(c.y() + dy),
                       z = static_cast<size_t>(c.z() + dz);
          const size_t k = (z * sy + y) * sx + x;
          const float d = (centre(x, y, z) - g.points[i]).squaredNorm();
          if (d < d2[k]) d2[k] = d, g.nearest[k] = static_cast<int32_t>(i);
        }
  }
  // Propagation: a forward and a backward sweep pass each cell's nearest point on to its
  // neighbours (a vector distance transform; near-exact for a sampled surface).
  const auto relax = [&](size_t x, size_t y, size_t z, int sign) {
    const size_t k = (z * sy + y) * sx + x;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int order = dz != 0 ? dz : dy != 0 ? dy : dx;  // visit only already swept neighbours
          if (order != -sign) continue;
          const long nx = static_cast<long>(x) + dx, ny = static_cast<long>(y) + dy, nz = static_cast<long>(z) + dz;
          if (nx < 0 || ny < 0 || nz < 0 || nx >= g.size.x() || ny >= g.size.y() || nz >= g.size.z()) continue;
          const int i = g.nearest[(static_cast<size_t>(nz) * sy + static_cast<size_t>(ny)) * sx + static_cast<size_t>(nx)];
          if (i < 0 || i == g.nearest[k]) continue;
          const float d = (centre(x, y, z) - g.points[static_cast<size_t>(i)]).squaredNorm();
          if (d < d2[k]) d2[k] = d, g.nearest[k] = i;
        }
  };
  for (size_t z = 0; z < sz; ++z)
    for (size_t y = 0; y < sy; ++y)
      for (size_t x = 0; x < sx; ++x) relax(x, y, z, 1);
  for (size_t z = sz; z-- > 0;)
    for (size_t y = sy; y-- > 0;)
      for (size_t x = sx; x-- > 0;) relax(x, y, z, -1);
  const float limit = m * m;
  for (size_t k = 0; k < d2.size(); ++k)
    if (d2[k] > limit) g.nearest[k] = -1;
  // Each sample's nearest neighbours, for the lookup's final descent.
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::copyPointCloud(cloud, *xyz);
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(xyz);
  g.neighbours.resize(g.points.size());
  const int k = static_cast<int>(NearestPointGrid::kNeighbours) + 1;
  std::vector<int> idx(static_cast<size_t>(k));
  std::vector<float> dist(static_cast<size_t>(k));
  for (size_t i = 0; i < g.points.size(); ++i) {
    g.neighbours[i].fill(-1);
    const int found = tree.nearestKSearch(xyz->points[i], k, idx, dist);
    size_t n = 0;
    for (int j = 0; j < found && n < NearestPointGrid::kNeighbours; ++j)
      if (static_cast<size_t>(idx[static_cast<size_t>(j)]) != i) g.neighbours[i][n++] = idx[static_cast<size_t>(j)];
  }
  return g;
}

PartModel modelFromCloud(const std::string& name, Cloud::Ptr points, Symmetry symmetry) {
  PartModel m;
  m.name = name;
  m.points = std::move(points);
  m.symmetry = symmetry;
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : m.points->points) pts.push_back(p.getVector3fMap().cast<double>());
  m.principal_axes = principalAxes(pts, &m.centroid);
  for (const auto& p : pts) m.radius_mm = std::max(m.radius_mm, (p - m.centroid).norm());
  m.grid = std::make_shared<const NearestPointGrid>(buildNearestPointGrid(*m.points, kGridCellMm, kGridMarginMm));
  m.sparse = voxelDownsample(*m.points, {kSparseSpacingMm}).cloud;
  if (symmetry == Symmetry::kRotationalZ && !m.points->empty()) {
    // End for end: turned half a turn about x through the centroid, each sample within
    // kEndSymmetryMm of the surface (its nearest sample's tangent plane) on average. The cheese
    // bobbin: 0.25 mm (facets and edges); the tower bobbin, a cone: 7.0 mm.
    constexpr double kEndSymmetryMm = 0.5;
    const Eigen::Isometry3f flipped = endForEnd(m.centroid).cast<float>();
    double sum = 0;
    for (const auto& p : m.points->points) {
      const Eigen::Vector3f q = flipped * p.getVector3fMap();
      const int i = m.grid->lookup(q, true);
      if (i < 0) {
        sum = INFINITY;
        break;
      }
      const Point& t = m.points->points[static_cast<size_t>(i)];
      sum += std::abs(Eigen::Vector3f(t.normal_x, t.normal_y, t.normal_z).dot(q - t.getVector3fMap()));
    }
    m.end_symmetric = sum / static_cast<double>(m.points->size()) < kEndSymmetryMm;
  }
  return m;
}

namespace {
Cloud::Ptr samplesOf(const TriangleMesh& mesh, double spacing_mm) {
  const SurfaceSample s = sampleSurface(mesh, spacing_mm);
  Cloud::Ptr cloud(new Cloud);
  for (size_t i = 0; i < s.points.size(); ++i) {
    Point p;
    p.getVector3fMap() = s.points[i];
    p.normal_x = s.normals[i].x();
    p.normal_y = s.normals[i].y();
    p.normal_z = s.normals[i].z();
    cloud->push_back(p);
  }
  return cloud;
}
}  // namespace

// A face smaller than this has too few pixels at a metre for its outline to be fitted.
constexpr double kMinFaceAreaMm2 = 400.0;

Expected<PartModel> buildPartModel(const PartConfig& part, double spacing_mm) {
  auto mesh = loadMesh(part.mesh_path);
  if (!mesh) return mesh.error();
  PartModel m = modelFromCloud(part.name, samplesOf(mesh.value(), spacing_mm), part.symmetry);
  m.grasps = part.grasps;
  // The tight stage pairs within 6 mm of the surface: its grid reaches 8 mm.
  m.dense = samplesOf(mesh.value(), spacing_mm / 2);
  m.dense_grid = std::make_shared<const NearestPointGrid>(buildNearestPointGrid(*m.dense, kGridCellMm, 8.0));
  m.faces = flatConvexFaces(mesh.value(), kMinFaceAreaMm2);
  return m;
}

}  // namespace picker::perception
