// Request checks: broken frames, wrong units, unknown function codes, quantities and values.
#include <gtest/gtest.h>

#include <vector>

#include "io/modbus/frame_validator.hpp"

namespace picker::plc {
namespace {

std::vector<uint8_t> frame(uint8_t unit, const std::vector<uint8_t>& pdu, uint16_t protocol = 0) {
  const auto len = static_cast<uint16_t>(pdu.size() + 1);
  std::vector<uint8_t> f;
  f.reserve(7 + pdu.size());
  for (uint8_t b : {uint8_t{0}, uint8_t{1}, static_cast<uint8_t>(protocol >> 8), static_cast<uint8_t>(protocol & 0xFF),
                    static_cast<uint8_t>(len >> 8), static_cast<uint8_t>(len & 0xFF), unit})
    f.push_back(b);
  for (uint8_t b : pdu) f.push_back(b);
  return f;
}

ValidatorConfig cfg() {
  ValidatorConfig c;
  c.unit_id = 1;
  c.limits = {3, 2};
  return c;
}

RequestCheck check(const std::vector<uint8_t>& f, bool may_write = true) {
  const FrameCheck fc = checkFrame(f.data(), f.size());
  EXPECT_EQ(fc.status, FrameStatus::kComplete);
  return checkRequest(f.data(), fc.length, cfg(), may_write);
}

TEST(FrameCheck, IncompleteUntilAllBytesArrive) {
  const auto f = frame(1, {0x04, 0, 0, 0, 33});
  for (size_t n = 0; n < f.size(); ++n) EXPECT_EQ(checkFrame(f.data(), n).status, FrameStatus::kIncomplete) << n;
  EXPECT_EQ(checkFrame(f.data(), f.size()).length, f.size());
}

TEST(FrameCheck, WrongProtocolIdIsBroken) {
  const auto f = frame(1, {0x04, 0, 0, 0, 1}, 1);
  EXPECT_EQ(checkFrame(f.data(), f.size()).status, FrameStatus::kBroken);
}

TEST(FrameCheck, MbapLengthOutsideTheSpecIsBroken) {
  std::vector<uint8_t> f = {0, 1, 0, 0, 0x01, 0x00, 1};  // length 256
  EXPECT_EQ(checkFrame(f.data(), f.size()).status, FrameStatus::kBroken);
  f[4] = 0;
  f[5] = 1;  // length 1: no function code
  EXPECT_EQ(checkFrame(f.data(), f.size()).status, FrameStatus::kBroken);
}

TEST(Request, ReadsWithinTheMapPass) {
  EXPECT_EQ(check(frame(1, {0x04, 0, 0, 0, 33})).verdict, Verdict::kReply);
  EXPECT_EQ(check(frame(1, {0x03, 0, 0, 0, 9})).verdict, Verdict::kReply);
  EXPECT_EQ(check(frame(1, {0x01, 0, 0, 0, 18})).verdict, Verdict::kReply);
  EXPECT_EQ(check(frame(1, {0x02, 0, 0, 0, 15})).verdict, Verdict::kReply);
}

TEST(Request, OtherUnitsAreIgnored) {
  EXPECT_EQ(check(frame(7, {0x04, 0, 0, 0, 1})).verdict, Verdict::kIgnore);
  EXPECT_EQ(check(frame(0, {0x04, 0, 0, 0, 1})).verdict, Verdict::kIgnore);
  EXPECT_EQ(check(frame(0xFF, {0x04, 0, 0, 0, 1})).verdict, Verdict::kReply);  // "non-significant" unit
}

TEST(Request, UnknownFunctionCodesGetException1) {
  for (uint8_t fc : {0x07, 0x08, 0x11, 0x14, 0x2B, 0x41, 0x80}) {
    const auto r = check(frame(1, {fc, 0, 0, 0, 1}));
    EXPECT_EQ(r.verdict, Verdict::kException) << int(fc);
    EXPECT_EQ(r.exception, 1) << int(fc);
  }
}

TEST(Request, OversizeQuantitiesGetException3) {
  EXPECT_EQ(check(frame(1, {0x04, 0, 0, 0, 126})).exception, 3);
  EXPECT_EQ(check(frame(1, {0x04, 0, 0, 0, 0})).exception, 3);
  EXPECT_EQ(check(frame(1, {0x01, 0, 0, 0x07, 0xD1})).exception, 3);  // 2001 coils
}

TEST(Request, AddressesBeyondTheMapGetException2) {
  // The last input register and one past it.
  EXPECT_EQ(check(frame(1, {0x04, 0, static_cast<uint8_t>(ir::kCount - 1), 0, 2})).exception, 2);
  EXPECT_EQ(check(frame(1, {0x04, 0, static_cast<uint8_t>(ir::kCount - 1), 0, 1})).exception, 0);
  EXPECT_EQ(check(frame(1, {0x03, 0, 9, 0, 1})).exception, 2);
  EXPECT_EQ(check(frame(1, {0x05, 0, 12, 0xFF, 0})).exception, 2);  // unmapped coil
}

TEST(Request, PduLengthMustMatchTheFunction) {
  EXPECT_EQ(check(frame(1, {0x04, 0, 0, 0, 1, 0})).exception, 3);
  EXPECT_EQ(check(frame(1, {0x04, 0, 0})).exception, 3);
  // FC16 with a byte count that disagrees with the quantity.
  EXPECT_EQ(check(frame(1, {0x10, 0, 0, 0, 2, 2, 0, 1, 0, 1})).exception, 3);
}

TEST(Request, OutOfRangeWritesGetException3) {
  EXPECT_EQ(check(frame(1, {0x06, 0, 0, 0, 42})).exception, 3);  // CntrlCmd 42
  EXPECT_EQ(check(frame(1, {0x06, 0, 3, 0, 3})).exception, 3);   // PartId 3 of 3 parts
  EXPECT_EQ(check(frame(1, {0x06, 0, 3, 0, 2})).verdict, Verdict::kReply);
  EXPECT_EQ(check(frame(1, {0x06, 0, 5, 0, 2})).exception, 3);   // PlaceSlot 2 of 2
  EXPECT_EQ(check(frame(1, {0x06, 0, 2, 0, 0})).exception, 3);   // UnitMode 0
  // FC16 with one bad value among good ones: refused whole.
  EXPECT_EQ(check(frame(1, {0x10, 0, 0, 0, 3, 6, 0, 2, 0, 5, 0, 9})).exception, 3);
  EXPECT_EQ(check(frame(1, {0x10, 0, 0, 0, 3, 6, 0, 2, 0, 5, 0, 1})).verdict, Verdict::kReply);
  EXPECT_EQ(check(frame(1, {0x05, 0, 1, 0x12, 0x34})).exception, 3);  // coil value neither 0 nor FF00
}

TEST(Request, ReadWriteMultipleIsChecked) {
  // Read 0..8, write CntrlCmd = 1 at 0.
  EXPECT_EQ(check(frame(1, {0x17, 0, 0, 0, 9, 0, 0, 0, 1, 2, 0, 1})).verdict, Verdict::kReply);
  EXPECT_EQ(check(frame(1, {0x17, 0, 0, 0, 9, 0, 0, 0, 1, 2, 0, 77})).exception, 3);
}

// A write that passes names the range it writes, so the server copies only that into the image
// without parsing the frame again.
TEST(Request, AWriteNamesTheRangeItWrites) {
  const auto single_coil = check(frame(1, {0x05, 0, 1, 0xFF, 0x00}));
  EXPECT_EQ(single_coil.verdict, Verdict::kReply);
  EXPECT_TRUE(single_coil.writes && single_coil.writes_coils);
  EXPECT_EQ(single_coil.write_address, 1);
  EXPECT_EQ(single_coil.write_count, 1);
  const auto coils = check(frame(1, {0x0F, 0, 0, 0, 10, 2, 0b00000011, 0}));
  EXPECT_TRUE(coils.writes_coils);
  EXPECT_EQ(coils.write_address, 0);
  EXPECT_EQ(coils.write_count, 10);
  const auto reg = check(frame(1, {0x06, 0, 4, 0, 7}));
  EXPECT_TRUE(reg.writes && !reg.writes_coils);
  EXPECT_EQ(reg.write_address, 4);
  EXPECT_EQ(reg.write_count, 1);
  const auto regs = check(frame(1, {0x10, 0, 1, 0, 2, 4, 0, 9, 0, 1}));
  EXPECT_FALSE(regs.writes_coils);
  EXPECT_EQ(regs.write_address, 1);
  EXPECT_EQ(regs.write_count, 2);
  // Read 2 from 0, write 1 at 4: the written range, not the read one.
  const auto rw = check(frame(1, {0x17, 0, 0, 0, 2, 0, 4, 0, 1, 2, 0, 5}));
  EXPECT_EQ(rw.verdict, Verdict::kReply);
  EXPECT_EQ(rw.write_address, 4);
  EXPECT_EQ(rw.write_count, 1);
  const auto read = check(frame(1, {0x03, 0, 0, 0, 9}));
  EXPECT_FALSE(read.writes);
  EXPECT_EQ(read.write_count, 0);
}

TEST(Request, NonWritersGetException1OnWritesOnly) {
  EXPECT_EQ(check(frame(1, {0x06, 0, 8, 0, 1}), false).exception, 1);
  EXPECT_EQ(check(frame(1, {0x0F, 0, 0, 0, 1, 1, 1}), false).exception, 1);
  EXPECT_EQ(check(frame(1, {0x04, 0, 0, 0, 1}), false).verdict, Verdict::kReply);
}

}  // namespace
}  // namespace picker::plc
