#pragma once
// The PLC tells the station that a full bin is in place (coil BinExchanged); the conveyor or the
// operator that exchanged it belongs to the PLC, not to the station. Where the station is told,
// this device hears it too: in the simulated cell, the exchange itself (a new bin of parts); on
// a real station there is none (Devices::bin is null).
namespace picker {

class BinExchange {
 public:
  virtual ~BinExchange() = default;
  virtual void exchanged() = 0;
};

}  // namespace picker
