// Decoding with the libraries Foxglove uses: the official ROS 2 message definitions
// (@foxglove/rosmsg-msgs-common), .msg text parsed by @foxglove/rosmsg, CDR read by
// @foxglove/rosmsg2-serialization. Shared by the wire and MCAP checks.
import { parse } from "@foxglove/rosmsg";
import { ros2humble } from "@foxglove/rosmsg-msgs-common";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

/// A reader for an official type ("sensor_msgs/PointCloud2"): its definition first, then
/// every definition it may refer to.
export function officialReader(name) {
  const root = ros2humble[name];
  if (root === undefined) throw new Error(`no official definition of ${name}`);
  return new MessageReader([root, ...Object.values(ros2humble).filter((d) => d !== root)]);
}

/// A reader for concatenated .msg text (the MCAP "ros2msg" schema form).
export function textReader(text) {
  return new MessageReader(parse(text, { ros2: true }));
}

/// The fields (name, type, array-ness) of every non-constant member, for comparing a schema
/// text with the official definition.
export function shape(definitions) {
  return definitions.map((d) => ({
    name: d.name?.replace("/msg/", "/"),
    fields: d.definitions
      .filter((f) => !f.isConstant)
      .map((f) => `${f.type.replace("/msg/", "/")}${f.isArray ? "[]" : ""} ${f.name}`),
  }));
}

export function check(condition, message) {
  if (!condition) throw new Error(message);
}

export function expectEqual(actual, expected, what) {
  // Canonical: bigints spelled out, object keys sorted (nlohmann::json sorts them).
  const canonical = (_, x) => {
    if (typeof x === "bigint") return `${x}n`;
    if (x === null || typeof x !== "object" || Array.isArray(x) || ArrayBuffer.isView(x)) return x;
    return Object.fromEntries(Object.keys(x).sort().map((k) => [k, x[k]]));
  };
  const text = (v) => JSON.stringify(v, canonical);
  const a = text(actual);
  const e = text(expected);
  if (a !== e) throw new Error(`${what}: ${a} != ${e}`);
}

/// Compares a decoded PointCloud2 with the project's view of it (echo --raw's .json).
export function expectCloudMatches(msg, view, what) {
  expectEqual(msg.header.stamp, view.stamp, `${what}: header.stamp`);
  expectEqual(msg.header.frame_id, view.frame_id, `${what}: header.frame_id`);
  for (const key of ["height", "width", "is_bigendian", "point_step", "row_step", "is_dense"]) {
    expectEqual(msg[key], view[key], `${what}: ${key}`);
  }
  expectEqual(msg.fields, view.fields, `${what}: fields`);
  expectEqual(msg.data.length, view.data_length, `${what}: data length`);
}

/// The valid points' x, y, z, intensity (float32, little-endian) as echo writes them (.bin),
/// read from the decoded message with its own field list and strides.
export function validPoints(msg) {
  const offset = (name) => msg.fields.find((f) => f.name === name && f.datatype === 7)?.offset;
  const [x, y, z, intensity] = ["x", "y", "z", "intensity"].map(offset);
  check(x !== undefined && y !== undefined && z !== undefined, "no float32 x/y/z fields");
  const view = new DataView(msg.data.buffer, msg.data.byteOffset, msg.data.byteLength);
  const out = [];
  const little = !msg.is_bigendian;
  for (let r = 0; r < msg.height; ++r) {
    for (let c = 0; c < msg.width; ++c) {
      const p = r * msg.row_step + c * msg.point_step;
      const v = [x, y, z].map((o) => view.getFloat32(p + o, little));
      if (!v.every(Number.isFinite)) continue;
      out.push(...v, intensity === undefined ? 0 : view.getFloat32(p + intensity, little));
    }
  }
  return Float32Array.from(out);
}
