#include "core/mesh.hpp"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <assimp/Importer.hpp>
#include <cmath>
#include <random>

namespace picker {

Eigen::Vector3f TriangleMesh::centroid() const {
  Eigen::Vector3f c = Eigen::Vector3f::Zero();
  for (const auto& v : vertices) c += v;
  return vertices.empty() ? c : Eigen::Vector3f(c / static_cast<float>(vertices.size()));
}

Eigen::Vector3f TriangleMesh::minCorner() const {
  Eigen::Vector3f m = Eigen::Vector3f::Constant(INFINITY);
  for (const auto& v : vertices) m = m.cwiseMin(v);
  return m;
}

Eigen::Vector3f TriangleMesh::maxCorner() const {
  Eigen::Vector3f m = Eigen::Vector3f::Constant(-INFINITY);
  for (const auto& v : vertices) m = m.cwiseMax(v);
  return m;
}

Expected<TriangleMesh> loadMesh(const std::string& path, double scale) {
  Assimp::Importer importer;
  // No pre-transform surprises: the part frame is the file's frame.
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices);
  if (!scene || !scene->mRootNode) return Error{path + ": cannot read mesh: " + importer.GetErrorString()};
  TriangleMesh out;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    const auto base = static_cast<uint32_t>(out.vertices.size());
    for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
      const aiVector3D& v = mesh->mVertices[i];
      out.vertices.emplace_back(static_cast<float>(v.x * scale), static_cast<float>(v.y * scale),
                                static_cast<float>(v.z * scale));
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines carry no surface
      out.triangles.push_back({base + face.mIndices[0], base + face.mIndices[1], base + face.mIndices[2]});
    }
  }
  if (out.triangles.empty()) return Error{path + ": mesh has no triangles"};
  return out;
}

SurfaceSample sampleSurface(const TriangleMesh& mesh, double spacing_mm, uint64_t seed) {
  SurfaceSample s;
  std::vector<double> cumulative;
  double total = 0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3f a = mesh.vertices[t[0]], b = mesh.vertices[t[1]], c = mesh.vertices[t[2]];
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative.push_back(total);
  }
  const auto n = static_cast<size_t>(std::ceil(total / (spacing_mm * spacing_mm)));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  s.points.reserve(n);
  s.normals.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    // Stratified over the area so that the sample is even.
    const double target = (static_cast<double>(i) + u(rng)) / static_cast<double>(n) * total;
    const size_t k = static_cast<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), target) -
                                         cumulative.begin());
    const auto& t = mesh.triangles[std::min(k, mesh.triangles.size() - 1)];
    const Eigen::Vector3f a = mesh.vertices[t[0]], b = mesh.vertices[t[1]], c = mesh.vertices[t[2]];
    double r1 = u(rng), r2 = u(rng);
    if (r1 + r2 > 1) {
      r1 = 1 - r1;
      r2 = 1 - r2;
    }
    s.points.push_back(a + static_cast<float>(r1) * (b - a) + static_cast<float>(r2) * (c - a));
    s.normals.push_back((b - a).cross(c - a).normalized());
  }
  return s;
}

}  // namespace picker
