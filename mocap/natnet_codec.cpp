#include "mocap/natnet_codec.hpp"

#include <algorithm>
#include <cmath>

#include "mocap/le_bytes.hpp"

namespace flockd::mocap {

std::string_view to_string(NatNetMessage m) {
  switch (m) {
    case NatNetMessage::connect:
      return "connect";
    case NatNetMessage::server_info:
      return "server_info";
    case NatNetMessage::request:
      return "request";
    case NatNetMessage::response:
      return "response";
    case NatNetMessage::request_model_def:
      return "request_model_def";
    case NatNetMessage::model_def:
      return "model_def";
    case NatNetMessage::request_frame:
      return "request_frame";
    case NatNetMessage::frame:
      return "frame";
    case NatNetMessage::message_string:
      return "message_string";
    case NatNetMessage::disconnect:
      return "disconnect";
    case NatNetMessage::keep_alive:
      return "keep_alive";
    case NatNetMessage::unrecognized_request:
      return "unrecognized_request";
  }
  return "?";
}

namespace {

constexpr std::size_t kNameField = 256;  // the server info's fixed name field
constexpr std::size_t kMaxNatNetName = 255;
constexpr std::int32_t kMaxItems = 100000;  // no section of a real frame has more
constexpr std::size_t kLabeledMarkerBytes = 4 + 12 + 4 + 2 + 4;

Unexpected<PlainDecodeError> fail(PlainError kind, std::string detail) {
  return unexpected(PlainDecodeError{kind, std::move(detail)});
}

// Checks that n more bytes are there for `what`.
bool has(const LeReader& r, std::size_t n) {
  return r.left() >= n;
}

Unexpected<PlainDecodeError> short_of(const LeReader& r, const std::string& what) {
  return fail(PlainError::truncated, what + " at byte " + std::to_string(r.at()));
}

// A section's item count, and from 4.1 on its byte count: the count must be sane and (4.1)
// the bytes must be there.
struct Section {
  std::int32_t count = 0;
  std::optional<std::size_t> bytes;  // 4.1 on
  std::size_t begins = 0;            // where its items begin
};
Result<Section, PlainDecodeError> section(LeReader& r, NatNetVersion v, const std::string& what) {
  const bool sized = v.at_least(4, 1);
  if (!has(r, sized ? 8 : 4)) return short_of(r, what + " count");
  Section s;
  s.count = r.i32();
  if (s.count < 0 || s.count > kMaxItems) {
    return fail(PlainError::bad_field, what + ": count " + std::to_string(s.count));
  }
  if (sized) {
    const std::int32_t b = r.i32();
    if (b < 0 || static_cast<std::size_t>(b) > r.left()) {
      return fail(PlainError::truncated, what + ": " + std::to_string(b) + " bytes, " +
                                             std::to_string(r.left()) + " left");
    }
    s.bytes = static_cast<std::size_t>(b);
  }
  s.begins = r.at();
  return s;
}

// From 4.1 on a section must end where its byte count says.
std::optional<PlainDecodeError> ends_right(const LeReader& r, const Section& s,
                                           const std::string& what) {
  if (!s.bytes || r.at() == s.begins + *s.bytes) return std::nullopt;
  return PlainDecodeError{PlainError::bad_field, what + ": " + std::to_string(r.at() - s.begins) +
                                                     " bytes read, " + std::to_string(*s.bytes) +
                                                     " said"};
}

// Skips `count` items of `size` bytes each.
std::optional<PlainDecodeError> skip_items(LeReader& r, std::int32_t count, std::size_t size,
                                           const std::string& what) {
  const std::size_t n = static_cast<std::size_t>(count) * size;
  if (!has(r, n)) return PlainDecodeError{PlainError::truncated, what};
  r.skip(n);
  return std::nullopt;
}

// Force plates and devices: i32 id, i32 channels, each: i32 frames, frames x f32.
std::optional<PlainDecodeError> skip_analog(LeReader& r, const Section& s,
                                            const std::string& what) {
  for (std::int32_t k = 0; k < s.count; ++k) {
    if (!has(r, 8)) return PlainDecodeError{PlainError::truncated, what};
    r.skip(4);
    const std::int32_t channels = r.i32();
    if (channels < 0 || channels > kMaxItems) {
      return PlainDecodeError{PlainError::bad_field, what + ": channels"};
    }
    for (std::int32_t c = 0; c < channels; ++c) {
      if (!has(r, 4)) return PlainDecodeError{PlainError::truncated, what};
      const std::int32_t frames = r.i32();
      if (frames < 0 || frames > kMaxItems) {
        return PlainDecodeError{PlainError::bad_field, what + ": frames"};
      }
      if (auto e = skip_items(r, frames, 4, what)) return e;
    }
  }
  return std::nullopt;
}

// One rigid body (also a skeleton's bone), NatNet 3.0 on: 38 bytes.
constexpr std::size_t kRigidBodyBytes = 4 + 7 * 4 + 4 + 2;

NatNetRigidBody read_rigid_body(LeReader& r) {
  NatNetRigidBody b;
  b.id = r.i32();
  for (auto& c : b.position) c = r.f32();
  for (auto& c : b.quaternion) c = r.f32();
  b.mean_error = r.f32();
  b.tracked = (r.u16() & 0x01) != 0;
  return b;
}

}  // namespace

Result<NatNetPacket, PlainDecodeError> decode_natnet_packet(std::span<const std::uint8_t> d) {
  LeReader r(d);
  if (!has(r, 4)) return fail(PlainError::truncated, std::to_string(d.size()) + " bytes");
  NatNetPacket p;
  p.id = r.u16();
  const std::size_t n = r.u16();
  if (n > r.left()) {
    return fail(PlainError::truncated, "payload of " + std::to_string(n) + " bytes, " +
                                           std::to_string(r.left()) + " there");
  }
  if (n < r.left()) {
    return fail(PlainError::trailing, std::to_string(r.left() - n) + " bytes after the payload");
  }
  p.payload = d.subspan(4, n);
  return p;
}

std::vector<std::uint8_t> encode_natnet_packet(NatNetMessage id,
                                               std::span<const std::uint8_t> payload) {
  std::vector<std::uint8_t> out;
  out.reserve(4 + payload.size());
  put_u16(out, static_cast<std::uint16_t>(id));
  put_u16(out, static_cast<std::uint16_t>(payload.size()));
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

Result<NatNetServerInfo, PlainDecodeError> decode_server_info(std::span<const std::uint8_t> p) {
  LeReader r(p);
  if (!has(r, kNameField + 8)) return short_of(r, "server info");
  NatNetServerInfo s;
  const std::string field = r.bytes(kNameField);
  s.app_name = field.substr(0, field.find('\0'));
  for (auto& b : s.app_version) b = r.u8();
  for (auto& b : s.natnet_version) b = r.u8();
  if (s.natnet_version[0] >= 3) {
    if (!has(r, 8 + 2 + 1 + 4)) return short_of(r, "server info (NatNet 3.0 fields)");
    s.clock_hz = r.u64();
    s.data_port = r.u16();
    s.multicast = r.u8() != 0;
    for (auto& b : s.multicast_group) b = r.u8();
  }
  return s;
}

std::vector<std::uint8_t> encode_server_info(const NatNetServerInfo& info) {
  std::vector<std::uint8_t> p(kNameField, 0);
  std::copy_n(info.app_name.begin(), std::min(info.app_name.size(), kNameField - 1), p.begin());
  for (auto b : info.app_version) put_u8(p, b);
  for (auto b : info.natnet_version) put_u8(p, b);
  put_u64(p, info.clock_hz);
  put_u16(p, info.data_port);
  put_u8(p, info.multicast ? 1 : 0);
  for (auto b : info.multicast_group) put_u8(p, b);
  return encode_natnet_packet(NatNetMessage::server_info, p);
}

Result<std::vector<NatNetRigidBodyDef>, PlainDecodeError> decode_model_def(
    std::span<const std::uint8_t> p, NatNetVersion v) {
  LeReader r(p);
  if (!has(r, 4)) return short_of(r, "dataset count");
  const std::int32_t datasets = r.i32();
  if (datasets < 0 || datasets > kMaxItems) {
    return fail(PlainError::bad_field, "dataset count " + std::to_string(datasets));
  }
  std::vector<NatNetRigidBodyDef> out;
  const bool sized = v.at_least(4, 1);
  for (std::int32_t k = 0; k < datasets; ++k) {
    const std::string what = "dataset " + std::to_string(k);
    if (!has(r, sized ? 8 : 4)) return short_of(r, what);
    const std::int32_t type = r.i32();
    std::optional<std::size_t> bytes;
    if (sized) {
      const std::int32_t b = r.i32();
      if (b < 0 || static_cast<std::size_t>(b) > r.left()) return short_of(r, what + " bytes");
      bytes = static_cast<std::size_t>(b);
    }
    const std::size_t begins = r.at();
    if (type == 1) {
      auto name = r.cstring(kMaxNatNetName);
      if (!name) return fail(PlainError::bad_field, what + ": rigid body name");
      if (!has(r, 4 + 4 + 12 + 4)) return short_of(r, what);
      NatNetRigidBodyDef d;
      d.name = *name;
      d.id = r.i32();
      r.skip(4 + 12);  // parent, offset
      const std::int32_t markers = r.i32();
      if (markers < 0 || markers > kMaxItems)
        return fail(PlainError::bad_field, what + ": markers");
      if (auto e = skip_items(r, markers, 12 + 4, what + ": markers")) return unexpected(*e);
      if (v.major >= 4) {
        for (std::int32_t m = 0; m < markers; ++m) {
          if (!r.cstring(kMaxNatNetName))
            return fail(PlainError::bad_field, what + ": marker name");
        }
      }
      out.push_back(std::move(d));
    } else if (bytes) {
      r.skip(*bytes);
    } else if (type == 0) {  // a marker set: name, i32 n, n names
      if (!r.cstring(kMaxNatNetName)) return fail(PlainError::bad_field, what + ": marker set");
      if (!has(r, 4)) return short_of(r, what);
      const std::int32_t n = r.i32();
      if (n < 0 || n > kMaxItems) return fail(PlainError::bad_field, what + ": markers");
      for (std::int32_t m = 0; m < n; ++m) {
        if (!r.cstring(kMaxNatNetName)) return fail(PlainError::bad_field, what + ": marker name");
      }
    } else if (type == 2) {  // a skeleton: name, i32 id, i32 n bones (name, id, parent, offset)
      if (!r.cstring(kMaxNatNetName)) return fail(PlainError::bad_field, what + ": skeleton");
      if (!has(r, 8)) return short_of(r, what);
      r.skip(4);
      const std::int32_t n = r.i32();
      if (n < 0 || n > kMaxItems) return fail(PlainError::bad_field, what + ": bones");
      for (std::int32_t m = 0; m < n; ++m) {
        if (!r.cstring(kMaxNatNetName)) return fail(PlainError::bad_field, what + ": bone");
        if (auto e = skip_items(r, 1, 4 + 4 + 12, what + ": bone")) return unexpected(*e);
      }
    } else {
      // Before 4.1 a force plate, device or camera cannot be skipped without its layout;
      // those come after the rigid bodies: what was read is the list.
      return out;
    }
    if (bytes && r.at() != begins + *bytes) {
      return fail(PlainError::bad_field, what + ": " + std::to_string(r.at() - begins) +
                                             " bytes read, " + std::to_string(*bytes) + " said");
    }
  }
  if (r.left() != 0) return fail(PlainError::trailing, std::to_string(r.left()) + " bytes");
  return out;
}

std::vector<std::uint8_t> encode_model_def(const std::vector<NatNetRigidBodyDef>& bodies,
                                           NatNetVersion v) {
  std::vector<std::uint8_t> p;
  put_i32(p, static_cast<std::int32_t>(bodies.size()));
  for (const auto& b : bodies) {
    put_i32(p, 1);
    std::vector<std::uint8_t> d;
    put_cstring(d, b.name);
    put_i32(d, b.id);
    put_i32(d, -1);                               // no parent
    for (int k = 0; k < 3; ++k) put_f32(d, 0.0);  // offset
    put_i32(d, 0);                                // no markers listed
    if (v.at_least(4, 1)) put_i32(p, static_cast<std::int32_t>(d.size()));
    p.insert(p.end(), d.begin(), d.end());
  }
  return encode_natnet_packet(NatNetMessage::model_def, p);
}

Result<NatNetFrame, PlainDecodeError> decode_frame(std::span<const std::uint8_t> p,
                                                   NatNetVersion v) {
  if (!v.at_least(3, 0)) {
    return fail(PlainError::bad_version, "NatNet " + std::to_string(v.major) + "." +
                                             std::to_string(v.minor) + ", reads 3.0 and later");
  }
  LeReader r(p);
  NatNetFrame f;
  if (!has(r, 4)) return short_of(r, "frame number");
  f.frame_number = r.i32();
  // Marker sets: name, i32 n, n x 12.
  {
    auto s = section(r, v, "marker sets");
    if (!s) return unexpected(s.error());
    for (std::int32_t k = 0; k < s->count; ++k) {
      if (!r.cstring(kMaxNatNetName)) return fail(PlainError::bad_field, "marker set name");
      if (!has(r, 4)) return short_of(r, "marker set");
      const std::int32_t n = r.i32();
      if (n < 0 || n > kMaxItems) return fail(PlainError::bad_field, "marker set markers");
      if (auto e = skip_items(r, n, 12, "marker set markers")) return unexpected(*e);
    }
    if (auto e = ends_right(r, *s, "marker sets")) return unexpected(*e);
  }
  // Other (unlabelled) markers: x, y, z.
  {
    auto s = section(r, v, "other markers");
    if (!s) return unexpected(s.error());
    if (!has(r, static_cast<std::size_t>(s->count) * 12)) return short_of(r, "other markers");
    f.other_markers.resize(static_cast<std::size_t>(s->count));
    for (auto& m : f.other_markers) {
      for (auto& c : m) c = r.f32();
    }
    if (auto e = ends_right(r, *s, "other markers")) return unexpected(*e);
  }
  {
    auto s = section(r, v, "rigid bodies");
    if (!s) return unexpected(s.error());
    if (!has(r, static_cast<std::size_t>(s->count) * kRigidBodyBytes)) {
      return short_of(r, "rigid bodies");
    }
    f.bodies.reserve(static_cast<std::size_t>(s->count));
    for (std::int32_t k = 0; k < s->count; ++k) {
      NatNetRigidBody b = read_rigid_body(r);
      for (float c : b.position) {
        if (!std::isfinite(c)) return fail(PlainError::not_finite, "rigid body position");
      }
      f.bodies.push_back(b);
    }
    if (auto e = ends_right(r, *s, "rigid bodies")) return unexpected(*e);
  }
  {
    auto s = section(r, v, "skeletons");
    if (!s) return unexpected(s.error());
    for (std::int32_t k = 0; k < s->count; ++k) {
      if (!has(r, 8)) return short_of(r, "skeleton");
      r.skip(4);
      const std::int32_t bones = r.i32();
      if (bones < 0 || bones > kMaxItems) return fail(PlainError::bad_field, "skeleton bones");
      if (auto e = skip_items(r, bones, kRigidBodyBytes, "skeleton bones")) return unexpected(*e);
    }
    if (auto e = ends_right(r, *s, "skeletons")) return unexpected(*e);
  }
  if (v.at_least(4, 1)) {  // assets: skipped by their byte count
    auto s = section(r, v, "assets");
    if (!s) return unexpected(s.error());
    r.skip(*s->bytes);
  }
  {
    // Labeled markers: i32 id, x, y, z, size, i16 params, f32 residual.
    auto s = section(r, v, "labeled markers");
    if (!s) return unexpected(s.error());
    if (!has(r, static_cast<std::size_t>(s->count) * kLabeledMarkerBytes)) {
      return short_of(r, "labeled markers");
    }
    f.labeled_markers.resize(static_cast<std::size_t>(s->count));
    for (auto& m : f.labeled_markers) {
      m.id = r.i32();
      for (auto& c : m.position) c = r.f32();
      m.size = r.f32();
      m.params = r.u16();
      m.residual = r.f32();
    }
    if (auto e = ends_right(r, *s, "labeled markers")) return unexpected(*e);
  }
  for (const char* what : {"force plates", "devices"}) {
    auto s = section(r, v, what);
    if (!s) return unexpected(s.error());
    if (auto e = skip_analog(r, *s, what)) return unexpected(*e);
    if (auto e = ends_right(r, *s, what)) return unexpected(*e);
  }
  const std::size_t tail = 4 + 4 + 8 + 24 + (v.at_least(4, 1) ? 8 : 0) + 2;
  if (!has(r, tail)) return short_of(r, "timestamps");
  r.skip(8);  // timecode, subframe
  f.timestamp_s = r.f64();
  f.mid_exposure = r.u64();
  f.data_received = r.u64();
  f.transmit = r.u64();
  if (v.at_least(4, 1)) r.skip(8);  // precision timestamp
  f.models_changed = (r.u16() & 0x02) != 0;
  // The end-of-data tag (i32 0) closes the frame; a server that leaves it out is read too.
  if (r.left() == 4) r.skip(4);
  if (r.left() != 0) return fail(PlainError::trailing, std::to_string(r.left()) + " bytes");
  return f;
}

std::vector<std::uint8_t> encode_frame(const NatNetFrame& f, NatNetVersion v) {
  const bool sized = v.at_least(4, 1);
  std::vector<std::uint8_t> p;
  const auto empty = [&] {
    put_i32(p, 0);
    if (sized) put_i32(p, 0);
  };
  put_i32(p, f.frame_number);
  empty();  // marker sets
  put_i32(p, static_cast<std::int32_t>(f.other_markers.size()));
  if (sized) put_i32(p, static_cast<std::int32_t>(f.other_markers.size() * 12));
  for (const auto& m : f.other_markers) {
    for (float c : m) put_f32(p, c);
  }
  put_i32(p, static_cast<std::int32_t>(f.bodies.size()));
  if (sized) put_i32(p, static_cast<std::int32_t>(f.bodies.size() * kRigidBodyBytes));
  for (const auto& b : f.bodies) {
    put_i32(p, b.id);
    for (float c : b.position) put_f32(p, c);
    for (float c : b.quaternion) put_f32(p, c);
    put_f32(p, b.mean_error);
    put_u16(p, b.tracked ? 0x01 : 0x00);
  }
  empty();             // skeletons
  if (sized) empty();  // assets
  put_i32(p, static_cast<std::int32_t>(f.labeled_markers.size()));
  if (sized) put_i32(p, static_cast<std::int32_t>(f.labeled_markers.size() * kLabeledMarkerBytes));
  for (const auto& m : f.labeled_markers) {
    put_i32(p, m.id);
    for (float c : m.position) put_f32(p, c);
    put_f32(p, m.size);
    put_u16(p, m.params);
    put_f32(p, m.residual);
  }
  empty();        // force plates
  empty();        // devices
  put_u32(p, 0);  // timecode
  put_u32(p, 0);  // subframe
  put_f64(p, f.timestamp_s);
  put_u64(p, f.mid_exposure);
  put_u64(p, f.data_received);
  put_u64(p, f.transmit);
  if (sized) {
    put_u32(p, 0);
    put_u32(p, 0);
  }
  put_u16(p, f.models_changed ? 0x02 : 0x00);
  put_i32(p, 0);  // end of data
  return encode_natnet_packet(NatNetMessage::frame, p);
}

}  // namespace flockd::mocap
