#pragma once
// What the capture-reading subcommands (info, decode) share: their options and the read loop.

#include <CLI/CLI.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/stream_router.hpp"

namespace ldn::apps {

struct CaptureArgs {
  std::string pcap;
  std::string model;
  std::string calibration;
  std::vector<std::string> metadata;
  std::optional<double> rpm;
  double cut_angle_deg = 0.0;
  std::optional<std::uint16_t> port;
  std::string source_address;
  bool first_return_only = false;
};

/// Adds the positional capture argument and the sensor options to a subcommand.
void add_capture_options(CLI::App& command, CaptureArgs& args);

/// Router options from the command line; Ouster metadata defaults to `<capture>.json` beside
/// the capture when none is given and that file exists.
drivers::RouterOptions router_options(const CaptureArgs& args);

/// What reading a capture met: the reader's counters and libpcap's first error ("" when none).
struct CaptureRead {
  drivers::io::PcapStats stats;
  std::string error;
};

/// Reads every datagram of the capture through the router into `sink`, then flushes it.
/// Shows a progress bar for long captures. Throws std::runtime_error for a capture that cannot
/// be opened; a read error met on the way is returned, for the caller to report once it has
/// shown what was read.
CaptureRead read_capture(const CaptureArgs& args, drivers::StreamRouter& router,
                         drivers::FrameSink& sink);

/// Throws std::runtime_error with libpcap's message when the read met an error: frames before
/// (or past) it were delivered, but a damaged capture must not end as a clean exit.
void throw_on_read_error(const CaptureArgs& args, const CaptureRead& read);

}  // namespace ldn::apps
