#include "core/mesh.hpp"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <assimp/Importer.hpp>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <vector>
#include <string>
#include <sstream>
#include <set>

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

namespace {

struct PlyProperty {
  bool list = false;
  std::string count_type, type;  // count_type for a list only
  std::string name;
};
struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

size_t plyTypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "double" || t == "float64") return 8;
  return 4;
}
bool plyFloat(const std::string& t) { return t == "float" || t == "double" || t == "float32" || t == "float64"; }

// assimp 5.2's PLY reader trusts what the body says (found by fuzzing): it reserves what a list's
// count says before reading it (a "uchar" count of 2e9 made it take 19 GB), and reads past a short
// body. The body is walked here against the header first: every value present, every list count
// within its type and what is left of the file, every vertex index below the vertex count.
Status checkPlyBody(std::istream& in, const std::string& format, const std::vector<PlyElement>& elements,
                    const std::string& path) {
  const auto bad = [&](const PlyElement& e, uint64_t i, const std::string& why) {
    return Error{path + ": PLY body: " + e.name + " " + std::to_string(i) + ": " + why};
  };
  const bool ascii = format == "ascii";
  const bool swap = format == "binary_big_endian";
  const auto here = in.tellg();
  in.seekg(0, std::ios::end);
  const auto end = in.tellg();
  in.seekg(here);
  uint64_t vertices = 0;
  for (const auto& e : elements)
    if (e.name == "vertex") vertices = e.count;
  // One value of type t: as a double (integers exactly up to 2^53), false when the body ends.
  const auto value = [&](const std::string& t, double* v) -> bool {
    if (ascii) {
      std::string token;
      if (!(in >> token)) return false;
      char* stop = nullptr;
      *v = std::strtod(token.c_str(), &stop);
      return stop && *stop == '\0';
    }
    unsigned char b[8] = {0};
    const size_t n = plyTypeSize(t);
    if (!in.read(reinterpret_cast<char*>(b), static_cast<std::streamsize>(n))) return false;
    if (swap) std::reverse(b, b + n);
    if (t == "float" || t == "float32") { float f; std::memcpy(&f, b, 4); *v = f; }
    else if (t == "double" || t == "float64") { std::memcpy(v, b, 8); }
    else {
      const bool is_signed = t == "char" || t == "int8" || t == "short" || t == "int16" || t == "int" || t == "int32";
      uint64_t u = 0;
      std::memcpy(&u, b, n);
      if (is_signed && n < 8 && (u >> (8 * n - 1)) & 1) *v = static_cast<double>(static_cast<int64_t>(u | (~0ull << (8 * n))));
      else *v = static_cast<double>(u);
    }
    return true;
  };
  for (const auto& e : elements) {
    for (uint64_t i = 0; i < e.count; ++i) {
      for (const auto& p : e.properties) {
        double v = 0;
        if (!p.list) {
          if (!value(p.type, &v)) return bad(e, i, "the body ends or is not a number at property " + p.name);
          continue;
        }
        if (!value(p.count_type, &v)) return bad(e, i, "the body ends or is not a number at list " + p.name);
        const double max_count = plyTypeSize(p.count_type) == 1 ? 255.0 : plyTypeSize(p.count_type) == 2 ? 65535.0 : 4294967295.0;
        const double left = static_cast<double>(end - in.tellg());
        if (!(v >= 0 && v <= max_count && v == std::floor(v)) || v * (ascii ? 1.0 : static_cast<double>(plyTypeSize(p.type))) > left)
          return bad(e, i, "list " + p.name + " counts " + std::to_string(v) + " values, more than its " + p.count_type +
                               " count or the rest of the file holds");
        const bool indices = e.name == "face" && (p.name == "vertex_indices" || p.name == "vertex_index");
        for (uint64_t k = 0; k < static_cast<uint64_t>(v); ++k) {
          double x = 0;
          if (!value(p.type, &x)) return bad(e, i, "the body ends or is not a number in list " + p.name);
          if (indices && !(x >= 0 && x < static_cast<double>(vertices)))
            return bad(e, i, "refers to vertex " + std::to_string(x) + " of " + std::to_string(vertices));
        }
      }
    }
  }
  return success();
}

// assimp 5.2's PLY reader never returns on some malformed headers (found by fuzzing: a header
// without end_header, end_header run into a property line). The header is checked here first,
// line by line against the forms the PLY format defines, and then the body against it.
Status checkPly(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext != ".ply") return success();
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{path + ": cannot open the mesh"};
  static const std::set<std::string> kTypes = {"char",  "uchar",  "short", "ushort",  "int",     "uint",
                                               "float", "double", "int8",  "uint8",   "int16",   "uint16",
                                               "int32", "uint32", "float32", "float64"};
  const auto bad = [&](int line, const std::string& why) {
    return Error{path + ":" + std::to_string(line) + ": PLY header: " + why};
  };
  std::string format;
  std::vector<PlyElement> elements;
  std::string line;
  for (int n = 1; n <= 1000 && std::getline(in, line); ++n) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (n == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 byte-order mark
    std::istringstream words(line);
    std::vector<std::string> w;
    for (std::string t; words >> t;) w.push_back(t);
    if (n == 1) {
      if (w.size() != 1 || w[0] != "ply") return bad(n, "not a PLY file (it does not start with 'ply')");
      continue;
    }
    if (!w.empty() && (w[0] == "comment" || w[0] == "obj_info")) continue;  // free text, any bytes
    if (w.empty()) continue;  // a blank line
    if (std::any_of(line.begin(), line.end(), [](unsigned char c) { return c != '\t' && (c < 0x20 || c > 0x7e); }))
      return bad(n, "a character that is not printable ASCII");
    const auto number = [](const std::string& t) { return !t.empty() && t.find_first_not_of("0123456789") == std::string::npos; };
    if (w[0] == "end_header" && w.size() == 1) {
      if (format.empty()) return bad(n, "no format line");
      return checkPlyBody(in, format, elements, path);
    }
    if (w[0] == "format" && w.size() == 3 &&
        (w[1] == "ascii" || w[1] == "binary_little_endian" || w[1] == "binary_big_endian")) {
      format = w[1];
      continue;
    }
    if (w[0] == "element" && w.size() == 3 && number(w[2]) && w[2].size() < 10) {
      elements.push_back({w[1], std::stoull(w[2]), {}});
      continue;
    }
    if (w[0] == "property" && !elements.empty() && w.size() == 3 && kTypes.count(w[1])) {
      elements.back().properties.push_back({false, "", w[1], w[2]});
      continue;
    }
    if (w[0] == "property" && !elements.empty() && w.size() == 5 && w[1] == "list" && kTypes.count(w[2]) &&
        kTypes.count(w[3]) && !plyFloat(w[2])) {
      elements.back().properties.push_back({true, w[2], w[3], w[4]});
      continue;
    }
    return bad(n, "'" + line + "' is none of format, comment, obj_info, element, property, end_header");
  }
  return Error{path + ": PLY header has no end_header line"};
}
}  // namespace

Expected<TriangleMesh> loadMesh(const std::string& path, double scale) {
  if (auto s = checkPly(path); !s) return Error{s.error().message};
  Assimp::Importer importer;
  // No pre-transform surprises: the part frame is the file's frame. The validation step runs
  // before the others: without it, a face that names a vertex past the file's last one reaches
  // assimp's own post-processing, which reads out of bounds. Polygons are split below, not by
  // aiProcess_Triangulate: Debian's assimp keeps its assertions, and one in that step aborts the
  // process on a malformed file.
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFile(path, aiProcess_ValidateDataStructure | aiProcess_JoinIdenticalVertices |
                                        aiProcess_PreTransformVertices);
  } catch (const std::exception& e) {
    return Error{path + ": cannot read mesh: " + e.what()};
  }
  if (!scene || !scene->mRootNode) return Error{path + ": cannot read mesh: " + importer.GetErrorString()};
  TriangleMesh out;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    const auto base = static_cast<uint32_t>(out.vertices.size());
    for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
      const aiVector3D& v = mesh->mVertices[i];
      if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
        return Error{path + ": vertex " + std::to_string(i) + " is not a finite point"};
      out.vertices.emplace_back(static_cast<float>(v.x * scale), static_cast<float>(v.y * scale),
                                static_cast<float>(v.z * scale));
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices < 3) continue;  // points and lines carry no surface
      // assimp passes a malformed file's indices through (found by fuzzing).
      for (unsigned k = 0; k < face.mNumIndices; ++k)
        if (face.mIndices[k] >= mesh->mNumVertices)
          return Error{path + ": face " + std::to_string(f) + " refers to vertex " + std::to_string(face.mIndices[k]) +
                       " of " + std::to_string(mesh->mNumVertices)};
      // A polygon as a fan from its first corner: exact for the convex faces (quads, n-gons of a
      // cylinder's caps) that part models are made of.
      for (unsigned k = 1; k + 1 < face.mNumIndices; ++k)
        out.triangles.push_back({base + face.mIndices[0], base + face.mIndices[k], base + face.mIndices[k + 1]});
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
