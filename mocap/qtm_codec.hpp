#pragma once
// Qualisys Track Manager's real-time (RT) protocol, the packets flockd reads and (for the
// mock mocap and tests) writes, from Qualisys's public protocol description (docs/mocap.md,
// "Qualisys"). Little-endian: the byte order of the server's port base + 1 (22223), which is
// the one flockd connects to.
//
// Every packet, on the TCP command channel and in each UDP datagram of a stream:
//   u32 size (these 8 header bytes included), u32 type, the payload.
// Types: 0 error, 1 command, 2 XML, 3 data, 4 no more data, 5 C3D file, 6 event, 7 discover,
// 8 QTM file. Error, command and XML payloads are NUL-terminated text; an event is one byte.
//
// A data payload: i64 timestamp (microseconds, QTM's clock), u32 frame number, u32 component
// count, then each component: u32 size (its 8 header bytes included), u32 type, the data.
// Read here: 6D (type 5) and 6D with residuals (11): i32 body count, u16 2D drop rate, u16
// out-of-sync rate, then per body f32 x, y, z (mm), f32 rotation[9] (column by column),
// and (11) f32 residual. An untracked body is sent with NaN in its position. 3D without
// labels (type 2) and with residuals (10): u32 marker count, u16 2D drop rate, u16 out-of-
// sync rate, then per marker f32 x, y, z (mm), u32 id (QTM's trajectory number, kept while
// it tracks the point), and (10) f32 residual. Any other component is skipped by its size. A NaN in
// a tracked body's rotation is not an error here: the reader keeps that body's position and drops
// its attitude.
//
// The 6D parameters (the XML reply to "GetParameters 6D") name the bodies, in the order the
// data lists them: <The_6D> <Body> <Name>cf1</Name> ... </Body> ... </The_6D>.
// Decoding is total: any input gives a value or an error, never a crash.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "mocap/plain_codec.hpp"  // PlainDecodeError: the kinds malformed input is counted by

namespace flockd::mocap {

enum class QtmPacketType : std::uint32_t {
  error = 0,
  command = 1,
  xml = 2,
  data = 3,
  no_more_data = 4,
  c3d_file = 5,
  event = 6,
  discover = 7,
  qtm_file = 8,
};
std::string_view to_string(QtmPacketType t);

// The server's base port is 22222 (QTM's default); + 1 is its little-endian RT port.
inline constexpr std::uint16_t kQtmLittleEndianPort = 22223;
inline constexpr std::size_t kQtmHeaderBytes = 8;
// Bigger than any packet flockd asks for (a 6D XML of 50 bodies is ~100 kB): a size above it
// is a broken stream, not a packet to wait for.
inline constexpr std::size_t kQtmMaxPacketBytes = 4u << 20;

enum class QtmComponent : std::uint32_t {
  three_d_no_labels = 2,
  six_d = 5,
  three_d_no_labels_residual = 10,
  six_d_residual = 11,
};

struct QtmPacket {
  QtmPacketType type = QtmPacketType::error;
  std::span<const std::uint8_t> payload;
  std::size_t size = 0;  // the whole packet, header included
};

// The packet at the start of `d`. Fewer bytes than its header says: nullopt (wait for more,
// on TCP). A size below the header, above kQtmMaxPacketBytes, or an unknown type: an error.
Result<std::optional<QtmPacket>, PlainDecodeError> decode_qtm_packet(
    std::span<const std::uint8_t> d);
std::vector<std::uint8_t> encode_qtm_packet(QtmPacketType type,
                                            std::span<const std::uint8_t> payload);
// A command, error or XML packet: the text and its NUL.
std::vector<std::uint8_t> encode_qtm_text(QtmPacketType type, std::string_view text);
// A text payload without its NUL (and whatever follows it); bad_field when there is none.
Result<std::string, PlainDecodeError> decode_qtm_text(std::span<const std::uint8_t> payload);

struct QtmBody {
  std::array<float, 3> position_mm{};
  std::array<float, 9> rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};  // column by column
  std::optional<float> residual;                             // 6D with residuals only
  bool tracked() const;                                      // a finite position
  // The rotation as a matrix (element (row, c) is rotation[3c + row]), and back.
  Eigen::Matrix3d rotation_matrix() const;
  void set_rotation(const Eigen::Matrix3d& r);
};

struct QtmMarker {
  std::array<float, 3> position_mm{};
  std::uint32_t id = 0;
  std::optional<float> residual;  // 3D without labels with residuals only
};

struct QtmFrame {
  std::int64_t timestamp_us = 0;
  std::uint32_t frame_number = 0;
  std::uint16_t drop_rate_2d = 0, out_of_sync_rate = 0;  // of the last component read
  bool has_6d = false;       // the frame carried a 6D component (with or without residuals)
  bool has_markers = false;  // ... a 3D-without-labels component (with or without residuals)
  std::vector<QtmBody> bodies;
  std::vector<QtmMarker> markers;
};

Result<QtmFrame, PlainDecodeError> decode_qtm_data(std::span<const std::uint8_t> payload);
// A data payload of a 6D component when `has_6d` and a 3D-without-labels component when
// `has_markers`, each with residuals when `residual`.
std::vector<std::uint8_t> encode_qtm_data(const QtmFrame& f, bool residual);

// The body names of a 6D parameters XML, in order; XML entities (&amp; &lt; &gt; &quot;
// &apos;) decoded. An XML without <The_6D> is bad_field; one without bodies, an empty list.
Result<std::vector<std::string>, PlainDecodeError> decode_qtm_6d_names(std::string_view xml);
std::string encode_qtm_6d_parameters(const std::vector<std::string>& names);

// The events flockd reacts to (an event payload is its number, one byte).
enum class QtmEvent : std::uint8_t {
  connected = 1,
  connection_closed = 2,
  capture_started = 3,
  capture_stopped = 4,
  calibration_started = 6,
  calibration_stopped = 7,
  rt_from_file_started = 8,
  rt_from_file_stopped = 9,
  waiting_for_trigger = 10,
  camera_settings_changed = 11,
  qtm_shutting_down = 12,
  capture_saved = 13,
};
std::string_view to_string(QtmEvent e);

}  // namespace flockd::mocap
