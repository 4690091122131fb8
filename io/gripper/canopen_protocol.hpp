#pragma once
// The CANopen subset the `can` gripper speaks (CiA 301 framing; the gripper's own objects in the
// manufacturer range). docs/grippers.md has the same table for integrators.
//   NMT          0x000        [command, node]     0x01 start, 0x80 pre-operational, 0x81 reset node,
//                                                 0x82 reset communication
//   SDO request  0x600+node   expedited download  0x2F/0x2B/0x23 (1/2/4 bytes), index LE, sub, data
//   SDO answer   0x580+node   0x60 done, 0x80 abort (+ 4-byte abort code)
//   TPDO1        0x180+node   [status, position lo, position hi, error]
//   Heartbeat    0x700+node   [NMT state]          0x00 boot-up, 0x04 stopped, 0x05 operational,
//                                                 0x7F pre-operational
#include <cstdint>

namespace picker::canopen {

constexpr uint32_t kNmt = 0x000;
constexpr uint32_t kTpdo1 = 0x180;
constexpr uint32_t kSdoAnswer = 0x580;
constexpr uint32_t kSdoRequest = 0x600;
constexpr uint32_t kHeartbeat = 0x700;

constexpr uint8_t kNmtStart = 0x01;
constexpr uint8_t kNmtPreOperational = 0x80;
constexpr uint8_t kNmtResetNode = 0x81;
constexpr uint8_t kNmtResetCommunication = 0x82;

constexpr uint8_t kStateBootUp = 0x00;
constexpr uint8_t kStateStopped = 0x04;
constexpr uint8_t kStateOperational = 0x05;
constexpr uint8_t kStatePreOperational = 0x7F;

constexpr uint8_t kSdoDownload1 = 0x2F;
constexpr uint8_t kSdoDownload2 = 0x2B;
constexpr uint8_t kSdoDownload4 = 0x23;
constexpr uint8_t kSdoDownloadDone = 0x60;
constexpr uint8_t kSdoAbort = 0x80;

// Object dictionary.
constexpr uint16_t kProducerHeartbeatMs = 0x1017;  // UNSIGNED16, ms
constexpr uint16_t kTargetPosition = 0x2100;       // UNSIGNED16, 0.1 mm finger gap
constexpr uint16_t kForce = 0x2101;                // UNSIGNED16, 0.1 N
constexpr uint16_t kCommand = 0x2102;              // UNSIGNED8: 1 move to target, 0 stop
constexpr uint16_t kStroke = 0x2103;               // UNSIGNED16, 0.1 mm (fully open gap)

// TPDO1 status bits.
constexpr uint8_t kStatusMoving = 0x01;
constexpr uint8_t kStatusAtTarget = 0x02;
constexpr uint8_t kStatusGripped = 0x04;  // stopped on an object before the target
constexpr uint8_t kStatusFault = 0x08;

constexpr uint32_t kAbortNoObject = 0x06020000;
constexpr uint32_t kAbortValueRange = 0x06090030;
constexpr uint32_t kAbortWrongState = 0x08000022;

}  // namespace picker::canopen
