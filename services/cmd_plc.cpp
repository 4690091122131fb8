// picker plc demo | status: the PLC side, over Modbus TCP with libmodbus, exactly as a PLC
// program would drive the station through its register map.
#include <modbus/modbus.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include "io/modbus/modbus_handle.hpp"
#include "io/modbus/register_map.hpp"
#include "io/modbus/word_codec.hpp"
#include "services/cli.hpp"
#include "supervisor/faults.hpp"
#include "supervisor/packml.hpp"

namespace picker::cli {
namespace {
using SteadyClock = std::chrono::steady_clock;

class Client {
 public:
  bool connect(const std::string& host, int port, int unit, double wait_s) {
    const auto deadline = SteadyClock::now() + std::chrono::duration<double>(wait_s);
    while (true) {
      auto c = plc::connectTcp(host, port, unit, std::chrono::seconds(2));
      if (c) {
        ctx_ = std::move(c.value());
        return true;
      }
      error_ = c.error().message;
      if (SteadyClock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  bool readStatus(std::vector<uint16_t>& ir, uint32_t& di) {
    ir.assign(plc::ir::kCount, 0);
    if (modbus_read_input_registers(ctx_.get(), 0, plc::ir::kCount, ir.data()) != plc::ir::kCount) return fail();
    uint8_t bits[plc::di::kCount];
    if (modbus_read_input_bits(ctx_.get(), 0, plc::di::kCount, bits) != plc::di::kCount) return fail();
    di = 0;
    for (int i = 0; i < plc::di::kCount; ++i) di |= (bits[i] ? 1u : 0u) << i;
    return true;
  }
  bool writeRegisters(int addr, const std::vector<uint16_t>& v) {
    if (modbus_write_registers(ctx_.get(), addr, static_cast<int>(v.size()), v.data()) != static_cast<int>(v.size()))
      return fail();
    return true;
  }
  bool writeRegister(int addr, uint16_t v) { return modbus_write_register(ctx_.get(), addr, v) == 1 || fail(); }
  const std::string& error() const { return error_; }

 private:
  bool fail() {
    error_ = modbus_strerror(errno);
    return false;
  }
  plc::ModbusConnection ctx_;
  std::string error_;
};

const char* stateName(uint16_t s) {
  return packml::validState(s) ? packml::name(static_cast<packml::State>(s)) : "?";
}

const char* reasonText(uint16_t r) {
  for (const auto& i : allStopReasons())
    if (static_cast<uint16_t>(i.code) == r) return i.text;
  return "?";
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double rank = p / 100.0 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(rank));
  const auto hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (rank - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

double mean(const std::vector<double>& v) {
  return v.empty() ? 0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

// The PLC's side of a session as the demo drives it: the status last read, the command sequence
// and the heartbeat it keeps writing while it waits.
class DemoSession {
 public:
  DemoSession(Client& c, WordOrder wo) : c_(c), wo_(wo) {}

  const std::vector<uint16_t>& ir() const { return ir_; }
  uint16_t state() const { return ir_[plc::ir::kStateCurrent]; }
  bool inState(packml::State s) const { return state() == static_cast<uint16_t>(s); }
  uint32_t u32(int address) const { return plc::decodeU32(&ir_[static_cast<size_t>(address)], wo_); }
  float f32(int address) const { return plc::decodeF32(&ir_[static_cast<size_t>(address)], wo_); }

  bool read() { return c_.readStatus(ir_, di_); }
  const std::string& error() const { return c_.error(); }
  bool begin() {
    if (!read()) return false;
    seq_ = static_cast<uint16_t>(ir_[plc::ir::kCmdAck] + 1);  // past what the station last acknowledged
    return true;
  }
  // The PLC heartbeat, every 200 ms while the session waits.
  void beat() {
    if (SteadyClock::now() < heartbeat_at_) return;
    c_.writeRegister(plc::hr::kPlcHeartbeat, ++heartbeat_);
    heartbeat_at_ = SteadyClock::now() + std::chrono::milliseconds(200);
  }
  // A command as a PLC sends it: CntrlCmd, a new CmdSeq and UnitMode in one write; then CmdAck.
  bool command(packml::Command cmd) {
    ++seq_;
    if (!c_.writeRegisters(plc::hr::kCntrlCmd, {static_cast<uint16_t>(cmd), seq_, 1})) return false;
    const auto deadline = SteadyClock::now() + std::chrono::seconds(5);
    while (SteadyClock::now() < deadline) {
      beat();
      if (!read()) return false;
      if (ir_[plc::ir::kCmdAck] == seq_) {
        if (ir_[plc::ir::kCmdResult] != 0) {
          std::fprintf(stderr, "picker plc demo: %s refused in state %s (CmdResult %u)\n", packml::name(cmd),
                       stateName(state()), ir_[plc::ir::kCmdResult]);
          return false;
        }
        std::printf("%-9s accepted (state %s)\n", packml::name(cmd), stateName(state()));
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::fprintf(stderr, "picker plc demo: %s not acknowledged within 5 s\n", packml::name(cmd));
    return false;
  }
  bool waitState(std::initializer_list<packml::State> states, double seconds) {
    const auto deadline = SteadyClock::now() + std::chrono::duration<double>(seconds);
    while (SteadyClock::now() < deadline) {
      beat();
      if (!read()) return false;
      for (auto s : states)
        if (inState(s)) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }

 private:
  Client& c_;
  WordOrder wo_;
  std::vector<uint16_t> ir_;
  uint32_t di_ = 0;
  uint16_t seq_ = 0;
  uint16_t heartbeat_ = 0;
  SteadyClock::time_point heartbeat_at_ = SteadyClock::now();
};

// What a run showed, as the PLC read it.
struct RunFigures {
  std::vector<double> cycle_s, robot_s, gripper_s, perception_ms;
  uint32_t placed = 0, failed = 0;
  uint16_t final_state = 0, reason = 0;
  SteadyClock::time_point started = SteadyClock::now();  // Start acknowledged
};

// From whatever state the station is in to Idle: Clear after an abort, Reset when not Idle.
bool toIdle(DemoSession& s) {
  if (s.inState(packml::State::kAborted) && !s.command(packml::Command::kClear)) return false;
  if (!s.waitState({packml::State::kStopped, packml::State::kComplete, packml::State::kIdle}, 30)) {
    std::fprintf(stderr, "picker plc demo: waiting for Stopped: %s\n", s.error().c_str());
    return false;
  }
  if (s.inState(packml::State::kIdle)) return true;
  if (!s.command(packml::Command::kReset)) return false;
  if (!s.waitState({packml::State::kIdle, packml::State::kAborted}, 60) || !s.inState(packml::State::kIdle)) {
    std::fprintf(stderr, "picker plc demo: Reset did not reach Idle (state %s, reason %s)\n", stateName(s.state()),
                 reasonText(s.ir()[plc::ir::kStopReason]));
    return false;
  }
  return true;
}

// Polls the running station until it suspends, completes, stops or aborts (or the timeout), with
// a line per cycle.
Expected<RunFigures> watchRun(DemoSession& s, double timeout_s) {
  RunFigures f;
  uint32_t last_cycles = s.u32(plc::ir::kCycles);
  const uint32_t placed0 = s.u32(plc::ir::kPartsPlaced);
  const uint32_t failed0 = s.u32(plc::ir::kPartsFailed);
  const bool tty = isatty(STDOUT_FILENO);
  const auto& ir = s.ir();
  while (true) {
    s.beat();
    if (!s.read()) return Error{"polling status"};
    f.placed = s.u32(plc::ir::kPartsPlaced) - placed0;
    f.failed = s.u32(plc::ir::kPartsFailed) - failed0;
    if (const uint32_t cycles = s.u32(plc::ir::kCycles); cycles != last_cycles) {
      last_cycles = cycles;
      f.cycle_s.push_back(ir[plc::ir::kCycleTimeMs] / 1000.0);
      f.robot_s.push_back(ir[plc::ir::kCycleRobotMs] / 1000.0);
      f.gripper_s.push_back(ir[plc::ir::kCycleGripperMs] / 1000.0);
      f.perception_ms.push_back(ir[plc::ir::kPerceptionTimeMs]);
      std::printf("%scycle %u: %.2f s, perception %u ms, placed %u, failed %u, seen %u, last grasp (%.1f, %.1f, %.1f) mm%s",
                  tty ? "\r\033[K" : "", cycles, ir[plc::ir::kCycleTimeMs] / 1000.0, ir[plc::ir::kPerceptionTimeMs],
                  f.placed, f.failed, ir[plc::ir::kPartsSeen], s.f32(plc::ir::kLastGraspPose),
                  s.f32(plc::ir::kLastGraspPose + 2), s.f32(plc::ir::kLastGraspPose + 4), tty ? "" : "\n");
      std::fflush(stdout);
    }
    using packml::State;
    if (s.inState(State::kSuspended) || s.inState(State::kComplete) || s.inState(State::kAborted) ||
        s.inState(State::kStopped))
      break;
    if (std::chrono::duration<double>(SteadyClock::now() - f.started).count() > timeout_s) {
      std::fprintf(stderr, "\npicker plc demo: still running after %.0f s: stopping\n", timeout_s);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  if (tty) std::printf("\n");
  f.final_state = s.state();
  f.reason = ir[plc::ir::kStopReason];
  return f;
}

void printSummary(const RunFigures& f, const DemoSession& s) {
  const uint32_t attempts = f.placed + f.failed;
  std::printf("\n== summary ==\n");
  std::printf("parts placed        %u\n", f.placed);
  std::printf("grasp attempts      %u (%u failed)\n", attempts, f.failed);
  std::printf("success rate        %.1f %%\n", attempts ? 100.0 * f.placed / attempts : 0.0);
  std::printf("cycle time          mean %.2f s, p95 %.2f s (station clock, %zu cycles)\n", mean(f.cycle_s),
              percentile(f.cycle_s, 95), f.cycle_s.size());
  if (!f.cycle_s.empty()) {
    const double busy = mean(f.robot_s) + mean(f.gripper_s);
    std::printf("robot busy          %.2f s of the mean cycle (%.0f %%): moving %.2f s, gripper %.2f s\n", busy,
                mean(f.cycle_s) > 0 ? 100.0 * busy / mean(f.cycle_s) : 0.0, mean(f.robot_s), mean(f.gripper_s));
  }
  std::printf("perception per scan mean %.0f ms, p95 %.0f ms (wall clock)\n", mean(f.perception_ms),
              percentile(f.perception_ms, 95));
  std::printf("wall time           %.1f s\n", std::chrono::duration<double>(SteadyClock::now() - f.started).count());
  // A conveyor station's figures (its registers are 0 on a bin station).
  const auto& ir = s.ir();
  uint32_t by_class = 0;
  for (int i = 0; i < plc::ir::kClassPlacedWords; ++i) by_class += ir[plc::ir::kClassPlaced + i];
  if (by_class > 0 || s.u32(plc::ir::kBitsMissed) > 0) {
    std::printf("bits missed         %u (left the reach unpicked)\n", s.u32(plc::ir::kBitsMissed));
    std::printf("bits rejected       %u\n", s.u32(plc::ir::kBitsRejected));
    std::printf("placed per class   ");
    for (int i = 0; i < plc::ir::kClassPlacedWords; ++i)
      if (ir[plc::ir::kClassPlaced + i]) std::printf(" %d:%u", i, ir[plc::ir::kClassPlaced + i]);
    std::printf(" (class id: count)\n");
  }
}

// The demo: Reset, Start, poll until the bin is empty (or --count parts), Stop; a live line and a summary.
int demo(const ArgParser& a) {
  const std::string host = a.get("--host", "127.0.0.1");
  const int port = std::stoi(a.get("--port", "1502"));
  const double timeout_s = std::stod(a.get("--timeout", "600"));
  const auto order = parseName<WordOrder>(a.get("--word-order", "abcd"));
  if (!order) {
    std::fprintf(stderr, "picker plc demo: --word-order must be %s\n", allowedNames<WordOrder>().c_str());
    return 2;
  }
  // Recipe: part --part (an index into the station's parts), --count parts (0: until the bin is
  // empty), slot 0.
  const int part = std::stoi(a.get("--part", "0"));
  const int count = std::stoi(a.get("--count", "0"));
  if (part < 0 || part > 65535 || count < 0 || count > 65535) {
    std::fprintf(stderr, "picker plc demo: --%s must be 0..65535\n", part < 0 || part > 65535 ? "part" : "count");
    return 2;
  }
  Client c;
  if (!c.connect(host, port, std::stoi(a.get("--unit", "1")), std::stod(a.get("--connect-wait", "30")))) {
    std::fprintf(stderr, "picker plc demo: the station: %s\n", c.error().c_str());
    return 1;
  }
  const auto fail = [&](const char* what) {
    std::fprintf(stderr, "picker plc demo: %s: %s\n", what, c.error().c_str());
    return 1;
  };
  DemoSession s(c, *order);
  if (!s.begin()) return fail("reading status");
  std::printf("station at %s:%d: state %s\n", host.c_str(), port, stateName(s.state()));
  if (!toIdle(s)) return 1;
  if (!c.writeRegisters(plc::hr::kPartId, {static_cast<uint16_t>(part), static_cast<uint16_t>(count), 0}))
    return fail("writing the recipe");
  if (!s.command(packml::Command::kStart)) return 1;
  const auto run = watchRun(s, timeout_s);
  if (!run) return fail(run.error().message.c_str());
  const RunFigures& f = run.value();
  std::printf("state %s, reason: %s\n", stateName(f.final_state), reasonText(f.reason));
  if (!s.inState(packml::State::kAborted) && !s.inState(packml::State::kStopped) &&
      (!s.command(packml::Command::kStop) || !s.waitState({packml::State::kStopped}, 60)))
    return fail("stopping");
  printSummary(f, s);
  if (f.final_state == static_cast<uint16_t>(packml::State::kAborted)) return 1;
  return f.reason == static_cast<uint16_t>(StopReason::kBinEmpty) ||
                 f.reason == static_cast<uint16_t>(StopReason::kBeltEmpty) ||
                 f.reason == static_cast<uint16_t>(StopReason::kTargetReached)
             ? 0
             : 1;
}

int status(const ArgParser& a) {
  Client c;
  const std::string host = a.get("--host", "127.0.0.1");
  const int port = std::stoi(a.get("--port", "1502"));
  const auto order = parseName<WordOrder>(a.get("--word-order", "abcd"));
  if (!order) {
    std::fprintf(stderr, "picker plc status: --word-order must be %s\n", allowedNames<WordOrder>().c_str());
    return 2;
  }
  const WordOrder wo = *order;
  if (!c.connect(host, port, std::stoi(a.get("--unit", "1")), 0)) {
    std::fprintf(stderr, "picker plc status: %s\n", c.error().c_str());
    return 1;
  }
  std::vector<uint16_t> ir;
  uint32_t di = 0;
  if (!c.readStatus(ir, di)) {
    std::fprintf(stderr, "picker plc status: %s\n", c.error().c_str());
    return 1;
  }
  for (const auto& e : plc::registerMap()) {
    if (e.table == plc::Table::kInputRegister) {
      if (e.kind == plc::Kind::kU32) {
        std::printf("IR %2d %-17s %u\n", e.address, e.name, plc::decodeU32(&ir[static_cast<size_t>(e.address)], wo));
      } else if (e.kind == plc::Kind::kF32x6) {
        std::printf("IR %2d %-17s", e.address, e.name);
        for (int i = 0; i < 6; ++i) std::printf(" %.2f", plc::decodeF32(&ir[static_cast<size_t>(e.address + 2 * i)], wo));
        std::printf("\n");
      } else {
        std::printf("IR %2d %-17s %u", e.address, e.name, ir[static_cast<size_t>(e.address)]);
        if (e.address == plc::ir::kStateCurrent) std::printf(" (%s)", stateName(ir[0]));
        if (e.address == plc::ir::kStopReason) std::printf(" (%s)", reasonText(ir[plc::ir::kStopReason]));
        std::printf("\n");
      }
    } else if (e.table == plc::Table::kDiscreteInput) {
      std::printf("DI %2d %-17s %u\n", e.address, e.name, (di >> e.address) & 1);
    }
  }
  return 0;
}
}  // namespace

const char* const kPlcUsage =
    "usage: picker plc demo [--host H] [--port P] [--unit U] [--timeout S] [--part INDEX] [--count N]\n"
    "                       [--word-order abcd|cdab] [--connect-wait S]\n"
    "       picker plc status [--host H] [--port P] [--unit U] [--word-order abcd|cdab]\n";

int plc(const Args& args) {
  ArgParser a(args, {});
  if (!a.error().empty()) {
    std::fprintf(stderr, "picker plc: %s\n", a.error().c_str());
    return 2;
  }
  const std::string what = a.positional().empty() ? "" : a.positional()[0];
  try {
    if (what == "demo") return demo(a);
    if (what == "status") return status(a);
  } catch (const std::exception& e) {  // std::stoi on a bad number
    std::fprintf(stderr, "picker plc: bad argument: %s\n", e.what());
    return 2;
  }
  std::fputs(kPlcUsage, stderr);
  return 2;
}

}  // namespace picker::cli
