#include "mocap/qtm_codec.hpp"

#include <cmath>
#include <cstring>

#include "mocap/le_bytes.hpp"

namespace flockd::mocap {

std::string_view to_string(QtmPacketType t) {
  switch (t) {
    case QtmPacketType::error:
      return "error";
    case QtmPacketType::command:
      return "command";
    case QtmPacketType::xml:
      return "xml";
    case QtmPacketType::data:
      return "data";
    case QtmPacketType::no_more_data:
      return "no_more_data";
    case QtmPacketType::c3d_file:
      return "c3d_file";
    case QtmPacketType::event:
      return "event";
    case QtmPacketType::discover:
      return "discover";
    case QtmPacketType::qtm_file:
      return "qtm_file";
  }
  return "?";
}

std::string_view to_string(QtmEvent e) {
  switch (e) {
    case QtmEvent::connected:
      return "connected";
    case QtmEvent::connection_closed:
      return "connection_closed";
    case QtmEvent::capture_started:
      return "capture_started";
    case QtmEvent::capture_stopped:
      return "capture_stopped";
    case QtmEvent::calibration_started:
      return "calibration_started";
    case QtmEvent::calibration_stopped:
      return "calibration_stopped";
    case QtmEvent::rt_from_file_started:
      return "rt_from_file_started";
    case QtmEvent::rt_from_file_stopped:
      return "rt_from_file_stopped";
    case QtmEvent::waiting_for_trigger:
      return "waiting_for_trigger";
    case QtmEvent::camera_settings_changed:
      return "camera_settings_changed";
    case QtmEvent::qtm_shutting_down:
      return "qtm_shutting_down";
    case QtmEvent::capture_saved:
      return "capture_saved";
  }
  return "?";
}

namespace {

constexpr std::uint32_t kMaxQtmBodies = 10000;  // QTM's own limit is far below
constexpr std::size_t kBodyBytes = 48;          // x, y, z, rotation[9]
constexpr std::size_t kBodyResidualBytes = 52;
constexpr std::uint32_t kMaxQtmMarkers = 100000;
constexpr std::size_t kMarkerBytes = 16;  // x, y, z, id
constexpr std::size_t kMarkerResidualBytes = 20;

Unexpected<PlainDecodeError> fail(PlainError kind, std::string detail) {
  return unexpected(PlainDecodeError{kind, std::move(detail)});
}

}  // namespace

bool QtmBody::tracked() const {
  return std::isfinite(position_mm[0]) && std::isfinite(position_mm[1]) &&
         std::isfinite(position_mm[2]);
}

Eigen::Matrix3d QtmBody::rotation_matrix() const {
  Eigen::Matrix3d r;
  for (int c = 0; c < 3; ++c) {
    for (int row = 0; row < 3; ++row) r(row, c) = rotation[static_cast<std::size_t>(3 * c + row)];
  }
  return r;
}

void QtmBody::set_rotation(const Eigen::Matrix3d& r) {
  for (int c = 0; c < 3; ++c) {
    for (int row = 0; row < 3; ++row)
      rotation[static_cast<std::size_t>(3 * c + row)] = static_cast<float>(r(row, c));
  }
}

Result<std::optional<QtmPacket>, PlainDecodeError> decode_qtm_packet(
    std::span<const std::uint8_t> d) {
  if (d.size() < kQtmHeaderBytes) return std::optional<QtmPacket>();
  LeReader r(d);
  const std::uint32_t size = r.u32();
  const std::uint32_t type = r.u32();
  if (size < kQtmHeaderBytes || size > kQtmMaxPacketBytes) {
    return fail(PlainError::bad_field, "packet size " + std::to_string(size));
  }
  if (type > static_cast<std::uint32_t>(QtmPacketType::qtm_file)) {
    return fail(PlainError::bad_field, "packet type " + std::to_string(type));
  }
  if (d.size() < size) return std::optional<QtmPacket>();
  QtmPacket p;
  p.type = static_cast<QtmPacketType>(type);
  p.size = size;
  p.payload = d.subspan(kQtmHeaderBytes, size - kQtmHeaderBytes);
  return std::optional<QtmPacket>(p);
}

std::vector<std::uint8_t> encode_qtm_packet(QtmPacketType type,
                                            std::span<const std::uint8_t> payload) {
  std::vector<std::uint8_t> out;
  out.reserve(kQtmHeaderBytes + payload.size());
  put_u32(out, static_cast<std::uint32_t>(kQtmHeaderBytes + payload.size()));
  put_u32(out, static_cast<std::uint32_t>(type));
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

std::vector<std::uint8_t> encode_qtm_text(QtmPacketType type, std::string_view text) {
  std::vector<std::uint8_t> payload(text.begin(), text.end());
  payload.push_back(0);
  return encode_qtm_packet(type, payload);
}

Result<std::string, PlainDecodeError> decode_qtm_text(std::span<const std::uint8_t> payload) {
  const void* nul = std::memchr(payload.data(), 0, payload.size());
  if (nul == nullptr) return fail(PlainError::bad_field, "text without its NUL");
  const auto n = static_cast<std::size_t>(static_cast<const std::uint8_t*>(nul) - payload.data());
  return std::string(reinterpret_cast<const char*>(payload.data()), n);
}

Result<QtmFrame, PlainDecodeError> decode_qtm_data(std::span<const std::uint8_t> payload) {
  LeReader r(payload);
  if (r.left() < 16) return fail(PlainError::truncated, "data header");
  QtmFrame f;
  f.timestamp_us = static_cast<std::int64_t>(r.u64());
  f.frame_number = r.u32();
  const std::uint32_t components = r.u32();
  for (std::uint32_t c = 0; c < components; ++c) {
    if (r.left() < 8) {
      return fail(PlainError::truncated, "component " + std::to_string(c) + " header");
    }
    const std::size_t begins = r.at();
    const std::uint32_t size = r.u32();
    const std::uint32_t type = r.u32();
    if (size < 8 || size - 8 > r.left()) {
      return fail(PlainError::truncated, "component " + std::to_string(c) + ": " +
                                             std::to_string(size) + " bytes, " +
                                             std::to_string(r.left() + 8) + " left");
    }
    const bool six_d = type == static_cast<std::uint32_t>(QtmComponent::six_d);
    const bool six_d_res = type == static_cast<std::uint32_t>(QtmComponent::six_d_residual);
    const bool points = type == static_cast<std::uint32_t>(QtmComponent::three_d_no_labels);
    const bool points_res =
        type == static_cast<std::uint32_t>(QtmComponent::three_d_no_labels_residual);
    if (!six_d && !six_d_res && !points && !points_res) {
      r.skip(size - 8);
      continue;
    }
    const bool is_6d = six_d || six_d_res;
    const bool residual = six_d_res || points_res;
    const char* what = is_6d ? "6D" : "3D without labels";
    if (is_6d ? f.has_6d : f.has_markers) {
      return fail(PlainError::bad_field, std::string("a second ") + what + " component");
    }
    (is_6d ? f.has_6d : f.has_markers) = true;
    if (size - 8 < 8) return fail(PlainError::truncated, std::string(what) + " component header");
    const std::uint32_t count = r.u32();
    f.drop_rate_2d = r.u16();
    f.out_of_sync_rate = r.u16();
    const std::uint32_t most = is_6d ? kMaxQtmBodies : kMaxQtmMarkers;
    if (count > most) {
      return fail(PlainError::bad_field,
                  std::string(what) + " count " + std::to_string(static_cast<std::int32_t>(count)));
    }
    const std::size_t each = is_6d ? (residual ? kBodyResidualBytes : kBodyBytes)
                                   : (residual ? kMarkerResidualBytes : kMarkerBytes);
    const std::size_t want = 16 + static_cast<std::size_t>(count) * each;
    if (size != want) {
      return fail(size < want ? PlainError::truncated : PlainError::trailing,
                  std::string(what) + " component of " + std::to_string(count) + " items: " +
                      std::to_string(size) + " bytes, " + std::to_string(want) + " expected");
    }
    if (is_6d) {
      f.bodies.resize(count);
      for (auto& b : f.bodies) {
        for (auto& v : b.position_mm) v = r.f32();
        for (auto& v : b.rotation) v = r.f32();
        // A NaN in a tracked body's rotation is that body's problem, not the frame's: its
        // reader keeps the position and leaves the attitude (mocap/qtm_source.cpp).
        if (residual) b.residual = r.f32();
      }
    } else {
      f.markers.resize(count);
      for (auto& m : f.markers) {
        for (auto& v : m.position_mm) v = r.f32();
        m.id = r.u32();
        if (residual) m.residual = r.f32();
      }
    }
    if (r.at() != begins + size) return fail(PlainError::bad_field, "component size");
  }
  if (r.left() != 0) {
    return fail(PlainError::trailing, std::to_string(r.left()) + " bytes after the components");
  }
  return f;
}

std::vector<std::uint8_t> encode_qtm_data(const QtmFrame& f, bool residual) {
  std::vector<std::uint8_t> out;
  const std::size_t body = residual ? kBodyResidualBytes : kBodyBytes;
  const std::size_t marker = residual ? kMarkerResidualBytes : kMarkerBytes;
  out.reserve(16 + 32 + f.bodies.size() * body + f.markers.size() * marker);
  put_u64(out, static_cast<std::uint64_t>(f.timestamp_us));
  put_u32(out, f.frame_number);
  put_u32(out, (f.has_6d ? 1u : 0u) + (f.has_markers ? 1u : 0u));
  const auto header = [&](std::size_t items, std::size_t each, QtmComponent type) {
    put_u32(out, static_cast<std::uint32_t>(16 + items * each));
    put_u32(out, static_cast<std::uint32_t>(type));
    put_u32(out, static_cast<std::uint32_t>(items));
    put_u16(out, f.drop_rate_2d);
    put_u16(out, f.out_of_sync_rate);
  };
  const auto f32 = [&](float v) { put_u32(out, std::bit_cast<std::uint32_t>(v)); };
  if (f.has_6d) {
    header(f.bodies.size(), body, residual ? QtmComponent::six_d_residual : QtmComponent::six_d);
    for (const auto& b : f.bodies) {
      for (const float v : b.position_mm) f32(v);
      for (const float v : b.rotation) f32(v);
      if (residual) f32(b.residual.value_or(0.0f));
    }
  }
  if (f.has_markers) {
    header(f.markers.size(), marker,
           residual ? QtmComponent::three_d_no_labels_residual : QtmComponent::three_d_no_labels);
    for (const auto& m : f.markers) {
      for (const float v : m.position_mm) f32(v);
      put_u32(out, m.id);
      if (residual) f32(m.residual.value_or(0.0f));
    }
  }
  return out;
}

namespace {

// The first element <tag>...</tag> (or <tag/>) from `from` on, within [from, end): the
// bounds of its text, or nullopt. Each search starts where the last one ended, so a
// document of n bodies is read in time linear in its size.
struct Span {
  std::size_t begin = 0, end = 0;  // the inner text
  std::size_t after = 0;           // past the closing tag
};
std::optional<Span> element(std::string_view xml, std::string_view tag, std::size_t from,
                            std::size_t end) {
  const std::string_view in = xml.substr(0, end);
  const std::string open = "<" + std::string(tag);
  for (std::size_t at = in.find(open, from); at != std::string_view::npos;
       at = in.find(open, at + 1)) {
    const std::size_t next = at + open.size();
    if (next < in.size() && in[next] == '>') {
      const std::string close = "</" + std::string(tag) + ">";
      const std::size_t c = in.find(close, next + 1);
      if (c == std::string_view::npos) return std::nullopt;
      return Span{next + 1, c, c + close.size()};
    }
    if (next + 1 < in.size() && in[next] == '/' && in[next + 1] == '>') {
      return Span{next, next, next + 2};
    }
    // <Bodies>, <Body attr="...">: another element, or one flockd does not read.
  }
  return std::nullopt;
}

Result<std::string, PlainDecodeError> unescape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '&') {
      out.push_back(s[i]);
      continue;
    }
    static constexpr std::array<std::pair<std::string_view, char>, 5> kEntities{
        {{"&amp;", '&'}, {"&lt;", '<'}, {"&gt;", '>'}, {"&quot;", '"'}, {"&apos;", '\''}}};
    bool known = false;
    for (const auto& [entity, c] : kEntities) {
      if (s.substr(i, entity.size()) == entity) {
        out.push_back(c);
        i += entity.size() - 1;
        known = true;
        break;
      }
    }
    if (!known) return fail(PlainError::bad_field, "an XML entity flockd does not read");
  }
  return out;
}

std::string escape(std::string_view s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      default:
        out.push_back(c);
    }
  }
  return out;
}

}  // namespace

Result<std::vector<std::string>, PlainDecodeError> decode_qtm_6d_names(std::string_view xml) {
  const auto six_d = element(xml, "The_6D", 0, xml.size());
  if (!six_d) return fail(PlainError::bad_field, "no <The_6D> in the 6D parameters");
  std::vector<std::string> names;
  std::size_t at = six_d->begin;
  while (auto body = element(xml, "Body", at, six_d->end)) {
    // The body's own name comes before its children (a mesh has a <Name> of its own).
    const std::size_t children = xml.substr(0, body->end).find("<Mesh", body->begin);
    const std::size_t name_end = children == std::string_view::npos ? body->end : children;
    const auto name = element(xml, "Name", body->begin, name_end);
    if (!name) {
      return fail(PlainError::bad_field, "6D body " + std::to_string(names.size()) + " unnamed");
    }
    auto text = unescape(xml.substr(name->begin, name->end - name->begin));
    if (!text) return unexpected(text.error());
    names.push_back(std::move(*text));
    at = body->after;
    if (names.size() > static_cast<std::size_t>(kMaxQtmBodies)) {
      return fail(PlainError::bad_field, "more than " + std::to_string(kMaxQtmBodies) + " bodies");
    }
  }
  return names;
}

std::string encode_qtm_6d_parameters(const std::vector<std::string>& names) {
  // Protocol 1.19's layout: a body count, then each body's name, colour and points (the
  // <Enabled> and <Mesh> children came with later versions).
  std::string x = "<QTM_Parameters_Ver_1.19>\n  <The_6D>\n    <Bodies>" +
                  std::to_string(names.size()) + "</Bodies>\n";
  for (const auto& n : names) {
    x += "    <Body>\n      <Name>" + escape(n) +
         "</Name>\n      <RGBColor>65280</RGBColor>\n"
         "      <Point><X>0</X><Y>0</Y><Z>0</Z></Point>\n    </Body>\n";
  }
  x += "  </The_6D>\n</QTM_Parameters_Ver_1.19>\n";
  return x;
}

}  // namespace flockd::mocap
