#pragma once
// Triangle meshes from PLY, STL or OBJ files (millimetres; the part frame is the mesh frame).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/error.hpp"

namespace picker {

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<uint32_t, 3>> triangles;

  Eigen::Vector3f centroid() const;
  // Axis-aligned bounds in the mesh frame.
  Eigen::Vector3f minCorner() const;
  Eigen::Vector3f maxCorner() const;
};

// `scale` multiplies coordinates (1 for millimetres, 1000 for a mesh in metres).
Expected<TriangleMesh> loadMesh(const std::string& path, double scale = 1.0);

// Points spread evenly over the surface, area-weighted, with their outward normals.
struct SurfaceSample {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;
};
SurfaceSample sampleSurface(const TriangleMesh& mesh, double spacing_mm, uint64_t seed = 7);

}  // namespace picker
