#include "io/dds/dds_link.hpp"

#include <chrono>

namespace picker::dds {
namespace {

std::string retcode(dds_return_t rc) { return dds_strretcode(rc < 0 ? -rc : rc); }

dds_qos_t* makeQos(const QosSpec& q) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, q.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT, DDS_MSECS(100));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, q.depth);
  dds_qset_durability(qos, q.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  if (q.deadline_ms > 0) dds_qset_deadline(qos, DDS_USECS(static_cast<int64_t>(q.deadline_ms * 1000)));
  return qos;
}

Expected<Entity> endpoint(bool writer, const Entity& participant, const dds_topic_descriptor_t* type,
                          const std::string& topic, const QosSpec& q) {
  const dds_entity_t t = dds_create_topic(participant.get(), type, topic.c_str(), nullptr, nullptr);
  if (t < 0) return Error{"DDS topic " + topic + ": " + retcode(t)};
  dds_qos_t* qos = makeQos(q);
  const dds_entity_t e = writer ? dds_create_writer(participant.get(), t, qos, nullptr)
                                : dds_create_reader(participant.get(), t, qos, nullptr);
  dds_delete_qos(qos);
  if (e < 0) return Error{std::string("DDS ") + (writer ? "writer" : "reader") + " on " + topic + ": " + retcode(e)};
  if (!writer) {
    // Status changes are polled; make sure they are counted.
    dds_set_status_mask(e, DDS_REQUESTED_DEADLINE_MISSED_STATUS | DDS_REQUESTED_INCOMPATIBLE_QOS_STATUS |
                               DDS_SUBSCRIPTION_MATCHED_STATUS | DDS_DATA_AVAILABLE_STATUS);
  }
  return Entity(e);
}

}  // namespace

Expected<Entity> createParticipant(int domain_id, const std::string& who) {
  const dds_entity_t p = dds_create_participant(static_cast<dds_domainid_t>(domain_id), nullptr, nullptr);
  if (p < 0) return Error{who + ": cannot join DDS domain " + std::to_string(domain_id) + ": " + retcode(p)};
  return Entity(p);
}

Expected<Entity> createWriter(const Entity& participant, const dds_topic_descriptor_t* type, const std::string& topic,
                              const QosSpec& qos) {
  return endpoint(true, participant, type, topic, qos);
}

Expected<Entity> createReader(const Entity& participant, const dds_topic_descriptor_t* type, const std::string& topic,
                              const QosSpec& qos) {
  return endpoint(false, participant, type, topic, qos);
}

Status write(const Entity& writer, const void* sample, const std::string& topic) {
  const dds_return_t rc = dds_write(writer.get(), sample);
  if (rc < 0) return Error{"DDS write on " + topic + ": " + retcode(rc)};
  return success();
}

int deadlineMissesSinceLastCall(const Entity& reader) {
  dds_requested_deadline_missed_status_t s{};
  if (dds_get_requested_deadline_missed_status(reader.get(), &s) < 0) return 0;
  return static_cast<int>(s.total_count_change);
}

int incompatibleQosPolicy(const Entity& reader) {
  dds_requested_incompatible_qos_status_t s{};
  if (dds_get_requested_incompatible_qos_status(reader.get(), &s) < 0 || s.total_count == 0) return 0;
  return static_cast<int>(s.last_policy_id);
}

int matchedWriters(const Entity& reader) {
  dds_subscription_matched_status_t s{};
  if (dds_get_subscription_matched_status(reader.get(), &s) < 0) return 0;
  return static_cast<int>(s.current_count);
}

geometry_msgs_msg_dds__Pose_ toMsg(const Pose& p) {
  geometry_msgs_msg_dds__Pose_ m{};
  m.position.x = p.translation().x() / 1000.0;
  m.position.y = p.translation().y() / 1000.0;
  m.position.z = p.translation().z() / 1000.0;
  const Eigen::Quaterniond q(p.linear());
  m.orientation.x = q.x();
  m.orientation.y = q.y();
  m.orientation.z = q.z();
  m.orientation.w = q.w();
  return m;
}

Pose fromMsg(const geometry_msgs_msg_dds__Pose_& m) {
  Pose p = Pose::Identity();
  p.translation() = Eigen::Vector3d(m.position.x, m.position.y, m.position.z) * 1000.0;
  Eigen::Quaterniond q(m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z);
  if (q.norm() < 1e-9) q = Eigen::Quaterniond::Identity();
  p.linear() = q.normalized().toRotationMatrix();
  return p;
}

builtin_interfaces_msg_dds__Time_ nowStamp() {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                      std::chrono::system_clock::now().time_since_epoch())
                      .count();
  builtin_interfaces_msg_dds__Time_ t{};
  t.sec = static_cast<int32_t>(ns / 1000000000);
  t.nanosec = static_cast<uint32_t>(ns % 1000000000);
  return t;
}

}  // namespace picker::dds
