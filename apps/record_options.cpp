// The recording options shared by run and replay.

#include "commands.hpp"
#include "ldn/rt/recorder.hpp"

namespace ldn::apps {

void add_record_options(CLI::App& command, RecordArgs& args) {
  command.add_option("--record", args.path,
                     "Also record every published topic to this MCAP file (ROS 2 schemas, CDR; "
                     "opens in Foxglove and ros2 bag)");
  command.add_option("--record-compression", args.compression, "Chunk compression: zstd or none")
      ->default_val("zstd");
}

std::optional<rt::RecorderOptions> recorder_options(const RecordArgs& args) {
  const rt::McapCompression compression = rt::parse_mcap_compression(args.compression);
  if (args.path.empty()) return std::nullopt;
  rt::RecorderOptions options;
  options.path = args.path;
  options.compression = compression;
  return options;
}

}  // namespace ldn::apps
