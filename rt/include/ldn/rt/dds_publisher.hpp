#pragma once
/// @file dds_publisher.hpp
/// @brief Publishing filtered frames as ROS 2 sensor_msgs/msg/PointCloud2 over Cyclone DDS.
///
/// Topics (ROS names under the configured prefix; DDS names get the "rt/" prefix ROS 2 uses):
/// <prefix>/points (cleaned), optional <prefix>/points_raw and <prefix>/points_snow, and
/// <prefix>/status (ldn::msg::PipelineStatus, project-defined). Writers are keyless, XCDR1,
/// RELIABLE + VOLATILE + KEEP_LAST 1 with a finite max_blocking_time: a write that times out is
/// reported as PublishStatus::kTimeout and counted as a dropped publish. The participant
/// carries USER_DATA "enclave=/;" as rmw_cyclonedds does.
///
/// header.stamp follows sensor.time_source (frame_stamp_ns()): the receive time of the frame's
/// first packet (default), or the sensor's time of its first firing; header.frame_id is the
/// configured frame_id.
///
/// Samples are built in place in pre-allocated buffers sized once in prepare(); publish()
/// allocates nothing itself (Cyclone allocates its serialised copy internally, with malloc).
/// Thread-safety: publish() from the publish thread, publish_status() from one other thread.
///
/// With record_to(), every sample written is also handed to a Recorder (an MCAP file), which
/// serializes it the way Cyclone does for the wire.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "ldn/rt/config.hpp"
#include "ldn/rt/publisher.hpp"
#include "ldn/rt/recorder.hpp"
#include "ldn/rt/stats.hpp"

namespace ldn::rt {

/// "rt/" + prefix + "/" + name: the DDS topic name of a ROS 2 topic.
[[nodiscard]] std::string dds_topic_name(const std::string& prefix, const std::string& name);

/// The DDS type name of sensor_msgs/msg/PointCloud2 ("sensor_msgs::msg::dds_::PointCloud2_").
[[nodiscard]] const char* point_cloud2_type_name() noexcept;

/// Cyclone mallocs a fresh serialised copy of every multi-MB sample: tells glibc to keep such
/// blocks in the heap instead of mmap/munmap per write (first-touch page faults cost ~10 ms
/// per sample otherwise). Process-wide; call once before publishing starts.
void keep_dds_samples_in_heap() noexcept;

class DdsPublisher final : public FramePublisher {
 public:
  /// Creates the participant (in config.domain, with config.cyclone_config when set, else
  /// CYCLONEDDS_URI), the topics and the writers.
  /// @throw std::runtime_error naming the DDS call and its return code.
  explicit DdsPublisher(const DdsConfig& config, TimeSource time_source = TimeSource::kReceive);
  ~DdsPublisher() override;
  DdsPublisher(const DdsPublisher&) = delete;
  DdsPublisher& operator=(const DdsPublisher&) = delete;

  void prepare(const core::RangeImageGeometry& geometry) override;
  using FramePublisher::publish;
  PublishStatus publish(const core::RangeImage& frame,
                        const FilterResult& result) noexcept override;

  /// Publishes a status sample (no-op when the status topic is off). Not for the RT threads:
  /// it builds a few strings.
  void publish_status(const PipelineSnapshot& snapshot) noexcept;

  /// Records every enabled topic ("/<prefix>/<name>") to `recorder` from now on. Before the
  /// recorder starts; the recorder must outlive the publishing.
  void record_to(Recorder& recorder);

  /// Readers matched on <prefix>/points.
  [[nodiscard]] std::uint32_t matched_readers() const noexcept;
  /// Waits until at least `count` readers matched <prefix>/points, or `timeout`. Returns
  /// whether they did.
  bool wait_for_readers(std::uint32_t count, std::chrono::milliseconds timeout) const;

  [[nodiscard]] const DdsConfig& config() const noexcept { return config_; }

 private:
  struct Impl;
  DdsConfig config_;
  TimeSource time_source_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ldn::rt
