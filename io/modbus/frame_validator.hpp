#pragma once
// Modbus TCP request checks made before libmodbus builds a reply. Pure functions over bytes, so
// the fuzzer and the tests reach them without sockets.
#include <cstddef>
#include <cstdint>
#include <string>

#include "io/modbus/register_map.hpp"

namespace picker::plc {

constexpr size_t kMbapSize = 7;  // transaction id, protocol id, length, unit id
constexpr size_t kMaxFrame = 260;

enum class FrameStatus { kIncomplete, kComplete, kBroken };
struct FrameCheck {
  FrameStatus status = FrameStatus::kIncomplete;
  size_t length = 0;  // whole frame, when complete
  std::string why;    // when broken
};
// Looks at the start of a receive buffer: is a whole frame there, and is its header sane?
FrameCheck checkFrame(const uint8_t* buf, size_t len);

enum class Verdict { kReply, kException, kIgnore };
struct RequestCheck {
  Verdict verdict = Verdict::kReply;
  uint8_t exception = 0;  // MODBUS_EXCEPTION_ILLEGAL_FUNCTION, _DATA_ADDRESS or _DATA_VALUE
  bool writes = false;    // the function writes (refused or not)
  // A write to reply to: the range it writes, coils or holding registers.
  bool writes_coils = false;
  int write_address = 0, write_count = 0;
};

struct ValidatorConfig {
  int unit_id = 1;
  WriteLimits limits;
};

// `frame` is one complete frame (checkFrame said so). may_write: the client passes the
// single-writer rule.
RequestCheck checkRequest(const uint8_t* frame, size_t len, const ValidatorConfig& config, bool may_write);

}  // namespace picker::plc
