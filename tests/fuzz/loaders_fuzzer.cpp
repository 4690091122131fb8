// libFuzzer harness over every loader of a file a user or a device hands the station, one target
// per build (PICKER_FUZZ_TARGET): the station configuration (YAML), camera YAML, the calibration
// file, meshes (PLY, STL, OBJ), depth images (PNG, TIFF) and point clouds (PCD). Property
// checked: whatever the bytes, the loader returns a value or an error, and a value it returns is
// usable (sizes agree, numbers finite where the station needs them to be).
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/log.hpp"

#if PICKER_FUZZ_TARGET == 1
#include "core/config.hpp"
#elif PICKER_FUZZ_TARGET == 2
#include "core/camera_yaml.hpp"
#elif PICKER_FUZZ_TARGET == 3
#include "calibration/calibration_file.hpp"
#elif PICKER_FUZZ_TARGET == 4
#include "core/mesh.hpp"
#elif PICKER_FUZZ_TARGET == 5
#include "camera/file_camera.hpp"
#endif

namespace {

// The folder run.sh gives (PICKER_FUZZ_DIR, removed by it), with the shipped models beside the
// configuration's file.
const std::string& folder() {
  static const std::string f = [] {
    const char* d = std::getenv("PICKER_FUZZ_DIR");
    const std::string dir = d ? d : "/tmp/picker-fuzz-" + std::to_string(::getpid());
    std::filesystem::create_directories(dir);
    const char* src = std::getenv("PICKER_SOURCE_DIR");
    if (src && !std::filesystem::exists(dir + "/models"))
      std::filesystem::create_directory_symlink(std::string(src) + "/firmware_cfg/models", dir + "/models");
    picker::log::setMinimumLevel(picker::log::Level::kError);
    return dir;
  }();
  return f;
}

std::string write(const uint8_t* data, size_t size, const std::string& name) {
  const std::string path = folder() + "/" + name;
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

void check(bool ok) {
  if (!ok) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
#if PICKER_FUZZ_TARGET == 1
  auto c = picker::parseStationConfig(write(data, size, "station.yaml"), nullptr);
  if (c) check(!c->parts.empty() && c->tick_ms > 0);
#elif PICKER_FUZZ_TARGET == 2
  auto k = picker::readCameraYaml(write(data, size, "camera.yaml"));
  if (k) check(k->width > 0 && k->height > 0 && std::isfinite(k->fx) && std::isfinite(k->fy));
#elif PICKER_FUZZ_TARGET == 3
  auto c = picker::calibration::readCalibrationFile(write(data, size, "calibration.yaml"));
  if (c && c->kind == "intrinsics") check(c->camera_matrix.empty() || (c->camera_matrix.rows == 3 && c->camera_matrix.cols == 3));
#elif PICKER_FUZZ_TARGET == 4
  if (size < 1) return 0;
  static const char* kExt[] = {"ply", "stl", "obj"};
  auto m = picker::loadMesh(write(data + 1, size - 1, std::string("mesh.") + kExt[data[0] % 3]));
  if (m) {
    for (const auto& t : m->triangles)
      for (int i = 0; i < 3; ++i) check(t[static_cast<size_t>(i)] < m->vertices.size());
    for (const auto& v : m->vertices) check(v.allFinite());
  }
#elif PICKER_FUZZ_TARGET == 5
  if (size < 1) return 0;
  picker::CameraIntrinsics k;
  k.width = 64;
  k.height = 48;
  k.fx = k.fy = 50;
  k.cx = 32;
  k.cy = 24;
  const int kind = data[0] % 3;
  if (kind == 2) {
    auto f = picker::readPcdFrame(write(data + 1, size - 1, "cloud.pcd"), &k);
    if (f) check(f->depth.size() == static_cast<size_t>(f->intrinsics.width) * f->intrinsics.height);
  } else {
    auto f = picker::readDepthImageFrame(write(data + 1, size - 1, kind ? "depth.tiff" : "depth.png"), k);
    if (f) check(f->depth.size() == static_cast<size_t>(f->intrinsics.width) * f->intrinsics.height);
  }
#endif
  return 0;
}
