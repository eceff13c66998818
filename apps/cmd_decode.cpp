// lidar-denoise decode: every frame of a capture to disk, plus a per-frame summary.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "capture.hpp"
#include "commands.hpp"
#include "ldn/core/point_export.hpp"

namespace ldn::apps {
namespace {

struct DecodeArgs {
  std::string out;
  std::string format = "kitti";
  bool organized = false;
  bool json = false;
};

/// Writes each frame as it is released; file names are per-sensor frame numbers.
class FrameWriter : public drivers::FrameSink {
 public:
  FrameWriter(const DecodeArgs& args) : args_(args), out_(args.out) {}

  void on_frame(core::RangeImage& frame) noexcept override {
    try {
      write(frame);
    } catch (const std::exception& e) {
      if (error_.empty()) error_ = e.what();
    }
  }

  [[nodiscard]] const std::string& error() const { return error_; }
  [[nodiscard]] const nlohmann::json& frames() const { return frames_; }

 private:
  void write(const core::RangeImage& frame) {
    const auto sensor_dir = out_ / ("sensor" + std::to_string(frame.info.sensor_id));
    std::filesystem::create_directories(sensor_dir);
    const std::size_t index = next_index_[frame.info.sensor_id]++;
    char stem[32];
    std::snprintf(stem, sizeof(stem), "%06zu", index);
    if (args_.format == "kitti" || args_.format == "both") {
      core::write_kitti_bin(frame, sensor_dir / (std::string(stem) + ".bin"));
    }
    if (args_.format == "pcd" || args_.format == "both") {
      core::write_pcd(frame, sensor_dir / (std::string(stem) + ".pcd"), args_.organized);
    }
    frames_.push_back({{"sensor", frame.info.sensor_id},
                       {"index", index},
                       {"frame_id", frame.info.frame_id},
                       {"start_time_ns", frame.info.start_time_ns},
                       {"end_time_ns", frame.info.end_time_ns},
                       {"points", frame.count_valid()},
                       {"complete", frame.info.complete},
                       {"packets_received", frame.info.packets_received},
                       {"packets_expected", frame.info.packets_expected},
                       {"columns_missing", frame.info.columns_missing}});
  }

  const DecodeArgs& args_;
  std::filesystem::path out_;
  std::map<std::uint32_t, std::size_t> next_index_;
  nlohmann::json frames_ = nlohmann::json::array();
  std::string error_;
};

}  // namespace

void add_decode_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "decode", "Write every frame of a capture as KITTI .bin and/or PCD, with a summary");
  auto args = std::make_shared<CaptureArgs>();
  auto decode = std::make_shared<DecodeArgs>();
  add_capture_options(*cmd, *args);
  cmd->add_option("--out", decode->out, "Output directory (created)")->required();
  cmd->add_option("--format", decode->format, "kitti, pcd or both")
      ->check(CLI::IsMember({"kitti", "pcd", "both"}))
      ->default_val("kitti");
  cmd->add_flag("--organized", decode->organized,
                "PCD keeps the range-image grid (NaN for pixels without a return)");
  cmd->add_flag("--json", decode->json, "Print the summary as JSON on stdout");
  cmd->callback([args, decode] {
    std::filesystem::create_directories(decode->out);
    drivers::StreamRouter router(router_options(*args));
    FrameWriter writer(*decode);
    const CaptureRead read = read_capture(*args, router, writer);
    if (!writer.error().empty()) throw std::runtime_error(writer.error());
    nlohmann::json summary;
    summary["frames"] = writer.frames();
    summary["read_error"] = read.error;
    summary["sensors"] = nlohmann::json::array();
    for (const auto& sensor : router.sensors()) {
      const auto& info = sensor.decoder->sensor();
      summary["sensors"].push_back({{"id", sensor.id},
                                    {"address", drivers::io::format_ipv4(sensor.address)},
                                    {"model", info.model},
                                    {"rows", info.geometry.rows},
                                    {"columns", info.geometry.cols}});
    }
    const auto summary_path = std::filesystem::path(decode->out) / "summary.json";
    std::ofstream(summary_path) << summary.dump(2) << "\n";
    if (decode->json) {
      std::cout << summary.dump() << "\n";
    } else {
      std::printf("wrote %zu frames from %zu sensors to %s (summary: %s)\n", writer.frames().size(),
                  router.sensors().size(), decode->out.c_str(), summary_path.string().c_str());
    }
    throw_on_read_error(*args, read);
  });
}

}  // namespace ldn::apps
