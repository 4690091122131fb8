// picker-robot-sim: the simulated robot in its own process, serving the DDS robot link
// (rt/<namespace>/motion_request in, rt/<namespace>/robot_state out) as a real robot's driver
// would. pickerd with robot backend dds drives it.
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>

#include "core/clock.hpp"
#include "core/config.hpp"
#include "core/log.hpp"
#include "motion/robot_link_server.hpp"
#include "sim/sim_devices.hpp"

namespace {
volatile std::sig_atomic_t g_signal = 0;
void onSignal(int s) { g_signal = s; }

// On stdout for --help, on stderr for a bad call.
void usage(std::FILE* to = stderr) {
  std::fputs(
      "usage: picker-robot-sim --config FILE [--time-scale X] [--period-ms MS]\n"
      "  --config FILE    station configuration: robot limits, home, robot.dds domain, namespace\n"
      "                   and deadline\n"
      "  --time-scale X   simulated seconds per real second (default: the file's sim.time_scale)\n"
      "  --period-ms MS   robot state period (default 20)\n", to);
}
}  // namespace

int main(int argc, char** argv) {
  using namespace picker;
  std::string config_path;
  double time_scale = -1, period_ms = 20;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    try {
      if (a == "--config" && i + 1 < argc) config_path = argv[++i];
      else if (a == "--time-scale" && i + 1 < argc) time_scale = std::stod(argv[++i]);
      else if (a == "--period-ms" && i + 1 < argc) period_ms = std::stod(argv[++i]);
      else if (a == "--help" || a == "-h") {
        usage(stdout);
        return 0;
      } else if (a == "--version") {
        std::puts("picker-robot-sim " PICKER_VERSION);
        return 0;
      } else {
        std::fprintf(stderr, "picker-robot-sim: unknown argument '%s'\n", a.c_str());
        usage();
        return 2;
      }
    } catch (const std::exception&) {
      std::fprintf(stderr, "picker-robot-sim: %s takes a number\n", a.c_str());
      return 2;
    }
  }
  if (config_path.empty()) {
    usage();
    return 2;
  }
  auto config = loadStationConfig(config_path);
  if (!config) {
    std::fprintf(stderr, "picker-robot-sim: configuration error: %s\n", config.error().message.c_str());
    return 2;
  }
  if (!(period_ms > 0 && period_ms < config->robot.dds.deadline_ms)) {
    std::fprintf(stderr, "picker-robot-sim: --period-ms must be above 0 and below robot.dds.deadline_ms (%g)\n",
                 config->robot.dds.deadline_ms);
    return 2;
  }
  ScaledClock clock(time_scale > 0 ? time_scale : config->sim.time_scale);
  sim::SimRobot robot(config->robot, clock);
  RobotLinkServerOptions o;
  o.domain_id = config->robot.dds.domain_id;
  o.ns = config->robot.dds.ns;
  o.period_ms = period_ms;
  o.deadline_ms = config->robot.dds.deadline_ms;
  RobotLinkServer server(o, robot);
  if (auto s = server.start(); !s) {
    std::fprintf(stderr, "picker-robot-sim: %s\n", s.error().message.c_str());
    return 1;
  }
  std::signal(SIGTERM, onSignal);
  std::signal(SIGINT, onSignal);
  log::info("robot-sim", "serving rt/" + o.ns + "/motion_request and rt/" + o.ns + "/robot_state on DDS domain " +
                             std::to_string(o.domain_id) + ", time scale " + std::to_string(clock.scale()));
  while (!g_signal) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  server.stop();
  log::info("robot-sim", "stopped after " + std::to_string(server.requestsHandled()) + " requests");
  return 0;
}
