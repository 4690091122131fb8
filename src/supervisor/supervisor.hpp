#pragma once
// The station: PackML state machine, pick cycle, faults and counters. Owns the devices.
// tick() never blocks on a device: captures and perception run on a worker thread, robot and
// gripper calls return at once and are polled.
#include <array>
#include <atomic>
#include <chrono>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "camera/camera.hpp"
#include "conveyor/conveyor_line.hpp"
#include "core/clock.hpp"
#include "core/config.hpp"
#include "core/executor.hpp"
#include "io/bin/bin_exchange.hpp"
#include "io/dio/digital_io.hpp"
#include "io/gripper/gripper.hpp"
#include "io/modbus/plc_adapter.hpp"
#include "motion/pick_sequence.hpp"
#include "motion/robot.hpp"
#include "perception/perception.hpp"
#include "perception/scan_archive.hpp"
#include "supervisor/faults.hpp"
#include "supervisor/packml.hpp"

namespace picker {

struct Devices {
  std::unique_ptr<Camera> camera;
  std::unique_ptr<Robot> robot;
  std::unique_ptr<Gripper> gripper;
  std::unique_ptr<DigitalIo> dio;
  std::unique_ptr<Perception> perception;
  std::unique_ptr<ScanArchive> archive;  // may be null: no scans saved
  std::unique_ptr<BinExchange> bin;      // may be null: the PLC's own business
  // A conveyor station's camera, belt and vision (camera and perception are then null); null on a
  // bin station.
  std::unique_ptr<conveyor::ConveyorLine> line;
};

struct Counters {
  uint32_t parts_placed = 0;
  uint32_t parts_failed = 0;  // failed grasp attempts: missed, lost, or ended by a fault with the gripper empty
  // Gripper closes on a part commanded. placed + failed = attempts, plus one while the gripper
  // still holds the part of an attempt a stop or fault ended (PartInGripper).
  uint32_t grasp_attempts = 0;
  uint32_t bins_exchanged = 0;  // BinExchanged coils taken
  uint32_t cycles = 0;
  uint32_t pushes = 0;  // parts pushed over when none could be grasped (cycle.push)
  std::array<double, packml::kStateCount + 1> state_time_s{};  // index = state number
  double last_cycle_ms = 0;
  double last_cycle_robot_ms = 0, last_cycle_gripper_ms = 0;  // of it, the robot moving and the gripper acting
  double last_perception_ms = 0;  // wall clock: capture + pipeline
  int parts_seen = 0;
  Pose last_grasp = Pose::Identity();
  double last_score = 0;
  // Conveyor stations.
  static constexpr int kClassCounters = 16;
  uint32_t bits_missed = 0;    // left the reach window unpicked
  uint32_t bits_rejected = 0;  // placed in the reject slot (no slot for the class, or unsure of it)
  std::array<uint32_t, kClassCounters> class_placed{};  // per class id
  int last_class = -1;
  double last_angle_deg = 0, last_heading_deg = 0;
  double belt_speed_mm_s = 0;
  int bits_tracked = 0;
};

// A finished scan as viewers see it (the web view's Last scan). Replaced by the next one, never
// changed, so a viewer on another thread may keep it while the station goes on.
struct ScanRecord {
  uint64_t id = 0;  // 1, 2, ... since start
  std::chrono::system_clock::time_point time;
  int part_index = 0;  // the recipe it looked for
  DepthFrame frame;    // empty where the capture failed
  std::optional<PerceptionResult> result;
  std::string error;  // the capture's or perception's, where one failed
  double wall_ms = 0;
};

class Supervisor final : public plc::PlcStation {
 public:
  // `executor` runs the device check and the scans (null: a thread each); it outlives the supervisor.
  // `clock` is the station's (scaled in the simulator); `wall_clock` the real world's, which the
  // PLC's heartbeat, the DIO debounce and the scan's deadline run on (null: the steady clock).
  Supervisor(const StationConfig& config, Devices devices, const Clock& clock,
             plc::PlcImage* plc = nullptr, Executor* executor = nullptr, const Clock* wall_clock = nullptr);
  ~Supervisor();
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  // One step: take inputs (PLC image, DIO), run the current state's work, publish status.
  void tick();

  // A command from any source; takes effect at once (the state changes in this call).
  plc::CommandResult command(packml::Command c) override;
  plc::CommandResult gripperCommand(int cmd) override;  // 1 open, 2 close
  // SIGTERM: Stop (or Abort when stopping is impossible), then done() once at rest.
  void requestShutdown();
  bool shutdownComplete() const;

  packml::State state() const { return state_; }
  packml::UnitMode unitMode() const { return unit_mode_; }
  StopReason stopReason() const { return stop_reason_; }
  Warning warning() const { return warning_; }
  const Counters& counters() const { return counters_; }
  const FaultLog& faults() const { return fault_log_; }
  const Devices& devices() const { return devices_; }
  const RobotStatus& robotStatus() const { return robot_status_; }  // as of the last tick
  const GripperStatus& gripperStatus() const { return gripper_status_; }  // as of the last tick
  bool cameraConnected() const { return camera_ok_; }                     // as of the last tick
  int partId() const { return part_id_; }
  // Where the cycle is: a pick sequence step's name (motion/pick_sequence.cpp), "waiting for the
  // scan", "choosing a grasp", "conveyor cycle"; "none" outside a cycle (Execute, Holding, Held,
  // Unholding, Stopping).
  const char* cycleStep() const;
  std::shared_ptr<const ScanRecord> lastScan() const { return last_scan_; }  // null before the first
  // Conveyor stations: the line's last frame (null before the first, and on a bin station), and
  // the belt as of the last tick.
  bool hasLine() const { return devices_.line != nullptr; }
  std::shared_ptr<const conveyor::LineView> lineView() const;
  const BeltStatus& beltStatus() const { return belt_status_; }

 private:
  enum class Step {
    kNone, kScan, kWaitScan, kChoose,
    kSequence,    // the pick sequence (motion/pick_sequence.hpp) runs
    kConvChoose,  // a conveyor station plans its next bit
  };
  struct ScanOutcome {
    Expected<PerceptionResult> result = Error{"not run"};
    DepthFrame frame;
    std::optional<Error> capture_error;  // its code says lost, timed out or faulty
    double wall_ms = 0;
    int part_index = 0;
  };

  void enter(packml::State s);
  void complete();
  // The fault becomes the StopReason; logged, and kept in the fault log.
  void fault(StopReason code, const std::string& component, const std::string& text);
  // Logged and kept in the fault log only: the StopReason stays.
  void recordFault(StopReason code, const std::string& component, const std::string& text);
  void abortFor(StopReason code, const std::string& component, const std::string& text);
  // A component's Error: its StopReason by the one table (supervisor/faults.hpp), its text as given.
  void abortOn(Component c, const Error& e);
  void internalError(const std::string& what);
  void settleAttempt();
  // The PLC's requests that only it makes (plc::PlcStation).
  plc::CommandResult setUnitMode(packml::UnitMode mode) override;
  void binExchanged() override;
  void plcHeartbeatSeen() override;
  void plcHeartbeatLost(double timeout_ms) override;
  void plcInterfaceFault(const std::string& text) override;
  // What PLC heartbeat loss, and a PLC server restart, do (plc.heartbeat_loss_action).
  packml::Command plcLossAction() const;
  plc::StationStatus plcStatus() const;
  Status checkAllDevices();

  void handleDio();
  void checkDevices();
  void runState();
  void runResetting();
  void runStarting();
  void runExecute();
  bool runCycleStep();  // false when the cycle is stalled waiting
  // The scan's result taken once it is ready (false: not yet, or the station stopped for it).
  bool takeScan();
  bool chooseGrasp(TimePoint now);
  bool nothingToPick();
  motion::CycleGeometry binGeometry() const;  // the place and the distances; a grasp or a push added
  bool beginSequence(motion::StepId first, TimePoint now);
  bool beginPush(PushCandidate push, TimePoint now);
  bool advanceSequence(TimePoint now);
  void onSequenceEvent(motion::Event e, TimePoint now);
  void startScan();
  bool scanRunning() const;
  void graspStarted();
  void beginCycle(TimePoint now);
  void finishCycle(bool placed);
  void failedAttempt(const std::string& why);
  void saveScan(const std::string& reason);
  void recordScan(const ScanOutcome& s);
  void publish();
  // Conveyor stations (supervisor_conveyor.cpp).
  bool runConveyorStep();
  void conveyorEnter(packml::State s);
  void conveyorChecks();
  bool conveyorStart();  // false: it aborted
  bool beginConveyorSequence(TimePoint now);
  void onConveyorEvent(motion::Event e);

  StationConfig config_;
  Devices devices_;
  const Clock& clock_;
  SteadyClock steady_;
  const Clock& wall_;
  std::unique_ptr<Executor> own_executor_;
  Executor& executor_;
  std::unique_ptr<plc::PlcAdapter> plc_;  // null: no PLC

  packml::State state_ = packml::State::kStopped;
  packml::UnitMode unit_mode_ = packml::UnitMode::kProduction;
  StopReason stop_reason_ = StopReason::kNone;
  Warning warning_ = Warning::kNone;
  Counters counters_;
  FaultLog fault_log_;
  TimePoint state_entered_;
  TimePoint last_tick_{};
  bool shutdown_requested_ = false;

  // Acting-state progress.
  int phase_ = 0;
  TimePoint phase_deadline_{};
  std::future<Status> connect_job_;

  // Cycle.
  Step step_ = Step::kNone;
  TimePoint scan_deadline_{};
  std::future<ScanOutcome> scan_job_;
  std::optional<ScanOutcome> scan_;  // latest finished scan, not yet used
  std::shared_ptr<const ScanRecord> last_scan_;
  std::string last_internal_error_;
  std::shared_ptr<std::atomic<bool>> scan_capturing_ = std::make_shared<std::atomic<bool>>(false);
  bool attempt_open_ = false;  // a grasp attempt neither placed nor failed yet
  size_t candidate_ = 0;
  int attempts_this_cycle_ = 0;
  // Where the parts lie on which a grasp failed, and where pushes started (base frame), since the
  // last part was picked: such a part is as it was, and neither it (by any grasp) nor the push is
  // tried there again (cycle.failed_grasp_radius_mm).
  std::vector<Eigen::Vector3d> failed_at_, pushed_from_;
  bool triedNear(const std::vector<Eigen::Vector3d>& tried, const Eigen::Vector3d& at) const;
  void afterPush();
  // The bin has changed (a part held or pushed away, a refill, a new run): every part and push
  // may be tried again.
  void forgetTried();
  std::optional<Eigen::Vector3d> pushed_part_at_;  // where the part last pushed lay (base frame), until the scan after
  static Eigen::Vector3d partOf(const GraspCandidate& g, const PerceptionResult& r);
  int empty_scans_ = 0;
  int pushes_in_a_row_ = 0;  // since a part was last held (cycle.push.max_in_a_row)
  std::optional<double> push_robot_ms0_;  // the sequence's robot time when the pushes before the next cycle began
  TimePoint cycle_start_{};
  // Where the cycle's time goes: the robot's moves and the gripper's strokes (the sequence times them).
  double cycle_robot_ms_ = 0, cycle_gripper_ms_ = 0;
  bool cycle_active_ = false;
  GraspCandidate current_grasp_;
  Eigen::Vector3d current_part_at_ = Eigen::Vector3d::Zero();  // where current_grasp_'s part lies (base frame)
  motion::PickSequence sequence_;
  double sequence_robot_ms0_ = 0, sequence_gripper_ms0_ = 0;  // the sequence's totals at the cycle's start
  bool at_place_ = false;  // the robot stands at the place pose, the part just released
  // When the last part was released: the next cycle's time runs from then while the station goes on.
  std::optional<TimePoint> next_cycle_from_;
  int target_count_ = 0;
  int placed_this_run_ = 0;
  int part_id_ = 0;
  int place_slot_ = 0;
  // Conveyor cycle.
  std::optional<conveyor::PickPlan> plan_;
  Pose conv_grasp_ = Pose::Identity(), conv_place_ = Pose::Identity();
  int conv_slot_ = 0;
  TimePoint conv_idle_since_{};  // the last plan, or the start: nothing to pick since
  int conv_waits_logged_ = 0;    // seconds of it logged (debug)

  // DIO edges, and the heartbeat output on the wall clock.
  TimePoint started_real_ = wall_.now();
  struct Debounced {
    bool stable = false, raw = false;
    TimePoint since{};
  };
  std::map<std::string, Debounced> inputs_;

  RobotStatus robot_status_;
  GripperStatus gripper_status_;
  BeltStatus belt_status_;  // conveyor stations, as of the last tick
  double belt_travel_seen_ = 0;  // the encoder, and when it last changed while the belt ran
  TimePoint belt_moved_at_{};
  bool camera_ok_ = false;
};

}  // namespace picker
