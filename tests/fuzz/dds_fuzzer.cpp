// libFuzzer target `dds`: the DDS samples the station and the robot side receive from the network.
// Input: one byte choosing the type (even: RobotState, which pickerd's robot backend reads; odd:
// MotionRequest, which the robot link server reads), one byte choosing the encoding (bit 0: the
// other byte order, bit 1: XCDR2), then the serialized sample. The bytes go through what Cyclone
// DDS does to a sample off the wire (dds_stream_normalize_data checks them against the type and
// swaps their byte order; dds_stream_read builds the sample), then through the link's decoder.
// Cyclone is Debian's uninstrumented libddsc: the run explores the decoders over the samples
// Cyclone accepts and checks that what it builds from them is sound; it is no fuzzing of Cyclone.
// Property checked: whatever the bytes, the decoder refuses them or returns what a robot may act
// on (finite poses with rotations, a defined kind and status, 1 to kMaxLinkWaypoints waypoints,
// every speed in (0, 1], a blend in [0, kMaxLinkBlendMm]).
//
// PICKER_DDS_WRITE_SEEDS=DIR makes the binary write the seed corpus (valid samples) and exit.
#include <dds/ddsi/ddsi_cdrstream.h>
#include <dds/ddsi/q_protocol.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "motion/robot_link_messages.hpp"
#include "picker_msgs.h"

namespace {

void check(bool ok) {
  if (!ok) std::abort();
}

bool usable(const picker::Pose& p) {
  if (!p.matrix().allFinite()) return false;
  const Eigen::Matrix3d R = p.linear();
  return (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-6 && std::abs(R.determinant() - 1.0) < 1e-6;
}

// Deserializes as Cyclone DDS does on receipt; false when Cyclone refuses the bytes.
bool deserialize(const dds_topic_descriptor_t& type, const uint8_t* data, size_t size, bool bswap,
                 uint32_t xcdr, void* sample) {
  // Cyclone normalizes in place, in a buffer aligned for any primitive; one of exactly `size`
  // bytes, so that AddressSanitizer sees a read past its end.
  char* bytes = static_cast<char*>(std::malloc(size > 0 ? size : 1));
  if (size > 0) std::memcpy(bytes, data, size);
  uint32_t actual = 0;
  bool accepted =
      dds_stream_normalize_data(bytes, &actual, static_cast<uint32_t>(size), bswap, xcdr, type.m_ops) != nullptr;
  // Cyclone 0.10.2 accepts some XCDR2 samples whose sequence header under-reports its length and
  // then says they are longer than the bytes it was given (KNOWN.md, known/); reading one would
  // read past the input. That finding is Cyclone's: such a sample is not read here, so that the run
  // goes on to what the decoders make of the rest.
  if (accepted && actual > size) accepted = false;
  if (accepted) {
    dds_istream_t is;
    dds_istream_init(&is, actual, bytes, xcdr);
    dds_stream_read(&is, static_cast<char*>(sample), type.m_ops);
    dds_istream_fini(&is);
  }
  std::free(bytes);
  return accepted;
}

template <typename Msg, typename F>
void receive(const dds_topic_descriptor_t& type, const uint8_t* data, size_t size, bool bswap, uint32_t xcdr,
             F&& decode_and_check) {
  void* sample = std::calloc(1, type.m_size);
  if (deserialize(type, data, size, bswap, xcdr, sample)) decode_and_check(*static_cast<const Msg*>(sample));
  dds_stream_free_sample(sample, type.m_ops);
  std::free(sample);
}

void writeSeed(const std::string& dir, const std::string& name, uint8_t selector, const dds_topic_descriptor_t& type,
               const void* sample) {
  dds_ostream_t os;
  dds_ostream_init(&os, 0, CDR_ENC_VERSION_1);
  dds_stream_write(&os, static_cast<const char*>(sample), type.m_ops);
  std::ofstream f(dir + "/" + name, std::ios::binary);
  const char head[2] = {static_cast<char>(selector), 0};
  f.write(head, 2);
  f.write(reinterpret_cast<const char*>(os.m_buffer), os.m_index);
  dds_ostream_fini(&os);
}

void writeSeeds(const std::string& dir) {
  geometry_msgs_msg_dds__Pose_ poses[3] = {};
  for (int i = 0; i < 3; ++i) {
    poses[i].position = {0.4 + 0.1 * i, -0.2, 0.3};
    poses[i].orientation = {0.0, 1.0, 0.0, 0.0};
  }
  picker_msgs_msg_dds__RobotState_ s{};
  s.header.frame_id = const_cast<char*>("base");
  s.tcp.header = s.header;
  s.tcp.pose = poses[0];
  char* names[2] = {const_cast<char*>("joint_1"), const_cast<char*>("joint_2")};
  double joints[2] = {0.1, -1.2};
  s.joint_names = {2, 2, names, false};
  s.joint_positions = {2, 2, joints, false};
  s.last_request_id = 7;
  s.active_request_id = 8;
  s.waypoints_passed = 1;
  s.motion_status = 1;
  s.fault = const_cast<char*>("");
  writeSeed(dir, "robot_state_moving", 0, picker_msgs_msg_dds__RobotState__desc, &s);
  s.motion_status = 3;
  s.fault = const_cast<char*>("joint 3 over its torque limit");
  writeSeed(dir, "robot_state_fault", 0, picker_msgs_msg_dds__RobotState__desc, &s);

  picker_msgs_msg_dds__MotionRequest_ m{};
  m.header.frame_id = const_cast<char*>("base");
  m.id = 8;
  m.kind = 0;
  m.waypoints = {3, 3, poses, false};
  m.speed_fraction = 0.5;
  double speeds[3] = {1.0, 1.0, 0.3};
  m.speed_fractions = {3, 3, speeds, false};
  m.blend_mm = 50;
  writeSeed(dir, "motion_request_move", 1, picker_msgs_msg_dds__MotionRequest__desc, &m);
  m.kind = 1;
  m.waypoints = {0, 0, nullptr, false};
  m.speed_fractions = {0, 0, nullptr, false};
  m.blend_mm = 0;
  writeSeed(dir, "motion_request_stop", 1, picker_msgs_msg_dds__MotionRequest__desc, &m);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("PICKER_DDS_WRITE_SEEDS")) {
    writeSeeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  const bool motion_request = data[0] & 1;
  const bool bswap = data[1] & 1;
  const uint32_t xcdr = (data[1] & 2) ? CDR_ENC_VERSION_2 : CDR_ENC_VERSION_1;
  data += 2;
  size -= 2;
  if (motion_request) {
    receive<picker_msgs_msg_dds__MotionRequest_>(
        picker_msgs_msg_dds__MotionRequest__desc, data, size, bswap, xcdr,
        [](const picker_msgs_msg_dds__MotionRequest_& m) {
          auto r = picker::decodeMotionRequest(m);
          if (!r) return;
          check(r->id == m.id);
          if (r->kind != picker::LinkRequestKind::kMove) return;
          check(!r->path.points.empty() && r->path.points.size() <= picker::kMaxLinkWaypoints);
          check(r->path.blend_mm >= 0.0 && r->path.blend_mm <= picker::kMaxLinkBlendMm);
          for (const auto& p : r->path.points) {
            check(p.speed_fraction > 0.0 && p.speed_fraction <= 1.0);
            check(usable(p.pose));
          }
        });
  } else {
    receive<picker_msgs_msg_dds__RobotState_>(picker_msgs_msg_dds__RobotState__desc, data, size, bswap, xcdr,
                                              [](const picker_msgs_msg_dds__RobotState_& s) {
                                                auto st = picker::decodeRobotState(s);
                                                if (!st) return;
                                                check(usable(st->base_T_tcp));
                                                check(static_cast<uint8_t>(st->motion_status) <= 4);
                                                check(st->fault.size() <= 512);
                                              });
  }
  return 0;
}
