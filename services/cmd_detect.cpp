// picker detect: the conveyor station's vision on one image: each bit's class, box, angle, heading
// and belt position, as JSON.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "conveyor/conveyor_config.hpp"
#include "conveyor/conveyor_vision.hpp"
#include "services/cli.hpp"

namespace picker::cli {

const char* const kDetectUsage =
    "usage: picker detect --image FILE --config conveyor.yaml [--json FILE] [--image-out FILE.png]\n"
    "  prints {\"image\", \"bits\": [{class, class_id, score, box_px [x, y, w, h], center_px,\n"
    "  angle_deg, heading_deg, position_mm, oriented[, why_not][, at_edges]}], \"timing_ms\"} (to --json FILE\n"
    "  instead when given); at_edges names the frame's edges a bit reaches (it may be cut off there)\n"
    "  --image-out: the image with each bit's box, axis, heading and class drawn\n";

namespace {

double round3(double v) { return std::round(v * 1000) / 1000; }

}  // namespace

int detect(const Args& args) {
  ArgParser a(args, {});
  if (!a.error().empty() || !a.has("--image") || !a.has("--config")) {
    std::fprintf(stderr, "%s%s", a.error().empty() ? "" : (a.error() + "\n").c_str(), kDetectUsage);
    return 2;
  }
  auto config = conveyor::loadConveyorConfig(a.get("--config"));
  if (!config) {
    std::fprintf(stderr, "picker detect: %s\n", config.error().message.c_str());
    return 1;
  }
  auto vision = conveyor::ConveyorVision::create(config.value());
  if (!vision) {
    std::fprintf(stderr, "picker detect: %s: %s\n", a.get("--config").c_str(), vision.error().message.c_str());
    return 1;
  }
  const std::string image_path = a.get("--image");
  const cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR);
  if (image.empty()) {
    std::fprintf(stderr, "picker detect: %s: not a readable image\n", image_path.c_str());
    return 1;
  }
  conveyor::VisionTiming t;
  auto bits = vision.value()->process(image, &t);
  if (!bits) {
    std::fprintf(stderr, "picker detect: %s: %s\n", image_path.c_str(), bits.error().message.c_str());
    return 1;
  }
  using nlohmann::json;
  json out{{"image", image_path}, {"image_size", {image.cols, image.rows}}, {"bits", json::array()}};
  for (const auto& b : bits.value()) {
    json j{{"class", b.class_name},
           {"class_id", b.class_id},
           {"score", round3(b.score)},
           {"box_px", {round3(b.box_px.x), round3(b.box_px.y), round3(b.box_px.width), round3(b.box_px.height)}},
           {"center_px", {round3(b.center_px.x), round3(b.center_px.y)}},
           {"angle_deg", round3(b.angle_deg)},
           {"heading_deg", round3(b.heading_deg)},
           {"position_mm", {round3(b.position_mm.x), round3(b.position_mm.y)}},
           {"oriented", b.oriented}};
    if (!b.oriented) j["why_not"] = b.why_not;
    if (b.edges) {  // the frame's edges it reaches: it may be cut off there
      json e = json::array();
      for (const auto& [bit, name] : {std::pair{conveyor::BitResult::kLeft, "left"}, {conveyor::BitResult::kTop, "top"},
                                      {conveyor::BitResult::kRight, "right"}, {conveyor::BitResult::kBottom, "bottom"}})
        if (b.edges & bit) e.push_back(name);
      j["at_edges"] = e;
    }
    out["bits"].push_back(j);
  }
  out["timing_ms"] = {{"detection", round3(t.detection_ms)},
                      {"network", round3(t.detection.network_ms)},
                      {"orientation", round3(t.orientation_ms)},
                      {"classification", round3(t.classification_ms)},
                      {"total", round3(t.total_ms)}};
  const std::string text = out.dump(1) + "\n";
  if (a.has("--json")) {
    std::ofstream f(a.get("--json"));
    if (!(f << text)) {
      std::fprintf(stderr, "picker detect: cannot write %s\n", a.get("--json").c_str());
      return 1;
    }
  } else {
    std::fputs(text.c_str(), stdout);
  }
  if (a.has("--image-out")) {
    cv::Mat drawn = image.clone();
    conveyor::drawBits(drawn, bits.value());
    if (!cv::imwrite(a.get("--image-out"), drawn)) {
      std::fprintf(stderr, "picker detect: cannot write %s\n", a.get("--image-out").c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace picker::cli
