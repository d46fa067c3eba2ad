#pragma once
// Parameters (port 2) and logging (port 5), table-of-contents protocol v2 (16-bit ids,
// CRTP protocol >= 4).
// Sources: firmware src/modules/src/param_logic.c, log.c, src/modules/interface/param.h,
// log.h, docs/functional-areas/crtp/crtp_parameters.md, crtp_log.md; cflib
// cflib/crazyflie/param.py, log.py, toc.py.
//
// TOC (param 2:0, log 5:0):
//   [0x03]                -> param [0x03, count u16, crc u32]; log adds [max_blocks u8, max_ops u8]
//   [0x02, id u16]        -> [0x02, id u16, type u8, group\0, name\0], or [0x02] past the end
// Param: read 2:1 [id u16] -> [id u16, status u8, value]; write 2:2 [id u16, value] -> echo;
//   misc 2:3 set-by-name [0x00, group\0, name\0, type u8, value] -> [0x00, group\0, name\0,
//   result u8]; value-updated (unsolicited) [0x01, id u16, value].
// Log control 5:1: create [0x06, block, n x (type u8, id u16)], append [0x07, ...], delete
//   [0x02, block], start [0x03, block, period/10 ms u8], stop [0x04, block], reset [0x05],
//   start v2 [0x08, block, period ms u16]; every command answered [cmd, block, result].
// Log data 5:2: [block u8, timestamp u24 (ms since boot), values packed in creation order].

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "base/result.hpp"
#include "crtp/packet.hpp"

namespace flockd::crtp {

inline constexpr std::uint8_t kTocChannel = 0;
inline constexpr std::uint8_t kParamReadChannel = 1;
inline constexpr std::uint8_t kParamWriteChannel = 2;
inline constexpr std::uint8_t kParamMiscChannel = 3;
inline constexpr std::uint8_t kLogControlChannel = 1;
inline constexpr std::uint8_t kLogDataChannel = 2;
inline constexpr std::size_t kMaxLogValueBytes = 26;       // 30 - block id - 3-byte timestamp
inline constexpr std::size_t kMaxLogEntriesPerPacket = 9;  // (30 - 2) / 3
inline constexpr int kProtocolTocV2 = 4;

// ---- Table of contents (shared by param and log) ----

enum class TocKind { param, log };  // selects port 2 or port 5
std::string_view to_string(TocKind k);

enum class TocCommand : std::uint8_t {
  get_item_v1 = 0,  // 8-bit ids, not supported here
  get_info_v1 = 1,
  get_item_v2 = 2,
  get_info_v2 = 3,
};
std::string_view to_string(TocCommand c);

struct TocRequest {
  TocCommand command = TocCommand::get_info_v2;
  std::uint16_t id = 0;  // only for get_item_v2
  bool operator==(const TocRequest&) const = default;
};

struct TocInfo {
  std::uint16_t count = 0;
  std::uint32_t crc = 0;        // fingerprint for caching the TOC
  std::uint8_t max_blocks = 0;  // log only
  std::uint8_t max_ops = 0;     // log only
  bool operator==(const TocInfo&) const = default;
};

struct TocItem {
  std::uint16_t id = 0;
  std::uint8_t type = 0;  // raw type byte; see param_type_info / log_type_from_toc
  std::string group;
  std::string name;
  bool operator==(const TocItem&) const = default;
};

CrtpPacket encode_toc_info_request(TocKind kind);
CrtpPacket encode_toc_item_request(TocKind kind, std::uint16_t id);
Result<TocRequest> decode_toc_request(TocKind kind, const CrtpPacket& p);  // v2 only

CrtpPacket encode_toc_info_reply(TocKind kind, const TocInfo& info);
Result<TocInfo> decode_toc_info_reply(TocKind kind, const CrtpPacket& p);  // 7 / 9 bytes
// Fails if group + name do not fit (name must be non-empty, no NULs inside).
Result<CrtpPacket> encode_toc_item_reply(TocKind kind, const TocItem& item);
CrtpPacket encode_toc_item_end_reply(TocKind kind);  // [0x02]: id past the end
// nullopt = the [0x02] "past the end" reply. The type byte is validated for the kind.
Result<std::optional<TocItem>> decode_toc_item_reply(TocKind kind, const CrtpPacket& p);

// ---- Parameter values ----

// TOC type codes (low nibble of the type byte).
enum class ParamType : std::uint8_t {
  int8 = 0x00,
  int16 = 0x01,
  int32 = 0x02,
  int64 = 0x03,
  fp16 = 0x05,
  float32 = 0x06,
  float64 = 0x07,
  uint8 = 0x08,
  uint16 = 0x09,
  uint32 = 0x0A,
  uint64 = 0x0B,
};
std::string_view to_string(ParamType t);
std::size_t param_type_size(ParamType t);

inline constexpr std::uint8_t kParamFlagExtended = 0x10;
inline constexpr std::uint8_t kParamFlagCore = 0x20;
inline constexpr std::uint8_t kParamFlagReadOnly = 0x40;

struct ParamTypeInfo {
  ParamType type = ParamType::uint8;
  bool extended = false;  // has persistence info
  bool core = false;
  bool read_only = false;
  bool operator==(const ParamTypeInfo&) const = default;
};
Result<ParamTypeInfo> param_type_info(std::uint8_t toc_type_byte);

// fp16 parameters decode to float; there is no typed way to write one (use the raw form).
using ParamValue =
    std::variant<std::uint8_t, std::uint16_t, std::uint32_t, std::uint64_t, std::int8_t,
                 std::int16_t, std::int32_t, std::int64_t, float, double>;
ParamType param_type_of(const ParamValue& v);
SmallBytes<8> encode_param_value(const ParamValue& v);  // little-endian, natural size
Result<ParamValue> decode_param_value(ParamType type, std::span<const std::uint8_t> bytes);

// ---- Parameter access ----

CrtpPacket encode_param_read_request(std::uint16_t id);
Result<std::uint16_t> decode_param_read_request(const CrtpPacket& p);

struct ParamReadReply {
  std::uint16_t id = 0;
  std::uint8_t status = 0;  // 0 ok, else errno (ENOENT = 2: no such id); value empty then
  SmallBytes<8> value;
  bool operator==(const ParamReadReply&) const = default;
};
Result<CrtpPacket> encode_param_read_reply(const ParamReadReply& r);
Result<ParamReadReply> decode_param_read_reply(const CrtpPacket& p);

// Write request and its echo share the layout. An unknown id is answered [id, 2 (ENOENT)],
// which looks exactly like the echo of a one-byte write of 2: the caller, who knows the
// parameter's size, tells them apart. Read-only parameters get no answer.
struct ParamWrite {
  std::uint16_t id = 0;
  SmallBytes<8> value;  // 1, 2, 4 or 8 bytes
  bool operator==(const ParamWrite&) const = default;
};
CrtpPacket encode_param_write(std::uint16_t id, const ParamValue& v);
Result<CrtpPacket> encode_param_write_raw(std::uint16_t id, std::span<const std::uint8_t> value);
Result<ParamWrite> decode_param_write(const CrtpPacket& p);

enum class ParamMiscCommand : std::uint8_t {
  set_by_name = 0x00,
  value_updated = 0x01,
  persistent_store = 0x03,
  persistent_get_state = 0x04,
  persistent_clear = 0x05,
  get_extended_type = 0x07,
  get_default_value = 0x08,
};
std::string_view to_string(ParamMiscCommand c);

struct ParamSetByName {
  std::string group;
  std::string name;
  ParamType type = ParamType::uint8;  // plain type code, flags cleared (the firmware masks them)
  SmallBytes<8> value;
  bool operator==(const ParamSetByName&) const = default;
};
Result<CrtpPacket> encode_param_set_by_name(std::string_view group, std::string_view name,
                                            const ParamValue& v);
Result<ParamSetByName> decode_param_set_by_name(const CrtpPacket& p);

struct ParamSetByNameReply {
  std::string group;
  std::string name;
  std::uint8_t result = 0;  // 0, ENOENT, EINVAL (type mismatch), EACCES (read-only)
  bool operator==(const ParamSetByNameReply&) const = default;
};
Result<CrtpPacket> encode_param_set_by_name_reply(const ParamSetByNameReply& r);
Result<ParamSetByNameReply> decode_param_set_by_name_reply(const CrtpPacket& p);

struct ParamValueUpdated {
  std::uint16_t id = 0;
  SmallBytes<8> value;
  bool operator==(const ParamValueUpdated&) const = default;
};
Result<CrtpPacket> encode_param_value_updated(const ParamValueUpdated& u);
Result<ParamValueUpdated> decode_param_value_updated(const CrtpPacket& p);

// ---- Logging ----

enum class LogType : std::uint8_t {
  uint8 = 1,
  uint16 = 2,
  uint32 = 3,
  int8 = 4,
  int16 = 5,
  int32 = 6,
  float32 = 7,
  fp16 = 8,
};
std::string_view to_string(LogType t);
std::size_t log_type_size(LogType t);
// The log TOC type byte: low nibble is the type (high nibble ignored).
Result<LogType> log_type_from_toc(std::uint8_t toc_type_byte);

enum class LogControlCommand : std::uint8_t {
  create_block_v1 = 0,  // not supported by TOC v2 firmware
  append_block_v1 = 1,
  delete_block = 2,
  start_block = 3,
  stop_block = 4,
  reset = 5,
  create_block = 6,  // v2: 16-bit variable ids
  append_block = 7,
  start_block_v2 = 8,  // period in ms (u16)
};
std::string_view to_string(LogControlCommand c);

struct LogBlockEntry {
  std::uint16_t var_id = 0;
  LogType fetch_as = LogType::float32;   // type sent in log data (low nibble)
  LogType stored_as = LogType::float32;  // TOC type (high nibble; the firmware uses the TOC)
  bool operator==(const LogBlockEntry&) const = default;
};

// create/append: 1..9 entries per packet; create also checks the values fit 26 bytes.
Result<CrtpPacket> encode_log_create_block(std::uint8_t block_id,
                                           std::span<const LogBlockEntry> entries);
Result<CrtpPacket> encode_log_append_block(std::uint8_t block_id,
                                           std::span<const LogBlockEntry> entries);
CrtpPacket encode_log_delete_block(std::uint8_t block_id);
// period_10ms = 0 runs the block once.
CrtpPacket encode_log_start_block(std::uint8_t block_id, std::uint8_t period_10ms);
CrtpPacket encode_log_start_block_v2(std::uint8_t block_id, std::uint16_t period_ms);
CrtpPacket encode_log_stop_block(std::uint8_t block_id);
CrtpPacket encode_log_reset();

struct LogControlRequest {
  LogControlCommand command = LogControlCommand::reset;
  std::uint8_t block_id = 0;           // not for reset
  std::vector<LogBlockEntry> entries;  // create/append
  std::uint16_t period_ms = 0;         // start (v1 scaled by 10) / start v2
  bool operator==(const LogControlRequest&) const = default;
};
Result<LogControlRequest> decode_log_control_request(const CrtpPacket& p);

struct LogControlReply {
  LogControlCommand command = LogControlCommand::reset;
  std::uint8_t block_id = 0;  // echo (meaningless for reset)
  std::uint8_t result = 0;    // 0 or errno: ENOENT, ENOMEM, EEXIST, E2BIG, ENOEXEC
  bool operator==(const LogControlReply&) const = default;
};
CrtpPacket encode_log_control_reply(const LogControlReply& r);
Result<LogControlReply> decode_log_control_reply(const CrtpPacket& p);

struct LogData {
  std::uint8_t block_id = 0;
  std::uint32_t timestamp_ms = 0;  // 24 bits, wraps every ~4.66 h
  SmallBytes<kMaxLogValueBytes> values;
  bool operator==(const LogData&) const = default;
};
Result<CrtpPacket> encode_log_data(const LogData& d);  // timestamp must fit 24 bits
Result<LogData> decode_log_data(const CrtpPacket& p);

// Splits a block's value bytes by the block's fetch types; the sizes must add up exactly.
Result<std::vector<double>> unpack_log_values(std::span<const std::uint8_t> values,
                                              std::span<const LogType> types);

// IEEE 754 binary16 (the firmware's fp16 log/param type) to float.
float half_to_float(std::uint16_t h);

}  // namespace flockd::crtp
