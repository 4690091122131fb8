#pragma once
// 32-bit values in two registers. Our own codec: libmodbus 3.1.6's float helpers do not
// round-trip. ABCD = high word first (Modbus big-endian convention), CDAB = low word first.
#include <cstdint>
#include <cstring>

#include "core/config.hpp"

namespace picker::plc {

inline void encodeU32(uint32_t v, WordOrder order, uint16_t* out) {
  const uint16_t hi = static_cast<uint16_t>(v >> 16), lo = static_cast<uint16_t>(v & 0xFFFF);
  out[0] = order == WordOrder::kAbcd ? hi : lo;
  out[1] = order == WordOrder::kAbcd ? lo : hi;
}

inline uint32_t decodeU32(const uint16_t* in, WordOrder order) {
  const uint16_t hi = order == WordOrder::kAbcd ? in[0] : in[1];
  const uint16_t lo = order == WordOrder::kAbcd ? in[1] : in[0];
  return (static_cast<uint32_t>(hi) << 16) | lo;
}

inline void encodeF32(float f, WordOrder order, uint16_t* out) {
  uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  encodeU32(bits, order, out);
}

inline float decodeF32(const uint16_t* in, WordOrder order) {
  const uint32_t bits = decodeU32(in, order);
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

}  // namespace picker::plc
