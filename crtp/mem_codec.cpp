#include "crtp/mem_codec.hpp"

#include <algorithm>
#include <string>

#include "crtp/wire.hpp"

namespace flockd::crtp {
namespace {

using wire::PayloadReader;
using wire::PayloadWriter;

constexpr std::uint8_t kCmdCount = 0x01;  // MEM_CMD_GET_NBR
constexpr std::uint8_t kCmdInfo = 0x02;   // MEM_CMD_GET_INFO
constexpr std::size_t kInfoReplyMin = 7 + kMemSerialMin;
constexpr std::size_t kInfoReplyMax = 7 + kMemSerialMax;
constexpr std::size_t kAddressedHeader = 5;  // id, address u32

Status expect_command(const CrtpPacket& p, std::uint8_t cmd, std::string_view what) {
  if (auto st = wire::expect_address(p, Port::mem, kMemInfoChannel, what); !st) return st;
  if (auto st = wire::expect_size_range(p, 1, kMaxPayload, what); !st) return st;
  if (p.payload()[0] != cmd) {
    return unexpected(std::string(what) + ": not command " + wire::hex_byte(cmd));
  }
  return {};
}

void put_addressed(PayloadWriter& w, std::uint8_t id, std::uint32_t address) {
  w.u8(id);
  w.u32(address);
}

}  // namespace

std::string_view to_string(MemType t) {
  switch (t) {
    case MemType::eeprom:
      return "eeprom";
    case MemType::one_wire:
      return "one_wire";
    case MemType::led12:
      return "led12";
    case MemType::loco:
      return "loco";
    case MemType::trajectory:
      return "trajectory";
    case MemType::loco2:
      return "loco2";
    case MemType::lighthouse:
      return "lighthouse";
    case MemType::tester:
      return "tester";
    case MemType::usd:
      return "usd";
    case MemType::led_timing:
      return "led_timing";
    case MemType::app:
      return "app";
    case MemType::deck:
      return "deck";
    case MemType::deckctrl_dfu:
      return "deckctrl_dfu";
    case MemType::deckctrl:
      return "deckctrl";
  }
  return "unknown";
}

CrtpPacket encode_mem_count_request() {
  PayloadWriter w;
  w.u8(kCmdCount);
  return wire::fixed_packet(Port::mem, kMemInfoChannel, w);
}

Status decode_mem_count_request(const CrtpPacket& p) {
  constexpr std::string_view what = "memory count request";
  if (auto st = expect_command(p, kCmdCount, what); !st) return st;
  return wire::expect_size(p, 1, what);
}

CrtpPacket encode_mem_count_reply(std::uint8_t count) {
  PayloadWriter w;
  w.u8(kCmdCount);
  w.u8(count);
  return wire::fixed_packet(Port::mem, kMemInfoChannel, w);
}

Result<std::uint8_t> decode_mem_count_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "memory count reply";
  if (auto st = expect_command(p, kCmdCount, what); !st) return unexpected(st.error());
  if (auto st = wire::expect_size(p, 2, what); !st) return unexpected(st.error());
  return p.payload()[1];
}

CrtpPacket encode_mem_info_request(std::uint8_t id) {
  PayloadWriter w;
  w.u8(kCmdInfo);
  w.u8(id);
  return wire::fixed_packet(Port::mem, kMemInfoChannel, w);
}

Result<std::uint8_t> decode_mem_info_request(const CrtpPacket& p) {
  constexpr std::string_view what = "memory info request";
  if (auto st = expect_command(p, kCmdInfo, what); !st) return unexpected(st.error());
  if (auto st = wire::expect_size(p, 2, what); !st) return unexpected(st.error());
  return p.payload()[1];
}

CrtpPacket encode_mem_info_reply(const MemInfoReply& r) {
  PayloadWriter w;
  w.u8(kCmdInfo);
  w.u8(r.id);
  if (r.info) {
    w.u8(static_cast<std::uint8_t>(r.info->type));
    w.u32(r.info->size);
    const std::size_t n =
        std::clamp<std::size_t>(r.info->serial_size, kMemSerialMin, kMemSerialMax);
    w.bytes(std::span(r.info->serial).first(n));
  }
  return wire::fixed_packet(Port::mem, kMemInfoChannel, w);
}

Result<MemInfoReply> decode_mem_info_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "memory info reply";
  if (auto st = expect_command(p, kCmdInfo, what); !st) return unexpected(st.error());
  if (p.size() != 2 && (p.size() < kInfoReplyMin || p.size() > kInfoReplyMax)) {
    return unexpected(std::string(what) + ": " + std::to_string(p.size()) +
                      " payload bytes, expected 2 (no such memory) or 15 to 19");
  }
  PayloadReader r(p.payload());
  r.u8();
  MemInfoReply out;
  out.id = r.u8();
  if (p.size() >= kInfoReplyMin) {
    MemInfo info;
    info.type = static_cast<MemType>(r.u8());
    info.size = r.u32();
    const auto serial = r.rest();
    std::copy(serial.begin(), serial.end(), info.serial.begin());
    info.serial_size = static_cast<std::uint8_t>(serial.size());
    out.info = info;
  }
  return out;
}

Result<CrtpPacket> encode_mem_read_request(const MemReadRequest& r) {
  if (r.length == 0 || r.length > kMemMaxRead) {
    return unexpected("memory read request: length " + std::to_string(r.length) +
                      ", expected 1 to " + std::to_string(kMemMaxRead));
  }
  PayloadWriter w;
  put_addressed(w, r.id, r.address);
  w.u8(r.length);
  return wire::fixed_packet(Port::mem, kMemReadChannel, w);
}

Result<MemReadRequest> decode_mem_read_request(const CrtpPacket& p) {
  constexpr std::string_view what = "memory read request";
  if (auto st = wire::expect_address(p, Port::mem, kMemReadChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size(p, kAddressedHeader + 1, what); !st) {
    return unexpected(st.error());
  }
  PayloadReader r(p.payload());
  MemReadRequest out;
  out.id = r.u8();
  out.address = r.u32();
  out.length = r.u8();
  return out;
}

Result<CrtpPacket> encode_mem_read_reply(const MemReadReply& r) {
  if (r.status != kMemStatusOk && !r.data.empty()) {
    return unexpected("memory read reply: data with status " + std::to_string(r.status));
  }
  PayloadWriter w;
  put_addressed(w, r.id, r.address);
  w.u8(r.status);
  w.bytes(r.data.span());
  return wire::checked_packet(Port::mem, kMemReadChannel, w, "memory read reply");
}

Result<MemReadReply> decode_mem_read_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "memory read reply";
  if (auto st = wire::expect_address(p, Port::mem, kMemReadChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size_range(p, kAddressedHeader + 1, kMaxPayload, what); !st) {
    return unexpected(st.error());
  }
  PayloadReader r(p.payload());
  MemReadReply out;
  out.id = r.u8();
  out.address = r.u32();
  out.status = r.u8();
  if (out.status != kMemStatusOk && r.remaining() != 0) {
    return unexpected(std::string(what) + ": data after the failed status " +
                      std::to_string(out.status));
  }
  out.data = *SmallBytes<kMemMaxRead>::from(r.rest());
  return out;
}

Result<CrtpPacket> encode_mem_write_request(const MemWriteRequest& r) {
  if (r.data.empty()) return unexpected("memory write request: no data");
  PayloadWriter w;
  put_addressed(w, r.id, r.address);
  w.bytes(r.data.span());
  return wire::checked_packet(Port::mem, kMemWriteChannel, w, "memory write request");
}

Result<MemWriteRequest> decode_mem_write_request(const CrtpPacket& p) {
  constexpr std::string_view what = "memory write request";
  if (auto st = wire::expect_address(p, Port::mem, kMemWriteChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size_range(p, kAddressedHeader + 1, kMaxPayload, what); !st) {
    return unexpected(st.error());
  }
  PayloadReader r(p.payload());
  MemWriteRequest out;
  out.id = r.u8();
  out.address = r.u32();
  out.data = *SmallBytes<kMemMaxWrite>::from(r.rest());
  return out;
}

CrtpPacket encode_mem_write_reply(const MemWriteReply& r) {
  PayloadWriter w;
  put_addressed(w, r.id, r.address);
  w.u8(r.status);
  return wire::fixed_packet(Port::mem, kMemWriteChannel, w);
}

Result<MemWriteReply> decode_mem_write_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "memory write reply";
  if (auto st = wire::expect_address(p, Port::mem, kMemWriteChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size(p, kAddressedHeader + 1, what); !st) {
    return unexpected(st.error());
  }
  PayloadReader r(p.payload());
  MemWriteReply out;
  out.id = r.u8();
  out.address = r.u32();
  out.status = r.u8();
  return out;
}

}  // namespace flockd::crtp
