#pragma once
// The robot side of the DDS robot link: executes motion requests on any Robot and publishes its
// state every period. picker-robot-sim runs it over the simulated robot; a vendor bridge can run
// it over a real driver's Robot.
#include <atomic>
#include <memory>
#include <thread>

#include "core/config.hpp"
#include "motion/robot.hpp"

namespace picker {

struct RobotLinkServerOptions {
  int domain_id = 0;
  std::string ns = "picker";
  double period_ms = 20.0;    // state publication period
  double deadline_ms = 500.0; // offered deadline (at most what the station requests)
};

class RobotLinkServer {
 public:
  RobotLinkServer(const RobotLinkServerOptions& options, Robot& robot);
  ~RobotLinkServer();
  Status start();
  void stop();
  // Stops publishing state while true, as a dead robot would (tests, commissioning).
  void setSilent(bool silent);
  uint64_t requestsHandled() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace picker
