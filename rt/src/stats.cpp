#include "ldn/rt/stats.hpp"

#include <bit>
#include <cmath>
#include <cstdio>

namespace ldn::rt {

int LatencyHistogram::bucket_of(std::uint64_t micros) noexcept {
  // Values below 16 µs map linearly onto octave 0; above, each octave has 16 linear sub-buckets.
  if (micros < (1u << kSubBits)) return static_cast<int>(micros);
  const int msb = std::bit_width(micros) - 1;  // >= kSubBits
  const int octave = msb - kSubBits + 1;
  if (octave >= kOctaves) return kBuckets - 1;
  const int sub = static_cast<int>((micros >> (msb - kSubBits)) & ((1u << kSubBits) - 1));
  return (octave << kSubBits) + sub;
}

double LatencyHistogram::bucket_upper_us(int bucket) noexcept {
  const int octave = bucket >> kSubBits;
  const int sub = bucket & ((1 << kSubBits) - 1);
  if (octave == 0) return sub + 1.0;
  const double base = std::ldexp(1.0, octave + kSubBits - 1);
  return base + (sub + 1) * std::ldexp(1.0, octave - 1);
}

void LatencyHistogram::record(std::int64_t duration_ns) noexcept {
  if (duration_ns < 0) duration_ns = 0;
  const auto micros = static_cast<std::uint64_t>(duration_ns / 1000);
  buckets_[static_cast<std::size_t>(bucket_of(micros))].fetch_add(1, std::memory_order_relaxed);
  samples_.fetch_add(1, std::memory_order_relaxed);
  if (duration_ns > max_ns_.load(std::memory_order_relaxed)) {
    max_ns_.store(duration_ns, std::memory_order_relaxed);  // single writer: no CAS needed
  }
}

double LatencyHistogram::percentile_ms(double fraction) const noexcept {
  std::uint64_t total = 0;
  for (const auto& b : buckets_) total += b.load(std::memory_order_relaxed);
  if (total == 0) return 0.0;
  const auto rank = static_cast<std::uint64_t>(std::ceil(fraction * static_cast<double>(total)));
  std::uint64_t seen = 0;
  for (int i = 0; i < kBuckets; ++i) {
    seen += buckets_[static_cast<std::size_t>(i)].load(std::memory_order_relaxed);
    if (seen >= rank && seen > 0) {
      // Never report more than the largest value seen.
      const double max_ms = max_ns_.load(std::memory_order_relaxed) / 1e6;
      return std::fmin(bucket_upper_us(i) / 1000.0, max_ms);
    }
  }
  return max_ns_.load(std::memory_order_relaxed) / 1e6;
}

LatencyHistogram::Summary LatencyHistogram::summary() const noexcept {
  Summary s;
  s.samples = samples_.load(std::memory_order_relaxed);
  s.p50_ms = percentile_ms(0.50);
  s.p99_ms = percentile_ms(0.99);
  s.max_ms = max_ns_.load(std::memory_order_relaxed) / 1e6;
  return s;
}

const char* to_string(Stage stage) noexcept {
  switch (stage) {
    case Stage::kReceive: return "receive";
    case Stage::kAssemble: return "assemble";
    case Stage::kFilter: return "filter";
    case Stage::kPublish: return "publish";
    case Stage::kEndToEnd: return "end_to_end";
    case Stage::kCount: break;
  }
  return "?";
}

std::string PipelineSnapshot::to_line() const {
  char text[768];
  const auto& e2e = latency[static_cast<std::size_t>(Stage::kEndToEnd)];
  const auto& filt = latency[static_cast<std::size_t>(Stage::kFilter)];
  std::snprintf(
      text, sizeof(text),
      "packets %llu (kernel drops %llu, ring drops %llu, lost %llu, rejected %llu) | "
      "stream restarts %llu | "
      "frames %llu assembled, %llu partial, %llu skipped, %llu dropped, %llu published, "
      "%llu deadline misses, %llu publish timeouts%s | points %llu published, %llu removed | "
      "filter p50 %.2f p99 %.2f ms | "
      "end-to-end p50 %.2f p99 %.2f max %.2f ms",
      static_cast<unsigned long long>(packets), static_cast<unsigned long long>(kernel_drops),
      static_cast<unsigned long long>(ring_drops), static_cast<unsigned long long>(packets_lost),
      static_cast<unsigned long long>(packets_rejected),
      static_cast<unsigned long long>(stream_restarts),
      static_cast<unsigned long long>(frames_assembled),
      static_cast<unsigned long long>(frames_partial),
      static_cast<unsigned long long>(frames_skipped),
      static_cast<unsigned long long>(frames_dropped),
      static_cast<unsigned long long>(frames_published),
      static_cast<unsigned long long>(deadline_misses),
      static_cast<unsigned long long>(publish_timeouts), degraded ? " DEGRADED" : "",
      static_cast<unsigned long long>(points_published),
      static_cast<unsigned long long>(points_removed), filt.p50_ms, filt.p99_ms, e2e.p50_ms,
      e2e.p99_ms, e2e.max_ms);
  return text;
}

}  // namespace ldn::rt
