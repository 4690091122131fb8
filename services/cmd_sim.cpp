// picker sim scene: a scene folder from a seed, with a picture a person can look at.
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/config.hpp"
#include "perception/recognition.hpp"
#include "perception/result_io.hpp"
#include "services/cli.hpp"
#include "sim/scene_io.hpp"
#include "sim/sim_cell.hpp"

namespace picker::cli {

const char* const kSimUsage =
    "usage: picker sim scene --out DIR [--seed N] [--scenario separated|stacked|pile] [--count N]\n"
    "                        [--part INDEX] [--config station.yaml]\n";

int sim(const Args& args) {
  ArgParser a(args, {});
  const std::string what = a.positional().empty() ? "" : a.positional()[0];
  if (what != "scene" || !a.error().empty() || !a.has("--out")) {
    std::fprintf(stderr, "%s%s\n", kSimUsage, a.error().c_str());
    return 2;
  }
  auto config = loadStationConfig(a.get("--config", PICKER_DEFAULT_CONFIG));
  if (!config) {
    std::fprintf(stderr, "picker sim: %s\n", config.error().message.c_str());
    return 2;
  }
  const std::string scenario = a.get("--scenario", config->sim.scenario);
  if (scenario != "separated" && scenario != "stacked" && scenario != "pile") {
    std::fprintf(stderr, "picker sim: --scenario must be separated, stacked or pile, not '%s'\n", scenario.c_str());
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
  const auto report = cell.generate(scenario, count, part, static_cast<uint64_t>(seed));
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
