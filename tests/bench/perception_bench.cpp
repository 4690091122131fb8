// Perception accuracy and speed over generated bins: for each shipped part, N separated and N
// stacked scenes of 9 parts, or N heaps (scenario pile: 20 bobbins or 30 cubes, as the heap issue
// asks). Prints recall (parts at least 50% visible), false positives, mean and maximum position
// error, symmetry-aware axis error, and median time per stage.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>

#include "bench_util.hpp"
#include "core/config.hpp"
#include "perception/pipeline.hpp"
#include "sim/scene_io.hpp"
#include "sim/sim_cell.hpp"

namespace {
using namespace picker;

// Rotation error under the part's symmetry: cylinders compare axes (either way round when the
// part is symmetric end to end), the cube the closest of its 24 orientations.
double rotationErrorDeg(const std::string& name, const Eigen::Matrix3d& truth, const Eigen::Matrix3d& found) {
  if (name == "cheese_bobbin" || name == "tower_bobbin") {
    const double a = angleBetweenDeg(truth.col(2), found.col(2));
    return name == "cheese_bobbin" ? std::min(a, 180 - a) : a;
  }
  double best = 180;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms)
    for (int s = 0; s < 8; ++s) {
      Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
      for (int c = 0; c < 3; ++c) S(p[c], c) = (s >> c) & 1 ? -1 : 1;
      if (S.determinant() < 0) continue;
      best = std::min(best, Eigen::AngleAxisd(truth.transpose() * found * S).angle() * 180 / M_PI);
    }
  return best;
}
}  // namespace

int main(int argc, char** argv) {
  const int scenes = argc > 1 ? std::atoi(argv[1]) : 20;
  const std::string only = argc > 2 && std::string(argv[2]) != "all" ? argv[2] : "";  // one part by name
  const bool noisy = !(argc > 3 && std::string(argv[3]) == "clean");  // clean: no sensor noise (diagnosis)
  // usage: bench_perception [scenes] [part|all] [noisy|clean] [station.yaml] [scenario,...] [first seed]
  auto config = loadStationConfig(argc > 4 ? argv[4] : PICKER_SOURCE_DIR "/firmware_cfg/station.yaml");
  std::vector<std::string> scenarios;
  for (std::string list = argc > 5 ? argv[5] : "separated,stacked"; !list.empty();) {
    const size_t comma = list.find(',');
    scenarios.push_back(list.substr(0, comma));
    if (!parseName<Scenario>(scenarios.back()))
      return std::fprintf(stderr, "scenario '%s': not %s\n", scenarios.back().c_str(), allowedNames<Scenario>().c_str()), 2;
    list = comma == std::string::npos ? "" : list.substr(comma + 1);
  }
  const int first_seed = argc > 6 ? std::atoi(argv[6]) : 1000;
  if (!config) return std::fprintf(stderr, "%s\n", config.error().message.c_str()), 1;
  auto pipeline = perception::Pipeline::create(perception::pipelineOptionsFrom(config.value()), config->parts);
  if (!pipeline) return std::fprintf(stderr, "%s\n", pipeline.error().message.c_str()), 1;
  const Pose base_T_camera = config->camera.base_T_camera;
  std::printf("%d scenes per part and scenario (9 parts; a pile 20 bobbins or 30 cubes), seeds from %d, bin %.0f x %.0f x %.0f mm%s\n",
              scenes, first_seed, config->bin.inner_size_mm[0], config->bin.inner_size_mm[1], config->bin.wall_height_mm,
              noisy ? "" : ", no sensor noise");
  for (int part = 0; part < static_cast<int>(config->parts.size()); ++part) {
    const std::string name = config->parts[static_cast<size_t>(part)].name;
    if (!only.empty() && name != only) continue;
    for (const std::string& scenario_name : scenarios) {
      const char* scenario = scenario_name.c_str();
      const int count = scenario_name == "pile" ? (name == "cube_block" ? 30 : 20) : 9;
      int visible = 0, found = 0, false_pos = 0, objects = 0, empty_reports = 0, layers = 0;
      int doubted = 0, doubted_false = 0;  // found parts whose outline disagrees (their grasps come last)
      std::vector<double> pos, rot, tilts, total, violations;
      std::map<std::string, std::vector<double>> stages;
      for (int s = 0; s < scenes; ++s) {
        sim::SimCell cell(config.value());
        layers += cell.generate(*parseName<Scenario>(scenario_name), count, part, static_cast<uint64_t>(first_seed + s)).layers;
        cell.computeVisibility();
        const auto frame = cell.render(noisy, static_cast<uint64_t>(first_seed - 999 + s));  // bin 1000 + s: frame s + 1
        if (const char* dir = std::getenv("BENCH_SAVE")) {  // each scene as `picker sim scene` writes one
          const std::string out = std::string(dir) + "/" + name + "-" + scenario_name + "-" + std::to_string(first_seed + s);
          if (auto saved = sim::saveScene(out, cell, frame, static_cast<uint64_t>(first_seed + s), scenario_name); !saved)
            return std::fprintf(stderr, "%s\n", saved.error().message.c_str()), 1;
        }
        DepthFrame f;
        f.intrinsics = config->camera.intrinsics;
        f.depth = frame.depth;
        auto r = pipeline.value()->perceive(f, base_T_camera, part);
        if (!r) return std::fprintf(stderr, "%s\n", r.error().message.c_str()), 1;
        empty_reports += r->contents == BinContents::kEmpty && cell.partsInBin() > 0;
        for (const auto& [k, v] : r->timing_ms) stages[k].push_back(v);
        total.push_back(r->timing_ms.at("total"));
        const auto truth = cell.parts();
        std::vector<bool> matched(truth.size(), false);
        for (const auto& o : r->objects) {
          ++objects;
          const Pose base_T_part = base_T_camera * o.camera_T_part;
          int best = -1;
          double best_d = 1e9;
          for (size_t i = 0; i < truth.size(); ++i) {
            if (!truth[i].in_bin || matched[i]) continue;
            const double d = (truth[i].base_T_part.translation() - base_T_part.translation()).norm();
            if (d < best_d) best_d = d, best = static_cast<int>(i);
          }
          const double rerr = best >= 0 ? rotationErrorDeg(name, truth[static_cast<size_t>(best)].base_T_part.linear(),
                                                            base_T_part.linear())
                                        : 180;
          doubted += o.outline_disagrees;
          // A match is within 10 mm and 10 degrees: a part slid along its axis or upside down is not.
          if (best < 0 || best_d > 10 || rerr > 10) {
            doubted_false += o.outline_disagrees;
            if (std::getenv("BENCH_FP"))
              std::printf("  false positive, scene %d: %.1f mm, %.1f deg from the nearest part (%.0f %% visible), score %.2f, fitness %.2f, "
                          "free-space violation %.3f\n", s,
                          best_d, rerr, best >= 0 ? 100 * truth[static_cast<size_t>(best)].visible_fraction : 0.0, o.score, o.fitness,
                          o.free_space_violation);
            ++false_pos;
            continue;
          }
          matched[static_cast<size_t>(best)] = true;
          violations.push_back(o.free_space_violation);
          if (std::getenv("BENCH_FP") && o.free_space_violation > 0.005)
            std::printf("  found, scene %d: %.1f mm, %.1f deg, free-space violation %.3f\n", s, best_d, rerr, o.free_space_violation);
          // The tilt of the part's most vertical axis (for the cube: its top face's normal; for a
          // bobbin: its axis) from the truth's.
          const Pose& t = truth[static_cast<size_t>(best)].base_T_part;
          int up = 0;
          for (int c = 1; c < 3; ++c)
            if (std::abs(t.linear().col(c).z()) > std::abs(t.linear().col(up).z())) up = c;
          double tilt = rerr;
          if (name == "cube_block") {  // the found axis nearest the truth's up, either way round
            tilt = 180;
            for (int c = 0; c < 3; ++c) {
              const double a = angleBetweenDeg(t.linear().col(up), base_T_part.linear().col(c));
              tilt = std::min({tilt, a, 180 - a});
            }
          }
          if (std::getenv("BENCH_ERR")) {
            // Where the error lies: along the base's vertical or across it.
            const Eigen::Vector3d d = base_T_part.translation() - t.translation();
            // Across split once more: away from the point under the camera (+) or towards it.
            Eigen::Vector3d away = t.translation() - base_T_camera.translation();
            away.z() = 0;
            const double outward_mm = away.norm() > 1 ? d.dot(away.normalized()) : 0.0;
            std::printf("  error, scene %d: dz %+.2f mm, across %.2f mm (%+.2f mm outward), along axis %+.2f mm, tilt %.2f deg, rotation %.2f deg, "
                        "%.0f %% visible, centre %.1f mm above the floor, axis %.0f deg from vertical, outward %+.2f, offset %.0f mm\n",
                        s, d.z(), d.head<2>().norm(), outward_mm, d.dot(t.linear().col(2)), tilt, rerr,
                        100 * truth[static_cast<size_t>(best)].visible_fraction,
                        (config->bin.base_T_bin.inverse() * t.translation()).z(),
                        angleBetweenDeg(t.linear().col(2), Eigen::Vector3d::UnitZ()),
                        // the part's z axis against the way out from under the camera, and how far out
                        [&] {
                          Eigen::Vector3d out = t.translation() - base_T_camera.translation(), z = t.linear().col(2);
                          out.z() = z.z() = 0;
                          return out.norm() > 1 && z.norm() > 0.1 ? out.normalized().dot(z.normalized()) : 0.0;
                        }(),
                        (t.translation() - base_T_camera.translation()).head<2>().norm());
          }
          if (truth[static_cast<size_t>(best)].visible_fraction >= 0.5) {
            pos.push_back(best_d);
            rot.push_back(rerr);
            tilts.push_back(tilt);
          }
        }
        for (size_t i = 0; i < truth.size(); ++i) {
          if (!truth[i].in_bin || truth[i].visible_fraction < 0.5) continue;
          ++visible;
          found += matched[i];
          if (!matched[i] && std::getenv("BENCH_MISS")) {
            // What was missed: the part's axis from vertical, and the nearest detection if any.
            const Pose& t = truth[i].base_T_part;
            double near_d = 1e9, near_r = 180;
            for (const auto& o : r->objects) {
              const Pose b = base_T_camera * o.camera_T_part;
              const double d = (b.translation() - t.translation()).norm();
              if (d < near_d) near_d = d, near_r = rotationErrorDeg(name, t.linear(), b.linear());
            }
            const Eigen::Vector3d c = base_T_camera.inverse() * t.translation();
            std::printf("  missed, scene %d: at (%.0f, %.0f, %.0f) mm (camera frame), axis %.0f deg from vertical, %.0f %% visible; "
                        "nearest detection %.1f mm, %.1f deg\n",
                        s, c.x(), c.y(), c.z(),
                        angleBetweenDeg(t.linear().col(2), Eigen::Vector3d::UnitZ()), 100 * truth[i].visible_fraction,
                        near_d, near_r);
          }
        }
      }
      const double mp = bench::mean(pos), mr = bench::mean(rot);
      std::string slowest;
      double slowest_ms = 0;
      for (const auto& [k, v] : stages) {
        if (k == "total") continue;
        const double m = bench::percentile(v, 50);
        if (m > slowest_ms) slowest_ms = m, slowest = k;
      }
      std::printf("%-14s %-9s recall %5.1f %% (%d/%d), false positives %d (%.2f per 10 scenes), position mean %.2f max %.2f mm, "
                  "axis mean %.2f max %.2f deg, total p50 %.0f ms p95 %.0f ms, slowest stage %s %.0f ms\n",
                  name.c_str(), scenario, visible ? 100.0 * found / visible : 0.0, found, visible, false_pos,
                  10.0 * false_pos / scenes, mp, pos.empty() ? 0 : bench::percentile(pos, 100), mr,
                  rot.empty() ? 0 : bench::percentile(rot, 100), bench::percentile(total, 50),
                  bench::percentile(total, 95), slowest.c_str(), slowest_ms);
      std::printf("    %.1f layers deep on average; a bin with parts reported empty %d times; free-space violation of the "
                  "parts found p50 %.3f p95 %.3f max %.3f\n",
                  static_cast<double>(layers) / std::max(1, scenes), empty_reports,
                  violations.empty() ? 0 : bench::percentile(violations, 50), violations.empty() ? 0 : bench::percentile(violations, 95),
                  violations.empty() ? 0 : bench::percentile(violations, 100));
      if (doubted > 0)
        std::printf("    %d found with the image's outline disagreeing (grasped last), %d of them false positives\n", doubted,
                    doubted_false);
      if (name == "cube_block")
        std::printf("    top face's normal: tilt mean %.2f max %.2f deg (the axis figure is the whole rotation, its turn about that normal too)\n",
                    bench::mean(tilts), tilts.empty() ? 0 : bench::percentile(tilts, 100));
      std::printf("    stages p50:");
      for (const auto& [k, v] : stages) std::printf(" %s %.0f", k.c_str(), bench::percentile(v, 50));
      std::printf(" ms\n");
      std::fflush(stdout);
    }
  }
  return 0;
}
