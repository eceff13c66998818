#pragma once
/// @file message_definitions.hpp
/// @brief The ROS 2 message definitions (rt/msg/*.msg) of the published types, in the form
/// rosbag2 stores as an MCAP schema with encoding "ros2msg": the root type's text, then every
/// type it uses after a line of 80 '=' and "MSG: package/Type".

#include <string>

namespace ldn::rt {

struct MessageDefinition {
  std::string name;  ///< "sensor_msgs/msg/PointCloud2"
  std::string text;  ///< the concatenated definition
};

[[nodiscard]] const MessageDefinition& point_cloud2_definition();
[[nodiscard]] const MessageDefinition& pipeline_status_definition();

}  // namespace ldn::rt
