#pragma once
// The conveyor belt: a drive that runs at a set speed and an encoder that counts its travel. The
// encoder is the conveyor station's ruler: a bit seen at one reading is found at a later one by
// the travel between them, whatever the speed did meanwhile. Calls return at once.
#include <memory>
#include <string>

#include "core/error.hpp"
#include "core/guarded.hpp"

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

// A belt drive whose every call is caught (core/guarded.hpp): the conveyor line wraps its drive in
// one, so that a driver's exception is the belt's fault, with the call named, not the station's.
class GuardedBelt final : public Belt {
 public:
  explicit GuardedBelt(std::unique_ptr<Belt> belt) : belt_(std::move(belt)) {}
  Status connect() override { return guard_.call("connect", [&] { return belt_->connect(); }); }
  void disconnect() override { guard_.run("disconnect", [&] { belt_->disconnect(); }); }
  Status run(double speed_mm_s) override { return guard_.call("run", [&] { return belt_->run(speed_mm_s); }); }
  // A status read that throws reports the last reading, so that nothing plans on a belt that
  // jumped back to travel 0, with the exception as its fault (it answered: not a lost link).
  BeltStatus status() override {
    return guard_.call("status", [&] { return last_ = belt_->status(); }, [&](std::string text) {
      BeltStatus s = last_;
      s.connected = true;
      s.fault = std::move(text);
      return s;
    });
  }

 private:
  std::unique_ptr<Belt> belt_;
  BeltStatus last_;
  ExceptionGuard guard_{"belt"};
};

}  // namespace picker
