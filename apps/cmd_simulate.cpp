// lidar-denoise simulate: labelled snowy scans, as a dataset and, optionally, as the sensor's own
// packets in a pcap (with a label sidecar). The clean geometry is a procedural street, the
// scans of a labelled dataset on disk (its own snow removed first) or the frames of a real,
// snow-free sensor capture.
//
// The Velodyne models (HDL-64E with a calibration file) and the Ouster models go through the
// drivers' encoder and decoder, so decoding the capture reproduces the simulated range images:
// training, evaluation and deployment see the same projection. HDL-64E without a calibration
// is the SnowyKITTI projection grid, written as it was simulated (no packets).

#include <strings.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "capture.hpp"
#include "commands.hpp"
#include "ldn/core/dataset/kitti.hpp"
#include "ldn/core/dataset/label_sidecar.hpp"
#include "ldn/core/nn/projection.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/ouster/decoder.hpp"
#include "ldn/drivers/ouster/encoder.hpp"
#include "ldn/drivers/ouster/metadata.hpp"
#include "ldn/drivers/velodyne/decoder.hpp"
#include "ldn/drivers/velodyne/encoder.hpp"
#include "ldn/sim/decoded_sensor.hpp"
#include "ldn/sim/raycast.hpp"
#include "ldn/sim/scene.hpp"
#include "ldn/sim/sensor_model.hpp"
#include "ldn/sim/simulated_metadata.hpp"
#include "ldn/sim/snow_clouds.hpp"
#include "ldn/sim/snowfall.hpp"
#include "progress.hpp"

namespace ldn::apps {
namespace {

namespace velodyne = drivers::velodyne;
namespace ouster = drivers::ouster;

struct SimulateArgs {
  std::string scene = "procedural";
  std::string sensor = "VLP-32C";
  double snowfall_rate = 1.5;
  double terminal_velocity = 1.5;
  std::string snow = "physics";  ///< physics (isolated flakes), clustered (snow clouds) or both
  std::uint32_t frames = 5;
  std::uint64_t seed = 1;
  double speed = 8.0;
  double turn_deg = 0.0;
  std::uint32_t pedestrians = 8;          ///< people walking on the sidewalks (procedural scenes)
  std::string return_mode = "strongest";  ///< Velodyne procedural captures: strongest or dual
  std::string out;
  std::string pcap;
  std::string calibration;  ///< HDL-64E: the Velodyne calibration of the simulated unit
  bool json = false;
  // Dataset and capture scenes (--scene dir, --scene capture).
  std::string input;
  std::uint32_t start = 0;
  std::optional<std::uint16_t> input_snow_label;  ///< unset: the layout's own snow class
  std::vector<std::string> metadata;              ///< capture scenes: Ouster sensor metadata
  /// Scene-specific options given on the command line, not defaulted (for a clear error when
  /// the chosen scene does not use one).
  std::vector<std::string> given;
};

/// A sensor the simulator renders; `velodyne` is set for the Velodyne models it writes as
/// packets (HDL-64E only with a calibration), `ouster` for the Ouster models.
struct SensorChoice {
  sim::SensorKind kind;
  std::optional<velodyne::Model> velodyne;
  bool ouster = false;
  [[nodiscard]] bool packets() const noexcept { return velodyne.has_value() || ouster; }
};

SensorChoice sensor_choice(const std::string& name, bool has_calibration) {
  const auto model = velodyne::model_from_name(name);
  if (model == velodyne::Model::kVlp16) return {sim::SensorKind::kVlp16, *model};
  if (model == velodyne::Model::kVlp32c) return {sim::SensorKind::kVlp32c, *model};
  if (model == velodyne::Model::kVls128) return {sim::SensorKind::kVls128, *model};
  if (strcasecmp(name.c_str(), "HDL-64E") == 0) {
    // The simulated unit is an S3: its calibration decides the beams, the S3 the packet layout.
    if (has_calibration) return {sim::SensorKind::kHdl64e, velodyne::Model::kHdl64eS3};
    return {sim::SensorKind::kHdl64e, std::nullopt};
  }
  if (strcasecmp(name.c_str(), "OS-1-64") == 0) {
    return {sim::SensorKind::kOs1_64, std::nullopt, true};
  }
  if (strcasecmp(name.c_str(), "OS-1-128") == 0) {
    return {sim::SensorKind::kOs1_128, std::nullopt, true};
  }
  throw std::runtime_error("simulate: sensor '" + name +
                           "' is not supported (supported: VLP-16, VLP-32C, VLS-128, HDL-64E, "
                           "OS-1-64, OS-1-128)");
}

/// Seed of the snow of frame `frame`: every frame gets its own flakes.
std::uint64_t frame_seed(std::uint64_t seed, std::uint64_t frame) {
  return seed * 1000003ULL + frame;
}

sim::Snowfall make_snowfall(const SimulateArgs& args, const sim::SensorModel& sensor) {
  sim::SnowfallParams params;
  params.rate_mm_h = args.snowfall_rate;
  params.terminal_velocity_m_s = args.terminal_velocity;
  params.validate();
  auto pool = std::make_shared<const sim::FlakePool>(params, 8, args.seed);
  return sim::Snowfall(sensor, pool);
}

/// Throws for a --snow mode that is not physics, clustered or both.
void check_snow_mode(const std::string& mode) {
  if (mode != "physics" && mode != "clustered" && mode != "both") {
    throw std::runtime_error("simulate: --snow '" + mode +
                             "' is not supported (supported: physics, clustered, both)");
  }
}

/// The snow of --snow: the physics model's isolated flakes, the snow clouds of a moving car, or
/// both (flakes first, then the clouds in front of whatever the flakes left). Clouds are one
/// drive's: seeded by --seed and moved on by each frame's time, so consecutive frames see the
/// same clouds; flakes are new in every frame (frame_seed).
class SnowModels {
 public:
  /// `args.snow` must have passed check_snow_mode; `cloud_config` and `cloud_sensor` (the
  /// flakes' sensor when not given) are used when the mode has clouds.
  SnowModels(const SimulateArgs& args, const sim::SensorModel& sensor,
             const sim::SnowCloudConfig& cloud_config,
             const sim::SensorModel* cloud_sensor = nullptr)
      : seed_(args.seed) {
    if (args.snow != "clustered") flakes_.emplace(make_snowfall(args, sensor));
    if (args.snow != "physics") {
      clouds_.emplace(cloud_sensor != nullptr ? *cloud_sensor : sensor, cloud_config);
    }
  }

  [[nodiscard]] bool has_clouds() const noexcept { return clouds_.has_value(); }

  /// Snows `image` (frame `frame`, taken at `time_s`); `snow` (one entry per pixel of every
  /// layer) receives kLabelSnow where the snow is. Returns false when the image does not have
  /// the sensor's grid.
  bool apply(core::RangeImage& image, std::uint64_t frame, double time_s,
             std::span<std::uint8_t> snow) {
    if (flakes_) {
      if (!flakes_->apply(image, frame_seed(seed_, frame), {}, snow, flake_scratch_)) return false;
    } else {
      std::fill(snow.begin(), snow.end(), sim::kLabelNotSnow);
    }
    return !clouds_ || clouds_->apply(image, seed_, time_s, {}, snow, *cloud_scratch_);
  }

  /// Point-list version (datasets): `after` starts as the clean points and ends as the snowy
  /// ones; `snow` and `source` (index into the clean points; SnowClouds::kNoSource for snow in
  /// an empty beam) get one entry per output point. Returns the clean points lost.
  std::size_t apply(std::span<const sim::SimPoint> before, std::vector<sim::SimPoint>& after,
                    std::uint64_t frame, double time_s, std::vector<std::uint8_t>& snow,
                    std::vector<std::size_t>& source);

 private:
  std::uint64_t seed_;
  std::optional<sim::Snowfall> flakes_;
  std::optional<sim::SnowClouds> clouds_;
  sim::SnowfallScratch flake_scratch_;
  std::unique_ptr<sim::SnowCloudScratch> cloud_scratch_ = std::make_unique<sim::SnowCloudScratch>();
};

/// The order in which a vendor's dual-return data names the two echoes of a firing: Velodyne
/// sends the strongest and the last, the Ouster DUAL profiles the stronger echo first (measured
/// on a real OS-0-32 capture).
sim::DualReturnNaming echo_naming(std::string_view vendor) noexcept {
  return vendor == "ouster" ? sim::DualReturnNaming::kFirstSecond
                            : sim::DualReturnNaming::kStrongestLast;
}

/// Clouds for a procedural scene: the ego speed and sensor height of that scene, and the order in
/// which the sensor names the two echoes of a dual-return firing.
sim::SnowCloudConfig procedural_clouds(
    const SimulateArgs& args,
    sim::DualReturnNaming naming = sim::DualReturnNaming::kStrongestLast) {
  sim::SnowCloudConfig config;
  config.ego_speed_m_s = args.speed;
  config.dual_naming = naming;
  config.sensor_height_m = sim::SceneConfig{}.sensor_height_m;
  config.validate();
  return config;
}

sim::Scene make_procedural_scene(const SimulateArgs& args, double rate_hz) {
  sim::SceneConfig scene_config;
  scene_config.seed = args.seed;
  scene_config.ego_speed_m_s = args.speed;
  scene_config.turn_angle_rad = args.turn_deg * M_PI / 180.0;
  scene_config.pedestrians = args.pedestrians;
  scene_config.duration_s = args.frames / rate_hz + 1.0;
  return sim::Scene(scene_config);
}

std::filesystem::path output_sequence(const SimulateArgs& args) {
  const std::filesystem::path sequence = std::filesystem::path(args.out) / "sequences" / "00";
  std::filesystem::create_directories(sequence);
  return sequence;
}

/// SemanticKITTI class ids for the scene's classes (falling snow is kSemanticKittiFallingSnow).
std::uint32_t semantic_kitti_label(sim::SemanticClass c) {
  switch (c) {
    case sim::SemanticClass::kRoad: return 40;
    case sim::SemanticClass::kSidewalk: return 48;
    case sim::SemanticClass::kTerrain: return 72;
    case sim::SemanticClass::kBuilding: return 50;
    case sim::SemanticClass::kCar: return 10;
    case sim::SemanticClass::kPole: return 80;
    case sim::SemanticClass::kSign: return 81;
    case sim::SemanticClass::kVegetation: return 70;
    case sim::SemanticClass::kPedestrian: return 30;
    default: return 0;
  }
}

constexpr std::uint32_t kSnowLabel = core::dataset::kSemanticKittiFallingSnow;

/// Label word of a simulated return: snow, or the class of the surface it hit.
std::uint32_t pixel_label(std::uint8_t snow, sim::SemanticClass semantic) {
  return snow != 0 ? kSnowLabel : semantic_kitti_label(semantic);
}

/// Every rotation rendered and snowed on the sensor's grid, with the label word of each pixel.
struct SimulatedFrames {
  std::vector<core::RangeImage> images;
  std::vector<std::vector<std::uint32_t>> labels;
};

/// `clean` (one layer, as the raycaster renders it) as layer 0 of a two-layer image of
/// `geometry`: each return the one echo of its firing (Velodyne dual: strongest = last; Ouster
/// DUAL: the first return, the second empty).
void as_dual_return_image(const core::RangeImage& clean, const core::RangeImageGeometry& geometry,
                          core::RangeImage& out) {
  out.allocate(geometry);
  out.info = clean.info;
  for (std::uint32_t c = 0; c < geometry.cols; ++c) {
    if (clean.column_valid[c] != 0) out.set_column(c, clean.column_time_ns[c]);
  }
  for (std::size_t p = 0; p < clean.geometry().pixels(); ++p) {
    if (!clean.valid(p)) continue;
    out.set_pixel(p, clean.range_m[p], clean.x_m[p], clean.y_m[p], clean.z_m[p], clean.intensity[p],
                  core::ReturnType::kBoth, clean.time_offset_ns[p]);
  }
}

SimulatedFrames render_frames(
    const SimulateArgs& args, const sim::SensorModel& sensor,
    const core::RangeImageGeometry& geometry,
    sim::DualReturnNaming naming = sim::DualReturnNaming::kStrongestLast) {
  const sim::Scene scene = make_procedural_scene(args, sensor.rate_hz);
  sim::Raycaster raycaster(scene, sensor);
  SnowModels snow_models(args, sensor, procedural_clouds(args, naming));

  const std::size_t pixels = geometry.pixels_per_layer();
  SimulatedFrames simulated;
  simulated.images.resize(args.frames);
  simulated.labels.resize(args.frames);
  std::vector<sim::SemanticClass> semantic(pixels);
  std::vector<std::uint32_t> instance(pixels);
  std::vector<std::uint8_t> snow(geometry.pixels());
  core::RangeImage clean;  // dual return: the raycaster's one layer
  ProgressBar progress("simulating", args.frames);
  for (std::uint32_t f = 0; f < args.frames; ++f) {
    core::RangeImage& image = simulated.images[f];
    if (geometry.layers == 1) {
      image.allocate(geometry);
      raycaster.render(f, image, semantic, instance);
    } else {
      raycaster.render(f, clean, semantic, instance);
      as_dual_return_image(clean, geometry, image);
    }
    snow_models.apply(image, f, static_cast<double>(image.info.start_time_ns) * 1e-9, snow);
    // A second layer's return is snow or the surface its pixel's first return hid.
    auto& labels = simulated.labels[f];
    labels.assign(geometry.pixels(), 0);
    for (std::size_t p = 0; p < geometry.pixels(); ++p) {
      if (image.valid(p)) labels[p] = pixel_label(snow[p], semantic[p % pixels]);
    }
    progress.update(f + 1);
  }
  progress.finish();
  return simulated;
}

/// Collects the complete frames of the capture's first sensor, as the decoder releases them.
drivers::FrameCollector complete_frames() {
  drivers::FrameCollector collector;
  collector.complete_only = true;
  collector.sensor_id = 0;
  return collector;
}

struct LabelledCapture {
  std::vector<std::vector<std::uint8_t>> sidecar;
  std::size_t snow_points = 0, total_points = 0, unmatched = 0;
};

/// Writes the dataset from the decoded frames. Labels follow the points: a decoded return takes
/// the label of the simulated return of the same row with the same range in its column or the
/// nearest ones (the Velodyne decoder moves a return a column on when timing jitter puts two
/// firings into one column).
LabelledCapture write_decoded_dataset(const SimulateArgs& args, const SimulatedFrames& simulated,
                                      const std::vector<core::RangeImage>& decoded,
                                      const core::RangeImageGeometry& geometry,
                                      const drivers::DecoderStats& stats) {
  if (decoded.size() != args.frames) {
    throw std::runtime_error("simulate: the decoder released " + std::to_string(decoded.size()) +
                             " complete frames for " + std::to_string(args.frames) +
                             " simulated rotations (packets: " + std::to_string(stats.packets) +
                             " fed, " + std::to_string(stats.packets_decoded) + " decoded, " +
                             std::to_string(stats.packets_rejected) + " rejected, " +
                             std::to_string(stats.packets_stale) + " stale, " +
                             std::to_string(stats.packets_lost) +
                             " lost; frames: " + std::to_string(stats.frames_partial) +
                             " partial, " + std::to_string(stats.frames_dropped) + " dropped)");
  }
  const std::filesystem::path sequence = output_sequence(args);
  LabelledCapture out;
  constexpr int kSearchColumns = 2;
  for (std::uint32_t f = 0; f < args.frames; ++f) {
    const core::RangeImage& image = decoded[f];
    const core::RangeImage& source = simulated.images[f];
    if (image.layers() != geometry.layers || source.layers() != geometry.layers) {
      throw std::runtime_error("simulate: the decoder released " + std::to_string(image.layers()) +
                               " return layers for " + std::to_string(geometry.layers) +
                               " simulated");
    }
    std::vector<core::nn::Point> points;
    std::vector<std::uint32_t> labels;
    std::vector<std::uint8_t> pixel_labels(geometry.pixels(), 0);
    for (std::uint32_t layer = 0; layer < geometry.layers; ++layer) {
      for (std::uint32_t r = 0; r < geometry.rows; ++r) {
        for (std::uint32_t c = 0; c < geometry.cols; ++c) {
          const std::size_t p = image.index(layer, r, c);
          if (!image.valid(p)) continue;
          std::uint32_t label = 0;
          float best = 0.01f;  // a different return is never within a centimetre by accident
          for (int dc = 0; dc <= kSearchColumns && label == 0; ++dc) {
            for (const int sign : {1, -1}) {
              const auto col = static_cast<std::uint32_t>(
                  (static_cast<int>(c) + sign * dc + static_cast<int>(geometry.cols)) %
                  static_cast<int>(geometry.cols));
              const std::size_t q = source.index(layer, r, col);
              const float error = std::abs(source.range_m[q] - image.range_m[p]);
              if (source.valid(q) && error < best) {
                best = error;
                label = simulated.labels[f][q];
              }
              if (dc == 0) break;
            }
          }
          if (label == 0) {
            ++out.unmatched;
            continue;  // counted and left out of the dataset rather than guessed
          }
          points.push_back({image.x_m[p], image.y_m[p], image.z_m[p], image.intensity[p]});
          labels.push_back(label);
          pixel_labels[p] = label == kSnowLabel ? 2 : 1;
          out.snow_points += label == kSnowLabel;
        }
      }
    }
    out.total_points += points.size();
    core::dataset::write_scan(sequence, core::dataset::Layout::kSemanticKitti, f, points, labels);
    out.sidecar.push_back(std::move(pixel_labels));
  }
  return out;
}

/// What every scene reports about the dataset it wrote.
nlohmann::json dataset_report(const SimulateArgs& args, const std::string& sensor_name,
                              const core::RangeImageGeometry& geometry, std::size_t points,
                              std::size_t snow_points) {
  return {{"frames", args.frames},
          {"scene", args.scene},
          {"snow", args.snow},
          {"sensor", sensor_name},
          {"rows", geometry.rows},
          {"columns", geometry.cols},
          {"points", points},
          {"snow_points", snow_points},
          {"dataset", output_sequence(args).string()}};
}

nlohmann::json capture_report(const SimulateArgs& args, const std::string& sensor_name,
                              const core::RangeImageGeometry& geometry,
                              const LabelledCapture& capture) {
  nlohmann::json report =
      dataset_report(args, sensor_name, geometry, capture.total_points, capture.snow_points);
  report["points_unmatched"] = capture.unmatched;
  return report;
}

/// Points and snow points of one written scan.
struct ScanCounts {
  std::size_t points = 0, snow_points = 0;
};

/// Writes every return of the image's first `layers` layers as frame `frame` of `sequence`, with
/// the label word `label_of(pixel)`.
template <typename LabelOf>
ScanCounts write_image_scan(const std::filesystem::path& sequence, std::uint32_t frame,
                            const core::RangeImage& image, LabelOf&& label_of,
                            std::uint32_t layers = 1) {
  std::vector<core::nn::Point> points;
  std::vector<std::uint32_t> labels;
  ScanCounts counts;
  const std::size_t end = image.geometry().pixels_per_layer() * std::min(layers, image.layers());
  for (std::size_t p = 0; p < end; ++p) {
    if (!image.valid(p)) continue;
    points.push_back({image.x_m[p], image.y_m[p], image.z_m[p], image.intensity[p]});
    labels.push_back(label_of(p));
    counts.snow_points += labels.back() == kSnowLabel;
  }
  counts.points = points.size();
  core::dataset::write_scan(sequence, core::dataset::Layout::kSemanticKitti, frame, points, labels);
  return counts;
}

/// Absolute time of the first packet of a simulated capture.
constexpr std::int64_t kCaptureStartNs = 1'700'000'000'000'000'000LL;
constexpr const char* kSensorAddress = "192.168.1.201";

/// A procedural street through a Velodyne model's packets and the product's own decoder.
nlohmann::json simulate_velodyne_capture(const SimulateArgs& args, sim::SensorKind kind,
                                         velodyne::Model model) {
  // The encoder defines the decoder's grid; the simulated sensor renders straight into it.
  velodyne::EncoderConfig encoder_config;
  encoder_config.model = model;
  encoder_config.rpm = 600.0;
  encoder_config.return_mode = args.return_mode == "dual" ? velodyne::ReturnMode::kDual
                                                          : velodyne::ReturnMode::kStrongest;
  encoder_config.start_time_ns = kCaptureStartNs;
  if (!args.calibration.empty()) {
    encoder_config.calibration =
        velodyne::load_calibration(args.calibration, velodyne::laser_count(model));
  }
  velodyne::Encoder encoder(encoder_config);
  const core::RangeImageGeometry geometry = encoder.geometry();
  sim::SensorModel sensor = args.calibration.empty()
                                ? sim::make_sensor_model(kind)
                                : sim::make_hdl64e_model_from_calibration(args.calibration);
  if (sensor.rows() != geometry.rows) {
    throw std::runtime_error("simulate: sensor model rows differ from the decoder's");
  }
  sensor.cols = geometry.cols;
  sensor.rate_hz = static_cast<float>(encoder_config.rpm / 60.0);
  sensor.first_column_azimuth_rad = -encoder_config.cut_angle_deg * M_PI / 180.0;

  const SimulatedFrames simulated = render_frames(args, sensor, geometry);

  // Through the sensor's packets and the product's own decoder: the dataset holds exactly what
  // the driver makes of the capture (its column placement, its quantisation).
  const auto packets = encoder.encode_frames(simulated.images);
  drivers::FrameCollector decoded = complete_frames();
  velodyne::DecoderConfig decoder_config = encoder.decoder_config();
  decoder_config.calibration = args.calibration;
  velodyne::VelodyneDecoder decoder(decoder_config, model, encoder_config.return_mode,
                                    encoder_config.rpm);
  for (const auto& packet : packets) decoder.feed(packet.bytes, packet.time_ns, decoded);
  decoder.flush(decoded);
  const LabelledCapture capture =
      write_decoded_dataset(args, simulated, decoded.frames, geometry, decoder.stats());

  nlohmann::json report = capture_report(args, velodyne::model_name(model), geometry, capture);
  report["returns_collided"] = decoder.stats().returns_collided;
  report["return_mode"] = velodyne::return_mode_name(encoder_config.return_mode);
  if (!args.calibration.empty()) report["calibration"] = args.calibration;
  if (!args.pcap.empty()) {
    drivers::io::PcapWriter writer(args.pcap);
    const std::uint32_t sensor_ip = drivers::io::parse_ipv4(kSensorAddress);
    const std::uint32_t broadcast = drivers::io::parse_ipv4("255.255.255.255");
    for (const auto& packet : packets) {
      writer.write(packet.bytes, packet.time_ns, sensor_ip, 2368, broadcast, 2368);
    }
    writer.close();
    const std::string sidecar_path = args.pcap + ".labels";
    core::dataset::write_label_sidecar(sidecar_path, {geometry.rows, geometry.cols, capture.sidecar,
                                                      geometry.layers});
    report["pcap"] = args.pcap;
    report["packets"] = packets.size();
    report["labels"] = sidecar_path;
  }
  return report;
}

/// A procedural street through an Ouster model's packets and the product's own decoder.
nlohmann::json simulate_ouster_capture(const SimulateArgs& args, sim::SensorKind kind) {
  sim::SensorModel sensor = sim::make_sensor_model(kind);
  const std::string prod_line = kind == sim::SensorKind::kOs1_128 ? "OS-1-128" : "OS-1-64";
  const bool dual = args.return_mode == "dual";
  const ouster::SensorMetadata metadata = sim::simulated_ouster_metadata(
      sensor, prod_line,
      dual ? ouster::Profile::kRng19Rfl8Sig16Nir16Dual : ouster::Profile::kLegacy);
  const ouster::Encoder encoder(metadata);
  auto decoder = ouster::make_decoder(metadata);
  const core::RangeImageGeometry geometry{metadata.pixels_per_column, metadata.columns_per_frame,
                                          dual ? 2u : 1u};
  // Destaggered column c holds measurement (c - shift) of every beam, which the vendor's LUT
  // points at one azimuth; the simulated grid gives column c the centre azimuth
  // first - 2 pi (c + 1/2) / W, so its first column starts half a column before that azimuth.
  const std::uint32_t first_measurement = static_cast<std::uint32_t>(
      (static_cast<int>(geometry.cols) - metadata.pixel_shift_by_row[0]) % geometry.cols);
  const ouster::XyzEntry& first = decoder->lut().at(0, first_measurement);
  sensor.first_column_azimuth_rad = std::atan2(first.dy, first.dx) + M_PI / geometry.cols;

  const SimulatedFrames simulated = render_frames(args, sensor, geometry, echo_naming("ouster"));

  // Each packet is received when its last column has been measured.
  std::vector<std::uint8_t> bytes;
  std::vector<std::int64_t> packet_times;
  const std::uint32_t per_frame = encoder.packets_per_frame();
  for (std::uint32_t f = 0; f < args.frames; ++f) {
    ouster::EncodeHeader header = encoder.default_header();
    header.frame_id = f;
    if (!encoder.encode(simulated.images[f], header, bytes)) {
      throw std::runtime_error("simulate: the Ouster encoder refused the simulated grid");
    }
    for (std::uint32_t k = 0; k < per_frame; ++k) {
      packet_times.push_back(kCaptureStartNs + simulated.images[f].info.start_time_ns +
                             sensor.period_ns() * (k + 1) / per_frame);
    }
  }
  const std::size_t packet_size = encoder.packet_size();
  drivers::FrameCollector decoded = complete_frames();
  for (std::size_t k = 0; k < packet_times.size(); ++k) {
    decoder->feed(std::span(bytes).subspan(k * packet_size, packet_size), packet_times[k], decoded);
  }
  decoder->flush(decoded);
  const LabelledCapture capture =
      write_decoded_dataset(args, simulated, decoded.frames, geometry, decoder->stats());

  nlohmann::json report = capture_report(
      args, prod_line + " " + metadata.lidar_mode + " " + metadata.udp_profile_lidar_name, geometry,
      capture);
  report["return_mode"] = dual ? "dual" : "strongest";
  if (!args.pcap.empty()) {
    drivers::io::PcapWriter writer(args.pcap);
    const std::uint32_t sensor_ip = drivers::io::parse_ipv4(kSensorAddress);
    const std::uint32_t host_ip = drivers::io::parse_ipv4("192.168.1.100");
    for (std::size_t k = 0; k < packet_times.size(); ++k) {
      writer.write(std::span(bytes).subspan(k * packet_size, packet_size), packet_times[k],
                   sensor_ip, metadata.udp_port_lidar, host_ip, metadata.udp_port_lidar);
    }
    writer.close();
    const std::string sidecar_path = args.pcap + ".labels";
    core::dataset::write_label_sidecar(sidecar_path, {geometry.rows, geometry.cols, capture.sidecar,
                                                      geometry.layers});
    const std::string metadata_path =
        std::filesystem::path(args.pcap).replace_extension(".json").string();
    std::ofstream json_out(metadata_path, std::ios::binary | std::ios::trunc);
    json_out << ouster::write_metadata(metadata);
    if (!json_out) throw std::runtime_error("write failed: " + metadata_path);
    report["pcap"] = args.pcap;
    report["packets"] = packet_times.size();
    report["labels"] = sidecar_path;
    report["metadata"] = metadata_path;
  }
  return report;
}

/// A procedural street on a sensor without packets: the simulated image's returns are the scan.
nlohmann::json simulate_procedural_image(const SimulateArgs& args, sim::SensorKind kind) {
  const sim::SensorModel sensor = sim::make_sensor_model(kind);
  const sim::Scene scene = make_procedural_scene(args, sensor.rate_hz);
  sim::Raycaster raycaster(scene, sensor);
  SnowModels snow_models(args, sensor, procedural_clouds(args));

  const core::RangeImageGeometry geometry{sensor.rows(), sensor.cols, 1};
  const std::size_t pixels = geometry.pixels_per_layer();
  const std::filesystem::path sequence = output_sequence(args);
  core::RangeImage image;
  image.allocate(geometry);
  std::vector<sim::SemanticClass> semantic(pixels);
  std::vector<std::uint32_t> instance(pixels);
  std::vector<std::uint8_t> snow(pixels);
  std::size_t snow_points = 0, total_points = 0;
  ProgressBar progress("simulating", args.frames);
  for (std::uint32_t f = 0; f < args.frames; ++f) {
    raycaster.render(f, image, semantic, instance);
    snow_models.apply(image, f, static_cast<double>(image.info.start_time_ns) * 1e-9, snow);
    const ScanCounts counts = write_image_scan(sequence, f, image, [&](std::size_t p) {
      return pixel_label(snow[p], semantic[p]);
    });
    total_points += counts.points;
    snow_points += counts.snow_points;
    progress.update(f + 1);
  }
  progress.finish();
  return dataset_report(args, sensor.name, geometry, total_points, snow_points);
}

/// KITTI-style datasets store reflectance in 0..1, this project's own datasets the sensors'
/// 0..255. The snowfall works in the sensor's intensity units (flake echoes, the noise floor),
/// so a 0..1 input gets a model with that full scale, continuous like the input, and the same
/// noise floor relative to full scale: otherwise attenuated points would be rounded to 0 or 1
/// and most of them would fall under a floor meant for 0..255.
void adapt_to_intensity_scale(sim::SensorModel& sensor, float input_intensity_max) {
  if (input_intensity_max > 1.0f) return;
  sensor.detection_floor /= sensor.intensity_max;
  sensor.intensity_max = 1.0f;
  sensor.intensity_resolution = 0.0f;
}

/// Step of a dataset's intensities (the smallest gap between two distinct values, to the
/// micro-unit), or 0 when there are fewer than two. KITTI-style reflectance comes in steps of
/// 0.01: snow must come in the same steps, or "tiny but not 0" would give it away.
double intensity_step(std::span<const core::nn::Point> points) {
  std::vector<float> values;
  values.reserve(points.size());
  for (const auto& p : points) values.push_back(p.intensity);
  std::sort(values.begin(), values.end());
  values.erase(std::unique(values.begin(), values.end()), values.end());
  double step = 0.0;
  for (std::size_t i = 1; i < values.size(); ++i) {
    const double gap = static_cast<double>(values[i]) - values[i - 1];
    if (gap > 1e-6 && (step == 0.0 || gap < step)) step = gap;
  }
  return std::round(step * 1e6) * 1e-6;
}

/// Row of the sensor model each point belongs to. HDL-64E is the SnowyKITTI projection grid, so
/// its rows are the paper's spherical projection's; other sensors take the row whose elevation
/// is nearest to the point's.
std::vector<sim::SimPoint> to_sim_points(std::span<const core::nn::Point> points,
                                         const sim::SensorModel& sensor, sim::SensorKind kind) {
  std::vector<sim::SimPoint> out;
  out.reserve(points.size());
  for (const core::nn::Point& p : points) out.push_back({p.x, p.y, p.z, p.intensity, 0});
  if (kind == sim::SensorKind::kHdl64e) {
    const core::nn::ProjectionConfig grid{};  // the SnowyKITTI projection, 64 x 2048
    core::nn::SphericalProjector projector(grid, points.size());
    core::RangeImage image;
    image.allocate({grid.rows, grid.cols, 1});
    std::vector<std::int32_t> pixel_of_point(points.size(), -1);
    if (!projector.project(points, image, pixel_of_point)) {
      throw std::runtime_error("simulate: the SnowyKITTI projection refused a scan");
    }
    for (std::size_t i = 0; i < out.size(); ++i) {
      // A point the projection cannot place gets a ring outside the model: the snowfall then
      // keeps it unchanged.
      out[i].ring = pixel_of_point[i] < 0
                        ? sensor.rows()
                        : static_cast<std::uint32_t>(pixel_of_point[i]) / grid.cols;
    }
  } else {
    for (sim::SimPoint& p : out) {
      p.ring = sensor.row_of_elevation(std::atan2(p.z, std::hypot(p.x, p.y)));
    }
  }
  return out;
}

/// Index in `before` of every point in `after`. Snowfall::apply on a point list drops lost
/// points, keeps the others in order and moves a scattered point along its own ray only, so
/// each survivor is the next input point on its ring that is the same point (or, for snow, on
/// the same ray). Two input points on one ray with the first one lost are the only ambiguity;
/// neither is snow then, and their labels rarely differ.
std::vector<std::size_t> survivor_sources(std::span<const sim::SimPoint> before,
                                          std::span<const sim::SimPoint> after,
                                          std::span<const sim::SnowOutcome> outcome) {
  const auto same_ray = [](const sim::SimPoint& a, const sim::SimPoint& b) {
    const double cx = double(a.y) * b.z - double(a.z) * b.y;
    const double cy = double(a.z) * b.x - double(a.x) * b.z;
    const double cz = double(a.x) * b.y - double(a.y) * b.x;
    const double dot = double(a.x) * b.x + double(a.y) * b.y + double(a.z) * b.z;
    return dot > 0.0 && std::sqrt(cx * cx + cy * cy + cz * cz) <= 1e-5 * dot;
  };
  std::vector<std::size_t> sources(after.size());
  std::size_t i = 0;
  for (std::size_t j = 0; j < after.size(); ++j) {
    const bool moved = outcome[j] == sim::SnowOutcome::kScattered;
    while (i < before.size() && !(before[i].ring == after[j].ring &&
                                  (moved ? same_ray(before[i], after[j])
                                         : before[i].x == after[j].x && before[i].y == after[j].y &&
                                               before[i].z == after[j].z))) {
      ++i;
    }
    if (i == before.size()) {
      throw std::runtime_error("simulate: cannot match a snowed point to its input point");
    }
    sources[j] = i++;
  }
  return sources;
}

std::size_t SnowModels::apply(std::span<const sim::SimPoint> before,
                              std::vector<sim::SimPoint>& after, std::uint64_t frame, double time_s,
                              std::vector<std::uint8_t>& snow, std::vector<std::size_t>& source) {
  after.assign(before.begin(), before.end());
  std::size_t lost = 0;
  if (flakes_) {
    std::vector<sim::SnowOutcome> outcome;
    flakes_->apply(after, frame_seed(seed_, frame), outcome, snow);
    source = survivor_sources(before, after, outcome);
    lost = before.size() - after.size();
  } else {
    snow.assign(after.size(), sim::kLabelNotSnow);
    source.resize(after.size());
    std::iota(source.begin(), source.end(), std::size_t{0});
  }
  if (!clouds_) return lost;
  std::vector<std::size_t> cloud_source;
  const sim::SnowCloudStats stats = clouds_->apply(after, seed_, time_s, snow, cloud_source);
  std::vector<std::size_t> composed(cloud_source.size());
  for (std::size_t j = 0; j < cloud_source.size(); ++j) {
    composed[j] = cloud_source[j] == sim::SnowClouds::kNoSource ? sim::SnowClouds::kNoSource
                                                                : source[cloud_source[j]];
  }
  source.swap(composed);
  return lost + stats.surfaces_lost;
}

/// Clean geometry from a labelled dataset on disk: its snow removed, this project's snowfall
/// added. Output frames keep the input's frame numbers, and frame N's snow is seeded by N, so
/// a range simulated in pieces equals the range simulated at once.
nlohmann::json simulate_dataset_scene(const SimulateArgs& args, sim::SensorKind kind) {
  if (args.input.empty()) throw std::runtime_error("simulate: --scene dir needs --input DIR");
  const core::dataset::Dataset dataset = core::dataset::Dataset::open(args.input);
  const std::string input_sequence = dataset.frames().front().sequence;
  std::vector<const core::dataset::FrameRef*> frames;
  for (std::uint64_t index = args.start; index < std::uint64_t{args.start} + args.frames; ++index) {
    const auto* frame = dataset.find(input_sequence, static_cast<std::uint32_t>(index));
    if (frame == nullptr) {
      throw std::runtime_error("simulate: --input " + args.input + " has no frame " +
                               core::dataset::frame_stem(static_cast<std::uint32_t>(index)) +
                               " in sequence " + input_sequence + " (--start " +
                               std::to_string(args.start) + ", --frames " +
                               std::to_string(args.frames) + ")");
    }
    frames.push_back(frame);
  }
  const std::uint16_t input_snow_label =
      args.input_snow_label.value_or(core::dataset::default_snow_label(dataset.layout()));

  const std::filesystem::path sequence = output_sequence(args);
  sim::SensorModel sensor = sim::make_sensor_model(kind);
  std::optional<SnowModels> snow_models;  // its intensity scale is the first scan's
  std::size_t snow_points = 0, total_points = 0, input_snow_removed = 0, lost = 0;
  ProgressBar progress("simulating", args.frames);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const core::dataset::FrameRef& frame = *frames[k];
    const core::dataset::Scan scan = dataset.read(frame);
    if (scan.labels.size() != scan.points.size()) {
      throw std::runtime_error("simulate: --input frame " + frame.points.string() +
                               " has no labels (" + frame.labels.string() + ")");
    }
    std::vector<core::nn::Point> clean;
    std::vector<std::uint32_t> clean_labels;
    for (std::size_t i = 0; i < scan.points.size(); ++i) {
      if (core::dataset::is_snow(scan.labels[i], input_snow_label)) {
        ++input_snow_removed;
        continue;
      }
      clean.push_back(scan.points[i]);
      clean_labels.push_back(scan.labels[i]);
    }
    if (!snow_models) {
      float intensity_max = 0.0f;
      for (const auto& p : clean) intensity_max = std::max(intensity_max, p.intensity);
      adapt_to_intensity_scale(sensor, intensity_max);
      // Cloud snow is mostly exactly 0, in the dataset's own intensity steps (the flakes keep
      // the continuous scale they always had).
      sim::SensorModel cloud_sensor = sensor;
      if (cloud_sensor.intensity_resolution == 0.0f) {
        cloud_sensor.intensity_resolution = static_cast<float>(intensity_step(clean));
      }
      // The dataset's ego speed is not known: the clouds' default speed stands for it.
      snow_models.emplace(args, sensor, sim::SnowCloudConfig{}, &cloud_sensor);
    }

    const std::vector<sim::SimPoint> before = to_sim_points(clean, sensor, kind);
    std::vector<sim::SimPoint> after;
    std::vector<std::uint8_t> snow;
    std::vector<std::size_t> sources;
    lost +=
        snow_models->apply(before, after, frame.index, frame.index / sensor.rate_hz, snow, sources);

    std::vector<core::nn::Point> points;
    std::vector<std::uint32_t> labels;
    points.reserve(after.size());
    labels.reserve(after.size());
    for (std::size_t j = 0; j < after.size(); ++j) {
      points.push_back({after[j].x, after[j].y, after[j].z, after[j].intensity});
      // Every point but snow in a beam that had no return comes from a clean point.
      labels.push_back(snow[j] == sim::kLabelSnow ? kSnowLabel : clean_labels[sources[j]]);
      snow_points += snow[j] == sim::kLabelSnow;
    }
    total_points += points.size();
    core::dataset::write_scan(sequence, core::dataset::Layout::kSemanticKitti, frame.index, points,
                              labels);
    progress.update(static_cast<std::uint32_t>(k + 1));
  }
  progress.finish();
  return {{"frames", args.frames},
          {"scene", args.scene},
          {"snow", args.snow},
          {"input", args.input},
          {"input_layout", core::dataset::to_string(dataset.layout())},
          {"input_sequence", input_sequence},
          {"start", args.start},
          {"input_snow_label", input_snow_label},
          {"input_snow_removed", input_snow_removed},
          {"sensor", sensor.name},
          {"rows", sensor.rows()},
          {"columns", sensor.cols},
          {"points", total_points},
          {"snow_points", snow_points},
          {"points_lost", lost},
          {"dataset", sequence.string()}};
}

/// Clean geometry from a real capture, decoded by the product's drivers: the first sensor's
/// complete frames, snowed on the decoded range image. The capture is assumed snow-free: its
/// returns are labelled 0 (it has no semantic labels), the added snow 110. Output frames keep
/// the capture's complete-frame numbers, and frame N's snow is seeded by N, as in dir scenes.
nlohmann::json simulate_capture_scene(const SimulateArgs& args) {
  if (args.input.empty()) {
    throw std::runtime_error("simulate: --scene capture needs --input CAPTURE.pcap");
  }
  if (!std::filesystem::is_regular_file(args.input)) {
    throw std::runtime_error(
        "simulate: --input " + args.input +
        (std::filesystem::exists(args.input) ? " is not a capture file" : " does not exist"));
  }
  CaptureArgs capture;
  capture.pcap = args.input;
  capture.calibration = args.calibration;
  capture.metadata = args.metadata;
  drivers::StreamRouter router(router_options(capture));
  drivers::FrameCollector decoded = complete_frames();
  decoded.skip = args.start;
  decoded.keep = args.frames;
  throw_on_read_error(capture, read_capture(capture, router, decoded));
  if (router.sensors().empty()) {
    throw std::runtime_error("simulate: --input " + args.input +
                             " holds no lidar sensor the drivers recognise (an Ouster capture "
                             "needs --metadata, or its metadata beside it as CAPTURE.json)");
  }
  const drivers::SensorInfo& info = router.sensors().front().decoder->sensor();
  if (decoded.frames.size() < args.frames) {
    throw std::runtime_error(
        "simulate: --input " + args.input + " has " + std::to_string(decoded.selected) +
        " complete frames of its first sensor (" + info.model + "); --start " +
        std::to_string(args.start) + " --frames " + std::to_string(args.frames) + " needs " +
        std::to_string(std::uint64_t{args.start} + args.frames));
  }

  const sim::SensorModel sensor = sim::decoded_sensor_model(info, decoded.frames.front());
  // The capture's ego speed is not known: the clouds' default speed stands for it.
  sim::SnowCloudConfig cloud_config;
  cloud_config.dual_naming = echo_naming(info.vendor);
  SnowModels snow_models(args, sensor, cloud_config);
  const std::filesystem::path sequence = output_sequence(args);
  std::vector<std::uint8_t> snow;
  std::size_t snow_points = 0, total_points = 0;
  ProgressBar progress("simulating", args.frames);
  for (std::uint32_t k = 0; k < args.frames; ++k) {
    const std::uint32_t frame = args.start + k;
    core::RangeImage& image = decoded.frames[k];
    snow.assign(image.geometry().pixels(), sim::kLabelNotSnow);
    const double time_s = static_cast<double>(image.info.start_time_ns) * 1e-9;
    if (!snow_models.apply(image, frame, time_s, snow)) {
      throw std::runtime_error("simulate: frame " + std::to_string(frame) +
                               " of the capture does not have the sensor's grid");
    }
    // Clustered snow puts the surfaces behind it into a dual-return capture's second layer,
    // so those datasets hold every layer; physics snow keeps writing the first, as it did.
    const ScanCounts counts = write_image_scan(
        sequence, frame, image,
        [&](std::size_t p) { return snow[p] == sim::kLabelSnow ? kSnowLabel : 0u; },
        snow_models.has_clouds() ? image.layers() : 1u);
    total_points += counts.points;
    snow_points += counts.snow_points;
    progress.update(k + 1);
  }
  progress.finish();
  nlohmann::json report = dataset_report(args, sensor.name, decoded.frames.front().geometry(),
                                         total_points, snow_points);
  report["input"] = args.input;
  report["start"] = args.start;
  report["vendor"] = info.vendor;
  report["profile"] = info.profile;
  report["rate_hz"] = sensor.rate_hz;
  report["capture_frames_complete"] = decoded.selected;
  return report;
}

/// Throws naming every option in `options` that the command line gave although `scene` does
/// not use it.
void reject_given_options(const SimulateArgs& args, std::initializer_list<std::string_view> options,
                          const std::string& scene) {
  std::string given;
  for (const std::string& name : args.given) {
    if (std::find(options.begin(), options.end(), name) == options.end()) continue;
    given += (given.empty() ? "" : ", ") + name;
  }
  if (!given.empty()) {
    throw std::runtime_error("simulate: " + given + " cannot be used with --scene " + scene);
  }
}

nlohmann::json simulate(const SimulateArgs& args) {
  if (args.frames == 0) throw std::runtime_error("simulate: --frames must be at least 1");
  check_snow_mode(args.snow);
  if (args.scene == "capture") {
    // The sensor and, through --calibration and --metadata, its decoding are the capture's.
    reject_given_options(args,
                         {"--speed", "--turn", "--pedestrians", "--return-mode", "--sensor",
                          "--input-snow-label"},
                         "capture");
    if (!args.pcap.empty()) {
      throw std::runtime_error("simulate: --pcap is not supported for capture scenes yet");
    }
    return simulate_capture_scene(args);
  }
  const SensorChoice choice = sensor_choice(args.sensor, !args.calibration.empty());
  if (!args.calibration.empty() && choice.kind != sim::SensorKind::kHdl64e) {
    throw std::runtime_error("simulate: --calibration applies to --sensor HDL-64E only");
  }
  if (!args.pcap.empty() && !choice.packets()) {
    throw std::runtime_error(
        "simulate: --pcap with --sensor HDL-64E needs --calibration FILE "
        "(e.g. config/calibration/hdl64e-ideal.yaml): without one it is "
        "the SnowyKITTI projection grid, which has no packets");
  }
  if (args.scene == "procedural") {
    reject_given_options(args, {"--input", "--start", "--input-snow-label", "--metadata"},
                         "procedural");
    if (choice.velodyne) return simulate_velodyne_capture(args, choice.kind, *choice.velodyne);
    if (choice.ouster) return simulate_ouster_capture(args, choice.kind);
    if (args.return_mode != "strongest") {
      throw std::runtime_error("simulate: --return-mode " + args.return_mode +
                               " is for the sensors with packets (VLP-16, VLP-32C, VLS-128, "
                               "OS-1-64, OS-1-128, HDL-64E with --calibration); " +
                               args.sensor + " without --calibration has one return here");
    }
    return simulate_procedural_image(args, choice.kind);
  }
  if (args.scene == "dir") {
    if (!args.pcap.empty()) {
      throw std::runtime_error("simulate: --pcap is not supported with --scene dir yet");
    }
    if (!args.calibration.empty()) {
      throw std::runtime_error("simulate: --calibration is not supported with --scene dir yet");
    }
    reject_given_options(
        args, {"--speed", "--turn", "--pedestrians", "--return-mode", "--metadata"}, "dir");
    return simulate_dataset_scene(args, choice.kind);
  }
  throw std::runtime_error("simulate: --scene '" + args.scene +
                           "' is not supported (supported: procedural, dir, capture)");
}

}  // namespace

void add_simulate_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "simulate",
      "Write labelled snowy scans of a procedural street, of a dataset's clean geometry or of a "
      "snow-free sensor capture (procedural scenes also as packets in a pcap for VLP-16, "
      "VLP-32C, VLS-128, HDL-64E with --calibration, OS-1-64, OS-1-128)");
  auto args = std::make_shared<SimulateArgs>();
  cmd->add_option("--scene", args->scene,
                  "Clean geometry: procedural (a generated street), dir (the scans of the "
                  "dataset --input, their own snow removed) or capture (the complete frames of "
                  "the first sensor of the capture --input, decoded by the drivers and assumed "
                  "snow-free; its points are labelled 0)")
      ->default_val("procedural");
  auto* sensor =
      cmd->add_option(
             "--sensor", args->sensor,
             "Procedural and dir scenes (capture scenes use the capture's own sensor): sensor model: "
             "VLP-16, VLP-32C, VLS-128 (through their packets and decoder), "
             "HDL-64E (without --calibration the SnowyKITTI projection, 64 x 2048, "
             "+3..-25 deg, for SnowyKITTI input; with it an HDL-64E S3 through its packets "
             "and decoder), OS-1-64, OS-1-128 (1024x10, LEGACY packets, through the Ouster "
             "encoder and decoder)")
          ->default_val("VLP-32C");
  cmd->add_option("--snow", args->snow,
                  "Snow model: physics (isolated flakes, SnowyKITTI-like; --snowfall-rate and "
                  "--terminal-velocity), clustered (the snow clouds a moving car sees: its own "
                  "wake, wheel spray, passing vehicles, gusts; tuned to the statistics of real "
                  "labelled snow, see snow-stats; capture scenes then write both layers "
                  "of dual-return captures) or both (flakes, then clouds)")
      ->default_val("physics");
  cmd->add_option("--snowfall-rate", args->snowfall_rate, "Snowfall rate, mm/h (0.5 to 3.0)")
      ->default_val(1.5);
  cmd->add_option("--terminal-velocity", args->terminal_velocity,
                  "Flake terminal velocity, m/s (0.5 to 2.0)")
      ->default_val(1.5);
  cmd->add_option("--frames", args->frames, "Consecutive frames")->default_val(5);
  cmd->add_option("--seed", args->seed, "Seed of the scene and the snow")->default_val(1);
  auto* speed =
      cmd->add_option("--speed", args->speed, "Ego speed, m/s (0 to 20; procedural scenes only)")
          ->default_val(8.0);
  auto* turn = cmd->add_option("--turn", args->turn_deg,
                               "Heading change of the road's turn, degrees (procedural scenes "
                               "only)")
                   ->default_val(0.0);
  auto* pedestrians =
      cmd->add_option("--pedestrians", args->pedestrians,
                      "People walking on the sidewalks (0 to 200; procedural scenes only)")
          ->default_val(8)
          ->check(CLI::Range(0, 200));
  auto* return_mode =
      cmd->add_option("--return-mode", args->return_mode,
                      "procedural captures with packets (VLP-16, VLP-32C, VLS-128, OS-1-64, "
                      "OS-1-128, HDL-64E with --calibration): strongest, or dual (both returns "
                      "as the two layers of every frame, in the dataset and the label sidecar: "
                      "Velodyne dual mode, strongest and last; Ouster "
                      "RNG19_RFL8_SIG16_NIR16_DUAL, the stronger echo first)")
          ->default_val("strongest")
          ->check(CLI::IsMember({"strongest", "dual"}));
  auto* input = cmd->add_option("--input", args->input,
                                "dir scenes: the dataset (SemanticKITTI or SnowyKITTI layout, "
                                "detected; its first sequence is used); capture scenes: the "
                                "capture (pcap or pcapng, Velodyne or Ouster)");
  auto* start = cmd->add_option("--start", args->start,
                                "dir and capture scenes: first input frame (dir: its frame "
                                "number; capture: complete frames of the first sensor to skip); "
                                "output frames keep the input's numbers")
                    ->default_val(0);
  auto* metadata = cmd->add_option("--metadata", args->metadata,
                                   "capture scenes: Ouster sensor metadata JSON (default: the "
                                   "capture with extension .json, when it exists)");
  auto input_snow_label = std::make_shared<std::uint32_t>(0);
  auto* snow_label = cmd->add_option(
      "--input-snow-label", *input_snow_label,
      "dir scenes: class of the input's falling snow, removed before the new snow is added (default: 1 "
      "for SnowyKITTI, 110 for SemanticKITTI; accumulated snow 111 is kept)");
  cmd->add_option("--out", args->out,
                  "Dataset directory (SemanticKITTI layout, snow = 110; dir scenes keep every "
                  "other point's input label, capture scenes label it 0)")
      ->required();
  cmd->add_option("--calibration", args->calibration,
                  "Procedural HDL-64E: Velodyne calibration of the simulated unit (ros-drivers "
                  "YAML or db.xml, e.g. config/calibration/hdl64e-ideal.yaml); its beams become "
                  "the grid's rows and --pcap writes HDL-64E S3 packets. Capture scenes: the "
                  "Velodyne calibration the capture is decoded with (required for HDL-64E)");
  cmd->add_option("--pcap", args->pcap,
                  "Also write the frames as sensor packets (+ .labels; Ouster also the sensor "
                  "metadata, FILE with extension .json), from 192.168.1.201 to port 2368 "
                  "(Velodyne) or 7502 (Ouster); procedural scenes only, HDL-64E needs "
                  "--calibration");
  cmd->add_flag("--json", args->json, "Print the summary as JSON");
  cmd->callback([args, sensor, speed, turn, pedestrians, return_mode, input, start, snow_label,
                 input_snow_label, metadata] {
    // Which options the user gave, not their defaults, decide what does not fit the scene.
    args->given.clear();
    for (const CLI::Option* option :
         {sensor, speed, turn, pedestrians, return_mode, input, start, snow_label, metadata}) {
      if (option->count() > 0) args->given.push_back(option->get_name());
    }
    args->input_snow_label.reset();
    if (snow_label->count() > 0) {
      if (*input_snow_label > 0xFFFFu) {
        throw std::runtime_error("simulate: --input-snow-label must be a class id below 65536");
      }
      args->input_snow_label = static_cast<std::uint16_t>(*input_snow_label);
    }
    const nlohmann::json report = simulate(*args);
    if (args->json) {
      std::cout << report.dump() << "\n";
    } else {
      std::printf("simulated %u frames of a %s: %zu points, %zu snow; dataset %s%s\n", args->frames,
                  report["sensor"].get<std::string>().c_str(), report["points"].get<std::size_t>(),
                  report["snow_points"].get<std::size_t>(),
                  report["dataset"].get<std::string>().c_str(),
                  args->pcap.empty() ? "" : (", capture " + args->pcap).c_str());
    }
  });
}

}  // namespace ldn::apps
