#pragma once
// A thin RAII layer over Cyclone DDS's C API: entities deleted with their owner, explicit QoS,
// typed writers and readers over idlc-generated types, and the conversions between the station's
// millimetre poses and ROS 2's metre ones.
#include <dds/dds.h>

#include <string>
#include <utility>

#include "core/error.hpp"
#include "core/pose.hpp"
#include "picker_msgs.h"

namespace picker::dds {

class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t e) : e_(e) {}
  ~Entity() { reset(); }
  Entity(Entity&& o) noexcept : e_(std::exchange(o.e_, 0)) {}
  Entity& operator=(Entity&& o) noexcept {
    if (this != &o) {
      reset();
      e_ = std::exchange(o.e_, 0);
    }
    return *this;
  }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  dds_entity_t get() const { return e_; }
  explicit operator bool() const { return e_ > 0; }
  void reset() {
    if (e_ > 0) dds_delete(e_);
    e_ = 0;
  }

 private:
  dds_entity_t e_ = 0;
};

struct QosSpec {
  bool reliable = true;
  int depth = 1;             // keep-last history depth
  double deadline_ms = 0;    // 0: no deadline
  bool transient_local = false;
};

// The participant of one DDS domain.
Expected<Entity> createParticipant(int domain_id, const std::string& who);
// A topic and a writer (or reader) on it, with `qos`.
Expected<Entity> createWriter(const Entity& participant, const dds_topic_descriptor_t* type,
                              const std::string& topic, const QosSpec& qos);
Expected<Entity> createReader(const Entity& participant, const dds_topic_descriptor_t* type,
                              const std::string& topic, const QosSpec& qos);

Status write(const Entity& writer, const void* sample, const std::string& topic);

// Takes every available valid sample, calls f(const T&) for each, returns the loan. Returns the
// number taken, or an error.
template <typename T, typename F>
Expected<int> takeEach(const Entity& reader, F&& f) {
  constexpr int kBatch = 16;
  int total = 0;
  for (;;) {
    void* samples[kBatch] = {nullptr};
    dds_sample_info_t infos[kBatch];
    const dds_return_t n = dds_take(reader.get(), samples, infos, kBatch, kBatch);
    if (n < 0) return Error{std::string("dds_take: ") + dds_strretcode(-n)};
    for (int i = 0; i < n; ++i)
      if (infos[i].valid_data) {
        f(*static_cast<const T*>(samples[i]));
        ++total;
      }
    if (n > 0) dds_return_loan(reader.get(), samples, n);
    if (n < kBatch) return total;
  }
}

// Requested-deadline misses on `reader` since the last call.
int deadlineMissesSinceLastCall(const Entity& reader);
// Writers seen with QoS this reader cannot accept, and the last policy at fault (0: none).
int incompatibleQosPolicy(const Entity& reader);
// Writers currently matched with this reader.
int matchedWriters(const Entity& reader);

// Station poses are in millimetres, ROS 2's in metres.
geometry_msgs_msg_dds__Pose_ toMsg(const Pose& p_mm);
Pose fromMsg(const geometry_msgs_msg_dds__Pose_& m);
builtin_interfaces_msg_dds__Time_ nowStamp();

}  // namespace picker::dds
