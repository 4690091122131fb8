// picker sim scene: a scene folder from a seed, with a picture a person can look at.
// picker sim conveyor: images of screwdriver bits on the simulated belt, with their truth.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/config.hpp"
#include "perception/recognition.hpp"
#include "perception/result_io.hpp"
#include "services/cli.hpp"
#include "sim/conveyor.hpp"
#include "sim/scene_io.hpp"
#include "sim/sim_cell.hpp"

namespace picker::cli {

const char* const kSimUsage =
    "usage: picker sim scene --out DIR [--seed N] [--scenario separated|stacked|pile] [--count N]\n"
    "                        [--part INDEX] [--config station.yaml]\n"
    "       picker sim conveyor --out DIR [--seed N] [--count IMAGES] [--bits PER_IMAGE] [--speed MM_S]\n"
    "                        [--width PX] [--height PX] [--px-per-mm P]\n"
    "  conveyor: DIR/images/*.png, DIR/labels/*.txt (YOLO: class cx cy w h, of the image's size),\n"
    "  DIR/classes.txt and DIR/truth.json (each bit's class, centre in px and mm, angle_deg in [0, 180),\n"
    "  heading_deg in [0, 360) from shank to tip, counter-clockwise as seen, box_px [x, y, w, h], obb_px corners)\n";

namespace {

// The oriented box as its four corners (px): no angle convention to get wrong.
nlohmann::json obbCorners(const cv::RotatedRect& r) {
  cv::Point2f p[4];
  r.points(p);
  nlohmann::json out = nlohmann::json::array();
  for (const auto& q : p) out.push_back({q.x, q.y});
  return out;
}

int conveyor(const ArgParser& a) {
  sim::ConveyorCameraOptions o;
  int seed = 1, count = 1, bits = 12;
  try {
    seed = std::stoi(a.get("--seed", "1"));
    count = std::stoi(a.get("--count", "1"));
    bits = std::stoi(a.get("--bits", "12"));
    o.belt_speed_mm_s = std::stod(a.get("--speed", "0"));
    o.width_px = std::stoi(a.get("--width", std::to_string(o.width_px)));
    o.height_px = std::stoi(a.get("--height", std::to_string(o.height_px)));
    o.px_per_mm = std::stod(a.get("--px-per-mm", std::to_string(o.px_per_mm)));
  } catch (const std::exception&) {
    std::fprintf(stderr, "picker sim conveyor: --seed, --count, --bits, --width and --height take integers, --speed and --px-per-mm numbers\n");
    return 2;
  }
  if (count < 1 || bits < 0 || o.width_px < 64 || o.height_px < 64 || o.px_per_mm < 1 || o.belt_speed_mm_s < 0) {
    std::fprintf(stderr, "picker sim conveyor: --count >= 1, --bits >= 0, --width and --height >= 64, --px-per-mm >= 1, --speed >= 0\n");
    return 2;
  }
  namespace fs = std::filesystem;
  const fs::path out = a.get("--out");
  std::error_code ec;
  fs::create_directories(out / "images", ec);
  fs::create_directories(out / "labels", ec);
  if (ec) {
    std::fprintf(stderr, "picker sim conveyor: %s: %s\n", out.c_str(), ec.message().c_str());
    return 1;
  }
  using nlohmann::json;
  json truth{{"seed", seed}, {"px_per_mm", o.px_per_mm}, {"image_size", {o.width_px, o.height_px}},
             {"belt_speed_mm_s", o.belt_speed_mm_s}, {"classes", json::array()}, {"images", json::array()}};
  {
    std::ofstream classes(out / "classes.txt");
    for (const auto& b : sim::screwdriverBits()) {
      classes << b.name << "\n";
      truth["classes"].push_back(b.name);
    }
  }
  size_t total = 0;
  for (int i = 0; i < count; ++i) {
    const auto img = sim::renderConveyorImage(static_cast<uint64_t>(seed) * 1000003ull + static_cast<uint64_t>(i), bits, o);
    char name[32];
    std::snprintf(name, sizeof name, "%06d", i);
    const std::string image_file = std::string("images/") + name + ".png", label_file = std::string("labels/") + name + ".txt";
    if (!cv::imwrite((out / image_file).string(), img.bgr)) {
      std::fprintf(stderr, "picker sim conveyor: cannot write %s\n", (out / image_file).c_str());
      return 1;
    }
    std::ofstream labels(out / label_file);
    json j{{"file", image_file}, {"labels", label_file}, {"bits", json::array()}};
    for (const auto& b : img.bits) {
      const double w = o.width_px, h = o.height_px;
      char line[128];
      std::snprintf(line, sizeof line, "%d %.6f %.6f %.6f %.6f\n", b.class_id, (b.box_px.x + b.box_px.width / 2.0) / w,
                    (b.box_px.y + b.box_px.height / 2.0) / h, b.box_px.width / w, b.box_px.height / h);
      labels << line;
      j["bits"].push_back({{"class", b.name},
                           {"class_id", b.class_id},
                           {"center_px", {b.center_px.x, b.center_px.y}},
                           {"center_mm", {b.center_mm.x, b.center_mm.y}},
                           {"angle_deg", b.angle_deg},
                           {"heading_deg", b.heading_deg},
                           {"box_px", {b.box_px.x, b.box_px.y, b.box_px.width, b.box_px.height}},
                           {"obb_px", obbCorners(b.obb_px)}});
    }
    total += img.bits.size();
    truth["images"].push_back(j);
  }
  std::ofstream(out / "truth.json") << truth.dump(1) << "\n";
  std::printf("%s: %d images, %zu bits, seed %d\n", out.c_str(), count, total, seed);
  return 0;
}

}  // namespace

int sim(const Args& args) {
  ArgParser a(args, {});
  const std::string what = a.positional().empty() ? "" : a.positional()[0];
  if (what == "conveyor" && a.error().empty() && a.has("--out")) return conveyor(a);
  if (what != "scene" || !a.error().empty() || !a.has("--out")) {
    std::fprintf(stderr, "%s%s\n", kSimUsage, a.error().c_str());
    return 2;
  }
  auto config = loadStationConfig(a.get("--config", PICKER_DEFAULT_CONFIG));
  if (!config) {
    std::fprintf(stderr, "picker sim: %s\n", config.error().message.c_str());
    return 2;
  }
  const std::string scenario = a.get("--scenario", name(config->sim.scenario));
  const auto parsed_scenario = parseName<Scenario>(scenario);
  if (!parsed_scenario) {
    std::fprintf(stderr, "picker sim: --scenario must be %s, not '%s'\n", allowedNames<Scenario>().c_str(), scenario.c_str());
    return 2;
  }
  int seed = 0, count = 0, part = 0;
  try {
    seed = std::stoi(a.get("--seed", "1"));
    count = std::stoi(a.get("--count", std::to_string(config->sim.part_count)));
    part = std::stoi(a.get("--part", std::to_string(config->sim.part_index)));
  } catch (const std::exception&) {
    std::fprintf(stderr, "picker sim: --seed, --count and --part take integers\n");
    return 2;
  }
  if (part < 0 || static_cast<size_t>(part) >= config->parts.size()) {
    std::fprintf(stderr, "picker sim: --part %d: the configuration has %zu parts\n", part, config->parts.size());
    return 2;
  }
  sim::SimCell cell(config.value());
  const auto report = cell.generate(*parsed_scenario, count, part, static_cast<uint64_t>(seed));
  const sim::RenderOutput frame = cell.render(true, static_cast<uint64_t>(seed));
  const std::string out = a.get("--out");
  if (auto s = sim::saveScene(out, cell, frame, static_cast<uint64_t>(seed), scenario); !s) {
    std::fprintf(stderr, "picker sim: %s\n", s.error().message.c_str());
    return 1;
  }
  // The picture: colour-mapped depth, true part outlines and axes.
  DepthFrame f;
  f.intrinsics = config->camera.intrinsics;
  f.depth = frame.depth;
  cv::Mat img = perception::colorizeDepth(f);
  auto model = perception::buildPartModel(config->parts[static_cast<size_t>(part)], 6.0);
  if (model) {
    const Pose camera_T_base = config->camera.mount_base_T_camera.inverse();
    int i = 0;
    for (const auto& p : cell.parts()) {
      if (p.in_bin)
        perception::drawPart(img, f.intrinsics, *model->points, camera_T_base * p.base_T_part, cv::Scalar(255, 255, 255),
                             true);
      ++i;
    }
  }
  cv::imwrite(out + "/preview.png", img);
  std::printf("%s: %d parts (%d in the bin), %s, seed %d, settled in %.2f s simulated (%.0f ms wall), at rest: %s, "
              "deepest contact %.2f mm, %d layers deep\n",
              out.c_str(), report.placed, cell.partsInBin(), scenario.c_str(), seed, report.settle.simulated_s,
              report.settle_wall_ms, report.settle.at_rest ? "yes" : "no", report.settle.max_penetration_mm, report.layers);
  return 0;
}

}  // namespace picker::cli
