#pragma once
/// @file recorder.hpp
/// @brief Records the published topics to an MCAP file (mcap_writer.hpp) on its own thread.
///
/// The publisher hands every sample it writes to record(): the sample is serialized there by
/// Cyclone's own CDR stream writer with the type's descriptor (the serializer dds_write runs),
/// into a pre-allocated slot, with the encapsulation header and padding the DDS payload
/// carries, so the recorded bytes are the bytes on the wire. The slot goes to the recorder
/// thread through a bounded ring; when the disk is slow and every slot is taken, the sample is
/// dropped and counted, and the caller never waits.
///
/// Two lanes, one per producer thread: clouds (the publish thread) and status (the thread
/// that publishes status), each with its own slots and single-producer rings.
/// Schemas: encoding "ros2msg" (message_definitions.hpp); messages: encoding "cdr".
/// log_time is the publish time (system clock), publish_time the sample's header stamp.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <thread>

#include "ldn/rt/mcap_writer.hpp"

struct dds_topic_descriptor;

namespace ldn::rt {

struct RecorderOptions {
  std::filesystem::path path;
  McapCompression compression = McapCompression::kZstd;
  std::uint32_t cloud_slots = 8;  ///< clouds that may wait for the disk
  std::uint32_t status_slots = 4;
  std::size_t cloud_slot_bytes = 4u << 20;  ///< initial size of a cloud slot (grows if needed)
  /// How long stop() keeps writing what is still queued. On a disk slower than the stream the
  /// queue can hold minutes of writing; past this limit the rest is dropped and counted
  /// (RecorderStats::dropped_at_stop) and the file is closed, so a stop never hangs on it.
  std::chrono::milliseconds stop_drain_limit{10'000};
};

struct RecorderStats {
  std::uint64_t messages = 0;        ///< written to the file
  std::uint64_t clouds = 0;          ///< of which clouds
  std::uint64_t dropped = 0;         ///< not recorded: no free slot (slow disk) or write error
  std::uint64_t clouds_dropped = 0;  ///< of which clouds
  /// Of the dropped: queued when stop() was called, and not written within its drain limit.
  std::uint64_t dropped_at_stop = 0;
  std::uint64_t chunks = 0;
  std::uint64_t bytes = 0;
  std::uint64_t thread_cpu_ns = 0;     ///< the recorder thread (compression, CRCs, writes)
  std::uint64_t serialize_cpu_ns = 0;  ///< in record(), on the producer threads
  std::string error;                   ///< the first write error, empty if none
};

class Recorder {
 public:
  enum class Lane : std::uint8_t { kClouds, kStatus };

  /// Creates the file (and writes its header). @throw std::runtime_error naming the file.
  explicit Recorder(const RecorderOptions& options);
  /// Stops (as stop()) if running.
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  /// Before start(): a channel for ROS topic `topic` ("/lidar/points") of a
  /// message_definitions.hpp type, with channel metadata (rosbag2 reads
  /// "offered_qos_profiles" from it). Returns its id for record().
  std::uint16_t add_channel(const std::string& topic, const std::string& type_name,
                            const std::string& definition,
                            const std::map<std::string, std::string>& metadata = {});

  void start();
  /// Records what is queued, closes the file and joins the thread. Idempotent.
  void stop();

  /// Serializes `sample` (of `descriptor`'s type) into a free slot of `lane` and queues it.
  /// noexcept, allocation-free once the slots are big enough. Returns false when dropped.
  /// One thread per lane.
  bool record(Lane lane, std::uint16_t channel, const void* sample,
              const dds_topic_descriptor& descriptor, std::int64_t publish_time_ns) noexcept;

  /// Safe from any thread at any time.
  [[nodiscard]] RecorderStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ldn::rt
