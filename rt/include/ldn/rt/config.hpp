#pragma once
/// @file config.hpp
/// @brief The YAML configuration of a pipeline run (`config/*.yaml`).
///
/// Defaults live in the shipped config files; the code only validates. Parsing is strict:
/// an unknown key, a value of the wrong type or out of range is an error whose message names
/// the file and the full key path (e.g. `vlp16.yaml: pipeline.deadline_ms: must be >= 0`).
/// Loading happens before any real-time thread starts.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "ldn/core/filters/classical.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/range_image.hpp"
#include "ldn/rt/filter.hpp"

namespace ldn::rt {

/// sensor.time_source: which clock header stamps follow.
enum class TimeSource : std::uint8_t {
  /// Host receive time of the frame's first packet (FrameInfo::receive_time_ns), as
  /// ros-drivers/velodyne and ouster-ros stamp without PTP/GPS: live it is wall time.
  kReceive,
  /// The sensor's own packet time (FrameInfo::start_time_ns): Velodyne µs past the hour with
  /// the hour from the receive time, Ouster nanosecond timestamps. Wall time only when the
  /// sensor is synchronised (PTP, GPS/PPS).
  kSensor,
};

struct SensorConfig {
  std::string model = "auto";                   ///< "auto" or a model name ("VLP-16", "OS-1-64")
  std::filesystem::path calibration;            ///< Velodyne calibration (db.xml / YAML); optional
  std::filesystem::path metadata;               ///< Ouster metadata JSON; required for Ouster
  std::string address = "0.0.0.0";              ///< local address to bind
  std::uint16_t port = 2368;                    ///< UDP port of the lidar packets
  std::optional<std::uint32_t> source_address;  ///< accept only this sender (host order)
  double cut_angle_deg = 0.0;
  std::string return_mode = "auto";               ///< auto, strongest, last, dual
  std::optional<double> rpm;                      ///< Velodyne only; empty = estimated
  std::uint32_t receive_buffer_bytes = 8u << 20;  ///< SO_RCVBUF request
  double gap_timeout_s = 0.2;
  TimeSource time_source = TimeSource::kReceive;
};

/// filter.type. The classical types (dror .. freespace+dror) are core::filters filters run
/// through ClassicalFilter.
enum class FilterType : std::uint8_t {
  kPassThrough,
  kDror,
  kDsor,
  kLior,
  kFreeSpace,
  kFreeSpaceDror,
  kDenoiseNet,
};
struct FilterConfig {
  FilterType type = FilterType::kPassThrough;
  std::filesystem::path model;  ///< 4DenoiseNet weights (type 4dn)
  /// fp32, or int8 with a model made by `lidar-denoise quantize` (checked when the model is
  /// loaded).
  core::nn::Precision precision = core::nn::Precision::kFp32;
  /// native: the project's own allocation-free kernels; onednn is faster on some CPUs but
  /// allocates inside the library on every convolution.
  core::nn::Backend backend = core::nn::Backend::kNative;
  std::uint32_t threads = 1;
  double threshold = 0.5;  ///< core::nn::is_snow(): removed when P(snow) is above it
  /// Models that read intensity: core::nn::EngineConfig::intensity_scale (1: the drivers'
  /// reflectivity byte is the model's 0..255; 0: do not use the sensor's intensity).
  double intensity_scale = 1.0;
  /// Parameters of the classical filters, from the filter.dror, .dsor, .lior and .freespace
  /// sections (freespace+dror uses dror and freespace). `classical.dror` also configures the
  /// degraded-mode fallback.
  core::filters::FilterSettings classical;
};

enum class OverloadPolicy : std::uint8_t {
  kDropOldest,  ///< newest frame wins; the receive side never waits (live sensors)
  kBlock,       ///< later stages hold the source back (offline replay at maximum rate only)
};

struct StageConfig {
  int cpu = -1;      ///< CPU to pin the thread to; -1 = no affinity
  int priority = 0;  ///< SCHED_FIFO priority 1..99; 0 = normal scheduling
};

struct PipelineConfig {
  double deadline_ms = 0.0;  ///< frame completed → published; 0 = one frame period
  OverloadPolicy overload = OverloadPolicy::kDropOldest;
  std::uint32_t queue_depth = 1;  ///< frames that may wait before filter and publish
  std::uint32_t packet_ring_bytes = 16u << 20;
  bool degraded_enabled = false;
  std::uint32_t degraded_after_misses = 3;    ///< consecutive misses before switching
  std::uint32_t degraded_recover_after = 20;  ///< on-time frames in degraded mode before back
  double stats_period_s = 1.0;                ///< console report period; 0 = never
  StageConfig receive, assemble, filter, publish;
};

enum class CloudLayout : std::uint8_t { kOrganized, kDense };

struct DdsConfig {
  std::uint32_t domain = 0;
  std::string prefix = "lidar";  ///< ROS namespace of the topics, no leading/trailing '/'
  std::string frame_id = "lidar";
  bool points = true;
  bool points_raw = false;
  bool points_snow = false;
  bool status = true;
  CloudLayout layout = CloudLayout::kOrganized;
  double max_blocking_ms = 100.0;  ///< reliable write; a timeout counts as a dropped publish
  std::string cyclone_config;      ///< Cyclone XML file or inline XML; empty = CYCLONEDDS_URI
};

struct Config {
  SensorConfig sensor;
  FilterConfig filter;
  PipelineConfig pipeline;
  DdsConfig dds;
  std::filesystem::path source;  ///< the file it was loaded from (for messages)
};

/// Parses and validates a configuration file. Relative file paths inside it (calibration,
/// metadata, model, cyclone_config) are resolved against the file's directory.
/// @throw std::runtime_error("<file>: <key>: <problem>") for every problem found first.
[[nodiscard]] Config load_config(const std::filesystem::path& path);

/// Same from YAML text; `name` is used in messages and `base_dir` to resolve relative paths.
[[nodiscard]] Config parse_config(const std::string& yaml, const std::string& name,
                                  const std::filesystem::path& base_dir = {});

/// Checks what the file system must provide (model file, metadata, calibration) so that a
/// run fails before starting threads. @throw std::runtime_error naming the key and the path.
void check_files(const Config& config);

[[nodiscard]] const char* to_string(FilterType type) noexcept;
[[nodiscard]] const char* to_string(OverloadPolicy policy) noexcept;
[[nodiscard]] const char* to_string(TimeSource source) noexcept;
/// filter.type names ("passthrough", "dror", ..., "4dn"); empty for anything else.
[[nodiscard]] std::optional<FilterType> filter_type_from_name(std::string_view name) noexcept;
/// "receive" or "sensor"; empty for anything else.
[[nodiscard]] std::optional<TimeSource> time_source_from_name(std::string_view name) noexcept;

/// The header stamp of a frame under `source`.
[[nodiscard]] inline std::int64_t frame_stamp_ns(const core::FrameInfo& info,
                                                 TimeSource source) noexcept {
  return source == TimeSource::kReceive ? info.receive_time_ns : info.start_time_ns;
}

}  // namespace ldn::rt
