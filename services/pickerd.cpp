// pickerd: the station. Runs the supervisor and the PLC server in the foreground; logs one line
// per state change and per cycle; SIGTERM or SIGINT goes through Stopping and exits 0. SIGHUP
// (systemctl reload, sent by the package on upgrade) asks for a restart that waits for Stopped,
// so that no cycle is cut short: pickerd then exits with kExitRestart and systemd starts it again.
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

#include "core/config.hpp"
#include "core/guarded.hpp"
#include "core/log.hpp"
#include "io/modbus/server.hpp"
#include "services/device_factory.hpp"
#include "services/sd_notify.hpp"
#include "services/telemetry.hpp"
#include "services/web/web_view.hpp"
#include "supervisor/supervisor.hpp"

namespace {
volatile std::sig_atomic_t g_signal = 0;
volatile std::sig_atomic_t g_restart = 0;
void onSignal(int s) { g_signal = s; }
void onHangup(int) { g_restart = 1; }
// pickerd.service: RestartForceExitStatus and SuccessExitStatus name it (EX_TEMPFAIL).
constexpr int kExitRestart = 75;

// On stdout for --help, on stderr for a bad call.
void usage(std::FILE* to = stderr) {
  std::fputs(
      "usage: pickerd --config FILE [--check] [--verbose]\n"
      "  --config FILE  station configuration (station.yaml)\n"
      "  --check        validate the configuration and exit (0 valid, 2 invalid)\n"
      "  --verbose      debug log lines\n"
      "signals: SIGTERM, SIGINT stop (the current motion step finishes) and exit 0;\n"
      "  SIGHUP exits 75 the next time the station is Stopped (a restart after an upgrade)\n"
      "serves: the PLC on plc.bind_address:plc.port (Modbus TCP); the web view and its JSON API on\n"
      "  http://web.bind_address:web.port/ (docs/web.md, docs/web-api.md)\n", to);
}
// A command from the web view, on the supervisor's thread. The mode is checked again here: the
// PLC may have switched to Production since the browser's request was checked.
picker::web::CommandOutcome webCommand(picker::Supervisor& supervisor, picker::web::Command c) {
  using namespace picker;
  constexpr int kGripperOpen = 1, kGripperClose = 2;  // GripperCmd's values (docs/plc-interface.md)
  if (supervisor.unitMode() == packml::UnitMode::kProduction)
    return {false, "refused in Production mode: the PLC commands the station (UnitMode register)"};
  plc::CommandResult r = plc::CommandResult::kInvalidValue;
  switch (c) {
    case web::Command::kReset: r = supervisor.command(packml::Command::kReset); break;
    case web::Command::kStart: r = supervisor.command(packml::Command::kStart); break;
    case web::Command::kStop: r = supervisor.command(packml::Command::kStop); break;
    case web::Command::kGripperOpen: r = supervisor.gripperCommand(kGripperOpen); break;
    case web::Command::kGripperClose: r = supervisor.gripperCommand(kGripperClose); break;
  }
  if (r == plc::CommandResult::kAccepted) return {true, ""};
  return {false, std::string(web::name(c)) + " is not allowed in state " + packml::name(supervisor.state())};
}
}  // namespace

int main(int argc, char** argv) {
  using namespace picker;
  std::string config_path;
  bool check_only = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) {
      config_path = argv[++i];
    } else if (a == "--check") {
      check_only = true;
    } else if (a == "--verbose") {
      log::setMinimumLevel(log::Level::kDebug);
    } else if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::puts("pickerd " PICKER_VERSION);
      return 0;
    } else {
      std::fprintf(stderr, "pickerd: unknown argument '%s'\n", a.c_str());
      usage();
      return 2;
    }
  }
  if (config_path.empty()) {
    std::fprintf(stderr, "pickerd: --config FILE is required\n");
    return 2;
  }
  // With the hand-eye result, where one is configured: grasp poses then go to the robot in the
  // base frame through the calibrated camera pose.
  auto config = loadStation(config_path);
  if (!config) {
    std::fprintf(stderr, "pickerd: configuration error: %s\n", config.error().message.c_str());
    return 2;
  }
  if (check_only) {
    std::printf("%s: valid\n", config_path.c_str());
    return 0;
  }
  auto station = buildStation(config.value());
  if (!station) {
    std::fprintf(stderr, "pickerd: %s\n", station.error().message.c_str());
    return 1;
  }
  plc::PlcImage image;
  Supervisor supervisor(config.value(), std::move(station->devices), *station->clock, &image);
  // A conveyor station has no part recipes: PartId 0 is all it takes.
  plc::WriteLimits limits{std::max(1, static_cast<int>(config->parts.size())), static_cast<int>(config->cycle.place_poses.size())};
  plc::ModbusServer server(config->plc, image, limits);
  if (auto s = server.start(); !s) {
    std::fprintf(stderr, "pickerd: PLC server: %s\n", s.error().message.c_str());
    return 1;
  }
  std::unique_ptr<TelemetryPublisher> telemetry;
  if (config->telemetry.dds) {
    auto t = TelemetryPublisher::create(config.value());
    if (!t) {
      std::fprintf(stderr, "pickerd: %s\n", t.error().message.c_str());
      return 1;
    }
    telemetry = std::move(t.value());
    log::info("pickerd", std::string("telemetry on DDS ") + kTelemetryTopic + ", domain " +
                             std::to_string(config->telemetry.domain_id));
  }
  std::unique_ptr<web::WebView> webview;
  if (config->web.enabled) {
    auto w = web::WebView::start(config.value(), station->pipeline ? &station->pipeline->models() : nullptr);
    if (!w) {
      std::fprintf(stderr, "pickerd: %s\n", w.error().message.c_str());
      return 1;
    }
    webview = std::move(w.value());
    webview->publish(web::snapshotOf(supervisor));  // a page opened before the first tick sees the boot state
    log::info("pickerd", "web view on http://" + config->web.bind_address + ":" + std::to_string(webview->port()) + "/");
  }
  std::signal(SIGTERM, onSignal);
  std::signal(SIGINT, onSignal);
  std::signal(SIGHUP, onHangup);
  std::signal(SIGPIPE, SIG_IGN);
  sdNotify("READY=1\nSTATUS=Stopped, ready for Reset");
  if (!config->camera.calibration_file.empty())
    log::info("pickerd", "base_T_camera from " + config->camera.calibration_file);
  log::info("pickerd", "station " + config->name + " ready");

  const long long watchdog_usec = sdWatchdogUsec();
  const auto tick = std::chrono::duration<double, std::milli>(config->tick_ms);
  auto next = std::chrono::steady_clock::now();
  auto last_watchdog = next;
  auto shutdown_deadline = std::chrono::steady_clock::time_point::max();
  bool restart_announced = false;
  constexpr auto kWebPeriod = std::chrono::milliseconds(50);
  auto last_web = next - kWebPeriod;
  packml::State web_state = supervisor.state();
  packml::UnitMode web_mode = supervisor.unitMode();
  ExceptionGuard views("pickerd");
  while (true) {
    if (g_restart && !restart_announced) {
      restart_announced = true;
      log::info("pickerd", "restart requested (SIGHUP): it happens when the station is next Stopped");
      sdNotify("STATUS=restart pending: waits for Stopped");
    }
    if (g_restart && supervisor.state() == packml::State::kStopped && !g_signal) {
      log::info("pickerd", std::string("restarting as requested: Stopped, ") +
                               std::to_string(supervisor.counters().parts_placed) + " parts placed");
      sdNotify("STOPPING=1");
      server.stop();
      return kExitRestart;
    }
    if (g_signal && shutdown_deadline == std::chrono::steady_clock::time_point::max()) {
      log::info("pickerd", std::string("signal ") + strsignal(g_signal) + ": stopping");
      sdNotify("STOPPING=1");
      supervisor.requestShutdown();
      shutdown_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    }
    supervisor.tick();  // catches its own
    // The views of the station: what they throw is logged (once per text), never the loop's end.
    if (telemetry) views.run("telemetry", [&] { telemetry->maybePublish(supervisor); });
    if (webview) views.run("the web view", [&] {
      webview->takeCommands([&](web::Command c) { return webCommand(supervisor, c); });
      // A page shows at most a few updates a second: a snapshot every kWebPeriod, and at once
      // on a change of state or mode (the mode decides who may command), keeps the tick's share small.
      const auto t = std::chrono::steady_clock::now();
      if (t - last_web >= kWebPeriod || supervisor.state() != web_state || supervisor.unitMode() != web_mode) {
        webview->publish(web::snapshotOf(supervisor));
        last_web = t;
        web_state = supervisor.state();
        web_mode = supervisor.unitMode();
      }
    });
    if (supervisor.shutdownComplete()) break;
    const auto now = std::chrono::steady_clock::now();
    if (now > shutdown_deadline) {
      log::error("pickerd", "station did not stop within 30 s: aborting");
      supervisor.command(packml::Command::kAbort);
      shutdown_deadline = now + std::chrono::seconds(5);
    }
    if (watchdog_usec > 0 && now - last_watchdog > std::chrono::microseconds(watchdog_usec / 3)) {
      sdNotify("WATCHDOG=1");
      last_watchdog = now;
    }
    next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(tick);
    if (next < now) next = now;
    std::this_thread::sleep_until(next);
  }
  server.stop();
  log::info("pickerd", std::string("stopped in state ") + packml::name(supervisor.state()) + ", " +
                           std::to_string(supervisor.counters().parts_placed) + " parts placed");
  return 0;
}
