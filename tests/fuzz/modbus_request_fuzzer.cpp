// libFuzzer harness over the request path of the PLC server: framing, request checks, and
// libmodbus building the reply into a socket, exactly as the server does. Property checked:
// whatever the bytes, no write that passed the checks leaves a holding register outside the
// register map's allowed range.
#include <modbus/modbus.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cassert>
#include <cstdint>
#include <vector>

#include "io/modbus/frame_validator.hpp"
#include "io/modbus/modbus_handle.hpp"
#include "io/modbus/register_map.hpp"

namespace {
struct Server {
  picker::plc::ModbusContext context{modbus_new_tcp("127.0.0.1", 1502)};
  picker::plc::ModbusMapping mapping{modbus_mapping_new(picker::plc::coil::kCount, picker::plc::di::kCount,
                                                        picker::plc::hr::kCount, picker::plc::ir::kCount)};
  modbus_t* ctx = context.get();
  modbus_mapping_t* map = mapping.get();
  int fds[2] = {-1, -1};
  picker::plc::ValidatorConfig config{1, {3, 2}};
  Server() {
    socketpair(AF_UNIX, SOCK_STREAM, 0, fds);
    modbus_set_socket(ctx, fds[0]);
    map->tab_registers[picker::plc::hr::kUnitMode] = 1;
  }
  void drain() {
    uint8_t buf[4096];
    while (recv(fds[1], buf, sizeof buf, MSG_DONTWAIT) > 0) {
    }
  }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static Server s;
  using namespace picker::plc;
  std::vector<uint8_t> buffer(data, data + size);
  size_t at = 0;
  // The first byte picks the writer rule, as a listed or unlisted client.
  const bool may_write = size == 0 || (data[0] & 1);
  while (at < buffer.size()) {
    const FrameCheck fc = checkFrame(buffer.data() + at, buffer.size() - at);
    if (fc.status != FrameStatus::kComplete) break;  // broken: the server drops the connection
    const uint8_t* frame = buffer.data() + at;
    const RequestCheck rc = checkRequest(frame, fc.length, s.config, may_write);
    if (rc.verdict == Verdict::kException) {
      modbus_reply_exception(s.ctx, frame, rc.exception);
    } else if (rc.verdict == Verdict::kReply) {
      modbus_reply(s.ctx, frame, static_cast<int>(fc.length), s.map);
      // The server copies this range out of the mapping: it must lie inside its table.
      assert(!rc.writes || (rc.write_address >= 0 && rc.write_count >= 1 &&
                            rc.write_address + rc.write_count <= (rc.writes_coils ? coil::kCount : hr::kCount)));
    }
    s.drain();
    for (int a = 0; a < hr::kCount; ++a) assert(holdingValueAllowed(a, s.map->tab_registers[a], s.config.limits));
    at += fc.length;
  }
  return 0;
}
