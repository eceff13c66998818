#include <gtest/gtest.h>

#include <cmath>

#include "dds_test_support.hpp"
#include "ldn/rt/cloud.hpp"
#include "ldn/rt/dds_publisher.hpp"
#include "rt_test_support.hpp"
#include "wire_reader.hpp"

namespace ldn::rt {
namespace {

using namespace std::chrono_literals;

struct Frame {
  core::RangeImage image{core::RangeImageGeometry{4, 6, 1}};
  FilterResult result;
  Frame() {
    result.prepare(image.geometry());
    for (std::uint32_t r = 0; r < 4; ++r) {
      for (std::uint32_t c = 0; c < 6; ++c) {
        if ((r + c) % 5 == 0) continue;  // no return
        const std::size_t p = image.index(0, r, c);
        image.set_pixel(p, 3.0f, 0.5f * c, -0.25f * r, 0.125f * (r + c), 7.0f + r,
                        core::ReturnType::kSingle, 250000u * c);
        const bool snow = c == 3;
        result.keep[p] = snow ? 0 : 1;
        result.snow_prob[p] = snow ? 0.75f : 0.0625f;
      }
    }
    result.recount(image);
    image.info.start_time_ns = 1'700'000'123'456'789'012LL;
    image.info.receive_time_ns = 1'700'000'124'000'000'500LL;  // host clock, ahead of the sensor's
    image.info.frame_id = 42;
    image.info.complete = true;
  }
};

DdsConfig test_config(const std::string& prefix) {
  DdsConfig c;
  c.domain = test::test_domain();
  c.prefix = prefix;
  c.frame_id = "test_lidar";
  c.points_raw = true;
  c.points_snow = true;
  return c;
}

void expect_fields(const test::DecodedCloud& c) {
  const char* names[] = {"x", "y", "z", "intensity", "ring", "t", "snow_prob"};
  const std::uint32_t offsets[] = {0, 4, 8, 12, 16, 20, 24};
  const std::uint8_t types[] = {7, 7, 7, 7, 4, 7, 7};  // FLOAT32 = 7, UINT16 = 4
  ASSERT_EQ(c.fields.size(), 7u);
  for (std::size_t i = 0; i < 7; ++i) {
    EXPECT_EQ(c.fields[i].name, names[i]);
    EXPECT_EQ(c.fields[i].offset, offsets[i]);
    EXPECT_EQ(c.fields[i].datatype, types[i]);
    EXPECT_EQ(c.fields[i].count, 1u);
  }
  EXPECT_FALSE(c.is_bigendian);
  EXPECT_EQ(c.point_step, 28u);
  EXPECT_EQ(c.row_step, c.width * c.point_step);
  EXPECT_EQ(c.data.size(), static_cast<std::size_t>(c.height) * c.row_step);
}

TEST(DdsNames, RosConventions) {
  EXPECT_EQ(dds_topic_name("lidar", "points"), "rt/lidar/points");
  EXPECT_EQ(dds_topic_name("car/front", "status"), "rt/car/front/status");
  EXPECT_STREQ(point_cloud2_type_name(), "sensor_msgs::msg::dds_::PointCloud2_");
}

TEST(DdsPublisher, OrganizedCloudDecodesFieldByFieldPerTheRosDefinition) {
  test::use_loopback_dds();
  const std::string prefix = test::unique_prefix("ldn_dds_org");
  DdsPublisher publisher(test_config(prefix), TimeSource::kSensor);  // stamps: the sensor's clock
  test::RawReader points(test::test_domain(), dds_topic_name(prefix, "points"));
  test::RawReader raw(test::test_domain(), dds_topic_name(prefix, "points_raw"));
  test::RawReader snow(test::test_domain(), dds_topic_name(prefix, "points_snow"));
  ASSERT_TRUE(publisher.wait_for_readers(1, 10s));
  Frame f;
  publisher.prepare(f.image.geometry());
  ASSERT_EQ(publisher.publish(f.image, f.result), PublishStatus::kOk);

  const auto samples = points.collect(1, 10s);
  ASSERT_EQ(samples.size(), 1u);
  const auto& bytes = samples.front();
  EXPECT_EQ(bytes[0], 0x00);
  EXPECT_EQ(bytes[1], 0x01);  // CDR_LE
  const test::DecodedCloud c = test::decode_point_cloud2(bytes);
  EXPECT_EQ(c.sec, 1'700'000'123);
  EXPECT_EQ(c.nanosec, 456'789'012u);
  EXPECT_EQ(c.frame_id, "test_lidar");
  EXPECT_EQ(c.height, 4u);
  EXPECT_EQ(c.width, 6u);
  EXPECT_FALSE(c.is_dense);
  expect_fields(c);
  std::size_t valid = 0;
  for (std::uint32_t r = 0; r < 4; ++r) {
    for (std::uint32_t c_ = 0; c_ < 6; ++c_) {
      const std::uint8_t* pt = c.data.data() + r * c.row_step + c_ * c.point_step;
      const bool present = (r + c_) % 5 != 0 && c_ != 3;
      if (!present) {
        EXPECT_TRUE(std::isnan(test::le_f32(pt))) << r << "," << c_;
        continue;
      }
      ++valid;
      EXPECT_FLOAT_EQ(test::le_f32(pt + 0), 0.5f * c_);
      EXPECT_FLOAT_EQ(test::le_f32(pt + 4), -0.25f * r);
      EXPECT_FLOAT_EQ(test::le_f32(pt + 8), 0.125f * (r + c_));
      EXPECT_FLOAT_EQ(test::le_f32(pt + 12), 7.0f + r);
      EXPECT_EQ(test::le_u16(pt + 16), r);
      EXPECT_FLOAT_EQ(test::le_f32(pt + 20), 0.00025f * c_);
      EXPECT_FLOAT_EQ(test::le_f32(pt + 24), 0.0625f);
    }
  }
  EXPECT_EQ(valid, f.result.kept);

  // Raw carries every valid point; snow only what was removed.
  const auto raw_samples = raw.collect(1, 10s);
  ASSERT_EQ(raw_samples.size(), 1u);
  const auto rc = test::decode_point_cloud2(raw_samples.front());
  std::size_t raw_valid = 0;
  for (std::size_t i = 0; i < rc.data.size(); i += rc.point_step) {
    raw_valid += std::isnan(test::le_f32(rc.data.data() + i)) ? 0 : 1;
  }
  EXPECT_EQ(raw_valid, f.result.kept + f.result.removed);
  const auto snow_samples = snow.collect(1, 10s);
  ASSERT_EQ(snow_samples.size(), 1u);
  const auto sc = test::decode_point_cloud2(snow_samples.front());
  std::size_t snow_valid = 0;
  for (std::size_t i = 0; i < sc.data.size(); i += sc.point_step) {
    const std::uint8_t* pt = sc.data.data() + i;
    if (std::isnan(test::le_f32(pt))) continue;
    ++snow_valid;
    EXPECT_FLOAT_EQ(test::le_f32(pt + 24), 0.75f);
  }
  EXPECT_EQ(snow_valid, f.result.removed);
}

TEST(DdsPublisher, DenseCloudHoldsOnlyKeptPoints) {
  test::use_loopback_dds();
  const std::string prefix = test::unique_prefix("ldn_dds_dense");
  DdsConfig config = test_config(prefix);
  config.layout = CloudLayout::kDense;
  config.points_raw = false;
  config.points_snow = false;
  DdsPublisher publisher(config);  // stamps: the receive time (the default)
  test::RawReader points(test::test_domain(), dds_topic_name(prefix, "points"));
  ASSERT_TRUE(publisher.wait_for_readers(1, 10s));
  Frame f;
  publisher.prepare(f.image.geometry());
  ASSERT_EQ(publisher.publish(f.image, f.result), PublishStatus::kOk);
  f.image.info.receive_time_ns += 100'000'000;
  ASSERT_EQ(publisher.publish(f.image, f.result), PublishStatus::kOk);
  const auto samples = points.collect(2, 10s);
  ASSERT_EQ(samples.size(), 2u);
  const auto c = test::decode_point_cloud2(samples[1]);
  EXPECT_EQ(c.height, 1u);
  EXPECT_EQ(c.width, f.result.kept);
  EXPECT_TRUE(c.is_dense);
  expect_fields(c);
  EXPECT_EQ(c.sec, 1'700'000'124);
  EXPECT_EQ(c.nanosec, 100'000'500u);
  for (std::size_t i = 0; i < c.data.size(); i += c.point_step) {
    EXPECT_FALSE(std::isnan(test::le_f32(c.data.data() + i)));
  }
}

TEST(DdsPublisher, StatusTopicCarriesTheCounters) {
  test::use_loopback_dds();
  const std::string prefix = test::unique_prefix("ldn_dds_status");
  DdsPublisher publisher(test_config(prefix));
  const dds_entity_t participant = dds_create_participant(test::test_domain(), nullptr, nullptr);
  ASSERT_GT(participant, 0);
  const dds_entity_t topic = dds_create_topic(participant, &ldn_msg_dds__PipelineStatus__desc,
                                              dds_topic_name(prefix, "status").c_str(), nullptr,
                                              nullptr);
  ASSERT_GT(topic, 0);
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  const dds_entity_t reader = dds_create_reader(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  ASSERT_GT(reader, 0);
  std::this_thread::sleep_for(300ms);  // discovery (the status writer is not the points writer)
  PipelineSnapshot snap;
  snap.packets = 1234;
  snap.frames_dropped = 5;
  snap.deadline_misses = 2;
  snap.degraded = true;
  snap.latency[static_cast<std::size_t>(Stage::kFilter)].p99_ms = 12.5;
  publisher.publish_status(snap);
  void* samples[1] = {nullptr};
  dds_sample_info_t info[1];
  dds_return_t n = 0;
  for (int i = 0; i < 500 && n <= 0; ++i) {
    n = dds_take(reader, samples, info, 1, 1);
    if (n <= 0) std::this_thread::sleep_for(10ms);
  }
  ASSERT_EQ(n, 1);
  const auto* s = static_cast<const ldn_msg_dds__PipelineStatus_*>(samples[0]);
  EXPECT_EQ(s->packets, 1234u);
  EXPECT_EQ(s->frames_dropped, 5u);
  EXPECT_EQ(s->deadline_misses, 2u);
  EXPECT_TRUE(s->degraded);
  ASSERT_EQ(s->latencies._length, 5u);
  EXPECT_STREQ(s->latencies._buffer[2].stage, "filter");
  EXPECT_FLOAT_EQ(s->latencies._buffer[2].p99_ms, 12.5f);
  dds_return_loan(reader, samples, n);
  dds_delete(participant);
}

TEST(DdsPublisher, BadCycloneConfigIsAClearError) {
  DdsConfig config = test_config(test::unique_prefix("ldn_dds_bad"));
  config.domain = 231;
  config.cyclone_config = "<CycloneDDS><Domain><NoSuchElement/></Domain></CycloneDDS>";
  try {
    DdsPublisher publisher(config);
    FAIL() << "accepted a broken Cyclone configuration";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("DDS"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ldn::rt
