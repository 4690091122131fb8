#pragma once
// The commissioning and operator web view: pages, the JSON API (docs/web-api.md) and /metrics,
// served by cpp-httplib on threads of their own. Two things cross between the view and the
// supervisor's thread, both through one mutex held only to copy: the snapshot the supervisor's
// thread publishes, and the commands a browser queued, which only that thread carries out
// (takeCommands). No browser, however slow or hostile, can reach the tick.
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/config.hpp"
#include "core/error.hpp"
#include "perception/recognition.hpp"
#include "supervisor/faults.hpp"
#include "supervisor/packml.hpp"
#include "supervisor/supervisor.hpp"

namespace picker::web {

struct DeviceHealth {
  std::string name;
  bool ok = false;
  std::string detail;  // what is wrong, or the device's state
};

// What the station is, as of one tick.
struct StationSnapshot {
  packml::State state = packml::State::kStopped;
  packml::UnitMode unit_mode = packml::UnitMode::kProduction;
  StopReason stop_reason = StopReason::kNone;
  Warning warning = Warning::kNone;
  int part_id = 0;
  std::string step = "none";  // Supervisor::cycleStep
  Counters counters;
  std::vector<DeviceHealth> devices;
  std::vector<Fault> faults;  // oldest first
  std::shared_ptr<const ScanRecord> last_scan;
  std::shared_ptr<const conveyor::LineView> line_view;  // conveyor stations: the camera's last frame
};

// Read on the supervisor's thread: the snapshot of it the view shows.
StationSnapshot snapshotOf(const Supervisor& supervisor);

enum class Command { kReset, kStart, kStop, kGripperOpen, kGripperClose };
const char* name(Command c);

struct CommandOutcome {
  bool accepted = false;
  std::string reason;  // why not, where refused
};

class WebView {
 public:
  // Binds web.bind_address:web.port (0 picks a free port, for tests) and starts serving.
  // `models` (indexed as config.parts; may be null) draw the parts in the scan pictures and must
  // outlive the view, as `config` must.
  static Expected<std::unique_ptr<WebView>> start(const StationConfig& config,
                                                  const std::vector<perception::PartModel>* models);
  ~WebView();  // stops serving; open streams end
  WebView(const WebView&) = delete;
  WebView& operator=(const WebView&) = delete;

  int port() const;

  // Supervisor's thread. Cheap: a copy under the lock; every stream is woken.
  void publish(StationSnapshot snapshot);
  // Supervisor's thread: carries out each queued command with `execute` and answers its browser.
  void takeCommands(const std::function<CommandOutcome(Command)>& execute);

  // How long a browser's command waits for the supervisor's thread before it is answered 503.
  static constexpr std::chrono::milliseconds kCommandWait{2000};

 private:
  WebView();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace picker::web
