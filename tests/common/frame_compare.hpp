#pragma once
// Comparing decoded frames field by field, for tests that prove two ways of feeding a decoder
// give the same images (shuffled or reordered packets, a restarted stream, a looped capture).

#include <gtest/gtest.h>

#include "ldn/core/range_image.hpp"

namespace ldn::test {

/// Every pixel and column array bit for bit, and the frame start.
inline void expect_same_image(const core::RangeImage& a, const core::RangeImage& b) {
  ASSERT_EQ(a.geometry(), b.geometry());
  EXPECT_EQ(a.range_m, b.range_m);
  EXPECT_EQ(a.x_m, b.x_m);
  EXPECT_EQ(a.y_m, b.y_m);
  EXPECT_EQ(a.z_m, b.z_m);
  EXPECT_EQ(a.intensity, b.intensity);
  EXPECT_EQ(a.return_type, b.return_type);
  EXPECT_EQ(a.time_offset_ns, b.time_offset_ns);
  EXPECT_EQ(a.column_time_ns, b.column_time_ns);
  EXPECT_EQ(a.column_valid, b.column_valid);
  EXPECT_EQ(a.info.start_time_ns, b.info.start_time_ns);
}

/// Same image, and the same frame bookkeeping (all of FrameInfo but the frame id, which counts
/// frames since the decoder was made).
inline void expect_same_frame(const core::RangeImage& a, const core::RangeImage& b) {
  expect_same_image(a, b);
  EXPECT_EQ(a.info.sensor_id, b.info.sensor_id);
  EXPECT_EQ(a.info.end_time_ns, b.info.end_time_ns);
  EXPECT_EQ(a.info.packets_received, b.info.packets_received);
  EXPECT_EQ(a.info.packets_expected, b.info.packets_expected);
  EXPECT_EQ(a.info.columns_missing, b.info.columns_missing);
  EXPECT_EQ(a.info.complete, b.info.complete);
}

}  // namespace ldn::test
