// 32-bit words against known register values (not against our own decoder alone).
#include <gtest/gtest.h>

#include "io/modbus/word_codec.hpp"

namespace picker::plc {
namespace {

TEST(WordCodec, U32KnownWords) {
  uint16_t w[2];
  encodeU32(0x12345678u, WordOrder::kAbcd, w);
  EXPECT_EQ(w[0], 0x1234);
  EXPECT_EQ(w[1], 0x5678);
  encodeU32(0x12345678u, WordOrder::kCdab, w);
  EXPECT_EQ(w[0], 0x5678);
  EXPECT_EQ(w[1], 0x1234);
  EXPECT_EQ(decodeU32(w, WordOrder::kCdab), 0x12345678u);
}

TEST(WordCodec, F32KnownWords) {
  // IEEE 754: 1.0f = 0x3F800000, -2.5f = 0xC0200000, 123.456f = 0x42F6E979.
  uint16_t w[2];
  encodeF32(1.0f, WordOrder::kAbcd, w);
  EXPECT_EQ(w[0], 0x3F80);
  EXPECT_EQ(w[1], 0x0000);
  encodeF32(-2.5f, WordOrder::kAbcd, w);
  EXPECT_EQ(w[0], 0xC020);
  encodeF32(123.456f, WordOrder::kAbcd, w);
  EXPECT_EQ(w[0], 0x42F6);
  EXPECT_EQ(w[1], 0xE979);
  encodeF32(123.456f, WordOrder::kCdab, w);
  EXPECT_EQ(w[0], 0xE979);
  EXPECT_EQ(w[1], 0x42F6);
  const uint16_t known[2] = {0x42F6, 0xE979};
  EXPECT_FLOAT_EQ(decodeF32(known, WordOrder::kAbcd), 123.456f);
}

TEST(WordCodec, RoundTripsEveryOrder) {
  for (WordOrder o : {WordOrder::kAbcd, WordOrder::kCdab}) {
    for (float f : {0.0f, -0.0f, 1e-30f, 3.14159f, -987654.3f, 1e30f}) {
      uint16_t w[2];
      encodeF32(f, o, w);
      EXPECT_EQ(decodeF32(w, o), f);
    }
  }
}

}  // namespace
}  // namespace picker::plc
