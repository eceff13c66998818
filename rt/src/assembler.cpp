#include "ldn/rt/assembler.hpp"

#include <algorithm>
#include <exception>
#include <vector>

#include "ldn/drivers/io/pcap.hpp"

namespace ldn::rt {

RouterAssembler::RouterAssembler(drivers::RouterOptions options)
    : options_(options), router_(std::make_unique<drivers::StreamRouter>(std::move(options))) {}

drivers::PacketStatus RouterAssembler::route(const drivers::io::UdpPacket& packet,
                                             drivers::FrameSink& sink) noexcept {
  if (!error_.empty()) {
    ++unrouted_;
    return drivers::PacketStatus::kForeign;
  }
  try {
    // Throws only while creating a sensor's decoder (once per sensor, at start-up).
    return router_->route(packet, sink_for(sink));
  } catch (const std::exception& e) {
    try {
      error_ = e.what();
    } catch (...) {
    }
  } catch (...) {
    error_ = "unknown error while creating a decoder";
  }
  ++unrouted_;
  return drivers::PacketStatus::kForeign;
}

void RouterAssembler::poll(std::int64_t now_ns, drivers::FrameSink& sink) noexcept {
  router_->poll(now_ns, sink_for(sink));
}

void RouterAssembler::flush(drivers::FrameSink& sink) noexcept {
  try {
    router_->flush(sink_for(sink));
  } catch (const std::exception& e) {
    if (error_.empty()) error_ = e.what();
  }
}

void RouterAssembler::restart(drivers::FrameSink& sink) noexcept {
  flush(sink);
  const AssemblerStats last = router_stats();
  before_restart_.packets_decoded += last.packets_decoded;
  before_restart_.packets_rejected += last.packets_rejected;
  before_restart_.packets_lost += last.packets_lost;
  before_restart_.frames_partial += last.frames_partial;
  before_restart_.stream_restarts += last.stream_restarts;
  seam_pending_ = true;
  try {
    router_ = std::make_unique<drivers::StreamRouter>(options_);
    ++restarts_;
  } catch (const std::exception& e) {
    // The same options built the first router; failing now means the metadata file changed.
    if (error_.empty()) error_ = e.what();
  } catch (...) {
    if (error_.empty()) error_ = "unknown error while restarting the stream";
  }
}

AssemblerStats RouterAssembler::stats() const noexcept {
  AssemblerStats s = router_stats();
  s.packets_decoded += before_restart_.packets_decoded;
  s.packets_rejected += before_restart_.packets_rejected + unrouted_;
  s.packets_lost += before_restart_.packets_lost;
  s.frames_partial += before_restart_.frames_partial;
  s.stream_restarts += before_restart_.stream_restarts;
  s.seam_fragments = seam_fragments_;
  return s;
}

AssemblerStats RouterAssembler::router_stats() const noexcept {
  AssemblerStats s;
  for (const auto& sensor : router_->sensors()) {
    if (!sensor.decoder) continue;
    const auto& d = sensor.decoder->stats();
    s.packets_decoded += d.packets_decoded;
    s.packets_rejected += d.packets_rejected + d.packets_stale;
    s.packets_lost += d.packets_lost;
    s.frames_partial += d.frames_partial;
    s.stream_restarts += d.stream_restarts;
  }
  for (const auto& u : router_->unrouted()) s.packets_rejected += u.packets;
  return s;
}

drivers::FrameSink& RouterAssembler::sink_for(drivers::FrameSink& sink) noexcept {
  if (loop_period_ns_ <= 0) return sink;
  loop_sink_.target = &sink;
  return loop_sink_;
}

void RouterAssembler::LoopSink::on_frame(core::RangeImage& frame) noexcept {
  RouterAssembler& a = owner_;
  if (!frame.info.complete) {
    ++a.seam_fragments_;
    return;
  }
  if (a.seam_pending_ && a.handed_on_) {
    a.loop_shift_ns_ = a.last_start_ns_ + a.loop_period_ns_ - frame.info.start_time_ns;
  }
  a.seam_pending_ = false;
  const std::int64_t shift = a.loop_shift_ns_;
  frame.info.start_time_ns += shift;
  frame.info.end_time_ns += shift;
  for (std::size_t c = 0; c < frame.column_time_ns.size(); ++c)
    if (frame.column_valid[c]) frame.column_time_ns[c] += shift;
  a.last_start_ns_ = frame.info.start_time_ns;
  a.handed_on_ = true;
  target->on_frame(frame);
}

double RouterAssembler::frame_rate_hz() const noexcept {
  const auto& sensors = router_->sensors();
  if (sensors.empty() || !sensors.front().decoder) return 0.0;
  return sensors.front().decoder->sensor().frame_rate_hz;
}

std::optional<core::RangeImageGeometry> probe_geometry(const std::filesystem::path& pcap,
                                                       const drivers::RouterOptions& options,
                                                       const drivers::io::UdpFilter& filter,
                                                       std::size_t max_packets) {
  class NullSink final : public drivers::FrameSink {
   public:
    void on_frame(core::RangeImage&) noexcept override {}
  } sink;
  drivers::io::PcapReader reader(pcap, filter);
  drivers::StreamRouter router(options);
  drivers::io::UdpPacket packet;
  for (std::size_t i = 0; i < max_packets && reader.next(packet); ++i) {
    (void)router.route(packet, sink);
    if (!router.sensors().empty() && router.sensors().front().decoder) {
      return router.sensors().front().decoder->sensor().geometry;
    }
  }
  return std::nullopt;
}

namespace {

struct Released {
  bool complete;
  std::int64_t start_ns;
};

struct Decoded {
  std::vector<Released> frames;
  std::uint64_t packets = 0;  ///< datagrams the filter accepted in the whole capture
  double frame_rate_hz = 0.0;
};

/// The frames a fresh decoder releases from the datagrams [first, end) of the capture.
Decoded decode_range(const std::filesystem::path& pcap, const drivers::RouterOptions& options,
                     const drivers::io::UdpFilter& filter, std::uint64_t first, std::uint64_t end) {
  class Recorder final : public drivers::FrameSink {
   public:
    void on_frame(core::RangeImage& frame) noexcept override {
      try {
        frames.push_back({frame.info.complete, frame.info.start_time_ns});
      } catch (...) {
      }
    }
    std::vector<Released> frames;
  } recorder;
  drivers::io::PcapReader reader(pcap, filter);
  drivers::StreamRouter router(options);
  drivers::io::UdpPacket packet;
  Decoded out;
  for (; reader.next(packet); ++out.packets)
    if (out.packets >= first && out.packets < end) (void)router.route(packet, recorder);
  router.flush(recorder);
  out.frames = std::move(recorder.frames);
  if (!router.sensors().empty() && router.sensors().front().decoder)
    out.frame_rate_hz = router.sensors().front().decoder->sensor().frame_rate_hz;
  return out;
}

/// Whether `frames` holds a complete frame that starts at `start_ns`.
bool has_complete(const std::vector<Released>& frames, std::int64_t start_ns) {
  return std::any_of(frames.begin(), frames.end(),
                     [&](const Released& r) { return r.complete && r.start_ns == start_ns; });
}

}  // namespace

std::optional<LoopSpan> find_loop_span(const std::filesystem::path& pcap,
                                       const drivers::RouterOptions& options,
                                       const drivers::io::UdpFilter& filter) {
  const Decoded whole = decode_range(pcap, options, filter, 0, UINT64_MAX);
  const auto& f = whole.frames;
  const auto first = std::find_if(f.begin(), f.end(), [](const Released& r) { return r.complete; });
  if (first == f.end()) return std::nullopt;
  const auto last =
      std::find_if(f.rbegin(), f.rend(), [](const Released& r) { return r.complete; });
  // The pass starts at the last datagram from which the first complete frame still decodes
  // complete (a Velodyne packet that straddles the cut, the first packet of an Ouster frame) and
  // ends at the first after which the last one does: decoders release a frame some packets
  // after its end, so the release point says nothing. Both are found by bisection.
  std::uint64_t lo = 0, hi = whole.packets;  // first frame complete from lo, not from hi
  while (hi - lo > 1) {
    const std::uint64_t mid = lo + (hi - lo) / 2;
    const auto d = decode_range(pcap, options, filter, mid, UINT64_MAX);
    (has_complete(d.frames, first->start_ns) ? lo : hi) = mid;
  }
  LoopSpan span;
  span.first_packet = lo;
  lo = span.first_packet;  // last frame not complete in [first, lo), complete in [first, hi)
  hi = whole.packets;
  while (hi - lo > 1) {
    const std::uint64_t mid = lo + (hi - lo) / 2;
    const auto d = decode_range(pcap, options, filter, span.first_packet, mid);
    (has_complete(d.frames, last->start_ns) ? hi : lo) = mid;
  }
  span.end_packet = hi;
  const auto pass = decode_range(pcap, options, filter, span.first_packet, span.end_packet);
  for (const Released& r : pass.frames) span.complete_frames += r.complete ? 1 : 0;
  const auto between = static_cast<std::int64_t>(
      std::count_if(first, last.base(), [](const Released& r) { return r.complete; }));
  if (between > 1) {
    span.period_ns = (last->start_ns - first->start_ns) / (between - 1);
  } else if (whole.frame_rate_hz > 0.0) {
    span.period_ns = static_cast<std::int64_t>(1e9 / whole.frame_rate_hz);
  }
  return span;
}

}  // namespace ldn::rt
