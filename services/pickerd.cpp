// pickerd: the station. Runs the supervisor and the PLC server in the foreground; logs one line
// per state change and per cycle; SIGTERM or SIGINT goes through Stopping and exits 0. SIGHUP
// (systemctl reload, sent by the package on upgrade) asks for a restart that waits for Stopped,
// so that no cycle is cut short: pickerd then exits with kExitRestart and systemd starts it again.
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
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

struct Args {
  std::string config_path;
  bool check_only = false;
};

// The exit code when the arguments say to exit at once (help, version, a bad call); else none.
std::optional<int> parseArgs(int argc, char** argv, Args& args) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) {
      args.config_path = argv[++i];
    } else if (a == "--check") {
      args.check_only = true;
    } else if (a == "--verbose") {
      picker::log::setMinimumLevel(picker::log::Level::kDebug);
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
  if (args.config_path.empty()) {
    std::fprintf(stderr, "pickerd: --config FILE is required\n");
    return 2;
  }
  return std::nullopt;
}

// The station's views, fed from the loop: DDS telemetry and the web view. What they throw is logged
// (once per text), never the loop's end.
class Views {
 public:
  picker::Status start(const picker::StationConfig& config, const picker::Station& station,
                       picker::Supervisor& supervisor) {
    using namespace picker;
    if (config.telemetry.dds) {
      auto t = TelemetryPublisher::create(config);
      if (!t) return t.error();
      telemetry_ = std::move(t.value());
      log::info("pickerd", std::string("telemetry on DDS ") + kTelemetryTopic + ", domain " +
                               std::to_string(config.telemetry.domain_id));
    }
    if (config.web.enabled) {
      auto w = web::WebView::start(config, station.pipeline ? &station.pipeline->models() : nullptr);
      if (!w) return w.error();
      web_ = std::move(w.value());
      web_->publish(web::snapshotOf(supervisor));  // a page opened before the first tick sees the boot state
      log::info("pickerd", "web view on http://" + config.web.bind_address + ":" + std::to_string(web_->port()) + "/");
    }
    return success();
  }

  void update(picker::Supervisor& supervisor) {
    using namespace picker;
    if (telemetry_) guard_.run("telemetry", [&] { telemetry_->maybePublish(supervisor); });
    if (!web_) return;
    guard_.run("the web view", [&] {
      web_->takeCommands([&](web::Command c) { return webCommand(supervisor, c); });
      // A page shows at most a few updates a second: a snapshot every kWebPeriod, and at once
      // on a change of state or mode (the mode decides who may command), keeps the tick's share small.
      const auto t = std::chrono::steady_clock::now();
      if (t - last_web_ >= kWebPeriod || supervisor.state() != web_state_ || supervisor.unitMode() != web_mode_) {
        web_->publish(web::snapshotOf(supervisor));
        last_web_ = t;
        web_state_ = supervisor.state();
        web_mode_ = supervisor.unitMode();
      }
    });
  }

 private:
  static constexpr auto kWebPeriod = std::chrono::milliseconds(50);
  std::unique_ptr<picker::TelemetryPublisher> telemetry_;
  std::unique_ptr<picker::web::WebView> web_;
  std::chrono::steady_clock::time_point last_web_ = std::chrono::steady_clock::now() - kWebPeriod;
  picker::packml::State web_state_{};
  picker::packml::UnitMode web_mode_{};
  picker::ExceptionGuard guard_{"pickerd"};
};

// What the signals ask for, around each tick: a stop with a deadline (SIGTERM, SIGINT), a restart
// once Stopped (SIGHUP); and systemd's watchdog.
class Lifecycle {
 public:
  // Before the tick: the exit code when pickerd is to exit now (a restart), else none.
  std::optional<int> beforeTick(picker::Supervisor& supervisor) {
    using namespace picker;
    if (g_restart && !restart_announced_) {
      restart_announced_ = true;
      log::info("pickerd", "restart requested (SIGHUP): it happens when the station is next Stopped");
      sdNotify("STATUS=restart pending: waits for Stopped");
    }
    if (g_restart && supervisor.state() == packml::State::kStopped && !g_signal) {
      log::info("pickerd", std::string("restarting as requested: Stopped, ") +
                               std::to_string(supervisor.counters().parts_placed) + " parts placed");
      sdNotify("STOPPING=1");
      return kExitRestart;
    }
    if (g_signal && shutdown_deadline_ == kNever) {
      log::info("pickerd", std::string("signal ") + strsignal(g_signal) + ": stopping");
      sdNotify("STOPPING=1");
      supervisor.requestShutdown();
      shutdown_deadline_ = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    }
    return std::nullopt;
  }

  void afterTick(picker::Supervisor& supervisor) {
    using namespace picker;
    const auto now = std::chrono::steady_clock::now();
    if (now > shutdown_deadline_) {
      log::error("pickerd", "station did not stop within 30 s: aborting");
      supervisor.command(packml::Command::kAbort);
      shutdown_deadline_ = now + std::chrono::seconds(5);
    }
    if (watchdog_usec_ > 0 && now - last_watchdog_ > std::chrono::microseconds(watchdog_usec_ / 3)) {
      sdNotify("WATCHDOG=1");
      last_watchdog_ = now;
    }
  }

 private:
  static constexpr auto kNever = std::chrono::steady_clock::time_point::max();
  const long long watchdog_usec_ = picker::sdWatchdogUsec();
  std::chrono::steady_clock::time_point last_watchdog_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point shutdown_deadline_ = kNever;
  bool restart_announced_ = false;
};
}  // namespace

int main(int argc, char** argv) {
  using namespace picker;
  Args args;
  if (const auto exit_code = parseArgs(argc, argv, args)) return *exit_code;
  // With the hand-eye result, where one is configured: grasp poses then go to the robot in the
  // base frame through the calibrated camera pose.
  auto config = loadStation(args.config_path);
  if (!config) {
    std::fprintf(stderr, "pickerd: configuration error: %s\n", config.error().message.c_str());
    return 2;
  }
  if (args.check_only) {
    std::printf("%s: valid\n", args.config_path.c_str());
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
  Views views;
  if (auto s = views.start(config.value(), station.value(), supervisor); !s) {
    std::fprintf(stderr, "pickerd: %s\n", s.error().message.c_str());
    return 1;
  }
  std::signal(SIGTERM, onSignal);
  std::signal(SIGINT, onSignal);
  std::signal(SIGHUP, onHangup);
  std::signal(SIGPIPE, SIG_IGN);
  sdNotify("READY=1\nSTATUS=Stopped, ready for Reset");
  if (!config->camera.calibration_file.empty())
    log::info("pickerd", "base_T_camera from " + config->camera.calibration_file);
  log::info("pickerd", "station " + config->name + " ready");

  const auto tick = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double, std::milli>(config->tick_ms));
  auto next = std::chrono::steady_clock::now();
  Lifecycle lifecycle;
  while (true) {
    if (const auto exit_code = lifecycle.beforeTick(supervisor)) {
      server.stop();
      return *exit_code;
    }
    supervisor.tick();  // catches its own
    views.update(supervisor);
    if (supervisor.shutdownComplete()) break;
    lifecycle.afterTick(supervisor);
    next += tick;
    const auto now = std::chrono::steady_clock::now();
    if (next < now) next = now;
    std::this_thread::sleep_until(next);
  }
  server.stop();
  log::info("pickerd", std::string("stopped in state ") + packml::name(supervisor.state()) + ", " +
                           std::to_string(supervisor.counters().parts_placed) + " parts placed");
  return 0;
}
