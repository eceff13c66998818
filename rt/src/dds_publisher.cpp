#include "ldn/rt/dds_publisher.hpp"

#include <dds/dds.h>
#include <malloc.h>

#include <array>
#include <atomic>
#include <cstring>
#include <map>
#include <stdexcept>
#include <thread>
#include <vector>

#include "ldn/msg/PipelineStatus.h"
#include "ldn/rt/cloud.hpp"
#include "ldn/rt/message_definitions.hpp"
#include "sensor_msgs/msg/PointCloud2.h"

namespace ldn::rt {
namespace {

void check(dds_return_t rc, const std::string& what) {
  if (rc < 0) {
    throw std::runtime_error("DDS: " + what + " failed: " + dds_strretcode(rc) + " (" +
                             std::to_string(rc) + ")");
  }
}

/// One PointCloud2 writer and the sample it reuses: the field list and frame_id are set once,
/// the data buffer is sized once in prepare().
struct CloudWriter {
  CloudSelection selection = CloudSelection::kKept;
  const char* name = "";
  std::uint16_t record_channel = 0;
  dds_entity_t topic = 0;
  dds_entity_t writer = 0;
  sensor_msgs_msg_dds__PointCloud2_ sample{};
  std::array<sensor_msgs_msg_dds__PointField_, std::size(kCloudFields)> fields{};
  std::vector<std::uint8_t> data;
};

}  // namespace

std::string dds_topic_name(const std::string& prefix, const std::string& name) {
  return "rt/" + prefix + "/" + name;
}

void keep_dds_samples_in_heap() noexcept {
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
}

const char* point_cloud2_type_name() noexcept {
  return sensor_msgs_msg_dds__PointCloud2__desc.m_typename;
}

struct DdsPublisher::Impl {
  dds_entity_t participant = 0;
  std::vector<CloudWriter> clouds;  // reserved up front: samples point into their own members
  dds_entity_t status_topic = 0;
  dds_entity_t status_writer = 0;
  Recorder* recorder = nullptr;
  std::uint16_t status_channel = 0;
  std::string frame_id;
  CloudLayout layout = CloudLayout::kOrganized;
  // Written by publish(), read by publish_status() on another thread: the count is written
  // after the stamp and read on both sides of it, so a pair read while it changes is retried.
  std::atomic<std::uint64_t> frames_sent{0};
  std::atomic<std::int64_t> last_stamp_ns{0};

  ~Impl() {
    if (participant > 0) dds_delete(participant);  // deletes topics and writers with it
  }
};

DdsPublisher::DdsPublisher(const DdsConfig& config, TimeSource time_source)
    : config_(config), time_source_(time_source), impl_(std::make_unique<Impl>()) {
  Impl& impl = *impl_;
  impl.frame_id = config.frame_id;
  impl.layout = config.layout;
  if (!config.cyclone_config.empty()) {
    // A file path or inline XML. The domain may already exist in this process (another
    // publisher, a subscriber in a test): then the existing one is used as is.
    std::string xml = config.cyclone_config;
    if (xml.front() != '<' && xml.rfind("file://", 0) != 0) xml = "file://" + xml;
    const dds_entity_t domain = dds_create_domain(config.domain, xml.c_str());
    if (domain < 0 && domain != DDS_RETCODE_PRECONDITION_NOT_MET) {
      check(domain,
            "creating domain " + std::to_string(config.domain) + " with " + config.cyclone_config);
    }
  }
  dds_qos_t* pqos = dds_create_qos();
  // rmw_cyclonedds puts the security enclave here; ROS tools use it to name the node.
  static constexpr char kUserData[] = "enclave=/;";
  dds_qset_userdata(pqos, kUserData, sizeof(kUserData) - 1);
  impl.participant = dds_create_participant(config.domain, pqos, nullptr);
  dds_delete_qos(pqos);
  check(impl.participant, "creating the participant in domain " + std::to_string(config.domain) +
                              " (check CYCLONEDDS_URI / dds.cyclone_config)");

  dds_qos_t* wqos = dds_create_qos();
  dds_qset_reliability(wqos, DDS_RELIABILITY_RELIABLE,
                       static_cast<dds_duration_t>(config.max_blocking_ms * 1e6));
  dds_qset_durability(wqos, DDS_DURABILITY_VOLATILE);
  dds_qset_history(wqos, DDS_HISTORY_KEEP_LAST, 1);
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(wqos, 1, xcdr1);

  struct Wanted {
    bool on;
    const char* name;
    CloudSelection selection;
  };
  const Wanted wanted[] = {{config.points, "points", CloudSelection::kKept},
                           {config.points_raw, "points_raw", CloudSelection::kAll},
                           {config.points_snow, "points_snow", CloudSelection::kRemoved}};
  impl.clouds.reserve(3);
  try {
    for (const auto& w : wanted) {
      if (!w.on) continue;
      CloudWriter& cw = impl.clouds.emplace_back();
      cw.selection = w.selection;
      cw.name = w.name;
      const std::string topic = dds_topic_name(config.prefix, w.name);
      cw.topic = dds_create_topic(impl.participant, &sensor_msgs_msg_dds__PointCloud2__desc,
                                  topic.c_str(), nullptr, nullptr);
      check(cw.topic, "creating topic " + topic);
      cw.writer = dds_create_writer(impl.participant, cw.topic, wqos, nullptr);
      check(cw.writer, "creating the writer of " + topic);
      for (std::size_t i = 0; i < std::size(kCloudFields); ++i) {
        cw.fields[i].name = const_cast<char*>(kCloudFields[i].name);
        cw.fields[i].offset = kCloudFields[i].offset;
        cw.fields[i].datatype = kCloudFields[i].datatype;
        cw.fields[i].count = kCloudFields[i].count;
      }
      cw.sample.header.frame_id = impl.frame_id.data();
      cw.sample.fields._buffer = cw.fields.data();
      cw.sample.fields._length = static_cast<std::uint32_t>(cw.fields.size());
      cw.sample.fields._maximum = static_cast<std::uint32_t>(cw.fields.size());
      cw.sample.fields._release = false;
      cw.sample.is_bigendian = false;
      cw.sample.point_step = kPointStep;
      cw.sample.data._release = false;
    }
    if (config.status) {
      const std::string topic = dds_topic_name(config.prefix, "status");
      impl.status_topic = dds_create_topic(impl.participant, &ldn_msg_dds__PipelineStatus__desc,
                                           topic.c_str(), nullptr, nullptr);
      check(impl.status_topic, "creating topic " + topic);
      impl.status_writer = dds_create_writer(impl.participant, impl.status_topic, wqos, nullptr);
      check(impl.status_writer, "creating the writer of " + topic);
    }
  } catch (...) {
    dds_delete_qos(wqos);
    throw;
  }
  dds_delete_qos(wqos);
}

DdsPublisher::~DdsPublisher() = default;

void DdsPublisher::prepare(const core::RangeImageGeometry& geometry) {
  for (auto& cw : impl_->clouds) {
    cw.data.assign(max_cloud_bytes(geometry), 0);
    cw.sample.data._buffer = cw.data.data();
    cw.sample.data._maximum = static_cast<std::uint32_t>(cw.data.size());
    cw.sample.data._length = 0;
  }
}

PublishStatus DdsPublisher::publish(const core::RangeImage& frame,
                                    const FilterResult& result) noexcept {
  PublishStatus status = PublishStatus::kOk;
  const std::int64_t stamp = frame_stamp_ns(frame.info, time_source_);
  // Time_ is {int32 sec, uint32 nanosec} with nanosec in [0, 1e9) also for times before 1970.
  std::int64_t sec = stamp / 1'000'000'000;
  std::int64_t nsec = stamp % 1'000'000'000;
  if (nsec < 0) {
    nsec += 1'000'000'000;
    --sec;
  }
  for (auto& cw : impl_->clouds) {
    const CloudShape shape =
        fill_cloud(frame, result, cw.selection, impl_->layout, std::span<std::uint8_t>(cw.data));
    if (shape.height == 0 && shape.width == 0) {
      status = PublishStatus::kError;  // not prepared for this geometry
      continue;
    }
    auto& s = cw.sample;
    s.header.stamp.sec = static_cast<std::int32_t>(sec);
    s.header.stamp.nanosec = static_cast<std::uint32_t>(nsec);
    s.height = shape.height;
    s.width = shape.width;
    s.row_step = shape.width * kPointStep;
    s.data._length = static_cast<std::uint32_t>(shape.bytes);
    s.is_dense = impl_->layout == CloudLayout::kDense;
    const dds_return_t rc = dds_write(cw.writer, &s);
    if (rc == DDS_RETCODE_OK && impl_->recorder != nullptr) {
      (void)impl_->recorder->record(Recorder::Lane::kClouds, cw.record_channel, &s,
                                    sensor_msgs_msg_dds__PointCloud2__desc, stamp);
    }
    if (rc == DDS_RETCODE_TIMEOUT) {
      if (status == PublishStatus::kOk) status = PublishStatus::kTimeout;
    } else if (rc < 0) {
      status = PublishStatus::kError;
    }
  }
  impl_->last_stamp_ns.store(stamp, std::memory_order_relaxed);
  impl_->frames_sent.fetch_add(1, std::memory_order_release);
  return status;
}

void DdsPublisher::publish_status(const PipelineSnapshot& snap) noexcept {
  if (impl_->status_writer <= 0) return;
  ldn_msg_dds__PipelineStatus_ s{};
  const auto now = std::chrono::system_clock::now().time_since_epoch();
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(now).count();
  s.stamp.sec = static_cast<std::int32_t>(ns / 1'000'000'000);
  s.stamp.nanosec = static_cast<std::uint32_t>(ns % 1'000'000'000);
  s.frame_id = impl_->frame_id.data();
  s.packets = snap.packets;
  s.kernel_drops = snap.kernel_drops;
  s.ring_drops = snap.ring_drops;
  s.packets_lost = snap.packets_lost;
  s.packets_rejected = snap.packets_rejected;
  s.frames_assembled = snap.frames_assembled;
  s.frames_partial = snap.frames_partial;
  s.frames_dropped = snap.frames_dropped;
  s.frames_filtered = snap.frames_filtered;
  s.frames_published = snap.frames_published;
  s.publish_timeouts = snap.publish_timeouts;
  s.deadline_misses = snap.deadline_misses;
  s.consecutive_misses = snap.consecutive_misses;
  s.degraded = snap.degraded;
  s.degraded_switches = snap.degraded_switches;
  std::uint64_t sent = 0;
  std::int64_t last = 0;
  do {
    sent = impl_->frames_sent.load(std::memory_order_acquire);
    last = impl_->last_stamp_ns.load(std::memory_order_acquire);
  } while (sent != impl_->frames_sent.load(std::memory_order_acquire));
  s.frames_sent = sent;
  s.last_frame_stamp.sec = static_cast<std::int32_t>(last / 1'000'000'000);
  s.last_frame_stamp.nanosec = static_cast<std::uint32_t>(last % 1'000'000'000);
  constexpr auto kStages = static_cast<std::size_t>(Stage::kCount);
  std::array<ldn_msg_dds__StageLatency_, kStages> latencies{};
  for (std::size_t i = 0; i < kStages; ++i) {
    latencies[i].stage = const_cast<char*>(to_string(static_cast<Stage>(i)));
    latencies[i].samples = snap.latency[i].samples;
    latencies[i].p50_ms = static_cast<float>(snap.latency[i].p50_ms);
    latencies[i].p99_ms = static_cast<float>(snap.latency[i].p99_ms);
    latencies[i].max_ms = static_cast<float>(snap.latency[i].max_ms);
  }
  s.latencies._buffer = latencies.data();
  s.latencies._length = static_cast<std::uint32_t>(kStages);
  s.latencies._maximum = static_cast<std::uint32_t>(kStages);
  s.latencies._release = false;
  if (dds_write(impl_->status_writer, &s) == DDS_RETCODE_OK && impl_->recorder != nullptr) {
    (void)impl_->recorder->record(Recorder::Lane::kStatus, impl_->status_channel, &s,
                                  ldn_msg_dds__PipelineStatus__desc, ns);
  }
}

void DdsPublisher::record_to(Recorder& recorder) {
  // The writers' QoS as rosbag2 (Humble and later) records it, so that `ros2 bag play`
  // offers the same: KEEP_LAST (1) depth 1, RELIABLE (1), VOLATILE (2), AUTOMATIC liveliness,
  // infinite durations.
  static constexpr char kInfinite[] = "\n    sec: 2147483647\n    nsec: 4294967295";
  const std::map<std::string, std::string> metadata = {
      {"offered_qos_profiles",
       std::string("- history: 1\n  depth: 1\n  reliability: 1\n  durability: 2\n  deadline:") +
           kInfinite + "\n  lifespan:" + kInfinite +
           "\n  liveliness: 1\n  liveliness_lease_duration:" + kInfinite +
           "\n  avoid_ros_namespace_conventions: false"}};
  const std::string ros_prefix = "/" + config_.prefix + "/";
  for (auto& cw : impl_->clouds) {
    cw.record_channel = recorder.add_channel(ros_prefix + cw.name, point_cloud2_definition().name,
                                             point_cloud2_definition().text, metadata);
  }
  if (impl_->status_writer > 0) {
    impl_->status_channel = recorder.add_channel(ros_prefix + "status",
                                                 pipeline_status_definition().name,
                                                 pipeline_status_definition().text, metadata);
  }
  impl_->recorder = &recorder;
}

std::uint32_t DdsPublisher::matched_readers() const noexcept {
  if (impl_->clouds.empty()) return 0;
  dds_publication_matched_status_t st{};
  if (dds_get_publication_matched_status(impl_->clouds.front().writer, &st) < 0) return 0;
  return st.current_count;
}

bool DdsPublisher::wait_for_readers(std::uint32_t count, std::chrono::milliseconds timeout) const {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (matched_readers() < count) {
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

}  // namespace ldn::rt
