#include "io/modbus/frame_validator.hpp"

#include <modbus/modbus.h>

namespace picker::plc {
namespace {
uint16_t be16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }

RequestCheck exception(uint8_t code, bool writes = false) {
  RequestCheck r;
  r.verdict = Verdict::kException;
  r.exception = code;
  r.writes = writes;
  return r;
}

bool rangeOk(int address, int quantity, int table_size) {
  return address >= 0 && quantity >= 0 && address + quantity <= table_size;
}

// A write of 1 to a coil that the map does not define is an address error.
bool coilWritable(int address) { return find(Table::kCoil, address) != nullptr; }

constexpr uint8_t kIllegalFunction = MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
constexpr uint8_t kIllegalAddress = MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
constexpr uint8_t kIllegalValue = MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;

RequestCheck writing(bool coils, int address, int count) {
  RequestCheck r;
  r.writes = true;
  r.writes_coils = coils;
  r.write_address = address;
  r.write_count = count;
  return r;
}
}  // namespace

FrameCheck checkFrame(const uint8_t* buf, size_t len) {
  FrameCheck c;
  if (len < 6) return c;
  const uint16_t protocol = be16(buf + 2);
  const uint16_t length = be16(buf + 4);
  if (protocol != 0) {
    c.status = FrameStatus::kBroken;
    c.why = "protocol id " + std::to_string(protocol) + " (must be 0)";
    return c;
  }
  if (length < 2 || length > 254) {
    c.status = FrameStatus::kBroken;
    c.why = "MBAP length " + std::to_string(length) + " outside 2..254";
    return c;
  }
  if (len < 6u + length) return c;
  c.status = FrameStatus::kComplete;
  c.length = 6u + length;
  return c;
}

RequestCheck checkRequest(const uint8_t* f, size_t len, const ValidatorConfig& config, bool may_write) {
  RequestCheck ok;
  if (len < 8) return exception(kIllegalValue);
  // 0xFF is the Modbus TCP "non-significant" unit: a client addressing this server directly
  // (Modbus Messaging on TCP/IP Implementation Guide, 4.4.2). Every other unit is not us.
  if (f[6] != config.unit_id && f[6] != 0xFF) {
    ok.verdict = Verdict::kIgnore;
    return ok;
  }
  const uint8_t fc = f[7];
  const uint8_t* pdu = f + 7;
  const size_t pdu_len = len - 7;
  const auto addr = [&]() { return static_cast<int>(be16(pdu + 1)); };
  const auto qty = [&]() { return static_cast<int>(be16(pdu + 3)); };
  switch (fc) {
    case MODBUS_FC_READ_COILS:
    case MODBUS_FC_READ_DISCRETE_INPUTS: {
      if (pdu_len != 5) return exception(kIllegalValue);
      if (qty() < 1 || qty() > 2000) return exception(kIllegalValue);
      if (!rangeOk(addr(), qty(), fc == MODBUS_FC_READ_COILS ? coil::kCount : di::kCount)) return exception(kIllegalAddress);
      return ok;
    }
    case MODBUS_FC_READ_HOLDING_REGISTERS:
    case MODBUS_FC_READ_INPUT_REGISTERS: {
      if (pdu_len != 5) return exception(kIllegalValue);
      if (qty() < 1 || qty() > 125) return exception(kIllegalValue);
      if (!rangeOk(addr(), qty(), fc == MODBUS_FC_READ_HOLDING_REGISTERS ? hr::kCount : ir::kCount)) return exception(kIllegalAddress);
      return ok;
    }
    case MODBUS_FC_WRITE_SINGLE_COIL: {
      if (!may_write) return exception(kIllegalFunction, true);
      if (pdu_len != 5) return exception(kIllegalValue, true);
      const uint16_t v = be16(pdu + 3);
      if (v != 0x0000 && v != 0xFF00) return exception(kIllegalValue, true);
      if (!rangeOk(addr(), 1, coil::kCount) || (v && !coilWritable(addr()))) return exception(kIllegalAddress, true);
      return writing(true, addr(), 1);
    }
    case MODBUS_FC_WRITE_SINGLE_REGISTER: {
      if (!may_write) return exception(kIllegalFunction, true);
      if (pdu_len != 5) return exception(kIllegalValue, true);
      if (!rangeOk(addr(), 1, hr::kCount)) return exception(kIllegalAddress, true);
      if (!holdingValueAllowed(addr(), be16(pdu + 3), config.limits)) return exception(kIllegalValue, true);
      return writing(false, addr(), 1);
    }
    case MODBUS_FC_WRITE_MULTIPLE_COILS: {
      if (!may_write) return exception(kIllegalFunction, true);
      if (pdu_len < 6) return exception(kIllegalValue, true);
      const int n = qty();
      const size_t bytes = pdu[5];
      if (n < 1 || n > 1968 || bytes != static_cast<size_t>((n + 7) / 8) || pdu_len != 6 + bytes)
        return exception(kIllegalValue, true);
      if (!rangeOk(addr(), n, coil::kCount)) return exception(kIllegalAddress, true);
      for (int i = 0; i < n; ++i) {
        const bool on = (pdu[6 + i / 8] >> (i % 8)) & 1;
        if (on && !coilWritable(addr() + i)) return exception(kIllegalAddress, true);
      }
      return writing(true, addr(), n);
    }
    case MODBUS_FC_WRITE_MULTIPLE_REGISTERS: {
      if (!may_write) return exception(kIllegalFunction, true);
      if (pdu_len < 6) return exception(kIllegalValue, true);
      const int n = qty();
      const size_t bytes = pdu[5];
      if (n < 1 || n > 123 || bytes != static_cast<size_t>(2 * n) || pdu_len != 6 + bytes) return exception(kIllegalValue, true);
      if (!rangeOk(addr(), n, hr::kCount)) return exception(kIllegalAddress, true);
      for (int i = 0; i < n; ++i)
        if (!holdingValueAllowed(addr() + i, be16(pdu + 6 + 2 * i), config.limits)) return exception(kIllegalValue, true);
      return writing(false, addr(), n);
    }
    case MODBUS_FC_WRITE_AND_READ_REGISTERS: {
      if (!may_write) return exception(kIllegalFunction, true);
      if (pdu_len < 10) return exception(kIllegalValue, true);
      const int read_addr = addr(), read_n = qty();
      const int write_addr = be16(pdu + 5), write_n = be16(pdu + 7);
      const size_t bytes = pdu[9];
      if (read_n < 1 || read_n > 125 || write_n < 1 || write_n > 121 || bytes != static_cast<size_t>(2 * write_n) ||
          pdu_len != 10 + bytes)
        return exception(kIllegalValue, true);
      if (!rangeOk(read_addr, read_n, hr::kCount) || !rangeOk(write_addr, write_n, hr::kCount))
        return exception(kIllegalAddress, true);
      for (int i = 0; i < write_n; ++i)
        if (!holdingValueAllowed(write_addr + i, be16(pdu + 10 + 2 * i), config.limits)) return exception(kIllegalValue, true);
      return writing(false, write_addr, write_n);
    }
    default:
      return exception(kIllegalFunction);
  }
}

}  // namespace picker::plc
