// picker record: an .oni recording from a live OpenNI2 device (OpenNI2's Recorder).
// picker telemetry: the stations' DDS telemetry as JSON lines, for a line controller or a shell.
#include <dds/dds.h>

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <thread>

#include "camera/openni2_camera.hpp"
#include "core/config.hpp"
#include "io/dds/dds_link.hpp"
#include "services/cli.hpp"
#include "services/telemetry.hpp"

namespace picker::cli {
namespace {

nlohmann::json poseJson(const geometry_msgs_msg_dds__Pose_& m) {
  const Pose p = dds::fromMsg(m);
  const Eigen::Vector3d t = p.translation();
  return {{"position_mm", {t.x(), t.y(), t.z()}},
          {"quaternion_xyzw", {m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w}}};
}

}  // namespace

const char* const kRecordUsage =
    "usage: picker record --out FILE.oni [--uri URI] [--frames N] [--width W --height H] [--fps F]\n"
    "                     [--ir] [--config station.yaml]\n"
    "  records depth (and IR with --ir) from an OpenNI2 device; the device and mode default to\n"
    "  the configuration's camera.openni2 section, else the first device found\n";

const char* const kTelemetryUsage =
    "usage: picker telemetry [--domain N] [--station NAME] [--count N] [--timeout-s S]\n"
    "  prints each station's telemetry from the DDS topic rt/picker/telemetry as one JSON line;\n"
    "  --count N stops after N samples, --timeout-s S fails (exit 1) when none came in S seconds\n";

int record(const Args& args) {
  ArgParser a(args, {"--ir"});
  if (!a.error().empty() || !a.has("--out")) {
    std::fprintf(stderr, "%s%s\n", kRecordUsage, a.error().c_str());
    return 2;
  }
  OpenNi2CameraConfig c;
  double timeout_ms = 2000;
  if (a.has("--config")) {
    auto config = loadStationConfig(a.get("--config"));
    if (!config) {
      std::fprintf(stderr, "picker record: %s\n", config.error().message.c_str());
      return 2;
    }
    c = config->camera.openni2;
    timeout_ms = config->camera.capture_timeout_ms;
  }
  int frames = 0;
  try {
    c.uri = a.get("--uri", c.uri);
    frames = std::stoi(a.get("--frames", "30"));
    c.width = std::stoi(a.get("--width", std::to_string(c.width)));
    c.height = std::stoi(a.get("--height", std::to_string(c.height)));
    c.fps = std::stoi(a.get("--fps", std::to_string(c.fps)));
  } catch (const std::exception&) {
    std::fprintf(stderr, "picker record: --frames, --width, --height and --fps take integers\n");
    return 2;
  }
  if (frames < 1 || (c.width > 0) != (c.height > 0)) {
    std::fprintf(stderr, "picker record: --frames must be at least 1; --width and --height go together\n");
    return 2;
  }
  c.ir = c.ir || a.has("--ir");
  auto n = recordOni(c, a.get("--out"), frames, timeout_ms);
  if (!n) {
    std::fprintf(stderr, "%s\n", n.error().message.c_str());
    return 1;
  }
  std::printf("%s: %d frames from %s\n", a.get("--out").c_str(), n.value(), c.uri.empty() ? "the first device" : c.uri.c_str());
  return 0;
}

int telemetry(const Args& args) {
  ArgParser a(args, {});
  int domain = 0, count = 0;
  double timeout_s = 0;
  try {
    domain = std::stoi(a.get("--domain", "0"));
    count = std::stoi(a.get("--count", "0"));
    timeout_s = std::stod(a.get("--timeout-s", "0"));
  } catch (const std::exception&) {
    std::fprintf(stderr, "picker telemetry: --domain and --count take integers, --timeout-s a number\n");
    return 2;
  }
  if (!a.error().empty() || domain < 0 || domain > 232 || count < 0 || timeout_s < 0) {
    std::fputs(kTelemetryUsage, stderr);
    return 2;
  }
  auto p = dds::createParticipant(domain, "picker telemetry");
  if (!p) {
    std::fprintf(stderr, "%s\n", p.error().message.c_str());
    return 1;
  }
  auto r = dds::createReader(p.value(), &picker_msgs_msg_dds__StationTelemetry__desc, kTelemetryTopic,
                             {.reliable = true, .depth = 1, .transient_local = true});
  if (!r) {
    std::fprintf(stderr, "picker telemetry: %s\n", r.error().message.c_str());
    return 1;
  }
  const std::string station = a.get("--station");
  const auto start = std::chrono::steady_clock::now();
  int printed = 0;
  while (count == 0 || printed < count) {
    auto n = dds::takeEach<picker_msgs_msg_dds__StationTelemetry_>(
        r.value(), [&](const picker_msgs_msg_dds__StationTelemetry_& m) {
          if ((count && printed >= count) || (!station.empty() && station != m.station)) return;
          nlohmann::json j = {{"station", m.station},
                              {"stamp", m.header.stamp.sec + m.header.stamp.nanosec * 1e-9},
                              {"state", m.state},
                              {"state_name", m.state_name},
                              {"stop_reason", m.stop_reason},
                              {"stop_text", m.stop_text},
                              {"parts_placed", m.parts_placed},
                              {"picks_failed", m.picks_failed},
                              {"cycles", m.cycles},
                              {"last_cycle_s", m.last_cycle_s},
                              {"last_perception_s", m.last_perception_s},
                              {"last_grasp", poseJson(m.last_grasp)},
                              {"tcp", poseJson(m.tcp)},
                              {"last_fault", m.last_fault}};
          std::printf("%s\n", j.dump().c_str());
          std::fflush(stdout);
          ++printed;
        });
    if (!n) {
      std::fprintf(stderr, "picker telemetry: %s\n", n.error().message.c_str());
      return 1;
    }
    if (timeout_s > 0 && printed == 0 &&
        std::chrono::steady_clock::now() - start > std::chrono::duration<double>(timeout_s)) {
      std::fprintf(stderr, "picker telemetry: no telemetry on %s (domain %d) within %g s\n", kTelemetryTopic, domain,
                   timeout_s);
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return 0;
}

}  // namespace picker::cli
