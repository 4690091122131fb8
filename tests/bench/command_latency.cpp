// Command-to-state latency over Modbus: the time from a command write (CntrlCmd + CmdSeq) until
// the status registers show it acknowledged with the new state. pickerd runs as in production.
// Prints p50, p99 and max; the goal is p99 <= 20 ms.
#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <thread>

#include "bench_util.hpp"
#include "io/modbus/modbus_handle.hpp"

int main(int argc, char** argv) {
  const std::string build = argc > 1 ? argv[1] : PICKER_BUILD_DIR;
  const int rounds = argc > 2 ? std::atoi(argv[2]) : 200;
  const int port = 15000 + ::getpid() % 1000;
  picker::bench::Pickerd station(build, port);
  picker::plc::ModbusConnection connection;
  for (int i = 0; i < 100 && !connection; ++i) {
    if (auto a = picker::plc::connectTcp("127.0.0.1", port, 1, std::chrono::milliseconds(500)))
      connection = std::move(a.value());
    else
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  modbus_t* const c = connection.get();
  if (!c) {
    std::fprintf(stderr, "command_latency: pickerd did not come up on port %d\n", port);
    return 1;
  }
  uint16_t ir[8];
  modbus_read_input_registers(c, 0, 8, ir);
  uint16_t seq = ir[2];
  std::vector<double> ms;
  int rejected = 0;
  for (int i = 0; i < 2 * rounds; ++i) {
    const uint16_t cmd = i % 2 == 0 ? 1 : 3;  // Reset (Stopped -> Idle), then Stop (Idle -> Stopped)
    const uint16_t want = i % 2 == 0 ? 15 : 7;  // Resetting, Stopping: the state entered on acceptance
    ++seq;
    const uint16_t w[3] = {cmd, seq, 1};
    const auto t0 = std::chrono::steady_clock::now();
    if (modbus_write_registers(c, 0, 3, w) != 3) {
      std::fprintf(stderr, "write: %s\n", modbus_strerror(errno));
      return 1;
    }
    while (true) {
      if (modbus_read_input_registers(c, 0, 4, ir) != 4) return 1;
      if (ir[2] == seq) break;
    }
    const double dt = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (ir[3] != 0 || (ir[0] != want && ir[0] != (cmd == 1 ? 4 : 2))) ++rejected;
    ms.push_back(dt);
    // Let the acting state finish before the next command.
    for (int k = 0; k < 2000; ++k) {
      modbus_read_input_registers(c, 0, 1, ir);
      if (ir[0] == (cmd == 1 ? 4 : 2)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  connection.reset();
  std::printf("command-to-state latency over Modbus, %zu commands (Reset/Stop), tick 5 ms:\n", ms.size());
  std::printf("  p50 %.2f ms, p99 %.2f ms, max %.2f ms, rejected %d\n", picker::bench::percentile(ms, 50),
              picker::bench::percentile(ms, 99), *std::max_element(ms.begin(), ms.end()), rejected);
  return rejected == 0 ? 0 : 1;
}
