#pragma once
// A belt drive and encoder behind one Modbus TCP device (ModbusBeltConfig says where its
// registers are). A poll thread makes one exchange every poll_ms: the run coil and the set speed
// written, the encoder count and the fault input read. run() and status() only touch its cache,
// so they return at once; a drive that stops answering reads as not connected, and the thread
// reconnects by itself, leaving the belt stopped until run() is called again. The encoder's 32-bit count may wrap: travel adds up signed differences.
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "io/belt/belt.hpp"
#include "io/belt/belt_config.hpp"

namespace picker {

class ModbusBelt final : public Belt {
 public:
  explicit ModbusBelt(const ModbusBeltConfig& config);
  ~ModbusBelt() override;
  Status connect() override;  // starts polling; fails if the drive does not answer in 1 s
  void disconnect() override;  // the belt told to stop, then polling ends
  Status run(double speed_mm_s) override;  // forward only: a negative speed is refused
  BeltStatus status() override;

 private:
  struct Link;  // the poller's connection to the drive and the last count it read
  void poll();
  bool reconnect(Link& link);  // false: not yet, or the drive did not answer
  // One exchange: run and speed out, count and fault in. False: the drive did not answer.
  bool exchange(Link& link, double speed);
  void lost(Link& link, const char* what);
  void forget();  // the drive not connected, and not told to run
  ModbusBeltConfig config_;
  std::mutex mutex_;  // the cache below
  double commanded_mm_s_ = 0;
  double travel_mm_ = 0, speed_mm_s_ = 0;
  bool fault_on_ = false;
  std::atomic<bool> connected_{false}, quit_{false};
  std::thread thread_;
};

}  // namespace picker
