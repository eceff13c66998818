#pragma once
// Frames a subscriber missed, by the publisher's own count. PointCloud2 has no sequence number
// (ROS 2 dropped header.seq), so the status topic carries one: how many frames the publisher has
// handed to DDS, and the stamp of the last of them. Between two status samples the publisher
// sent the difference of the counts; the clouds received with stamps in between are what
// arrived of them.

#include <algorithm>
#include <cstdint>
#include <deque>
#include <vector>

namespace ldn::apps {

class FrameGapCounter {
 public:
  /// A cloud arrived with header stamp `stamp_ns` (stamps increase from frame to frame).
  void on_frame(std::int64_t stamp_ns) {
    if (!any_) first_ = stamp_ns;
    any_ = true;
    stamps_.push_back(stamp_ns);
    newest_ = std::max(newest_, stamp_ns);
    judge(false);
  }

  /// A status sample: `frames_sent` frames handed to DDS so far, the last one stamped
  /// `last_stamp_ns`.
  void on_status(std::uint64_t frames_sent, std::int64_t last_stamp_ns) {
    if (!pending_.empty() && frames_sent < pending_.back().sent) {
      // A count that went back is a publisher that started again (its stamps may start over
      // too): what it sent before cannot be told any more, its new count starts afresh.
      // The subscription was there before the new run began: judge it from its first count.
      pending_.clear();
      stamps_.clear();
      any_ = true;
      first_ = last_stamp_ns;
      newest_ = last_stamp_ns;
      last_window_lossy_ = false;
    }
    if (!pending_.empty() && frames_sent == pending_.back().sent) return;  // nothing new
    pending_.push_back({frames_sent, last_stamp_ns});
    judge(false);
  }

  /// End of the subscription: judges the windows up to the last cloud received.
  void finish() { judge(true); }

  /// Frames sent but not received, over the windows judged so far.
  [[nodiscard]] std::uint64_t missed() const noexcept { return missed_; }
  /// Outages: runs of consecutive status windows in which frames were missed.
  [[nodiscard]] std::uint64_t gaps() const noexcept { return gaps_; }

 private:
  struct Mark {
    std::uint64_t sent;
    std::int64_t stamp_ns;
  };

  /// A window (previous mark, next mark] is judged once a later cloud has arrived (the status
  /// topic can overtake the clouds), or at the end once its last cloud has (frames lost after
  /// the last cloud received cannot be told from frames not yet sent). Windows that begin before the first cloud
  /// received are not judged: the subscription may have started inside them.
  void judge(bool final) {
    while (pending_.size() >= 2) {
      const Mark a = pending_[0], b = pending_[1];
      if (final ? newest_ < b.stamp_ns : newest_ <= b.stamp_ns) return;
      pending_.pop_front();
      if (!any_ || a.stamp_ns < first_) continue;
      std::uint64_t received = 0;
      for (const std::int64_t s : stamps_) received += s > a.stamp_ns && s <= b.stamp_ns ? 1 : 0;
      std::erase_if(stamps_, [&](std::int64_t s) { return s <= b.stamp_ns; });
      const std::uint64_t sent = b.sent - a.sent;
      const bool lossy = sent > received;
      if (lossy) missed_ += sent - received;
      if (lossy && !last_window_lossy_) ++gaps_;
      last_window_lossy_ = lossy;
    }
  }

  std::vector<std::int64_t> stamps_;  ///< clouds not yet in a judged window
  std::deque<Mark> pending_;
  bool any_ = false;
  std::int64_t first_ = 0;  ///< stamp of the first cloud received
  std::int64_t newest_ = INT64_MIN;
  std::uint64_t missed_ = 0;
  std::uint64_t gaps_ = 0;
  bool last_window_lossy_ = false;
};

}  // namespace ldn::apps
