#include "crtp/param_log_codec.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "crtp/wire.hpp"

namespace flockd::crtp {
namespace {

using wire::PayloadReader;
using wire::PayloadWriter;

constexpr std::size_t kParamTocInfoSize = 1 + 2 + 4;            // 7
constexpr std::size_t kLogTocInfoSize = kParamTocInfoSize + 2;  // 9
constexpr std::size_t kLogDataHeaderSize = 1 + 3;
constexpr std::uint32_t kMaxTimestamp = 0xFFFFFF;

Port port_of(TocKind kind) {
  return kind == TocKind::param ? Port::param : Port::log;
}

std::string toc_what(TocKind kind, std::string_view what) {
  return std::string(to_string(kind)) + " " + std::string(what);
}

bool valid_value_size(std::size_t n) {
  return n == 1 || n == 2 || n == 4 || n == 8;
}

SmallBytes<8> small(std::span<const std::uint8_t> b) {
  return *SmallBytes<8>::from(b);
}

Status check_name(std::string_view s, std::string_view what, std::string_view field,
                  bool may_be_empty) {
  if (!may_be_empty && s.empty()) {
    return unexpected(std::string(what) + ": " + std::string(field) + " is empty");
  }
  if (s.find('\0') != std::string_view::npos) {
    return unexpected(std::string(what) + ": " + std::string(field) + " contains a NUL byte");
  }
  return {};
}

// Reads "group\0name\0" and requires name to be non-empty.
Result<std::pair<std::string, std::string>> read_group_name(PayloadReader& r,
                                                            std::string_view what) {
  auto group = r.cstr();
  auto name = group ? r.cstr() : std::nullopt;
  if (!group || !name) {
    return unexpected(std::string(what) + ": group and name are not both NUL-terminated");
  }
  if (name->empty()) return unexpected(std::string(what) + ": empty name");
  return std::make_pair(std::move(*group), std::move(*name));
}

Status check_toc_type(TocKind kind, std::uint8_t type, std::string_view what) {
  if (kind == TocKind::param) {
    auto info = param_type_info(type);
    if (!info) return unexpected(std::string(what) + ": " + info.error());
  } else {
    auto t = log_type_from_toc(type);
    if (!t) return unexpected(std::string(what) + ": " + t.error());
  }
  return {};
}

bool known_log_type(std::uint8_t v) {
  return v >= 1 && v <= 8;
}

Result<CrtpPacket> encode_block_entries(LogControlCommand cmd, std::uint8_t block_id,
                                        std::span<const LogBlockEntry> entries,
                                        std::string_view what) {
  if (entries.empty() || entries.size() > kMaxLogEntriesPerPacket) {
    return unexpected(std::string(what) + ": " + std::to_string(entries.size()) +
                      " entries, expected 1..9 per packet");
  }
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(cmd));
  w.u8(block_id);
  for (const LogBlockEntry& e : entries) {
    if (!known_log_type(static_cast<std::uint8_t>(e.fetch_as)) ||
        !known_log_type(static_cast<std::uint8_t>(e.stored_as))) {
      return unexpected(std::string(what) + ": unknown log type in entry for variable " +
                        std::to_string(e.var_id));
    }
    // 0xFFFF is the firmware's "raw memory address follows" marker, which we never send.
    if (e.var_id == 0xFFFF) {
      return unexpected(std::string(what) + ": variable id 0xFFFF is reserved");
    }
    // Low nibble: type to transmit; high nibble: storage type.
    w.u8(static_cast<std::uint8_t>(static_cast<std::uint8_t>(e.fetch_as) |
                                   (static_cast<std::uint8_t>(e.stored_as) << 4)));
    w.u16(e.var_id);
  }
  return wire::checked_packet(Port::log, kLogControlChannel, w, what);
}

CrtpPacket block_command(LogControlCommand cmd, std::uint8_t block_id) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(cmd));
  w.u8(block_id);
  return wire::fixed_packet(Port::log, kLogControlChannel, w);
}

}  // namespace

// ---- enums ----

std::string_view to_string(TocKind k) {
  switch (k) {
    case TocKind::param:
      return "param";
    case TocKind::log:
      return "log";
  }
  return "unknown";
}

std::string_view to_string(TocCommand c) {
  switch (c) {
    case TocCommand::get_item_v1:
      return "get_item_v1";
    case TocCommand::get_info_v1:
      return "get_info_v1";
    case TocCommand::get_item_v2:
      return "get_item_v2";
    case TocCommand::get_info_v2:
      return "get_info_v2";
  }
  return "unknown";
}

std::string_view to_string(ParamType t) {
  switch (t) {
    case ParamType::int8:
      return "int8";
    case ParamType::int16:
      return "int16";
    case ParamType::int32:
      return "int32";
    case ParamType::int64:
      return "int64";
    case ParamType::fp16:
      return "fp16";
    case ParamType::float32:
      return "float32";
    case ParamType::float64:
      return "float64";
    case ParamType::uint8:
      return "uint8";
    case ParamType::uint16:
      return "uint16";
    case ParamType::uint32:
      return "uint32";
    case ParamType::uint64:
      return "uint64";
  }
  return "unknown";
}

std::size_t param_type_size(ParamType t) {
  switch (t) {
    case ParamType::int8:
    case ParamType::uint8:
      return 1;
    case ParamType::int16:
    case ParamType::uint16:
    case ParamType::fp16:
      return 2;
    case ParamType::int32:
    case ParamType::uint32:
    case ParamType::float32:
      return 4;
    case ParamType::int64:
    case ParamType::uint64:
    case ParamType::float64:
      return 8;
  }
  return 0;
}

std::string_view to_string(ParamMiscCommand c) {
  switch (c) {
    case ParamMiscCommand::set_by_name:
      return "set_by_name";
    case ParamMiscCommand::value_updated:
      return "value_updated";
    case ParamMiscCommand::persistent_store:
      return "persistent_store";
    case ParamMiscCommand::persistent_get_state:
      return "persistent_get_state";
    case ParamMiscCommand::persistent_clear:
      return "persistent_clear";
    case ParamMiscCommand::get_extended_type:
      return "get_extended_type";
    case ParamMiscCommand::get_default_value:
      return "get_default_value";
  }
  return "unknown";
}

std::string_view to_string(LogType t) {
  switch (t) {
    case LogType::uint8:
      return "uint8";
    case LogType::uint16:
      return "uint16";
    case LogType::uint32:
      return "uint32";
    case LogType::int8:
      return "int8";
    case LogType::int16:
      return "int16";
    case LogType::int32:
      return "int32";
    case LogType::float32:
      return "float32";
    case LogType::fp16:
      return "fp16";
  }
  return "unknown";
}

std::size_t log_type_size(LogType t) {
  switch (t) {
    case LogType::uint8:
    case LogType::int8:
      return 1;
    case LogType::uint16:
    case LogType::int16:
    case LogType::fp16:
      return 2;
    case LogType::uint32:
    case LogType::int32:
    case LogType::float32:
      return 4;
  }
  return 0;
}

std::string_view to_string(LogControlCommand c) {
  switch (c) {
    case LogControlCommand::create_block_v1:
      return "create_block_v1";
    case LogControlCommand::append_block_v1:
      return "append_block_v1";
    case LogControlCommand::delete_block:
      return "delete_block";
    case LogControlCommand::start_block:
      return "start_block";
    case LogControlCommand::stop_block:
      return "stop_block";
    case LogControlCommand::reset:
      return "reset";
    case LogControlCommand::create_block:
      return "create_block";
    case LogControlCommand::append_block:
      return "append_block";
    case LogControlCommand::start_block_v2:
      return "start_block_v2";
  }
  return "unknown";
}

// ---- TOC ----

CrtpPacket encode_toc_info_request(TocKind kind) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(TocCommand::get_info_v2));
  return wire::fixed_packet(port_of(kind), kTocChannel, w);
}

CrtpPacket encode_toc_item_request(TocKind kind, std::uint16_t id) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(TocCommand::get_item_v2));
  w.u16(id);
  return wire::fixed_packet(port_of(kind), kTocChannel, w);
}

Result<TocRequest> decode_toc_request(TocKind kind, const CrtpPacket& p) {
  // Messages are built only on failure.
  const auto what = [kind] { return toc_what(kind, "toc request"); };
  if (auto st = wire::expect_address(p, port_of(kind), kTocChannel, to_string(kind), "toc request");
      !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(what() + ": empty, no command byte");
  PayloadReader r(p.payload());
  const std::uint8_t cmd = r.u8();
  if (cmd == static_cast<std::uint8_t>(TocCommand::get_info_v2)) {
    if (auto st = wire::expect_size(p, 1, to_string(kind), "toc request get_info_v2"); !st) {
      return unexpected(st.error());
    }
    return TocRequest{TocCommand::get_info_v2, 0};
  }
  if (cmd == static_cast<std::uint8_t>(TocCommand::get_item_v2)) {
    if (auto st = wire::expect_size(p, 3, to_string(kind), "toc request get_item_v2"); !st) {
      return unexpected(st.error());
    }
    return TocRequest{TocCommand::get_item_v2, r.u16()};
  }
  return unexpected(what() + ": command " + wire::hex_byte(cmd) + " not supported (TOC v2 only)");
}

CrtpPacket encode_toc_info_reply(TocKind kind, const TocInfo& info) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(TocCommand::get_info_v2));
  w.u16(info.count);
  w.u32(info.crc);
  if (kind == TocKind::log) {
    w.u8(info.max_blocks);
    w.u8(info.max_ops);
  }
  return wire::fixed_packet(port_of(kind), kTocChannel, w);
}

Result<TocInfo> decode_toc_info_reply(TocKind kind, const CrtpPacket& p) {
  // Messages are built only on failure.
  const auto what = [kind] { return toc_what(kind, "toc info reply"); };
  if (auto st =
          wire::expect_address(p, port_of(kind), kTocChannel, to_string(kind), "toc info reply");
      !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(what() + ": empty");
  PayloadReader r(p.payload());
  if (const std::uint8_t cmd = r.u8(); cmd != static_cast<std::uint8_t>(TocCommand::get_info_v2)) {
    return unexpected(what() + ": command " + wire::hex_byte(cmd) + ", expected 0x03");
  }
  const std::size_t size = kind == TocKind::param ? kParamTocInfoSize : kLogTocInfoSize;
  if (auto st = wire::expect_size(p, size, to_string(kind), "toc info reply"); !st)
    return unexpected(st.error());
  TocInfo info;
  info.count = r.u16();
  info.crc = r.u32();
  if (kind == TocKind::log) {
    info.max_blocks = r.u8();
    info.max_ops = r.u8();
  }
  return info;
}

Result<CrtpPacket> encode_toc_item_reply(TocKind kind, const TocItem& item) {
  const std::string what = toc_what(kind, "toc item reply");
  if (auto st = check_name(item.group, what, "group", true); !st) return unexpected(st.error());
  if (auto st = check_name(item.name, what, "name", false); !st) return unexpected(st.error());
  if (auto st = check_toc_type(kind, item.type, what); !st) return unexpected(st.error());
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(TocCommand::get_item_v2));
  w.u16(item.id);
  w.u8(item.type);
  w.cstr(item.group);
  w.cstr(item.name);
  return wire::checked_packet(port_of(kind), kTocChannel, w, what);
}

CrtpPacket encode_toc_item_end_reply(TocKind kind) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(TocCommand::get_item_v2));
  return wire::fixed_packet(port_of(kind), kTocChannel, w);
}

Result<std::optional<TocItem>> decode_toc_item_reply(TocKind kind, const CrtpPacket& p) {
  const std::string what = toc_what(kind, "toc item reply");
  if (auto st = wire::expect_address(p, port_of(kind), kTocChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(what + ": empty");
  PayloadReader r(p.payload());
  if (const std::uint8_t cmd = r.u8(); cmd != static_cast<std::uint8_t>(TocCommand::get_item_v2)) {
    return unexpected(what + ": command " + wire::hex_byte(cmd) + ", expected 0x02");
  }
  if (p.size() == 1) return std::optional<TocItem>();  // id past the end of the TOC
  // id (2) + type (1) + at least "\0" + "x\0"
  if (p.size() < 1 + 2 + 1 + 1 + 2) {
    return unexpected(what + ": " + std::to_string(p.size()) + " payload bytes, too short");
  }
  TocItem item;
  item.id = r.u16();
  item.type = r.u8();
  if (auto st = check_toc_type(kind, item.type, what); !st) return unexpected(st.error());
  auto names = read_group_name(r, what);
  if (!names) return unexpected(names.error());
  if (r.remaining() != 0) {
    return unexpected(what + ": " + std::to_string(r.remaining()) +
                      " bytes after the name terminator");
  }
  item.group = std::move(names->first);
  item.name = std::move(names->second);
  return std::optional<TocItem>(std::move(item));
}

// ---- parameter values ----

Result<ParamTypeInfo> param_type_info(std::uint8_t b) {
  if ((b & 0x80) != 0) {
    return unexpected("param type byte " + wire::hex_byte(b) + " has the group bit set");
  }
  const std::uint8_t code = b & 0x0F;
  if (code == 0x04 || code > 0x0B) {
    return unexpected("param type byte " + wire::hex_byte(b) + ": unknown type code");
  }
  ParamTypeInfo info;
  info.type = static_cast<ParamType>(code);
  info.extended = (b & kParamFlagExtended) != 0;
  info.core = (b & kParamFlagCore) != 0;
  info.read_only = (b & kParamFlagReadOnly) != 0;
  return info;
}

ParamType param_type_of(const ParamValue& v) {
  struct Visitor {
    ParamType operator()(std::uint8_t) const { return ParamType::uint8; }
    ParamType operator()(std::uint16_t) const { return ParamType::uint16; }
    ParamType operator()(std::uint32_t) const { return ParamType::uint32; }
    ParamType operator()(std::uint64_t) const { return ParamType::uint64; }
    ParamType operator()(std::int8_t) const { return ParamType::int8; }
    ParamType operator()(std::int16_t) const { return ParamType::int16; }
    ParamType operator()(std::int32_t) const { return ParamType::int32; }
    ParamType operator()(std::int64_t) const { return ParamType::int64; }
    ParamType operator()(float) const { return ParamType::float32; }
    ParamType operator()(double) const { return ParamType::float64; }
  };
  return std::visit(Visitor{}, v);
}

SmallBytes<8> encode_param_value(const ParamValue& v) {
  PayloadWriter w;
  struct Visitor {
    PayloadWriter& w;
    void operator()(std::uint8_t x) const { w.u8(x); }
    void operator()(std::uint16_t x) const { w.u16(x); }
    void operator()(std::uint32_t x) const { w.u32(x); }
    void operator()(std::uint64_t x) const { w.u64(x); }
    void operator()(std::int8_t x) const { w.i8(x); }
    void operator()(std::int16_t x) const { w.i16(x); }
    void operator()(std::int32_t x) const { w.i32(x); }
    void operator()(std::int64_t x) const { w.i64(x); }
    void operator()(float x) const { w.f32(x); }
    void operator()(double x) const { w.f64(x); }
  };
  std::visit(Visitor{w}, v);
  return small(w.view());
}

Result<ParamValue> decode_param_value(ParamType type, std::span<const std::uint8_t> bytes) {
  if (bytes.size() != param_type_size(type)) {
    return unexpected("param value: " + std::to_string(bytes.size()) + " bytes for type " +
                      std::string(to_string(type)) + ", expected " +
                      std::to_string(param_type_size(type)));
  }
  PayloadReader r(bytes);
  switch (type) {
    case ParamType::uint8:
      return ParamValue(r.u8());
    case ParamType::uint16:
      return ParamValue(r.u16());
    case ParamType::uint32:
      return ParamValue(r.u32());
    case ParamType::uint64:
      return ParamValue(r.u64());
    case ParamType::int8:
      return ParamValue(r.i8());
    case ParamType::int16:
      return ParamValue(r.i16());
    case ParamType::int32:
      return ParamValue(r.i32());
    case ParamType::int64:
      return ParamValue(r.i64());
    case ParamType::fp16:
      return ParamValue(half_to_float(r.u16()));
    case ParamType::float32:
      return ParamValue(r.f32());
    case ParamType::float64:
      return ParamValue(r.f64());
  }
  return unexpected(std::string("param value: unknown type"));
}

// ---- parameter access ----

CrtpPacket encode_param_read_request(std::uint16_t id) {
  PayloadWriter w;
  w.u16(id);
  return wire::fixed_packet(Port::param, kParamReadChannel, w);
}

Result<std::uint16_t> decode_param_read_request(const CrtpPacket& p) {
  constexpr std::string_view what = "param read request";
  if (auto st = wire::expect_address(p, Port::param, kParamReadChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size(p, 2, what); !st) return unexpected(st.error());
  PayloadReader r(p.payload());
  return r.u16();
}

Result<CrtpPacket> encode_param_read_reply(const ParamReadReply& reply) {
  if (reply.status == 0 ? !valid_value_size(reply.value.size()) : !reply.value.empty()) {
    return unexpected("param read reply: " + std::to_string(reply.value.size()) +
                      " value bytes with status " + std::to_string(reply.status));
  }
  PayloadWriter w;
  w.u16(reply.id);
  w.u8(reply.status);
  w.bytes(reply.value.span());
  return wire::fixed_packet(Port::param, kParamReadChannel, w);
}

Result<ParamReadReply> decode_param_read_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "param read reply";
  if (auto st = wire::expect_address(p, Port::param, kParamReadChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size_range(p, 3, 3 + 8, what); !st) return unexpected(st.error());
  PayloadReader r(p.payload());
  ParamReadReply reply;
  reply.id = r.u16();
  reply.status = r.u8();
  const auto value = r.rest();
  if (reply.status != 0 && !value.empty()) {
    return unexpected("param read reply: status " + std::to_string(reply.status) + " with " +
                      std::to_string(value.size()) + " value bytes");
  }
  if (reply.status == 0 && !valid_value_size(value.size())) {
    return unexpected("param read reply: " + std::to_string(value.size()) +
                      " value bytes, expected 1, 2, 4 or 8");
  }
  reply.value = small(value);
  return reply;
}

CrtpPacket encode_param_write(std::uint16_t id, const ParamValue& v) {
  PayloadWriter w;
  w.u16(id);
  w.bytes(encode_param_value(v).span());
  return wire::fixed_packet(Port::param, kParamWriteChannel, w);
}

Result<CrtpPacket> encode_param_write_raw(std::uint16_t id, std::span<const std::uint8_t> value) {
  if (!valid_value_size(value.size())) {
    return unexpected("param write: " + std::to_string(value.size()) +
                      " value bytes, expected 1, 2, 4 or 8");
  }
  PayloadWriter w;
  w.u16(id);
  w.bytes(value);
  return wire::fixed_packet(Port::param, kParamWriteChannel, w);
}

Result<ParamWrite> decode_param_write(const CrtpPacket& p) {
  constexpr std::string_view what = "param write";
  if (auto st = wire::expect_address(p, Port::param, kParamWriteChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() < 2 || !valid_value_size(p.size() - 2)) {
    return unexpected("param write: " + std::to_string(p.size()) +
                      " payload bytes, expected 3, 4, 6 or 10");
  }
  PayloadReader r(p.payload());
  ParamWrite out;
  out.id = r.u16();
  out.value = small(r.rest());
  return out;
}

Result<CrtpPacket> encode_param_set_by_name(std::string_view group, std::string_view name,
                                            const ParamValue& v) {
  constexpr std::string_view what = "param set-by-name";
  if (auto st = check_name(group, what, "group", false); !st) return unexpected(st.error());
  if (auto st = check_name(name, what, "name", false); !st) return unexpected(st.error());
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(ParamMiscCommand::set_by_name));
  w.cstr(group);
  w.cstr(name);
  w.u8(static_cast<std::uint8_t>(param_type_of(v)));
  w.bytes(encode_param_value(v).span());
  return wire::checked_packet(Port::param, kParamMiscChannel, w, what);
}

Result<ParamSetByName> decode_param_set_by_name(const CrtpPacket& p) {
  constexpr std::string_view what = "param set-by-name";
  if (auto st = wire::expect_address(p, Port::param, kParamMiscChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("param set-by-name: empty"));
  PayloadReader r(p.payload());
  if (const std::uint8_t cmd = r.u8(); cmd != 0x00) {
    return unexpected("param set-by-name: command " + wire::hex_byte(cmd) + ", expected 0x00");
  }
  auto names = read_group_name(r, what);
  if (!names) return unexpected(names.error());
  if (r.remaining() == 0) return unexpected(std::string("param set-by-name: no type byte"));
  auto info = param_type_info(r.u8());
  if (!info) return unexpected("param set-by-name: " + info.error());
  ParamSetByName out;
  out.group = std::move(names->first);
  out.name = std::move(names->second);
  out.type = info->type;
  const auto value = r.rest();
  if (value.size() != param_type_size(out.type)) {
    return unexpected("param set-by-name: " + std::to_string(value.size()) +
                      " value bytes for type " + std::string(to_string(out.type)) + ", expected " +
                      std::to_string(param_type_size(out.type)));
  }
  out.value = small(value);
  return out;
}

Result<CrtpPacket> encode_param_set_by_name_reply(const ParamSetByNameReply& reply) {
  constexpr std::string_view what = "param set-by-name reply";
  if (auto st = check_name(reply.group, what, "group", false); !st) {
    return unexpected(st.error());
  }
  if (auto st = check_name(reply.name, what, "name", false); !st) return unexpected(st.error());
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(ParamMiscCommand::set_by_name));
  w.cstr(reply.group);
  w.cstr(reply.name);
  w.u8(reply.result);
  return wire::checked_packet(Port::param, kParamMiscChannel, w, what);
}

Result<ParamSetByNameReply> decode_param_set_by_name_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "param set-by-name reply";
  if (auto st = wire::expect_address(p, Port::param, kParamMiscChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("param set-by-name reply: empty"));
  PayloadReader r(p.payload());
  if (const std::uint8_t cmd = r.u8(); cmd != 0x00) {
    return unexpected("param set-by-name reply: command " + wire::hex_byte(cmd) +
                      ", expected 0x00");
  }
  auto names = read_group_name(r, what);
  if (!names) return unexpected(names.error());
  if (r.remaining() != 1) {
    return unexpected("param set-by-name reply: " + std::to_string(r.remaining()) +
                      " bytes after the name, expected 1 (result)");
  }
  ParamSetByNameReply out;
  out.group = std::move(names->first);
  out.name = std::move(names->second);
  out.result = r.u8();
  return out;
}

Result<CrtpPacket> encode_param_value_updated(const ParamValueUpdated& u) {
  if (!valid_value_size(u.value.size())) {
    return unexpected("param value-updated: " + std::to_string(u.value.size()) +
                      " value bytes, expected 1, 2, 4 or 8");
  }
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(ParamMiscCommand::value_updated));
  w.u16(u.id);
  w.bytes(u.value.span());
  return wire::fixed_packet(Port::param, kParamMiscChannel, w);
}

Result<ParamValueUpdated> decode_param_value_updated(const CrtpPacket& p) {
  constexpr std::string_view what = "param value-updated";
  if (auto st = wire::expect_address(p, Port::param, kParamMiscChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("param value-updated: empty"));
  PayloadReader r(p.payload());
  if (const std::uint8_t cmd = r.u8(); cmd != 0x01) {
    return unexpected("param value-updated: command " + wire::hex_byte(cmd) + ", expected 0x01");
  }
  if (p.size() < 3 || !valid_value_size(p.size() - 3)) {
    return unexpected("param value-updated: " + std::to_string(p.size()) +
                      " payload bytes, expected 4, 5, 7 or 11");
  }
  ParamValueUpdated out;
  out.id = r.u16();
  out.value = small(r.rest());
  return out;
}

// ---- logging ----

Result<LogType> log_type_from_toc(std::uint8_t b) {
  const std::uint8_t code = b & 0x0F;
  if (!known_log_type(code)) {
    return unexpected("log type byte " + wire::hex_byte(b) + ": unknown type code");
  }
  return static_cast<LogType>(code);
}

Result<CrtpPacket> encode_log_create_block(std::uint8_t block_id,
                                           std::span<const LogBlockEntry> entries) {
  std::size_t bytes = 0;
  for (const LogBlockEntry& e : entries) bytes += log_type_size(e.fetch_as);
  if (bytes > kMaxLogValueBytes) {
    return unexpected("log create block: values take " + std::to_string(bytes) +
                      " bytes, at most 26 per block");
  }
  return encode_block_entries(LogControlCommand::create_block, block_id, entries,
                              "log create block");
}

Result<CrtpPacket> encode_log_append_block(std::uint8_t block_id,
                                           std::span<const LogBlockEntry> entries) {
  return encode_block_entries(LogControlCommand::append_block, block_id, entries,
                              "log append block");
}

CrtpPacket encode_log_delete_block(std::uint8_t block_id) {
  return block_command(LogControlCommand::delete_block, block_id);
}

CrtpPacket encode_log_start_block(std::uint8_t block_id, std::uint8_t period_10ms) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(LogControlCommand::start_block));
  w.u8(block_id);
  w.u8(period_10ms);
  return wire::fixed_packet(Port::log, kLogControlChannel, w);
}

CrtpPacket encode_log_start_block_v2(std::uint8_t block_id, std::uint16_t period_ms) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(LogControlCommand::start_block_v2));
  w.u8(block_id);
  w.u16(period_ms);
  return wire::fixed_packet(Port::log, kLogControlChannel, w);
}

CrtpPacket encode_log_stop_block(std::uint8_t block_id) {
  return block_command(LogControlCommand::stop_block, block_id);
}

CrtpPacket encode_log_reset() {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(LogControlCommand::reset));
  return wire::fixed_packet(Port::log, kLogControlChannel, w);
}

Result<LogControlRequest> decode_log_control_request(const CrtpPacket& p) {
  constexpr std::string_view what = "log control request";
  if (auto st = wire::expect_address(p, Port::log, kLogControlChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("log control request: empty"));
  PayloadReader r(p.payload());
  const std::uint8_t cmd = r.u8();
  LogControlRequest req;
  auto sized = [&p](LogControlCommand c, std::size_t n) {
    return wire::expect_size(p, n, "log control request", to_string(c));
  };
  switch (cmd) {
    case static_cast<std::uint8_t>(LogControlCommand::reset):
      req.command = LogControlCommand::reset;
      if (auto st = sized(req.command, 1); !st) return unexpected(st.error());
      return req;
    case static_cast<std::uint8_t>(LogControlCommand::delete_block):
    case static_cast<std::uint8_t>(LogControlCommand::stop_block):
      req.command = static_cast<LogControlCommand>(cmd);
      if (auto st = sized(req.command, 2); !st) return unexpected(st.error());
      req.block_id = r.u8();
      return req;
    case static_cast<std::uint8_t>(LogControlCommand::start_block):
      req.command = LogControlCommand::start_block;
      if (auto st = sized(req.command, 3); !st) return unexpected(st.error());
      req.block_id = r.u8();
      req.period_ms = static_cast<std::uint16_t>(r.u8() * 10);
      return req;
    case static_cast<std::uint8_t>(LogControlCommand::start_block_v2):
      req.command = LogControlCommand::start_block_v2;
      if (auto st = sized(req.command, 4); !st) return unexpected(st.error());
      req.block_id = r.u8();
      req.period_ms = r.u16();
      return req;
    case static_cast<std::uint8_t>(LogControlCommand::create_block):
    case static_cast<std::uint8_t>(LogControlCommand::append_block): {
      req.command = static_cast<LogControlCommand>(cmd);
      if (p.size() < 2 + 3 || (p.size() - 2) % 3 != 0) {
        return unexpected("log control request " + std::string(to_string(req.command)) + ": " +
                          std::to_string(p.size()) + " payload bytes, expected 2 + 3n, n >= 1");
      }
      req.block_id = r.u8();
      while (r.remaining() >= 3) {
        const std::uint8_t type = r.u8();
        LogBlockEntry e;
        e.var_id = r.u16();
        // A zero high nibble (storage type omitted) is accepted: the firmware takes the
        // storage type from its TOC anyway.
        const std::uint8_t stored = (type >> 4) == 0 ? (type & 0x0F) : (type >> 4);
        if (!known_log_type(type & 0x0F) || !known_log_type(stored)) {
          return unexpected("log control request: entry type byte " + wire::hex_byte(type) +
                            " has an unknown log type");
        }
        if (e.var_id == 0xFFFF) {
          return unexpected(
              std::string("log control request: raw memory entries (id 0xFFFF) are not supported"));
        }
        e.fetch_as = static_cast<LogType>(type & 0x0F);
        e.stored_as = static_cast<LogType>(stored);
        req.entries.push_back(e);
      }
      return req;
    }
    default:
      return unexpected("log control request: command " + wire::hex_byte(cmd) + " not supported");
  }
}

CrtpPacket encode_log_control_reply(const LogControlReply& reply) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(reply.command));
  w.u8(reply.block_id);
  w.u8(reply.result);
  return wire::fixed_packet(Port::log, kLogControlChannel, w);
}

Result<LogControlReply> decode_log_control_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "log control reply";
  if (auto st = wire::expect_address(p, Port::log, kLogControlChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size(p, 3, what); !st) return unexpected(st.error());
  PayloadReader r(p.payload());
  const std::uint8_t cmd = r.u8();
  if (cmd > static_cast<std::uint8_t>(LogControlCommand::start_block_v2)) {
    return unexpected("log control reply: unknown command " + wire::hex_byte(cmd));
  }
  LogControlReply reply;
  reply.command = static_cast<LogControlCommand>(cmd);
  reply.block_id = r.u8();
  reply.result = r.u8();
  return reply;
}

Result<CrtpPacket> encode_log_data(const LogData& d) {
  if (d.timestamp_ms > kMaxTimestamp) {
    return unexpected("log data: timestamp " + std::to_string(d.timestamp_ms) +
                      " does not fit 24 bits");
  }
  PayloadWriter w;
  w.u8(d.block_id);
  w.u24(d.timestamp_ms);
  w.bytes(d.values.span());
  return wire::fixed_packet(Port::log, kLogDataChannel, w);
}

Result<LogData> decode_log_data(const CrtpPacket& p) {
  constexpr std::string_view what = "log data";
  if (auto st = wire::expect_address(p, Port::log, kLogDataChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() < kLogDataHeaderSize) {
    return unexpected("log data: " + std::to_string(p.size()) +
                      " payload bytes, expected at least 4");
  }
  PayloadReader r(p.payload());
  LogData d;
  d.block_id = r.u8();
  d.timestamp_ms = r.u24();
  d.values = *SmallBytes<kMaxLogValueBytes>::from(r.rest());  // <= 26 since size <= 30
  return d;
}

Result<std::vector<double>> unpack_log_values(std::span<const std::uint8_t> values,
                                              std::span<const LogType> types) {
  std::size_t expected = 0;
  for (LogType t : types) {
    const std::size_t n = log_type_size(t);
    if (n == 0) return unexpected(std::string("log values: unknown log type"));
    expected += n;
  }
  if (expected != values.size()) {
    return unexpected("log values: " + std::to_string(values.size()) + " bytes, the block's " +
                      std::to_string(types.size()) + " variables need " + std::to_string(expected));
  }
  PayloadReader r(values);
  std::vector<double> out;
  out.reserve(types.size());
  for (LogType t : types) {
    switch (t) {
      case LogType::uint8:
        out.push_back(r.u8());
        break;
      case LogType::uint16:
        out.push_back(r.u16());
        break;
      case LogType::uint32:
        out.push_back(r.u32());
        break;
      case LogType::int8:
        out.push_back(r.i8());
        break;
      case LogType::int16:
        out.push_back(r.i16());
        break;
      case LogType::int32:
        out.push_back(r.i32());
        break;
      case LogType::float32:
        out.push_back(r.f32());
        break;
      case LogType::fp16:
        out.push_back(half_to_float(r.u16()));
        break;
    }
  }
  return out;
}

float half_to_float(std::uint16_t h) {
  const bool negative = (h & 0x8000) != 0;
  const int exponent = (h >> 10) & 0x1F;
  const int mantissa = h & 0x3FF;
  float v = 0.0f;
  if (exponent == 0) {
    v = std::ldexp(static_cast<float>(mantissa), -24);  // zero or subnormal
  } else if (exponent == 0x1F) {
    v = mantissa == 0 ? INFINITY : NAN;
  } else {
    v = std::ldexp(static_cast<float>(mantissa | 0x400), exponent - 25);
  }
  return negative ? -v : v;
}

}  // namespace flockd::crtp
