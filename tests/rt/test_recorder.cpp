// The recorder and its MCAP writer: the recorded bytes are the bytes DDS delivers, a slow disk
// drops and counts instead of blocking, bad paths are clear errors. (Foxglove's readers open
// the files in tests/interop/.)

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "common/alloc_counter.hpp"
#include "dds_test_support.hpp"
#include "ldn/rt/dds_publisher.hpp"
#include "ldn/rt/mcap_writer.hpp"
#include "ldn/rt/message_definitions.hpp"
#include "ldn/rt/recorder.hpp"
#include "rt_test_support.hpp"
#include "wire_reader.hpp"

namespace ldn::rt {
namespace {

using namespace std::chrono_literals;

std::filesystem::path temp_file(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("ldn_recorder_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return dir / name;
}

std::vector<std::uint8_t> read_all(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::uint64_t le_u64(const std::uint8_t* p) {
  return test::le_u32(p) | static_cast<std::uint64_t>(test::le_u32(p + 4)) << 32;
}

struct RecordedMessage {
  std::uint16_t channel;
  std::uint32_t sequence;
  std::vector<std::uint8_t> data;
};

/// The messages of an uncompressed MCAP file, from its chunks, read per the specification
/// (independently of the writer); also checks the magic at both ends.
std::vector<RecordedMessage> read_uncompressed_mcap(const std::vector<std::uint8_t>& file,
                                                    std::map<std::uint16_t, std::string>& topics) {
  static const std::uint8_t magic[] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};
  if (file.size() < 16 || std::memcmp(file.data(), magic, 8) != 0 ||
      std::memcmp(file.data() + file.size() - 8, magic, 8) != 0) {
    throw std::runtime_error("no MCAP magic at both ends");
  }
  std::vector<RecordedMessage> out;
  auto parse = [&](std::span<const std::uint8_t> records, auto& self) -> void {
    for (std::size_t at = 0; at + 9 <= records.size();) {
      const std::uint8_t op = records[at];
      const std::uint64_t len = le_u64(&records[at + 1]);
      if (at + 9 + len > records.size()) throw std::runtime_error("record past the end");
      const std::uint8_t* p = &records[at + 9];
      if (op == 0x04) {  // Channel: id, schema id, topic
        const std::uint32_t n = test::le_u32(p + 4);
        topics[test::le_u16(p)] = std::string(reinterpret_cast<const char*>(p + 8), n);
      } else if (op == 0x05) {  // Message: channel, sequence, log time, publish time, data
        out.push_back({test::le_u16(p), test::le_u32(p + 2), {p + 22, p + len}});
      } else if (op == 0x06) {  // Chunk: 3 times u64, crc, compression, u64 length, records
        const std::uint32_t clen = test::le_u32(p + 28);
        if (clen != 0) throw std::runtime_error("compressed chunk");
        const std::uint64_t rlen = le_u64(p + 32);
        self(std::span<const std::uint8_t>(p + 40, rlen), self);
      }
      at += 9 + len;
    }
  };
  parse(std::span<const std::uint8_t>(file).subspan(8, file.size() - 16), parse);
  return out;
}

struct Frame {
  core::RangeImage image{core::RangeImageGeometry{16, 32, 1}};
  FilterResult result;
  Frame() {
    result.prepare(image.geometry());
    for (std::uint32_t r = 0; r < 16; ++r) {
      for (std::uint32_t c = 0; c < 32; ++c) {
        if ((r + c) % 7 == 0) continue;
        const std::size_t p = image.index(0, r, c);
        image.set_pixel(p, 5.0f, 0.5f * c, -0.25f * r, 1.0f, 3.0f, core::ReturnType::kSingle,
                        1000u * c);
        result.keep[p] = c % 4 == 0 ? 0 : 1;
        result.snow_prob[p] = c % 4 == 0 ? 0.875f : 0.125f;
      }
    }
    result.recount(image);
    image.info.start_time_ns = 1'700'000'000'123'456'789LL;
    image.info.complete = true;
  }
};

TEST(Recorder, RecordedBytesAreTheBytesDdsDelivers) {
  test::use_loopback_dds();
  const std::string prefix = test::unique_prefix("ldn_rec");
  DdsConfig config;
  config.domain = test::test_domain();
  config.prefix = prefix;
  config.frame_id = "rec_lidar";
  config.points_raw = true;
  config.points_snow = true;
  const auto path = temp_file("wire.mcap");
  RecorderOptions options;
  options.path = path;
  options.compression = McapCompression::kNone;
  options.cloud_slots = 16;  // the nine clouds are published back to back
  std::vector<std::vector<std::uint8_t>> wire_points, wire_raw, wire_snow, wire_status;
  {
    DdsPublisher publisher(config);
    Recorder recorder(options);
    publisher.record_to(recorder);
    test::RawReader points(config.domain, dds_topic_name(prefix, "points"));
    test::RawReader raw(config.domain, dds_topic_name(prefix, "points_raw"));
    test::RawReader snow(config.domain, dds_topic_name(prefix, "points_snow"));
    test::RawReader status(config.domain, dds_topic_name(prefix, "status"),
                           &ldn_msg_dds__PipelineStatus__desc);
    ASSERT_TRUE(publisher.wait_for_readers(1, 10s));
    recorder.start();
    Frame f;
    publisher.prepare(f.image.geometry());
    for (int i = 0; i < 3; ++i) {
      f.image.info.start_time_ns += 100'000'000;
      ASSERT_EQ(publisher.publish(f.image, f.result), PublishStatus::kOk);
    }
    PipelineSnapshot snap;
    snap.frames_published = 3;
    snap.packets = 1234;
    publisher.publish_status(snap);
    wire_points = points.collect(3, 10s);
    wire_raw = raw.collect(3, 10s);
    wire_snow = snow.collect(3, 10s);
    wire_status = status.collect(1, 10s);
    recorder.stop();
    const RecorderStats stats = recorder.stats();
    EXPECT_EQ(stats.messages, 10u);
    EXPECT_EQ(stats.clouds, 9u);
    EXPECT_EQ(stats.dropped, 0u);
    EXPECT_EQ(stats.error, "");
  }
  ASSERT_EQ(wire_points.size(), 3u);
  ASSERT_EQ(wire_status.size(), 1u);
  std::map<std::uint16_t, std::string> topics;
  const auto recorded = read_uncompressed_mcap(read_all(path), topics);
  std::map<std::string, std::vector<std::vector<std::uint8_t>>> by_topic;
  for (const auto& m : recorded) by_topic[topics.at(m.channel)].push_back(m.data);
  const std::string ros = "/" + prefix + "/";
  EXPECT_EQ(by_topic[ros + "points"], wire_points);
  EXPECT_EQ(by_topic[ros + "points_raw"], wire_raw);
  EXPECT_EQ(by_topic[ros + "points_snow"], wire_snow);
  EXPECT_EQ(by_topic[ros + "status"], wire_status);
  // And they are what the ROS definition says (the project's independent decoder).
  const test::DecodedCloud c = test::decode_point_cloud2(by_topic[ros + "points"].at(0));
  EXPECT_EQ(c.frame_id, "rec_lidar");
  EXPECT_EQ(c.height * c.width, 16u * 32u);
}

/// A PointCloud2 sample over `data` (no DDS needed to serialize it).
struct CloudSample {
  std::vector<std::uint8_t> data;
  std::array<sensor_msgs_msg_dds__PointField_, 1> fields{};
  sensor_msgs_msg_dds__PointCloud2_ sample{};
  explicit CloudSample(std::size_t bytes) : data(bytes, 0x5a) {
    fields[0].name = const_cast<char*>("x");
    fields[0].datatype = 7;
    fields[0].count = 1;
    sample.header.frame_id = const_cast<char*>("slow");
    sample.fields._buffer = fields.data();
    sample.fields._length = sample.fields._maximum = 1;
    sample.height = 1;
    sample.width = static_cast<std::uint32_t>(bytes / 4);
    sample.point_step = 4;
    sample.row_step = static_cast<std::uint32_t>(bytes);
    sample.data._buffer = data.data();
    sample.data._length = sample.data._maximum = static_cast<std::uint32_t>(bytes);
  }
};

TEST(Recorder, RecordingAllocatesNothingOnceTheSlotsAreSized) {
  RecorderOptions options;
  options.path = temp_file("alloc.mcap");
  options.compression = McapCompression::kNone;
  options.cloud_slots = 4;
  options.cloud_slot_bytes = 1u << 20;
  Recorder recorder(options);
  const std::uint16_t channel = recorder.add_channel(
      "/alloc/points", point_cloud2_definition().name, point_cloud2_definition().text);
  CloudSample cloud(512u << 10);
  // The thread is not started: the slots fill, then the rest is dropped; neither allocates.
  const std::uint64_t before = ldn::test::allocation_count();
  for (int i = 0; i < 6; ++i) {
    (void)recorder.record(Recorder::Lane::kClouds, channel, &cloud.sample,
                          sensor_msgs_msg_dds__PointCloud2__desc, i);
  }
  EXPECT_EQ(ldn::test::allocation_count(), before);
  recorder.start();
  recorder.stop();
  const RecorderStats stats = recorder.stats();
  EXPECT_EQ(stats.messages, 4u);
  EXPECT_EQ(stats.dropped, 2u);
  EXPECT_EQ(stats.clouds_dropped, 2u);
}

// A disk that does not keep up (a pipe nobody reads until the end): record() keeps returning,
// the samples that find no free slot are dropped and counted, the rest are in the file.
TEST(Recorder, SlowDiskDropsAndCountsInsteadOfBlocking) {
  const auto fifo = temp_file("slow.fifo");
  std::filesystem::remove(fifo);
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  std::atomic<bool> drain{false};
  std::vector<std::uint8_t> received;
  std::thread reader([&] {
    const int fd = open(fifo.c_str(), O_RDONLY);
    while (!drain.load()) std::this_thread::sleep_for(1ms);
    std::uint8_t buffer[1 << 16];
    for (ssize_t n; (n = read(fd, buffer, sizeof(buffer))) > 0;) {
      received.insert(received.end(), buffer, buffer + n);
    }
    close(fd);
  });
  RecorderOptions options;
  options.path = fifo;
  options.compression = McapCompression::kNone;
  options.cloud_slots = 2;
  options.cloud_slot_bytes = 2u << 20;
  std::uint64_t accepted = 0;
  constexpr int kClouds = 20;
  {
    Recorder recorder(options);
    const std::uint16_t channel = recorder.add_channel(
        "/slow/points", point_cloud2_definition().name, point_cloud2_definition().text);
    recorder.start();
    CloudSample cloud(1536u << 10);  // a 4 MiB chunk holds 2: the third blocks on the pipe
    for (int i = 0; i < kClouds; ++i) {
      accepted += recorder.record(Recorder::Lane::kClouds, channel, &cloud.sample,
                                  sensor_msgs_msg_dds__PointCloud2__desc, i)
                      ? 1
                      : 0;
    }
    drain.store(true);
    recorder.stop();
    const RecorderStats stats = recorder.stats();
    EXPECT_GT(stats.dropped, 0u);
    EXPECT_EQ(stats.messages + stats.dropped, static_cast<std::uint64_t>(kClouds));
    EXPECT_EQ(stats.messages, accepted);
  }
  reader.join();
  std::map<std::uint16_t, std::string> topics;
  const auto recorded = read_uncompressed_mcap(received, topics);
  EXPECT_EQ(recorded.size(), accepted);
  for (std::size_t i = 1; i < recorded.size(); ++i) {
    EXPECT_GT(recorded[i].sequence, recorded[i - 1].sequence);  // gaps where it dropped
  }
}

// Stopping on a disk far slower than the stream: what is queued is written for at most the
// stop limit, the rest dropped and counted, and the file still closes as valid MCAP.
TEST(Recorder, StopOnASlowDiskWritesForItsLimitThenDropsAndCountsTheRest) {
  const auto fifo = temp_file("slow-stop.fifo");
  std::filesystem::remove(fifo);
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  std::atomic<bool> fast{false};
  std::vector<std::uint8_t> received;
  std::thread reader([&] {
    const int fd = open(fifo.c_str(), O_RDONLY);
    std::uint8_t buffer[1 << 16];
    for (ssize_t n; (n = read(fd, buffer, fast.load() ? sizeof(buffer) : 4096)) > 0;) {
      received.insert(received.end(), buffer, buffer + n);
      if (!fast.load()) std::this_thread::sleep_for(5ms);  // under 1 MB/s
    }
    close(fd);
  });
  RecorderOptions options;
  options.path = fifo;
  options.compression = McapCompression::kNone;
  options.cloud_slots = 8;
  options.cloud_slot_bytes = 2u << 20;
  options.stop_drain_limit = 100ms;
  constexpr int kClouds = 8;
  RecorderStats stats;
  {
    Recorder recorder(options);
    const std::uint16_t channel = recorder.add_channel(
        "/slow/points", point_cloud2_definition().name, point_cloud2_definition().text);
    recorder.start();
    CloudSample cloud(1536u << 10);  // 12 MiB queued: over 12 s at the reader's pace
    for (int i = 0; i < kClouds; ++i) {
      ASSERT_TRUE(recorder.record(Recorder::Lane::kClouds, channel, &cloud.sample,
                                  sensor_msgs_msg_dds__PointCloud2__desc, i));
    }
    // The disk speeds up once the limit has passed, so that closing the file is quick.
    std::thread speed_up([&] {
      std::this_thread::sleep_for(300ms);
      fast.store(true);
    });
    recorder.stop();
    speed_up.join();
    stats = recorder.stats();
  }
  reader.join();
  EXPECT_GT(stats.dropped_at_stop, 0u);
  EXPECT_EQ(stats.dropped, stats.dropped_at_stop);
  EXPECT_EQ(stats.messages + stats.dropped, static_cast<std::uint64_t>(kClouds));
  EXPECT_TRUE(stats.error.empty()) << stats.error;
  std::map<std::uint16_t, std::string> topics;
  EXPECT_EQ(read_uncompressed_mcap(received, topics).size(), stats.messages);
}

TEST(Recorder, UnwritablePathIsAClearError) {
  RecorderOptions options;
  options.path = "/nonexistent/dir/x.mcap";
  try {
    Recorder recorder(options);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/x.mcap"), std::string::npos) << e.what();
  }
  options.path = "/dev/full";
  EXPECT_THROW(Recorder{options}, std::runtime_error);
  EXPECT_THROW((void)parse_mcap_compression("lz4"), std::runtime_error);
}

}  // namespace
}  // namespace ldn::rt
