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

// The demo: Reset, Start, poll until the bin is empty (or --count parts), Stop; a live line and a summary.
int demo(const ArgParser& a) {
  const std::string host = a.get("--host", "127.0.0.1");
  const int port = std::stoi(a.get("--port", "1502"));
  const double timeout_s = std::stod(a.get("--timeout", "600"));
  const WordOrder wo = a.get("--word-order", "abcd") == "cdab" ? WordOrder::kCdab : WordOrder::kAbcd;
  Client c;
  if (!c.connect(host, port, std::stoi(a.get("--unit", "1")), std::stod(a.get("--connect-wait", "30")))) {
    std::fprintf(stderr, "picker plc demo: the station: %s\n", c.error().c_str());
    return 1;
  }
  std::vector<uint16_t> ir;
  uint32_t di = 0;
  uint16_t seq = 0;
  const auto fail = [&](const char* what) {
    std::fprintf(stderr, "picker plc demo: %s: %s\n", what, c.error().c_str());
    return 1;
  };
  if (!c.readStatus(ir, di)) return fail("reading status");
  seq = static_cast<uint16_t>(ir[plc::ir::kCmdAck] + 1);
  auto heartbeat_at = SteadyClock::now();
  uint16_t heartbeat = 0;
  const auto beat = [&]() {
    if (SteadyClock::now() >= heartbeat_at) {
      c.writeRegister(plc::hr::kPlcHeartbeat, ++heartbeat);
      heartbeat_at = SteadyClock::now() + std::chrono::milliseconds(200);
    }
  };
  // A command as a PLC sends it: CntrlCmd, a new CmdSeq and UnitMode in one write; then CmdAck.
  const auto command = [&](packml::Command cmd) -> bool {
    ++seq;
    if (!c.writeRegisters(plc::hr::kCntrlCmd, {static_cast<uint16_t>(cmd), seq, 1})) return false;
    const auto deadline = SteadyClock::now() + std::chrono::seconds(5);
    while (SteadyClock::now() < deadline) {
      beat();
      if (!c.readStatus(ir, di)) return false;
      if (ir[plc::ir::kCmdAck] == seq) {
        if (ir[plc::ir::kCmdResult] != 0) {
          std::fprintf(stderr, "picker plc demo: %s refused in state %s (CmdResult %u)\n", packml::name(cmd),
                       stateName(ir[plc::ir::kStateCurrent]), ir[plc::ir::kCmdResult]);
          return false;
        }
        std::printf("%-9s accepted (state %s)\n", packml::name(cmd), stateName(ir[plc::ir::kStateCurrent]));
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::fprintf(stderr, "picker plc demo: %s not acknowledged within 5 s\n", packml::name(cmd));
    return false;
  };
  const auto waitState = [&](std::initializer_list<packml::State> states, double seconds) -> bool {
    const auto deadline = SteadyClock::now() + std::chrono::duration<double>(seconds);
    while (SteadyClock::now() < deadline) {
      beat();
      if (!c.readStatus(ir, di)) return false;
      for (auto s : states)
        if (ir[plc::ir::kStateCurrent] == static_cast<uint16_t>(s)) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  };

  std::printf("station at %s:%d: state %s\n", host.c_str(), port, stateName(ir[plc::ir::kStateCurrent]));
  if (ir[plc::ir::kStateCurrent] == static_cast<uint16_t>(packml::State::kAborted) && !command(packml::Command::kClear))
    return 1;
  if (!waitState({packml::State::kStopped, packml::State::kComplete, packml::State::kIdle}, 30))
    return fail("waiting for Stopped");
  if (ir[plc::ir::kStateCurrent] != static_cast<uint16_t>(packml::State::kIdle)) {
    if (!command(packml::Command::kReset)) return 1;
    if (!waitState({packml::State::kIdle, packml::State::kAborted}, 60) ||
        ir[plc::ir::kStateCurrent] != static_cast<uint16_t>(packml::State::kIdle)) {
      std::fprintf(stderr, "picker plc demo: Reset did not reach Idle (state %s, reason %s)\n",
                   stateName(ir[plc::ir::kStateCurrent]), reasonText(ir[plc::ir::kStopReason]));
      return 1;
    }
  }
  // Recipe: part --part (an index into the station's parts), --count parts (0: until the bin is
  // empty), slot 0.
  const int part = std::stoi(a.get("--part", "0"));
  if (part < 0 || part > 65535) {
    std::fprintf(stderr, "picker plc demo: --part must be 0..65535\n");
    return 2;
  }
  const int count = std::stoi(a.get("--count", "0"));
  if (count < 0 || count > 65535) {
    std::fprintf(stderr, "picker plc demo: --count must be 0..65535\n");
    return 2;
  }
  if (!c.writeRegisters(plc::hr::kPartId, {static_cast<uint16_t>(part), static_cast<uint16_t>(count), 0}))
    return fail("writing the recipe");
  if (!command(packml::Command::kStart)) return 1;

  std::vector<double> cycle_s, robot_s, gripper_s, perception_ms;
  uint32_t last_cycles = plc::decodeU32(&ir[plc::ir::kCycles], wo);
  const uint32_t placed0 = plc::decodeU32(&ir[plc::ir::kPartsPlaced], wo);
  const uint32_t failed0 = plc::decodeU32(&ir[plc::ir::kPartsFailed], wo);
  const bool tty = isatty(STDOUT_FILENO);
  const auto t0 = SteadyClock::now();
  uint16_t state = 0;
  while (true) {
    beat();
    if (!c.readStatus(ir, di)) return fail("polling status");
    state = ir[plc::ir::kStateCurrent];
    const uint32_t cycles = plc::decodeU32(&ir[plc::ir::kCycles], wo);
    const uint32_t placed = plc::decodeU32(&ir[plc::ir::kPartsPlaced], wo) - placed0;
    const uint32_t failed = plc::decodeU32(&ir[plc::ir::kPartsFailed], wo) - failed0;
    if (cycles != last_cycles) {
      last_cycles = cycles;
      cycle_s.push_back(ir[plc::ir::kCycleTimeMs] / 1000.0);
      robot_s.push_back(ir[plc::ir::kCycleRobotMs] / 1000.0);
      gripper_s.push_back(ir[plc::ir::kCycleGripperMs] / 1000.0);
      perception_ms.push_back(ir[plc::ir::kPerceptionTimeMs]);
      const float x = plc::decodeF32(&ir[plc::ir::kLastGraspPose], wo);
      const float y = plc::decodeF32(&ir[plc::ir::kLastGraspPose + 2], wo);
      const float z = plc::decodeF32(&ir[plc::ir::kLastGraspPose + 4], wo);
      std::printf("%scycle %u: %.2f s, perception %u ms, placed %u, failed %u, seen %u, last grasp (%.1f, %.1f, %.1f) mm%s",
                  tty ? "\r\033[K" : "", cycles, ir[plc::ir::kCycleTimeMs] / 1000.0, ir[plc::ir::kPerceptionTimeMs],
                  placed, failed, ir[plc::ir::kPartsSeen], x, y, z, tty ? "" : "\n");
      std::fflush(stdout);
    }
    if (state == static_cast<uint16_t>(packml::State::kSuspended) ||
        state == static_cast<uint16_t>(packml::State::kComplete) ||
        state == static_cast<uint16_t>(packml::State::kAborted) ||
        state == static_cast<uint16_t>(packml::State::kStopped))
      break;
    if (std::chrono::duration<double>(SteadyClock::now() - t0).count() > timeout_s) {
      std::fprintf(stderr, "\npicker plc demo: still running after %.0f s: stopping\n", timeout_s);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  if (tty) std::printf("\n");
  const uint16_t final_state = state;
  const uint16_t reason = ir[plc::ir::kStopReason];
  const uint32_t placed = plc::decodeU32(&ir[plc::ir::kPartsPlaced], wo) - placed0;
  const uint32_t failed = plc::decodeU32(&ir[plc::ir::kPartsFailed], wo) - failed0;
  std::printf("state %s, reason: %s\n", stateName(final_state), reasonText(reason));
  if (final_state != static_cast<uint16_t>(packml::State::kAborted) &&
      final_state != static_cast<uint16_t>(packml::State::kStopped)) {
    if (!command(packml::Command::kStop) || !waitState({packml::State::kStopped}, 60)) return fail("stopping");
  }
  const uint32_t attempts = placed + failed;
  std::printf("\n== summary ==\n");
  std::printf("parts placed        %u\n", placed);
  std::printf("grasp attempts      %u (%u failed)\n", attempts, failed);
  std::printf("success rate        %.1f %%\n", attempts ? 100.0 * placed / attempts : 0.0);
  std::printf("cycle time          mean %.2f s, p95 %.2f s (station clock, %zu cycles)\n", mean(cycle_s),
              percentile(cycle_s, 95), cycle_s.size());
  if (!cycle_s.empty()) {
    const double busy = mean(robot_s) + mean(gripper_s);
    std::printf("robot busy          %.2f s of the mean cycle (%.0f %%): moving %.2f s, gripper %.2f s\n", busy,
                mean(cycle_s) > 0 ? 100.0 * busy / mean(cycle_s) : 0.0, mean(robot_s), mean(gripper_s));
  }
  std::printf("perception per scan mean %.0f ms, p95 %.0f ms (wall clock)\n", mean(perception_ms),
              percentile(perception_ms, 95));
  std::printf("wall time           %.1f s\n", std::chrono::duration<double>(SteadyClock::now() - t0).count());
  // A conveyor station's figures (its registers are 0 on a bin station).
  uint32_t by_class = 0;
  for (int i = 0; i < plc::ir::kClassPlacedWords; ++i) by_class += ir[plc::ir::kClassPlaced + i];
  if (by_class > 0 || plc::decodeU32(&ir[plc::ir::kBitsMissed], wo) > 0) {
    std::printf("bits missed         %u (left the reach unpicked)\n", plc::decodeU32(&ir[plc::ir::kBitsMissed], wo));
    std::printf("bits rejected       %u\n", plc::decodeU32(&ir[plc::ir::kBitsRejected], wo));
    std::printf("placed per class   ");
    for (int i = 0; i < plc::ir::kClassPlacedWords; ++i)
      if (ir[plc::ir::kClassPlaced + i]) std::printf(" %d:%u", i, ir[plc::ir::kClassPlaced + i]);
    std::printf(" (class id: count)\n");
  }
  if (final_state == static_cast<uint16_t>(packml::State::kAborted)) return 1;
  return reason == static_cast<uint16_t>(StopReason::kBinEmpty) ||
                 reason == static_cast<uint16_t>(StopReason::kBeltEmpty) ||
                 reason == static_cast<uint16_t>(StopReason::kTargetReached)
             ? 0
             : 1;
}

int status(const ArgParser& a) {
  Client c;
  const std::string host = a.get("--host", "127.0.0.1");
  const int port = std::stoi(a.get("--port", "1502"));
  const WordOrder wo = a.get("--word-order", "abcd") == "cdab" ? WordOrder::kCdab : WordOrder::kAbcd;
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
