#pragma once
// In-test DDS subscribers: raw CDR bytes of PointCloud2 samples (decoded by wire_reader.hpp,
// never by the publisher's code) and typed status samples.

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>

#include <chrono>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "ldn/msg/PipelineStatus.h"
#include "sensor_msgs/msg/PointCloud2.h"

namespace ldn::rt::test {

/// A reliable, keep-all reader that hands out each sample's serialized bytes.
class RawReader {
 public:
  RawReader(std::uint32_t domain, const std::string& topic_name,
            const dds_topic_descriptor_t* descriptor = &sensor_msgs_msg_dds__PointCloud2__desc) {
    participant_ = dds_create_participant(domain, nullptr, nullptr);
    if (participant_ < 0) throw std::runtime_error("test reader: participant");
    topic_ = dds_create_topic(participant_, descriptor, topic_name.c_str(), nullptr, nullptr);
    if (topic_ < 0) throw std::runtime_error("test reader: topic");
    dds_qos_t* qos = dds_create_qos();
    dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
    dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
    const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
    dds_qset_data_representation(qos, 1, xcdr1);
    reader_ = dds_create_reader(participant_, topic_, qos, nullptr);
    dds_delete_qos(qos);
    if (reader_ < 0) throw std::runtime_error("test reader: reader");
  }
  ~RawReader() { dds_delete(participant_); }
  RawReader(const RawReader&) = delete;
  RawReader& operator=(const RawReader&) = delete;

  /// Moves every available sample's bytes (encapsulation header first) into `out`.
  void take(std::vector<std::vector<std::uint8_t>>& out) {
    while (true) {
      ddsi_serdata* sd = nullptr;
      dds_sample_info_t info;
      const dds_return_t n = dds_takecdr(reader_, &sd, 1, &info, DDS_ANY_STATE);
      if (n <= 0) break;
      if (info.valid_data) {
        const std::uint32_t size = ddsi_serdata_size(sd);
        std::vector<std::uint8_t> bytes(size);
        ddsi_serdata_to_ser(sd, 0, size, bytes.data());
        out.push_back(std::move(bytes));
      }
      ddsi_serdata_unref(sd);
    }
  }

  /// Collects samples until `count` arrived or `timeout` passed.
  std::vector<std::vector<std::uint8_t>> collect(std::size_t count,
                                                 std::chrono::milliseconds timeout) {
    std::vector<std::vector<std::uint8_t>> out;
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (out.size() < count && std::chrono::steady_clock::now() < until) {
      take(out);
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    take(out);
    return out;
  }

  [[nodiscard]] dds_entity_t reader() const { return reader_; }

 private:
  dds_entity_t participant_ = 0;
  dds_entity_t topic_ = 0;
  dds_entity_t reader_ = 0;
};

}  // namespace ldn::rt::test
