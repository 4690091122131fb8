#pragma once
// The conveyor belt: a drive that runs at a set speed and an encoder that counts its travel. The
// encoder is the conveyor station's ruler: a bit seen at one reading is found at a later one by
// the travel between them, whatever the speed did meanwhile. Calls return at once.
#include <string>

#include "core/error.hpp"

namespace picker {

struct BeltStatus {
  bool connected = false;
  bool running = false;    // the drive has been told to run (a non-zero speed)
  double speed_mm_s = 0;   // measured (encoder)
  double travel_mm = 0;    // encoder reading, millimetres of belt since connect
  std::string fault;       // empty when none
};

class Belt {
 public:
  virtual ~Belt() = default;
  Belt() = default;
  Belt(const Belt&) = delete;
  Belt& operator=(const Belt&) = delete;

  virtual Status connect() = 0;
  virtual void disconnect() = 0;
  virtual Status run(double speed_mm_s) = 0;  // 0 stops it
  virtual BeltStatus status() = 0;
};

}  // namespace picker
