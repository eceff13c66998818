#include "ldn/rt/filter.hpp"

#include <algorithm>
#include <stdexcept>
#include <utility>

namespace ldn::rt {

void FilterResult::prepare(const core::RangeImageGeometry& geometry) {
  snow_prob.assign(geometry.pixels(), 0.0f);
  keep.assign(geometry.pixels(), 0);
  kept = 0;
  removed = 0;
}

void FilterResult::recount(const core::RangeImage& frame) noexcept {
  std::uint32_t k = 0;
  std::uint32_t r = 0;
  const std::size_t n = std::min(keep.size(), frame.range_m.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (!frame.valid(i)) continue;
    if (keep[i] != 0) {
      ++k;
    } else {
      ++r;
    }
  }
  kept = k;
  removed = r;
}

void PassThroughFilter::filter(const core::RangeImage& in, FilterResult& out) noexcept {
  const std::size_t n = std::min(out.keep.size(), in.range_m.size());
  std::uint32_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const bool valid = in.valid(i);
    out.keep[i] = valid ? 1 : 0;
    out.snow_prob[i] = 0.0f;
    kept += valid ? 1u : 0u;
  }
  out.kept = kept;
  out.removed = 0;
}

ClassicalFilter::ClassicalFilter(std::unique_ptr<core::filters::SnowFilter> filter)
    : filter_(std::move(filter)) {
  if (!filter_) throw std::invalid_argument("classical filter: no filter to wrap");
  name_ = std::string(filter_->name());
  temporal_ = filter_->temporal();
}

void ClassicalFilter::prepare(const core::RangeImageGeometry& geometry) {
  filter_->prepare(geometry);
  is_snow_.assign(geometry.pixels(), 0);
  if (temporal_) {
    previous_.allocate(geometry);
  } else {
    previous_ = core::RangeImage();
  }
  has_previous_ = false;
  last_status_ = core::filters::FilterStatus::kNotPrepared;
}

void ClassicalFilter::remember(const core::RangeImage& frame) noexcept {
  // Copy-assigning vectors of equal size reuses their storage; any other size would allocate,
  // so such a frame is not kept (the wrapped filter rejected it anyway).
  const auto same = [](const auto& a, const auto& b) { return a.size() == b.size(); };
  if (frame.geometry() != previous_.geometry() || !same(frame.range_m, previous_.range_m) ||
      !same(frame.x_m, previous_.x_m) || !same(frame.y_m, previous_.y_m) ||
      !same(frame.z_m, previous_.z_m) || !same(frame.intensity, previous_.intensity) ||
      !same(frame.return_type, previous_.return_type) ||
      !same(frame.time_offset_ns, previous_.time_offset_ns) ||
      !same(frame.column_time_ns, previous_.column_time_ns) ||
      !same(frame.column_valid, previous_.column_valid)) {
    has_previous_ = false;
    return;
  }
  previous_ = frame;
  has_previous_ = true;
}

void ClassicalFilter::filter(const core::RangeImage& in, FilterResult& out) noexcept {
  const core::RangeImage* previous = temporal_ && has_previous_ ? &previous_ : nullptr;
  last_status_ = filter_->filter(in, previous, out.snow_prob, is_snow_);
  const std::size_t n = std::min(out.keep.size(), in.range_m.size());
  if (last_status_ != core::filters::FilterStatus::kOk) {
    // Unfiltered rather than empty: losing the whole cloud is worse than keeping the snow.
    ++rejected_frames_;
    for (std::size_t i = 0; i < n; ++i) out.keep[i] = in.valid(i) ? 1 : 0;
    std::fill(out.snow_prob.begin(),
              out.snow_prob.begin() +
                  static_cast<std::ptrdiff_t>(std::min(n, out.snow_prob.size())),
              0.0f);
    out.recount(in);
    has_previous_ = false;
    return;
  }
  for (std::size_t i = 0; i < n; ++i) {
    out.keep[i] = in.valid(i) && is_snow_[i] == 0 ? 1 : 0;
  }
  out.recount(in);
  if (temporal_) remember(in);
}

}  // namespace ldn::rt
