#include "ldn/drivers/decoder.hpp"

namespace ldn::drivers {

const char* to_string(PacketStatus status) noexcept {
  switch (status) {
    case PacketStatus::kOk: return "ok";
    case PacketStatus::kAuxiliary: return "auxiliary";
    case PacketStatus::kWrongSize: return "wrong size";
    case PacketStatus::kMalformed: return "malformed";
    case PacketStatus::kForeign: return "foreign";
    case PacketStatus::kStale: return "stale";
    case PacketStatus::kDuplicate: return "duplicate";
  }
  return "unknown";
}

void DecoderStats::count(PacketStatus status) noexcept {
  ++packets;
  switch (status) {
    case PacketStatus::kOk: ++packets_decoded; break;
    case PacketStatus::kAuxiliary: ++packets_auxiliary; break;
    case PacketStatus::kWrongSize:
    case PacketStatus::kMalformed:
    case PacketStatus::kForeign: ++packets_rejected; break;
    case PacketStatus::kStale:
    case PacketStatus::kDuplicate: ++packets_stale; break;
  }
}

void DecoderStats::recount_stale_as_decoded() noexcept {
  if (packets_stale == 0) return;
  --packets_stale;
  ++packets_decoded;
}

}  // namespace ldn::drivers
