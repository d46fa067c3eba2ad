#pragma once
// The memory subsystem (port 4): how many memories a Crazyflie has, what each is, and reads
// and writes of their bytes. The high-level commander's trajectory memory (type 0x12,
// 4096 bytes) is one of them: trajectories are uploaded through it.
// Sources: firmware src/modules/src/crtp_mem.c (memSettingsProcess, createInfoResponse,
// memReadProcess, memWriteProcess), src/modules/interface/mem.h (MemoryType_t,
// MEMORY_SERIAL_LENGTH), src/modules/src/crtp_commander_high_level.c
// (TRAJECTORY_MEMORY_SIZE, handleMemRead/handleMemWrite); cflib cflib/crazyflie/mem/.
//
//   4:0 [0x01]                  -> [0x01, count]
//   4:0 [0x02, id]              -> [0x02, id, type, size u32, serial 8-12 bytes]  (15-19)
//                                  or [0x02, id] when no memory has that id (2 bytes; firmware
//                                  from 2026 asserts and resets instead: never ask for an id
//                                  at or above the count)
//   4:1 [id, address u32, n]    -> [id, address u32, status, n bytes]  (status 0)
//                                  or [id, address u32, status]        (status EIO, 5)
//   4:2 [id, address u32, data] -> [id, address u32, status]
// Integers little-endian. The firmware does not bound a read's n: more than 24 would write
// past its 30-byte reply, so the encoder refuses it. A write carries at most 25 bytes.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "base/result.hpp"
#include "crtp/packet.hpp"

namespace flockd::crtp {

inline constexpr std::uint8_t kMemInfoChannel = 0;
inline constexpr std::uint8_t kMemReadChannel = 1;
inline constexpr std::uint8_t kMemWriteChannel = 2;
inline constexpr std::size_t kMemMaxRead = 24;   // 6-byte reply header + 24 = 30
inline constexpr std::size_t kMemMaxWrite = 25;  // 5-byte request header + 25 = 30
inline constexpr std::uint8_t kMemStatusOk = 0;
inline constexpr std::uint8_t kMemStatusIoError = 5;  // EIO: out of range, or refused
inline constexpr std::size_t kMemSerialMin = 8;       // sent even for a memory without one
inline constexpr std::size_t kMemSerialMax = 12;      // MEMORY_SERIAL_LENGTH (8 before 2026)
// The high-level commander's trajectory memory (crtp_commander_high_level.c).
inline constexpr std::uint32_t kTrajectoryMemorySize = 4096;

// MemoryType_t. A type this list does not name is kept as its byte (to_string: "unknown").
enum class MemType : std::uint8_t {
  eeprom = 0x00,
  one_wire = 0x01,
  led12 = 0x10,
  loco = 0x11,
  trajectory = 0x12,
  loco2 = 0x13,
  lighthouse = 0x14,
  tester = 0x15,
  usd = 0x16,
  led_timing = 0x17,
  app = 0x18,
  deck = 0x19,
  deckctrl_dfu = 0x20,  // from 2026
  deckctrl = 0x21,
};
std::string_view to_string(MemType t);

// 4:0 count.
CrtpPacket encode_mem_count_request();
Status decode_mem_count_request(const CrtpPacket& p);
CrtpPacket encode_mem_count_reply(std::uint8_t count);
Result<std::uint8_t> decode_mem_count_reply(const CrtpPacket& p);

// 4:0 info.
struct MemInfo {
  MemType type = MemType::eeprom;
  std::uint32_t size = 0;                            // bytes
  std::array<std::uint8_t, kMemSerialMax> serial{};  // a deck's; zeros otherwise
  std::uint8_t serial_size = kMemSerialMin;          // kMemSerialMin..kMemSerialMax
  bool operator==(const MemInfo&) const = default;
};
struct MemInfoReply {
  std::uint8_t id = 0;
  std::optional<MemInfo> info;  // nullopt: no memory with this id
  bool operator==(const MemInfoReply&) const = default;
};
CrtpPacket encode_mem_info_request(std::uint8_t id);
Result<std::uint8_t> decode_mem_info_request(const CrtpPacket& p);
CrtpPacket encode_mem_info_reply(const MemInfoReply& r);
Result<MemInfoReply> decode_mem_info_reply(const CrtpPacket& p);

// 4:1 read.
struct MemReadRequest {
  std::uint8_t id = 0;
  std::uint32_t address = 0;
  std::uint8_t length = 0;  // 1..kMemMaxRead
  bool operator==(const MemReadRequest&) const = default;
};
struct MemReadReply {
  std::uint8_t id = 0;
  std::uint32_t address = 0;
  std::uint8_t status = kMemStatusOk;
  SmallBytes<kMemMaxRead> data;  // empty unless status is kMemStatusOk
  bool operator==(const MemReadReply&) const = default;
};
Result<CrtpPacket> encode_mem_read_request(const MemReadRequest& r);
Result<MemReadRequest> decode_mem_read_request(const CrtpPacket& p);
Result<CrtpPacket> encode_mem_read_reply(const MemReadReply& r);
Result<MemReadReply> decode_mem_read_reply(const CrtpPacket& p);

// 4:2 write.
struct MemWriteRequest {
  std::uint8_t id = 0;
  std::uint32_t address = 0;
  SmallBytes<kMemMaxWrite> data;  // 1..kMemMaxWrite bytes
  bool operator==(const MemWriteRequest&) const = default;
};
struct MemWriteReply {
  std::uint8_t id = 0;
  std::uint32_t address = 0;
  std::uint8_t status = kMemStatusOk;
  bool operator==(const MemWriteReply&) const = default;
};
Result<CrtpPacket> encode_mem_write_request(const MemWriteRequest& r);
Result<MemWriteRequest> decode_mem_write_request(const CrtpPacket& p);
CrtpPacket encode_mem_write_reply(const MemWriteReply& r);
Result<MemWriteReply> decode_mem_write_reply(const CrtpPacket& p);

}  // namespace flockd::crtp
