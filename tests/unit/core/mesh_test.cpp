// The shipped part meshes: readable, closed and outward-facing (positive volume), sizes as stated.
#include <gtest/gtest.h>

#include <fstream>

#include "core/mesh.hpp"

namespace picker {
namespace {

double signedVolume(const TriangleMesh& m) {
  double v = 0;
  for (const auto& t : m.triangles)
    v += m.vertices[t[0]].cast<double>().dot(m.vertices[t[1]].cast<double>().cross(m.vertices[t[2]].cast<double>())) / 6.0;
  return v;
}

TEST(Mesh, ShippedModelsAreClosedAndOutwardFacing) {
  const std::string dir = PICKER_SOURCE_DIR "/firmware_cfg/models/";
  auto cube = loadMesh(dir + "cube_block.ply");
  ASSERT_TRUE(cube) << cube.error().message;
  EXPECT_NEAR(signedVolume(cube.value()), 50.0 * 50 * 50, 1e-3);
  auto cheese = loadMesh(dir + "cheese_bobbin.ply");
  ASSERT_TRUE(cheese);
  const double expected = M_PI * (60.0 * 60 - 25 * 25) * 150 + M_PI * (25.0 * 25 - 20 * 20) * 160;
  EXPECT_NEAR(signedVolume(cheese.value()), expected, expected * 0.01);  // 48-gon vs circle
  EXPECT_NEAR(cheese->maxCorner().z(), 80, 1e-4);
  auto tower = loadMesh(dir + "tower_bobbin.ply");
  ASSERT_TRUE(tower);
  EXPECT_GT(signedVolume(tower.value()), 0);
}

TEST(Mesh, MissingFileIsAnError) {
  auto m = loadMesh("/nonexistent/part.stl");
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("/nonexistent/part.stl"), std::string::npos);
}

// Found by the mesh fuzzer (tests/fuzz): assimp never returns on these PLY headers.
TEST(Mesh, MalformedPlyHeadersAreErrorsNotHangs) {
  for (const char* name : {"mesh_ply_without_end_header.ply", "mesh_ply_end_header_in_a_property.ply"}) {
    auto m = loadMesh(std::string(PICKER_SOURCE_DIR "/tests/fuzz/regressions/") + name);
    ASSERT_FALSE(m) << name;
    EXPECT_NE(m.error().message.find("PLY header"), std::string::npos) << m.error().message;
  }
}

// Found by the mesh fuzzer: a face that names a vertex past the last one crashed assimp's own
// post-processing before the mesh came back.
TEST(Mesh, AFaceNamingAVertexPastTheLastIsAnErrorNotACrash) {
  auto m = loadMesh(PICKER_SOURCE_DIR "/tests/fuzz/regressions/mesh_ply_face_index_past_the_vertices.ply");
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("mesh_ply_face_index_past_the_vertices.ply: PLY body: vertex 0"), std::string::npos)
      << m.error().message;
}

// What the PLY body says is checked against its header before assimp reads it (found by fuzzing:
// a list count that made assimp reserve 19 GB). Each file: one face after three vertices.
TEST(Mesh, APlyBodyThatDisagreesWithItsHeaderIsAnErrorBeforeAssimpReadsIt) {
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                           "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                           "0 0 0\n1 0 0\n0 1 0\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"3000000000 0 1 2\n", "face 0: list vertex_indices counts 3000000000"},
      {"3 0 1 7\n", "face 0: refers to vertex 7.000000 of 3"},
      {"3 0 1\n", "face 0: the body ends"},
      {"", "face 0: the body ends"},
  };
  for (const auto& [body, says] : cases) {
    const std::string path = ::testing::TempDir() + "body.ply";
    std::ofstream(path, std::ios::binary) << head << body;
    auto m = loadMesh(path);
    ASSERT_FALSE(m) << body;
    EXPECT_NE(m.error().message.find("PLY body: " + says), std::string::npos) << m.error().message;
  }
  auto m19 = loadMesh(PICKER_SOURCE_DIR "/tests/fuzz/regressions/mesh_ply_list_count_takes_19_gb.ply");
  EXPECT_FALSE(m19);
  // Binary: a uint count of 4e9 values in a file of a few bytes.
  const std::string path = ::testing::TempDir() + "binary.ply";
  {
    std::ofstream f(path, std::ios::binary);
    f << "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n";
    const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    f.write(reinterpret_cast<const char*>(v), sizeof v);
    const uint32_t count = 4000000000u;
    f.write(reinterpret_cast<const char*>(&count), 4);
  }
  auto b = loadMesh(path);
  ASSERT_FALSE(b);
  EXPECT_NE(b.error().message.find("list vertex_indices counts 4000000000"), std::string::npos) << b.error().message;
  {
    std::ofstream f(path, std::ios::binary);
    f << "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    f.write(reinterpret_cast<const char*>(v), sizeof v);
    const uint8_t n = 3;
    const int32_t idx[3] = {0, 1, 2};
    f.write(reinterpret_cast<const char*>(&n), 1);
    f.write(reinterpret_cast<const char*>(idx), sizeof idx);
  }
  auto good = loadMesh(path);
  ASSERT_TRUE(good) << good.error().message;
  EXPECT_EQ(good->triangles.size(), 1u);
}

// assimp's validation step (asked for against the crash above) must pass what the three formats
// write for a plain triangle.
TEST(Mesh, APlainTriangleLoadsFromStlAndObj) {
  const std::string stl = ::testing::TempDir() + "triangle.stl", obj = ::testing::TempDir() + "triangle.obj";
  std::ofstream(stl) << "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 10 0 0\nvertex 0 10 0\n"
                        "endloop\nendfacet\nendsolid t\n";
  std::ofstream(obj) << "v 0 0 0\nv 10 0 0\nv 0 10 0\nf 1 2 3\n";
  for (const auto& path : {stl, obj}) {
    auto m = loadMesh(path);
    ASSERT_TRUE(m) << path << ": " << m.error().message;
    EXPECT_EQ(m->triangles.size(), 1u) << path;
    EXPECT_EQ(m->vertices.size(), 3u) << path;
  }
}

// Found by the mesh fuzzer: assimp's triangulation step aborts the process on an assertion for this
// file; the loader splits polygons itself and never asks for that step.
TEST(Mesh, AFileThatTripsAssimpsTriangulationIsAnErrorNotAnAbort) {
  auto m = loadMesh(PICKER_SOURCE_DIR "/tests/fuzz/regressions/mesh_ply_triangulate_assertion.ply");
  EXPECT_FALSE(m);
}

TEST(Mesh, AQuadAndAPentagonAreSplitIntoFans) {
  const std::string obj = ::testing::TempDir() + "polygons.obj";
  std::ofstream(obj) << "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nv 5 15 0\nv 0 0 5\n"
                        "f 1 2 3 4\nf 1 2 3 5 4\nl 1 6\n";
  auto m = loadMesh(obj);
  ASSERT_TRUE(m) << m.error().message;
  ASSERT_EQ(m->triangles.size(), 5u) << "2 from the quad, 3 from the pentagon, none from the line";
  double area = 0;
  for (const auto& t : m->triangles)
    area += 0.5 * (m->vertices[t[1]] - m->vertices[t[0]]).cross(m->vertices[t[2]] - m->vertices[t[0]]).norm();
  EXPECT_NEAR(area, 100.0 + 125.0, 1e-3) << "the quad's 100 mm2 and the pentagon's 125 mm2, covered once";
}

TEST(Mesh, AValidPlyWithFreeTextCommentsAndCrlfLoads) {
  const std::string path = ::testing::TempDir() + "commented.ply";
  {
    std::ofstream f(path, std::ios::binary);
    f << "ply\r\nformat ascii 1.0\r\ncomment made by \xC3\xA9quipe\r\nobj_info \xE2\x9C\x93\r\n"
         "element vertex 3\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
         "element face 1\r\nproperty list uint8 int32 vertex_indices\r\nend_header\r\n"
         "0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n";
  }
  auto m = loadMesh(path);
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->triangles.size(), 1u);
}

TEST(Mesh, AFileNamedPlyThatIsNotPlyIsAnError) {
  const std::string path = ::testing::TempDir() + "not_a_mesh.ply";
  { std::ofstream(path) << "solid cube\nendsolid cube\n"; }
  auto m = loadMesh(path);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("not a PLY file"), std::string::npos) << m.error().message;
}

TEST(Mesh, SurfaceSampleIsEvenAndOnTheSurface) {
  auto cube = loadMesh(PICKER_SOURCE_DIR "/firmware_cfg/models/cube_block.ply");
  ASSERT_TRUE(cube);
  const SurfaceSample s = sampleSurface(cube.value(), 2.0);
  EXPECT_NEAR(static_cast<double>(s.points.size()), 6 * 50 * 50 / 4.0, 2);
  for (size_t i = 0; i < s.points.size(); ++i) {
    EXPECT_NEAR(s.points[i].cwiseAbs().maxCoeff(), 25.0, 1e-3);
    EXPECT_NEAR(s.normals[i].norm(), 1.0, 1e-5);
    EXPECT_GT(s.normals[i].dot(s.points[i]), 0);  // outward
  }
}

}  // namespace
}  // namespace picker
