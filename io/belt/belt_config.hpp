#pragma once
// The conveyor belt's options: which drive and encoder, and for a Modbus TCP one, where its
// registers are.
#include <string>

#include "core/config.hpp"

namespace picker {

// A belt drive and encoder behind one Modbus TCP device (a VFD with an encoder input, or a remote
// I/O coupler with a counter module): a coil runs it, a holding register sets its speed, two input
// registers hold the encoder's 32-bit count, and a discrete input may report the drive's fault.
struct ModbusBeltConfig {
  std::string address = "127.0.0.1";
  int port = 502;
  int unit_id = 1;
  double poll_ms = 10;
  double response_timeout_ms = 200;
  int run_coil = 0;
  int speed_register = 0;          // holding register: the set speed
  double speed_units_per_mm_s = 10;  // its units per mm/s (10: 0.1 mm/s)
  int encoder_register = 0;        // input registers: the count, two words
  WordOrder encoder_word_order = WordOrder::kAbcd;
  double counts_per_mm = 10;       // encoder counts per millimetre of belt
  int fault_input = -1;            // discrete input, on while the drive is in fault; -1: none
};

struct BeltConfig {
  enum class Backend { kSim, kModbusTcp };
  friend constexpr std::array<EnumName<Backend>, 2> enumNames(Backend) {
    return {{{Backend::kSim, "sim"}, {Backend::kModbusTcp, "modbus-tcp"}}};
  }
  Backend backend = Backend::kSim;
  double speed_mm_s = 100;         // the set speed while the station runs
  double stall_timeout_ms = 1000;  // running, the encoder unchanged this long: stalled, or the encoder lost
  ModbusBeltConfig modbus;
  FaultInjection fault;            // sim only
};

}  // namespace picker
