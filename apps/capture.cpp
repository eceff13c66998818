#include "capture.hpp"

#include <filesystem>
#include <stdexcept>

#include "ldn/drivers/vendor_registry.hpp"
#include "progress.hpp"

namespace ldn::apps {

void add_capture_options(CLI::App& command, CaptureArgs& args) {
  command.add_option("pcap", args.pcap, "Capture file (pcap or pcapng)")->required();
  command.add_option("--model", args.model,
                     "Sensor model override: " + drivers::model_names() +
                         " (default: detected from the packets)");
  command.add_option("--calibration", args.calibration,
                     "Velodyne calibration (db.xml or ros-drivers YAML); required for HDL-64E");
  command.add_option("--metadata", args.metadata,
                     "Ouster sensor metadata JSON, once per Ouster sensor "
                     "(default: <pcap without .pcap>.json when it exists)");
  command.add_option("--rpm", args.rpm, "Velodyne rotation rate (default: measured)");
  command.add_option("--cut-angle", args.cut_angle_deg, "Velodyne frame cut angle, degrees")
      ->default_val(0.0);
  command.add_option("--port", args.port, "Only UDP datagrams to this destination port");
  command.add_option("--source", args.source_address, "Only datagrams from this IPv4 address");
  command.add_flag(
      "--first-return-only", args.first_return_only,
      "Dual-return streams: keep only the first (Ouster) / strongest (Velodyne) return");
}

drivers::RouterOptions router_options(const CaptureArgs& args) {
  drivers::RouterOptions options;
  options.model = args.model;
  options.calibration = args.calibration;
  options.rpm = args.rpm;
  options.cut_angle_deg = args.cut_angle_deg;
  options.keep_second_return = !args.first_return_only;
  for (const auto& path : args.metadata) options.metadata.emplace_back(path);
  if (options.metadata.empty()) {
    std::filesystem::path beside(args.pcap);
    beside.replace_extension(".json");
    if (std::filesystem::exists(beside)) options.metadata.push_back(beside);
  }
  return options;
}

CaptureRead read_capture(const CaptureArgs& args, drivers::StreamRouter& router,
                         drivers::FrameSink& sink) {
  drivers::io::UdpFilter filter;
  filter.dst_port = args.port;
  if (!args.source_address.empty()) filter.src_ip = drivers::io::parse_ipv4(args.source_address);
  drivers::io::PcapReader reader(args.pcap, filter);
  std::error_code size_error;
  const auto file_size = std::filesystem::file_size(args.pcap, size_error);
  ProgressBar progress("reading " + std::filesystem::path(args.pcap).filename().string(),
                       size_error ? 0 : file_size);
  std::uint64_t bytes_seen = 0;
  drivers::io::UdpPacket packet;
  while (reader.next(packet)) {
    router.route(packet, sink);
    // Ethernet + IPv4 + UDP headers and the pcap record header, roughly, per datagram.
    bytes_seen += packet.payload.size() + 58;
    progress.update(bytes_seen);
  }
  router.flush(sink);
  return {reader.stats(), std::string(reader.error())};
}

void throw_on_read_error(const CaptureArgs& args, const CaptureRead& read) {
  if (read.error.empty()) return;
  std::string message = args.pcap + ": read error: " + read.error;
  if (read.stats.unreadable != 0) {
    message += " (" + std::to_string(read.stats.unreadable) +
               " unreadable pcapng blocks skipped; the frames around them were decoded)";
  } else if (read.stats.truncated != 0) {
    message += " (reading stopped there; the frames before were decoded)";
  }
  throw std::runtime_error(message);
}

}  // namespace ldn::apps
