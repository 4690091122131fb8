#pragma once
// Taking a cluster apart into the parts it holds: by the smooth surfaces of the depth image, by
// k-means, by how many faces its area holds; and putting pieces back together.
#include <cstdint>
#include <optional>
#include <vector>

#include "perception/cloud_stages.hpp"

namespace picker::perception {

// Smooth surfaces in the depth image: the pixels more than above_mm above the floor whose four
// neighbours all lie within jump_mm of their depth, labelled by connected component (4-connected;
// 0: none). A gap between two blocks side by side, however narrow, holds pixels at mixed depths
// that no such surface crosses. The labels are the organized cloud's pixels, row by row.
struct SurfaceLabels : StageTime {
  int width = 0, height = 0;
  std::vector<int32_t> label;
  int count = 0;  // labels 1 to count
  int at(int u, int v) const { return u < 0 || v < 0 || u >= width || v >= height ? 0 : label[static_cast<size_t>(v) * width + u]; }
};
SurfaceLabels smoothSurfaces(const Cloud& organized, const Eigen::Vector4d& floor, double above_mm, double jump_mm);

// A cluster in k pieces: k-means seeded at points far apart (the first the farthest from the
// centroid, each next the farthest from those chosen). With `up`, distances are measured across
// it only: parts side by side on a floor are told apart by where they lie, not by their heights.
std::vector<Cloud::Ptr> splitInto(const Cloud& c, int k, const std::optional<Eigen::Vector3f>& up = std::nullopt);

// How many parts lie side by side in a cluster: the area it covers seen along `up` (on a grid of
// cell_mm) over a part's area seen so (a block's largest face, a bobbin's outline lying), rounded.
int partsSideBySide(const Cloud& c, const Eigen::Vector3f& up, double face_area_mm2, double cell_mm);

// A cluster's points grouped by the smooth surface their pixel lies on, the surfaces of at least
// min_points; points on none (edges, steep sides) are left out.
std::vector<Cloud::Ptr> bySurface(const Cloud& c, const SurfaceLabels& surfaces, const CameraIntrinsics& k, size_t min_points);

// Pieces whose centroids lie within radius_mm of the first of a group, each group as one cloud;
// only groups of two or more.
std::vector<Cloud::Ptr> piecesTogether(const std::vector<Cloud::Ptr>& pieces, double radius_mm);

}  // namespace picker::perception
