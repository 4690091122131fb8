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

namespace {

int addressOf(const uint8_t* pdu) { return be16(pdu + 1); }
int quantityOf(const uint8_t* pdu) { return be16(pdu + 3); }

// A read request's PDU (function code first): the size, the quantity, the range.
RequestCheck checkRead(const uint8_t* pdu, size_t pdu_len) {
  if (pdu_len != 5) return exception(kIllegalValue);
  const uint8_t fc = pdu[0];
  const int addr = addressOf(pdu), qty = quantityOf(pdu);
  const bool bits = fc == MODBUS_FC_READ_COILS || fc == MODBUS_FC_READ_DISCRETE_INPUTS;
  if (qty < 1 || qty > (bits ? 2000 : 125)) return exception(kIllegalValue);
  const int count = fc == MODBUS_FC_READ_COILS             ? coil::kCount
                    : fc == MODBUS_FC_READ_DISCRETE_INPUTS  ? di::kCount
                    : fc == MODBUS_FC_READ_HOLDING_REGISTERS ? hr::kCount
                                                             : ir::kCount;
  if (!rangeOk(addr, qty, count)) return exception(kIllegalAddress);
  return {};
}

// A write request's PDU from a client that may write: the size, the range, and every value.
RequestCheck checkWrite(const uint8_t* pdu, size_t pdu_len, const WriteLimits& limits) {
  if (pdu_len < 5) return exception(kIllegalValue, true);  // each write's PDU is longer
  const int addr = addressOf(pdu);
  switch (pdu[0]) {
    case MODBUS_FC_WRITE_SINGLE_COIL: {
      if (pdu_len != 5) return exception(kIllegalValue, true);
      const uint16_t v = be16(pdu + 3);
      if (v != 0x0000 && v != 0xFF00) return exception(kIllegalValue, true);
      if (!rangeOk(addr, 1, coil::kCount) || (v && !coilWritable(addr))) return exception(kIllegalAddress, true);
      return writing(true, addr, 1);
    }
    case MODBUS_FC_WRITE_SINGLE_REGISTER: {
      if (pdu_len != 5) return exception(kIllegalValue, true);
      if (!rangeOk(addr, 1, hr::kCount)) return exception(kIllegalAddress, true);
      if (!holdingValueAllowed(addr, be16(pdu + 3), limits)) return exception(kIllegalValue, true);
      return writing(false, addr, 1);
    }
    case MODBUS_FC_WRITE_MULTIPLE_COILS: {
      if (pdu_len < 6) return exception(kIllegalValue, true);
      const int n = quantityOf(pdu);
      const size_t bytes = pdu[5];
      if (n < 1 || n > 1968 || bytes != static_cast<size_t>((n + 7) / 8) || pdu_len != 6 + bytes)
        return exception(kIllegalValue, true);
      if (!rangeOk(addr, n, coil::kCount)) return exception(kIllegalAddress, true);
      for (int i = 0; i < n; ++i) {
        const bool on = (pdu[6 + i / 8] >> (i % 8)) & 1;
        if (on && !coilWritable(addr + i)) return exception(kIllegalAddress, true);
      }
      return writing(true, addr, n);
    }
    case MODBUS_FC_WRITE_MULTIPLE_REGISTERS: {
      if (pdu_len < 6) return exception(kIllegalValue, true);
      const int n = quantityOf(pdu);
      const size_t bytes = pdu[5];
      if (n < 1 || n > 123 || bytes != static_cast<size_t>(2 * n) || pdu_len != 6 + bytes) return exception(kIllegalValue, true);
      if (!rangeOk(addr, n, hr::kCount)) return exception(kIllegalAddress, true);
      for (int i = 0; i < n; ++i)
        if (!holdingValueAllowed(addr + i, be16(pdu + 6 + 2 * i), limits)) return exception(kIllegalValue, true);
      return writing(false, addr, n);
    }
    default: {  // MODBUS_FC_WRITE_AND_READ_REGISTERS
      if (pdu_len < 10) return exception(kIllegalValue, true);
      const int read_n = quantityOf(pdu);
      const int write_addr = be16(pdu + 5), write_n = be16(pdu + 7);
      const size_t bytes = pdu[9];
      if (read_n < 1 || read_n > 125 || write_n < 1 || write_n > 121 || bytes != static_cast<size_t>(2 * write_n) ||
          pdu_len != 10 + bytes)
        return exception(kIllegalValue, true);
      if (!rangeOk(addr, read_n, hr::kCount) || !rangeOk(write_addr, write_n, hr::kCount))
        return exception(kIllegalAddress, true);
      for (int i = 0; i < write_n; ++i)
        if (!holdingValueAllowed(write_addr + i, be16(pdu + 10 + 2 * i), limits)) return exception(kIllegalValue, true);
      return writing(false, write_addr, write_n);
    }
  }
}

}  // namespace

RequestCheck checkRequest(const uint8_t* f, size_t len, const ValidatorConfig& config, bool may_write) {
  if (len < 8) return exception(kIllegalValue);
  // 0xFF is the Modbus TCP "non-significant" unit: a client addressing this server directly
  // (Modbus Messaging on TCP/IP Implementation Guide, 4.4.2). Every other unit is not us.
  if (f[6] != config.unit_id && f[6] != 0xFF) {
    RequestCheck ignored;
    ignored.verdict = Verdict::kIgnore;
    return ignored;
  }
  const uint8_t* pdu = f + 7;
  const size_t pdu_len = len - 7;
  switch (pdu[0]) {
    case MODBUS_FC_READ_COILS:
    case MODBUS_FC_READ_DISCRETE_INPUTS:
    case MODBUS_FC_READ_HOLDING_REGISTERS:
    case MODBUS_FC_READ_INPUT_REGISTERS:
      return checkRead(pdu, pdu_len);
    case MODBUS_FC_WRITE_SINGLE_COIL:
    case MODBUS_FC_WRITE_SINGLE_REGISTER:
    case MODBUS_FC_WRITE_MULTIPLE_COILS:
    case MODBUS_FC_WRITE_MULTIPLE_REGISTERS:
    case MODBUS_FC_WRITE_AND_READ_REGISTERS:
      if (!may_write) return exception(kIllegalFunction, true);
      return checkWrite(pdu, pdu_len, config.limits);
    default:
      return exception(kIllegalFunction);
  }
}

}  // namespace picker::plc
