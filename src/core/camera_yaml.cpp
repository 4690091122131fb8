#include "core/camera_yaml.hpp"

#include <yaml-cpp/yaml.h>

#include <fstream>

#include "core/config_reader.hpp"

namespace picker {

Expected<CameraIntrinsics> readCameraYaml(const std::string& path) {
  YAML::Node doc;
  try {
    doc = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return Error{path + ": cannot open the camera file"};
  } catch (const YAML::Exception& e) {
    return Error{path + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg};
  } catch (const std::exception& e) {
    return Error{path + ": " + e.what()};
  }
  config::ReadContext ctx{path, nullptr};
  try {
    config::MapReader m(doc, "", &ctx);
    if (!doc.IsMap()) m.fail(doc, "(top level)", config::describe(doc), "a map of camera keys");
    for (const char* key : {"width", "height", "fx", "fy", "cx", "cy"})
      if (!doc[key]) m.fail(doc, key, "no value (the key is missing)", "a number");
    CameraIntrinsics k;
    k.width = m.integer("width", 0, 1, 65535, "px", "");
    k.height = m.integer("height", 0, 1, 65535, "px", "");
    k.fx = m.number("fx", 0, 1e-3, 1e6, "px", "");
    k.fy = m.number("fy", 0, 1e-3, 1e6, "px", "");
    k.cx = m.number("cx", 0, -1e5, 1e5, "px", "");
    k.cy = m.number("cy", 0, -1e5, 1e5, "px", "");
    k.depth_unit_mm = m.number("depth_unit_mm", 1.0, 1e-4, 1e4, "mm", "");
    k.k1 = m.number("k1", 0, -100, 100, "", "");
    k.k2 = m.number("k2", 0, -100, 100, "", "");
    k.p1 = m.number("p1", 0, -10, 10, "", "");
    k.p2 = m.number("p2", 0, -10, 10, "", "");
    k.k3 = m.number("k3", 0, -100, 100, "", "");
    m.finish();
    return k;
  } catch (const config::ConfigError& e) {
    return Error{e.what()};
  } catch (const std::exception& e) {
    return Error{path + ": " + e.what()};
  }
}

Status writeCameraYaml(const std::string& path, const CameraIntrinsics& k) {
  std::ofstream out(path);
  if (!out) return Error{path + ": cannot write"};
  out.precision(10);
  out << "width: " << k.width << "\nheight: " << k.height << "\nfx: " << k.fx << "\nfy: " << k.fy
      << "\ncx: " << k.cx << "\ncy: " << k.cy << "\ndepth_unit_mm: " << k.depth_unit_mm << "\n";
  if (k.hasDistortion())
    out << "k1: " << k.k1 << "\nk2: " << k.k2 << "\np1: " << k.p1 << "\np2: " << k.p2 << "\nk3: " << k.k3 << "\n";
  if (!out) return Error{path + ": write failed"};
  return success();
}

}  // namespace picker
